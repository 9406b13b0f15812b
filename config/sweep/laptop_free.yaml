# Free laptop preset: the same Morris screening as laptop.yaml, but with the state weight q
# and the pump bound sampled instead of derived from T by the calibration's closed forms.
# `snakemake -j2 robustness --config sweep=laptop_free`. It shows what Table I looks like
# when the closed forms are not imposed: CEN and DEC then miss by large factors almost
# everywhere, so no point of it matches Table I (see its summary).
#
# The bounds. Each range is meant to contain every reasonable reading of the paper
# (Sec. V states none of these values); the reason for each bound is on its line.
# Keys not listed keep their packaged default (grid_size 4, sampling_time 1,
# setpoint 0.5, initial_state 0.25 are stated by the paper; polish is an implementation
# choice, seed is replaced by pairing_seeds).
preset: laptop_free
description: "Morris screening (10 trajectories) of the 11 unstated parameters, free mode (q and the pump bound sampled)."
method: morris
samples: 10                 # trajectories: the issue's minimum for screening
num_levels: 6               # 6 levels: a 2- or 3-level categorical then gets every level equally often
seed: 20150701
mode: free                  # q and the pump bound are screened too (anchored: see full.yaml)
pairing_seeds: 10           # a random-pairing point is the mean over seeds 0-9 (the calibration's count)
references: ../../references.yaml
parameters:
  # Np: 5 is below the grid's diameter (6 hops), so no MPC sees water reach the far corner;
  # 25 is half the default run, past which the horizon covers the whole fill (~41 steps at T = 50
  # from the first step on) and stops mattering. Calibrated: 14.
  horizon: {low: 5, high: 25, integer: true}
  # Lifetime: 1 dissolves a coalition at the step after it forms (the shortest the rule allows);
  # 16 is a third of the run, beyond the 10 that already keeps coalitions to the end.
  coalition_lifetime: {low: 1, high: 16, integer: true}
  # Bargaining period: the paper's "in general multiple of the sample time": 1 (every step) to
  # 5 (a tenth of the run, 4 bargaining rounds during the fill).
  bargaining_period: {low: 1, high: 5, integer: true}
  # Pairing: the paper does not say how players are paired; every rule the code has.
  pairing: [sequential, imbalance, random]
  # chi of a standing player in eq. (8): both readings of the paper.
  standing_chi: [zero, index]
  # Whether Table I's accumulated cost includes the chi paid: both readings.
  table_cost: [stage, stage_plus_chi]
  # T: 30 steps leaves the pump (anchored) 24 steps to fill; 100 is twice the default, beyond
  # which the tail after the fill only adds steady-state error. Fig. 1's axis is unlabeled.
  steps: {low: 30, high: 100, integer: true}
  # q: a decade either side of the closed form 998.4 (T = 50); contains the anchored value for
  # every T above (499 at T = 100, 1664 at T = 30).
  state_weight: {low: 100.0, high: 10000.0, log: true}
  # Pump bound: 0.03 cannot bring the 4 missing units in even in 100 steps; 0.5 brings them in
  # 8 steps (nearly unbounded). Contains the closed form for every T above (0.048-0.169).
  source_max: {low: 0.03, high: 0.5, log: true}
  # R: two decades either side of 1; against q ~ 1e3 a smaller R is negligible, and a larger
  # one makes moving water cost as much as the error it removes.
  input_weight: {low: 0.01, high: 100.0, log: true}
  # Link and sink bound: none (the closed forms assume none), loose (1.0, never active),
  # 0.25 and 0.1 (about the pump's rate, the tightest that still lets the water through).
  input_max: [null, 1.0, 0.25, 0.1]
