# Laptop preset of the identification census (issue 17): `snakemake -j2 identify`, about
# 15 min on 2 cores. A coarse stage-1 lattice, refined where it comes near Table I.
#
# Every value lies inside the bounds of coal.study.identification.lattice.BOUNDS (each with
# its reason; docs/guide/identification.md). This preset's coarseness: T in {30, 50, 80},
# Np in {4, 8, 14, 20} (4 is below the grid's diameter of 6 hops), lifetimes {2, 4, 6, 10},
# bargaining periods {1, 2}; the full preset (full.yaml) fills in between.
preset: laptop
description: "Coarse stage-1 lattice (3 T x 4 Np x 3 pairings x 2 chi x 2 periods x 4 lifetimes = 576 cells, both table_cost readings), refined over R x input_max near Table I."
axes:
  steps: [30, 50, 80]
  horizon: [4, 8, 14, 20]
  input_weight: [1.0]       # reference R (the calibrated one); stage 2 varies it
  input_max: [null]         # reference: links unbounded; stage 2 tries a bound
  pairing: [sequential, imbalance, random]
  standing_chi: [zero, index]
  bargaining_period: [1, 2]
  coalition_lifetime: [2, 4, 6, 10]
refine:
  input_weight: [0.1, 1.0, 10.0]   # R on a log range, a decade each side
  input_max: [null, 0.5]           # unbounded, and the bound the README says changes nothing
seeds: [3, 10, 30]          # random pairing: 3 seeds, 10 while within 3 %, 30 while within 1.5 %
extend_within: [0.03, 0.015]
reject_above: 0.05          # a cell whose COO(a) misses by more than 5 % skips COO(b)
refine_within: 0.02         # stage-1 cells within 2 % enter stage 2
consistent: 0.01            # the consistent set: all four entries within 1 %
chunk_size: 2               # plants per stage-1 job: 6 jobs
stage2_parts: 2
