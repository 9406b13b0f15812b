# Read automatically by every `snakemake` run in this directory (the workflow profile).
# A run interrupted by SIGINT or SIGKILL leaves its outputs marked incomplete in
# .snakemake/; rerun them instead of stopping with IncompleteFilesException.
rerun-incomplete: true
printshellcmds: true
# A failing check (or claim) still lets every independent artifact be built;
# the run still exits non-zero, naming the failed job.
keep-going: true
# Make-like: an input whose modification time is newer than the outputs reruns
# them, even when its content is unchanged (Snakemake otherwise compares the
# checksums of small inputs and skips the job), so touching a source file reruns
# the rules of its layer (workflow/rules/common.smk, `code`): a core module reruns
# everything, a claim module only what reads the claims.
max-checksum-file-size: 0
