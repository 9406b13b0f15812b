"""The SLURM tests run only under ``make test-slurm`` (issue 11).

They need a SLURM controller, which ``tests/slurm/cluster.sh`` brings up, and
take several minutes, so plain ``make test`` (``pytest`` over ``tests/``) does
not collect them. ``make test-slurm`` sets ``COAL_SLURM_TESTS=1``.
"""

from __future__ import annotations

import os

if os.environ.get("COAL_SLURM_TESTS") != "1":
    collect_ignore_glob = ["test_*.py"]
