# Read automatically by every `snakemake` run in this directory (the workflow profile).
# A run interrupted by SIGINT or SIGKILL leaves its outputs marked incomplete in
# .snakemake/; rerun them instead of stopping with IncompleteFilesException.
rerun-incomplete: true
printshellcmds: true
# A failing check (or claim) still lets every independent artifact be built;
# the run still exits non-zero, naming the failed job.
keep-going: true
