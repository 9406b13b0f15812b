# Full preset: first-order and total Sobol indices (Saltelli design, SALib.sample.sobol)
# of every unstated parameter, for a cluster (`--profile profiles/slurm`). Do not run on
# a laptop: N (d + 2) = 1024 x 13 = 13312 points (about 1.6e5 simulations).
#
# Same bounds as laptop.yaml (reasons there); anchored mode, so state_weight and source_max
# follow steps through the calibration's closed forms and Table I's scale is not what is
# tested. (Pass mode: free and the two ranges of laptop.yaml for the unanchored study.)
preset: full
description: "Sobol indices (Saltelli, N = 1024, first and total order) of 9 parameters, anchored."
method: saltelli
samples: 1024               # base sample N (a power of 2): bootstrap CIs of ~+-0.03 on S1/ST
second_order: false
seed: 20150701
mode: anchored
pairing_seeds: 10
references: ../../references.yaml
parameters:
  horizon: {low: 5, high: 25, integer: true}
  coalition_lifetime: {low: 1, high: 16, integer: true}
  bargaining_period: {low: 1, high: 5, integer: true}
  pairing: [sequential, imbalance, random]
  standing_chi: [zero, index]
  table_cost: [stage, stage_plus_chi]
  steps: {low: 30, high: 100, integer: true}
  input_weight: {low: 0.01, high: 100.0, log: true}
  input_max: [null, 1.0, 0.25, 0.1]
