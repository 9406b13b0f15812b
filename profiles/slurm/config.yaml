# Run the workflow on a SLURM cluster through snakemake-executor-plugin-slurm
# (in environment.lock). From a login node, in a clone of the repository on the
# shared file system:
#
#   .venv/bin/snakemake --profile profiles/slurm                    # Table I, Fig. 1-2, checks
#   .venv/bin/snakemake --profile profiles/slurm robustness --config sweep=full
#
# profiles/default (the workflow profile: rerun-incomplete, keep-going, mtime
# triggers) still applies on top of this one.
#
# Account, partition and QoS are the user's and never set here:
#   --default-resources slurm_account=ACCOUNT slurm_partition=PARTITION --slurm-qos QOS
# on the command line, or the same keys in a copy of this profile of your own
# (e.g. ~/.config/snakemake/coal-slurm/config.yaml, then --profile coal-slurm).
# Without an account the plugin guesses one from sacct and otherwise submits
# without one (in plugin 2.8, --slurm-no-account is accepted but has no effect).
# On a cluster without an accounting database (sacct reports nothing) add
# --slurm-status-command squeue; SLURM's MinJobAge must then be at least
# 3 x --slurm-init-seconds-before-status-checks (40 s by default).
# See README.md, "Running on a cluster".

executor: slurm

# At most this many SLURM jobs queued or running at once (most sites cap a user's
# jobs at a few hundred); raise it to use more cores for the full sweep.
jobs: 100
# Submissions per second: a login node's sbatch is not free.
max-jobs-per-timespan: "10/1s"

# A group job runs its member jobs one after another: the plugin's job step
# executes a group with `--jobs 1`, so a group needs one core, and its runtime
# is the sum of its members'. `cores` is the limit Snakemake stacks a group
# within; with 1, it requests 1 CPU and sum(runtime).
cores: 1

# Sizes per rule, from the measured per-rule benchmarks
# (results/benchmarks/rules/*.tsv, 2 cores): a simulation takes 2-3 s and at most
# 166 MB RSS, a notebook 4-7 s and at most 205 MB, a check 0.5-1.3 s. Each member
# of a group job also starts a Snakemake of its own under srun (5-10 s more).
# runtime is in minutes: 2 per job leaves room for a busy node, and a group asks
# for the sum over its members; mem_mb 1000 is 5x the largest peak.
# They are set per rule (set-resources), so that a user's
#   --default-resources slurm_account=ACCOUNT slurm_partition=PARTITION
# (which replaces the whole default-resources list below) keeps them.
default-resources:
  runtime: 2
  mem_mb: 1000
  cpus_per_task: 1
set-resources:
  sim: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}
  seeds: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}
  table1: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}
  fig_states: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}
  fig_coalitions: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}
  check: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}
  claims: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}
  readme: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}
  run_config: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}
  # the tutorial notebook: CEN, DEC and COO on a two-source network
  custom_network: {runtime: 5, mem_mb: 1000, cpus_per_task: 1}
  # the calibration notebook (not in the default target): minutes, 2 worker processes
  calibration: {runtime: 60, mem_mb: 2000, cpus_per_task: 2}
  # The sweep (issue 10): a chunk is sweep_chunk_size points (10 by default) in one
  # process: 36-320 s in the committed laptop run (-j2, load ~5); the full preset
  # samples the same box. 15 min per chunk is 2.8x the slowest.
  sweep_chunk: {runtime: 15, mem_mb: 1000, cpus_per_task: 1}
  sweep_merge: {runtime: 5, mem_mb: 2000, cpus_per_task: 1}
  robustness_analysis: {runtime: 15, mem_mb: 2000, cpus_per_task: 1}
  robustness_readme: {runtime: 2, mem_mb: 1000, cpus_per_task: 1}

# Grouping: thousands of few-second jobs are a burden on a scheduler, so jobs go
# to SLURM in batches. group-components is how many otherwise unconnected parts
# of the DAG one group job may hold.
#   table1_runs:   the 10 simulations, 5 per SLURM job (2 jobs, side by side)
#   table1_report: notebooks (the tutorial's too), checks, the run's config record
#                  and README, 1 SLURM job once the runs are in (6 otherwise
#                  unconnected parts)
#   sweep:         5 chunks of the robustness sweep per SLURM job (~5 min: in the
#                  laptop run a point took 4.3 CPU-s, a chunk of 10 points 36-320 s
#                  of wall time at load ~5 on 2 cores); the design they read is drawn
#                  once on the submit host (sweep_design is a local rule)
#   sweep_report:  the merge of the chunks, the analysis notebook and (laptop) its
#                  README block, 1 SLURM job
groups:
  sim: table1_runs
  seeds: table1_runs
  table1: table1_report
  fig_states: table1_report
  fig_coalitions: table1_report
  check: table1_report
  claims: table1_report
  readme: table1_report
  custom_network: table1_report
  run_config: table1_report
  sweep_chunk: sweep
  sweep_merge: sweep_report
  robustness_analysis: sweep_report
  robustness_readme: sweep_report
group-components:
  table1_runs: 5
  table1_report: 6
  sweep: 5

# A job's outputs may appear on the submit host later than on the compute node
# (NFS attribute caching).
latency-wait: 60
# One resubmission of a failed job (a node failure, a preemption) before the
# run counts it as failed.
retries: 1
rerun-incomplete: true
