# Workflow-only settings. The experiment's parameters are NOT here: they are the
# packaged defaults in src/coal/config/defaults.yaml (shared with `coal run`),
# loaded by the Snakefile as a second configfile. Any key of either file can be
# overridden on the command line, e.g. `snakemake -j2 --config horizon=12`.
# Allowed values: workflow/schemas/workflow.schema.yaml and src/coal/config/schema.yaml.
#
# These values and the packaged defaults are the reference: what results/, figures/ and
# the README show. Any other value makes the run an experiment, written to
# experiments/<name>/ (coal.study.experiment), and leaves the reference alone.

# With `pairing: random`, Table I reports for COO and CIR the mean over these seeds
# (the paper does not say how players were paired, so one run is one sample). With a
# deterministic pairing (the default, `sequential`) only `seed` runs.
pairing_seeds: [0, 1, 2, 3, 4]

# Number of evenly spaced grid snapshots in figures/coalitions (the paper's Fig. 2).
n_snapshots: 8

# Passed to notebooks/calibration.ipynb (rule `calibration`, not part of the default target).
calibration_quick: false

# The robustness study (issue 10; rules in workflow/rules/robustness*.smk, not part of the
# default target): the parameter space config/sweep/<sweep>.yaml, run by `snakemake -j2
# robustness`. smoke: a handful of points (tests); laptop: Morris screening, <= 15 min on
# 2 cores (committed); full: Sobol indices, for a cluster.
sweep: laptop

# Points per sweep job. The merged points.csv does not depend on it (nor on -j); a killed
# sweep reruns only its unfinished chunks. 10 points is ~1 min of work, so a kill loses
# little, and the 2 cores stay balanced.
sweep_chunk_size: 10

# The identification census (`snakemake -j2 identify`): config/identification/<preset>.yaml.
preset: laptop

# Name the experiment directory experiments/<experiment>/ (null: a hash of the
# configuration, or the reference when nothing differs). Not part of the configuration.
experiment: null

# An experiment's reference check and claims are reports; true makes them fail the run
# as the reference's do. Not part of the configuration.
strict: false
