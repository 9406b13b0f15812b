# Full preset of the identification census (issue 17):
#   snakemake -j2 identify --config preset=full
#   snakemake --profile profiles/slurm identify --config preset=full
# 104 stage-1 jobs (one plant each: T x Np), then 8 stage-2 jobs. Stage 1 is about 10
# CPU-hours; stage 2 costs what stage 1 finds near Table I, about 13 more if 1 % of the cells
# are (docs/guide/identification.md gives the measured cost and the projection).
#
# Resolution inside BOUNDS (coal.study.identification.lattice): T every 10 steps from 20
# to 60, then 80, 100, 150; Np 2-6 every step (below and at the grid's diameter), then
# every 2-3 to 20, then 25 and 30; lifetime every step to 8, then 10, 12, 15 (from ~10 on
# coalitions last to the end of the run); bargaining periods 1-4 and 6.
preset: full
description: "The whole census: 8 T x 13 Np x 3 pairings x 2 chi x 5 periods x 11 lifetimes = 34320 cells, both table_cost readings, refined over R x input_max near Table I."
axes:
  steps: [20, 30, 40, 50, 60, 80, 100, 150]
  horizon: [2, 3, 4, 5, 6, 8, 10, 12, 14, 17, 20, 25, 30]
  input_weight: [1.0]
  input_max: [null]
  pairing: [sequential, imbalance, random]
  standing_chi: [zero, index]
  bargaining_period: [1, 2, 3, 4, 6]
  coalition_lifetime: [1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 15]
refine:
  input_weight: [0.01, 0.1, 1.0, 10.0, 100.0]
  input_max: [null, 0.1, 0.5]
seeds: [3, 10, 30]
extend_within: [0.03, 0.015]
reject_above: 0.05
refine_within: 0.02
consistent: 0.01
chunk_size: 1
stage2_parts: 8
