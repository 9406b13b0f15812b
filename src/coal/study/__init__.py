"""The replication study built on the ``coal`` core.

Everything here is specific to reproducing Sec. V of the paper: Table I and its
reference check, the seven claims, the calibration of the unstated parameters,
the pairing-seed summaries, the figures and the notebooks' parameter checks.
The core (network, mpc, coalitions, bargaining, controller, simulate, results)
never imports this subpackage; ``tests/test_architecture.py`` holds that line.
"""
