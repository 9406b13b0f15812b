# Default experiment: the paper's Section V. Shared by `coal run` and the Snakemake workflow.
# Values marked "stated" are the paper's; every other value is an assumption, calibrated
# once for ALL schemes together (notebooks/calibration.ipynb, results/calibration.json)
# and explained in the README's "Assumptions" table.
grid_size: 4            # stated: "arranged into a 4 by 4 matrix"
sampling_time: 1.0      # assumed: Ts only enters as source_max*Ts, input_max*Ts and R/Ts^2, so 1 loses no generality
horizon: 14             # assumed: sets how much a merger gains over chi, so it fits COO(a) (-0.4%; 15: -2.4%); not pinned by Table I (census: 8, 14, 20 within 1%)
state_weight: 998.4     # assumed: DEC ~ 15*q*0.25^2*T = 4.68e4 at T = 50 (closed form, not fitted)
input_weight: 1.0       # assumed: R from 0.1 to 10 moves no Table I entry by more than 0.05 points
setpoint: 0.5           # stated: "target setpoint x_i = 0.5"
initial_state: 0.25     # stated: "x_i(0) = 0.25"
input_max: null         # assumed: links and sink unbounded; a bound of 0.5 changes nothing
source_max: 0.0986      # assumed: CEN/DEC = 0.299 needs the pump to bring the missing 4 units in 40.6 of 50 steps (closed form)
steps: 50               # assumed: only the time resolution (T, Np, lifetime, 1/q scale together)
bargaining_period: 1    # assumed: bargain at every step ("in general multiple of the sample time"); 2 puts COO 12-16% high
coalition_lifetime: 6   # assumed: the grid fills by step ~41, so coalitions can dissolve before the end; not pinned by Table I (census: 2-10 within 1%)
pairing: sequential     # assumed: deterministic maximal matching in link order; random pairing's 10-seed mean misses COO(b) by 1.3%
seed: 0                 # used by pairing=random only
standing_chi: zero      # assumed: a merger pays its whole chi12; with 'index' it pays 2|P1||P2| or 1 link and COO(a) = COO(b)
table_cost: stage       # assumed: Table I reports eq. (16) summed, without chi ('stage_plus_chi' puts COO(a) at +31%)
polish: true            # implementation: exact zeros on inactive flows (no interior-point leak)
