# Full preset: first-order and total Sobol indices (Saltelli design, SALib.sample.sobol)
# of every unstated parameter, for a cluster (`--profile profiles/slurm`). Do not run on
# a laptop: N (d + 2) = 1024 x 11 = 11264 points, about 1.35e5 simulations (6 per point,
# 24 with random pairing: 10 seeds of COO(a) and COO(b)); ~13-14 core-hours from the
# laptop preset's CPU time per point (by pairing rule). On a cluster, pass e.g.
# --config sweep_chunk_size=50.
#
# The same space as laptop.yaml (anchored: state_weight and source_max follow steps through
# the calibration's closed forms), so Morris screening there and Sobol indices here describe
# one space; the bounds and their reasons are copied from it. For the unanchored study, use
# mode: free with the two extra ranges of laptop_free.yaml. (The "levels" named below are
# laptop's Morris levels; a Saltelli design draws every integer of each range.)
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
  # Np: 6 is the grid's diameter (6 hops), below which no MPC sees water reach the far
  # corner; 25 is half the default run, past which the horizon covers the whole fill (~41
  # steps at T = 50) and stops mattering. Levels 6, 10, 14, 18, 22, 25; calibrated: 14.
  horizon: {low: 6, high: 25, integer: true}
  # Lifetime: 2 (a coalition acts at the step it forms and the next) to 11 steps, beyond the
  # 10 that already keeps coalitions to the end of the default run. Levels 2, 4, 6, 8, 10, 11.
  coalition_lifetime: {low: 2, high: 11, integer: true}
  # Bargaining period: the paper's "in general multiple of the sample time": 1 (every step)
  # to 4 (a bargaining round every 4 steps, 10 rounds during the fill).
  bargaining_period: {low: 1, high: 4, integer: true}
  # Pairing: the paper does not say how players are paired; every rule the code has.
  pairing: [sequential, imbalance, random]
  # chi of a standing player in eq. (8): both readings of the paper.
  standing_chi: [zero, index]
  # Whether Table I's accumulated cost includes the chi paid: both readings.
  table_cost: [stage, stage_plus_chi]
  # T: 26 steps leaves the pump 21 steps to fill; 85 is 1.7 times the default, beyond
  # which the tail after the fill only adds steady-state error. Fig. 1's time axis is
  # unlabeled. Levels 26, 38, 50, 62, 74, 85.
  steps: {low: 26, high: 85, integer: true}
  # R: two decades either side of 1; against q ~ 1e3 a smaller R is negligible, and a larger
  # one makes moving water cost as much as the error it removes.
  input_weight: {low: 0.01, high: 100.0, log: true}
  # Link and sink bound: none (the closed forms assume none), loose (1.0, never active),
  # 0.25 and 0.1 (about the pump's rate, the tightest that still lets the water through).
  input_max: [null, 1.0, 0.25, 0.1]
