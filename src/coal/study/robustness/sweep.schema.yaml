$schema: "https://json-schema.org/draft/2020-12/schema"
title: coal robustness-study parameter space
description: >
  A space file of the robustness study (config/sweep/*.yaml, or anywhere: its
  relative paths resolve from its own folder), read by
  coal.study.robustness.space.load_space, which validates it with this schema
  and then checks what JSON Schema cannot say (low <= high, finite range ends,
  a log range above 0, a power of 2 for sobol and saltelli, values allowed by
  the experiment schema src/coal/config/schema.yaml, the keys that anchored
  mode derives, the references file on disk). It names the sampling method and
  its size, and gives any experiment config key a fixed value, a list of
  levels or a range; keys left out keep their packaged defaults.
type: object
additionalProperties: false
required: [method, samples]
allOf:
  - if: {required: [num_levels], properties: {method: {not: {const: morris}}}}
    then:
      description: "num_levels is a morris setting: remove it, or use method: morris"
      not: {required: [num_levels]}
  - if: {required: [second_order], properties: {method: {not: {enum: [saltelli, sobol_indices]}}}}
    then:
      description: "second_order is a saltelli setting: remove it, or use method: saltelli"
      not: {required: [second_order]}
properties:
  preset:
    description: "Name of the space (default: the file name without .yaml)."
    type: string
    minLength: 1
  description:
    description: "Free text: what the space is for."
    type: string
  method:
    description: >
      Sampling method: grid (full grid over levels; a range gets `samples` levels),
      sobol or lhs (space-filling, scipy.stats.qmc, `samples` points; sobol needs a
      power of 2), morris (SALib.sample.morris, `samples` trajectories of d + 1 points),
      saltelli or sobol_indices (SALib.sample.sobol for Sobol indices, base sample
      `samples`, a power of 2; N (d + 2) points, N (2d + 2) with second_order).
    enum: [grid, sobol, lhs, morris, saltelli, sobol_indices]
  samples:
    description: "Size of the design; its meaning depends on the method (see method)."
    type: integer
    minimum: 1
  seed:
    description: "Seed of the design (Sobol scrambling, Latin hypercube, Morris trajectories)."
    type: integer
    minimum: 0
    default: 0
  mode:
    description: >
      anchored: state_weight and source_max are derived from steps by the calibration's
      closed forms (coal.study.calibration.physical_start) and may not be given;
      free: they are parameters like any other.
    enum: [anchored, free]
    default: anchored
  pairing_seeds:
    description: "Seeds averaged at a pairing: random point: a count n (seeds 0..n-1) or a list."
    oneOf:
      - type: integer
        minimum: 1
      - type: array
        items: {type: integer, minimum: 0}
        minItems: 1
        uniqueItems: true
    default: 10
  references:
    description: >
      references.yaml, relative to this file (or absolute): the published values
      for the anchor and the errors. Without it: references.yaml in the working directory.
    type: string
    minLength: 1
  num_levels:
    description: "Morris only: number of grid levels of each trajectory."
    type: integer
    minimum: 2
    default: 6
  second_order:
    description: "saltelli/sobol_indices only: also sample for second-order indices."
    type: boolean
    default: false
  parameters:
    description: "Config key -> fixed value, list of levels, or range {low, high, log, integer} (default: none, the packaged defaults' one point)."
    type: [object, "null"]
    propertyNames:
      enum: [grid_size, sampling_time, horizon, state_weight, input_weight, setpoint,
             initial_state, input_max, source_max, steps, bargaining_period,
             coalition_lifetime, pairing, seed, standing_chi, table_cost, polish]
    additionalProperties:
      oneOf:
        - description: "A fixed value."
          type: [number, string, boolean, "null"]
        - description: "Levels: the parameter takes one of these values."
          type: array
          minItems: 1
          uniqueItems: true
          items:
            type: [number, string, boolean, "null"]
        - description: "A numeric range."
          type: object
          additionalProperties: false
          required: [low, high]
          properties:
            low: {type: number}
            high: {type: number}
            log:
              description: "Sample on a log scale (needs low > 0)."
              type: boolean
              default: false
            integer:
              description: "Integer values low..high, each level equally likely."
              type: boolean
              default: false
