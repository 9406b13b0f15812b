$schema: "https://json-schema.org/draft/2020-12/schema"
title: coal experiment configuration
description: >
  Every parameter of the closed-loop experiment of Fele, Maestre & Camacho (ACC 2015),
  Section V. Values the paper does not state are assumptions; defaults.yaml gives each
  one's value and the reason it was chosen.
type: object
additionalProperties: false
required: [grid_size, sampling_time, horizon, state_weight, input_weight, setpoint,
           initial_state, input_max, source_max, steps, bargaining_period,
           coalition_lifetime, pairing, seed, standing_chi, table_cost, polish]
properties:
  grid_size:
    description: "G: the network is a G x G grid of storage nodes (the paper: 4); null when the network comes from a network file (`coal run --network`)."
    type: [integer, "null"]
    minimum: 2
  sampling_time:
    description: "Ts in eq. (15), time units per step."
    type: number
    exclusiveMinimum: 0
  horizon:
    description: "Np, prediction horizon of every MPC, in steps (eq. (3), (9))."
    type: integer
    minimum: 1
  state_weight:
    description: "Q = state_weight * I in eq. (2)."
    type: number
    minimum: 0
  input_weight:
    description: "R = input_weight * I in eq. (2)."
    type: number
    minimum: 0
  setpoint:
    description: "x-bar, the level every node is regulated to (the paper: 0.5)."
    type: number
  initial_state:
    description: "x(0) of every node (the paper: 0.25)."
    type: number
  input_max:
    description: "Common upper bound on every neighbour-to-neighbour flow and on the sink; null for none."
    type: [number, "null"]
    exclusiveMinimum: 0
  source_max:
    description: "Upper bound on the pump flow from the source into the top-left node; null for none."
    type: [number, "null"]
    exclusiveMinimum: 0
  steps:
    description: "T, length of the closed-loop simulation, in steps."
    type: integer
    minimum: 1
  bargaining_period:
    description: "Steps between two bargaining instants (Sec. III)."
    type: integer
    minimum: 1
  coalition_lifetime:
    description: "Steps after its last merger at which a coalition dissolves back to singletons."
    type: integer
    minimum: 1
  pairing:
    description: "How players are paired at a bargaining instant."
    enum: [random, imbalance, sequential]
  seed:
    description: "Seed of the random pairing."
    type: integer
    minimum: 0
  standing_chi:
    description: "chi_i of a standing player in eq. (8): 'index' applies the cost index to the player itself, 'zero' charges nothing."
    enum: [index, zero]
  table_cost:
    description: "Which accumulated cost Table I reports: 'stage' (eq. (16) summed) or 'stage_plus_chi' (adds the cooperation costs paid)."
    enum: [stage, stage_plus_chi]
  polish:
    description: "Polish every interior-point solution on its active set (removes the sqrt(tol) leak through inactive flows)."
    type: boolean
# Solver keys: optional (the default is used when absent), validated like the keys above,
# and not part of the experiment's record (Config.to_dict, results/config.json): they
# choose how the same QPs are solved, not which. The workflow runs the defaults.
solver_properties:
  qp_backend:
    description: "How each player's QP data are built: 'direct' (numpy, the default) or 'cvxpy' (the readable reference formulation, compiled; same data to 1e-14)."
    enum: [direct, cvxpy]
