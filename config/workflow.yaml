# Workflow-only settings. The experiment's parameters are NOT here: they are the
# packaged defaults in src/coal/config/defaults.yaml (shared with `coal run`),
# loaded by the Snakefile as a second configfile. Any key of either file can be
# overridden on the command line, e.g. `snakemake -j2 --config horizon=12`.
# Allowed values: config/workflow.schema.yaml and src/coal/config/schema.yaml.

# Table I reports, for COO and CIR, the mean over these random-pairing seeds
# (the paper does not say how players were paired, so one run is one sample).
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
