$schema: "https://json-schema.org/draft/2020-12/schema"
title: coal workflow settings
description: >
  Keys of config/workflow.yaml. The experiment keys are validated separately
  against src/coal/config/schema.yaml; a key that belongs to neither schema is
  refused before any job runs.
type: object
additionalProperties: false
required: [pairing_seeds, n_snapshots, calibration_quick, sweep, sweep_chunk_size, preset, experiment, strict]
properties:
  pairing_seeds:
    description: "Random-pairing seeds behind the COO/CIR means of Table I when pairing is random (at least one, no repeats)."
    type: array
    items:
      type: integer
      minimum: 0
    minItems: 1
    uniqueItems: true
    default: [0, 1, 2, 3, 4]
  n_snapshots:
    description: "Number of evenly spaced grid snapshots in figures/coalitions.{png,pdf}."
    type: integer
    minimum: 1
    maximum: 24
    default: 8
  calibration_quick:
    description: "Run notebooks/calibration.ipynb in its quick mode (rule `calibration` only)."
    type: boolean
    default: false
  sweep:
    description: "Preset of the robustness study: the space file config/sweep/<sweep>.yaml (smoke, laptop, full)."
    type: string
    pattern: "^[A-Za-z0-9_-]+$"
    default: laptop
  sweep_chunk_size:
    description: "Points per sweep job (the merged points.csv is the same for every chunk size)."
    type: integer
    minimum: 1
    default: 10
  preset:
    description: "Preset of the identification census (target `identify`): the lattice file config/identification/<preset>.yaml (tiny, laptop, full)."
    type: string
    pattern: "^[A-Za-z0-9_-]+$"
    default: laptop
  experiment:
    description: "Name of an experiment: its outputs go to experiments/<name>/, never to the reference results/ and figures/. null: the reference if every value is the default, else experiments/<hash of the configuration>/."
    type: [string, "null"]
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
    default: null
  strict:
    description: "Make an experiment's reference check and claims fail the run, as the reference's always do (otherwise they are reports)."
    type: boolean
    default: false
