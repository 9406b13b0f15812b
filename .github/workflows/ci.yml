# Hosted CI: the reproduction, its checks against the paper and the test suite,
# on every push and pull request. `make lint` validates this file offline
# (check-jsonschema's GitHub-workflow schema and zizmor).
#
# Actions are pinned by full commit SHA (a tag can be moved), with the release
# in a comment; each SHA was read from the action's own repository at that tag.
name: CI

on:
  push:
  pull_request:

# Least privilege: the jobs only read the repository. Uploading artifacts
# needs no token scope.
permissions:
  contents: read

concurrency:
  group: ci-${{ github.workflow }}-${{ github.ref }}
  cancel-in-progress: true

jobs:
  lint:
    name: lint (ruff, mypy, snakemake --lint, this workflow, CITATION.cff)
    runs-on: ubuntu-24.04
    timeout-minutes: 20
    steps:
      - uses: actions/checkout@3d3c42e5aac5ba805825da76410c181273ba90b1 # v7.0.1
        with:
          persist-credentials: false

      - id: python
        uses: actions/setup-python@5fda3b95a4ea91299a34e894583c3862153e4b97 # v7.0.0
        with:
          python-version: "3.11"
          cache: pip
          cache-dependency-path: environment.lock

      - name: make lint
        env:
          PYTHON: ${{ steps.python.outputs.python-path }}
        run: make lint

  test:
    name: reproduce, test, SLURM test (Python 3.11)
    runs-on: ubuntu-24.04
    timeout-minutes: 90
    env:
      HYPOTHESIS_PROFILE: ci          # derandomized: a failure replays anywhere
      PIP_DISABLE_PIP_VERSION_CHECK: "1"
    steps:
      - uses: actions/checkout@3d3c42e5aac5ba805825da76410c181273ba90b1 # v7.0.1
        with:
          persist-credentials: false

      - id: python
        uses: actions/setup-python@5fda3b95a4ea91299a34e894583c3862153e4b97 # v7.0.0
        with:
          python-version: "3.11"
          # pip's download cache, keyed on the hashed locks: a changed pin is a new key.
          cache: pip
          cache-dependency-path: |
            environment.lock
            environment-lab.lock

      # .venv from environment.lock, then the whole workflow in the checkout:
      # it fails if a reproduced number leaves its tolerance, and it renders the
      # notebooks and results/check.md uploaded below.
      - name: make reproduce
        env:
          PYTHON: ${{ steps.python.outputs.python-path }}
        run: make reproduce

      # The page is built even when the reference check has failed, and shows why.
      - name: make report
        if: ${{ !cancelled() }}
        run: make report

      - name: make test
        env:
          PYTHON: ${{ steps.python.outputs.python-path }}
        run: make test

      # A single-node SLURM from Ubuntu's packages; tests/slurm/cluster.sh
      # installs and starts it, which needs root. PATH is kept so that make finds
      # the same tools as the steps above.
      - name: make test-slurm
        run: sudo --preserve-env=HYPOTHESIS_PROFILE env "PATH=$PATH" make test-slurm

      - name: upload rendered notebooks and the reference check
        if: ${{ !cancelled() }}
        uses: actions/upload-artifact@bbbca2ddaa5d8feaa63e36b76fdaad77386f024f # v7.0.0
        with:
          name: results
          path: |
            results/notebooks/*.html
            results/check.md
            results/claims.md
            results/report.html
          if-no-files-found: error
          retention-days: 30
