# Laptop preset: Morris screening of every unstated parameter (issue 10), anchored.
# `snakemake -j2 robustness` (<= 15 min on 2 cores): 14 trajectories of d + 1 = 10 points.
#
# Anchored: the state weight q and the pump bound follow from T through the calibration's
# closed forms (DEC ~ 15 q 0.25^2 T; the pump brings the missing 4 units in over the share of
# the run that CEN/DEC fixes), so CEN and DEC match Table I at every point and the question
# is what the coalitional readings do. laptop_free.yaml screens q and the pump bound too.
#
# The bounds. Each range is meant to contain every reasonable reading of the paper
# (Sec. V states none of these values); the reason for each bound is on its line. The 6
# Morris levels u = 0, 0.2, ..., 1 decode an integer range of n values to low + floor(u n)
# (the last level capped at high): each range below is sized so that the calibrated reading
# (Np 14, lifetime 6, T 50) is one of its levels. Keys not listed keep their packaged default (grid_size 4, sampling_time
# 1, setpoint 0.5, initial_state 0.25 are stated by the paper; polish is an implementation
# choice, seed is replaced by pairing_seeds).
preset: laptop
description: "Morris screening (14 trajectories) of the 9 unstated parameters left once q and the pump bound are anchored to T."
method: morris
samples: 14                 # trajectories: above the issue's minimum of 10
num_levels: 6               # SALib wants an even number; 6 levels, see the ranges
seed: 20150701
mode: anchored              # q and the pump bound from T (closed forms); laptop_free.yaml samples them
pairing_seeds: 10           # a random-pairing point is the mean over seeds 0-9 (the calibration's count)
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
