# Tiny preset: the test suite's (tests/test_identification*.py). Two plants, 12 cells.
preset: tiny
description: "Two plants (Np 4 and 14 at T = 30) x two pairings x two lifetimes: the census's machinery, not an answer."
axes:
  steps: [30]
  horizon: [4, 14]
  input_weight: [1.0]
  input_max: [null]
  pairing: [sequential, random]
  standing_chi: [zero]
  bargaining_period: [1]
  coalition_lifetime: [3, 6]
refine:
  input_weight: [1.0, 10.0]
  input_max: [null]
seeds: [2, 3]
extend_within: [0.5]
reject_above: 0.5
refine_within: 0.5
consistent: 0.01
chunk_size: 1
