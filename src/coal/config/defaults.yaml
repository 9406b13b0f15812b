# Default experiment: the paper's Section V. Shared by `coal run` and the Snakemake workflow.
# Each value the paper leaves unstated carries the reason it was chosen (see README, "Assumptions").
grid_size: 4            # stated: "arranged into a 4 by 4 matrix"
sampling_time: 1.0      # ASSUMED (placeholder, calibrated in notebooks/calibration.ipynb)
horizon: 10             # ASSUMED (placeholder)
state_weight: 1000.0    # ASSUMED (placeholder)
input_weight: 1.0       # ASSUMED (placeholder)
setpoint: 0.5           # stated: "target setpoint x_i = 0.5"
initial_state: 0.25     # stated: "x_i(0) = 0.25"
input_max: null         # ASSUMED (placeholder)
source_max: 0.1         # ASSUMED (placeholder)
steps: 50               # ASSUMED (placeholder)
bargaining_period: 1    # ASSUMED (placeholder)
coalition_lifetime: 10  # ASSUMED (placeholder)
pairing: random         # ASSUMED (placeholder)
seed: 0                 # ASSUMED (placeholder)
standing_chi: index     # ASSUMED (placeholder)
table_cost: stage       # ASSUMED (placeholder)
polish: true            # implementation choice: exact zeros on inactive flows
