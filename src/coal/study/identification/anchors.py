"""Exact anchors: ``q`` and the pump bound that put CEN and DEC at Table I's printed values.

CEN and DEC read only the plant and MPC keys (``steps`` T, ``input_weight`` R,
``input_max``, ``horizon`` Np, ``sampling_time``), never the bargaining keys. For
each combination of those keys, :func:`anchor` finds the state weight ``q`` and
the pump bound ``source_max`` for which the *real* closed loop gives

    CEN = Table I's CEN and DEC = Table I's DEC, each to ``rtol`` (1e-6) relative.

The problem is nearly triangular: DEC is set mostly by ``q`` (only the source
node moves, ``DEC ~ 15 q gap^2 T``), and the ratio CEN/DEC by the pump bound
(how fast the missing water comes in). So it is solved as nested 1-D solves: for
a trial pump bound, a secant iteration in ``q`` puts DEC on target (DEC is
increasing in ``q``, nearly proportional to it); a secant iteration in
``log source_max`` then puts CEN on target. Both start from the closed forms of
:func:`coal.study.calibration.physical_start`. The closed-form anchor of the
earlier sweep (``q = DEC / (15 gap^2 T)``) leaves out the source node's own
filling cost, which puts DEC 0.16-0.28 % high: outside the values that print as
Table I's 4.68.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from coal.bank import ControllerBank
from coal.config import Config
from coal.scheme import Scheme
from coal.simulate import network_from_config, simulate
from coal.study.calibration import PAPER_TABLE1, physical_start

__all__ = ["ANCHOR_KEYS", "RTOL", "Anchor", "AnchorError", "anchor", "printed"]

#: Keys that CEN and DEC read besides q and the pump bound: one anchor per combination.
ANCHOR_KEYS: tuple[str, ...] = ("steps", "input_weight", "input_max", "horizon", "sampling_time")
#: Relative accuracy of an anchor: four decades inside the printed precision of Table I
#: (three significant digits, a half-width of 1.8e-3 relative at 1.40 and 1.1e-3 at 4.68).
RTOL = 1e-6
_CEN, _DEC = Scheme("cen"), Scheme("dec")
_MAX_ITER = 40


class AnchorError(RuntimeError):
    """The nested solve did not reach ``rtol``; the message names the keys and the residuals."""


def printed(value: float, digits: int = 3) -> str:
    """``value`` as Table I prints it: ``digits`` significant digits (``'1.40e+04'``)."""
    return f"{float(value):.{digits - 1}e}"


@dataclass(frozen=True)
class Anchor:
    """One anchored plant: the solved ``q`` and pump bound, and CEN/DEC there.

    Attributes
    ----------
    keys
        The anchor keys' values (:data:`ANCHOR_KEYS`).
    state_weight, source_max
        The solved ``q`` and pump bound.
    cen, dec
        CEN and DEC of the closed loop at the anchor (accumulated eq. (16) costs).
    runs
        Closed-loop runs the solve took (CEN and DEC together).

    """

    keys: dict[str, Any]
    state_weight: float
    source_max: float
    cen: float
    dec: float
    runs: int

    def overrides(self) -> dict[str, Any]:
        """Config overrides that reproduce this anchor."""
        return {**self.keys, "state_weight": self.state_weight, "source_max": self.source_max}

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-serialisable dict."""
        return {
            "keys": dict(self.keys),
            "state_weight": self.state_weight,
            "source_max": self.source_max,
            "CEN": self.cen,
            "DEC": self.dec,
            "runs": self.runs,
        }


def _secant(
    f: Callable[[float], float], x0: float, x1: float, rtol: float, what: str
) -> tuple[float, float]:
    """Root of ``f`` (a relative residual) by the secant method; returns ``(x, f(x))``."""
    f0, f1 = f(x0), f(x1)
    for _ in range(_MAX_ITER):
        if abs(f1) <= rtol:
            return x1, f1
        if f1 == f0:
            break
        x0, x1, f0 = x1, x1 - f1 * (x1 - x0) / (f1 - f0), f1
        f1 = f(x1)
    if abs(f1) <= rtol:
        return x1, f1
    raise AnchorError(f"{what}: residual {f1:.3g} after {_MAX_ITER} secant steps (rtol {rtol:g})")


def anchor(
    base: Config,
    keys: Mapping[str, Any] | None = None,
    reference: Mapping[str, float] = PAPER_TABLE1,
    rtol: float = RTOL,
) -> Anchor:
    """Solve ``q`` and ``source_max`` so that CEN and DEC equal ``reference`` to ``rtol``.

    Parameters
    ----------
    base
        The experiment; ``keys`` are applied to it first.
    keys
        Values of :data:`ANCHOR_KEYS` (others are refused: they do not move CEN or DEC,
        or they are what the anchor solves for).
    reference
        Table I (``'CEN'`` and ``'DEC'`` are read).
    rtol
        Relative accuracy of both entries.

    Raises
    ------
    ValueError
        If ``keys`` holds a key outside :data:`ANCHOR_KEYS`.
    AnchorError
        If either solve does not converge.

    """
    keys = dict(keys or {})
    bad = sorted(set(keys) - set(ANCHOR_KEYS))
    if bad:
        raise ValueError(f"anchor keys {bad} are not allowed: must be among {list(ANCHOR_KEYS)}")
    config = base.replace(**keys)
    if config.grid_size is None:
        raise ValueError("grid_size is null: anchors need the paper's grid")
    cen_ref, dec_ref = float(reference["CEN"]), float(reference["DEC"])
    gap = abs(config.setpoint - config.initial_state)
    start = physical_start(config.steps, {"CEN": cen_ref, "DEC": dec_ref}, config.grid_size, gap)
    runs = 0

    def cost(scheme: Scheme, q: float, s: float) -> float:
        nonlocal runs
        c = config.replace(state_weight=q, source_max=s)
        runs += 1
        bank = ControllerBank(network_from_config(c), c)
        return float(simulate(c, scheme, bank=bank).accumulated_cost)

    solved_q: dict[float, float] = {}

    def q_for(s: float) -> float:
        # inner solve: DEC on target at this pump bound
        if s not in solved_q:
            q0 = start["state_weight"]
            q, _ = _secant(
                lambda q: cost(_DEC, q, s) / dec_ref - 1.0,
                q0,
                q0 * (1.0 - 2e-3),
                rtol,
                f"DEC at source_max {s:.6g}, {keys}",
            )
            solved_q[s] = q
        return solved_q[s]

    def cen_residual(log_s: float) -> float:
        s = math.exp(log_s)
        return cost(_CEN, q_for(s), s) / cen_ref - 1.0

    s0 = start["water_per_step"] / config.sampling_time
    log_s, _ = _secant(cen_residual, math.log(s0), math.log(s0 * 1.02), rtol, f"CEN, {keys}")
    s = math.exp(log_s)
    q = q_for(s)
    cen, dec = cost(_CEN, q, s), cost(_DEC, q, s)
    for name, v, ref in (("CEN", cen, cen_ref), ("DEC", dec, dec_ref)):
        if abs(v / ref - 1.0) > rtol:
            raise AnchorError(f"{name} = {v:.9g} at the anchor of {keys}, not {ref:g} to {rtol:g}")
    return Anchor(keys, q, s, cen, dec, runs)
