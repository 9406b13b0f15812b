# Smoke preset: a handful of short runs that exercise every part of the sweep (anchored
# derivation, grid decoding, deterministic and random pairing, seed means, margins) in
# well under a minute on 2 cores. For the tests and the SLURM test, not for conclusions.
# Its outputs (results/robustness/smoke/, results/notebooks/robustness_smoke.*) are not
# committed: `snakemake -j2 robustness --config sweep=smoke` leaves `git status` clean.
preset: smoke
description: "8 short points: steps x lifetime x pairing, anchored, 2 pairing seeds."
method: grid
samples: 2                  # a range gets 2 levels (its ends)
seed: 0
mode: anchored              # state_weight and source_max follow steps (closed forms)
pairing_seeds: 2            # random pairing averaged over seeds 0, 1
references: ../../references.yaml
parameters:
  steps: {low: 16, high: 24, integer: true}   # short runs: the smoke test measures plumbing, not the paper
  horizon: 8                                   # shorter than the default 14, so each QP is small
  coalition_lifetime: [4, 6]
  pairing: [sequential, random]
