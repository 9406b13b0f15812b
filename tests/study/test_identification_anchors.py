"""Exact anchors: CEN and DEC at Table I's printed values on the real closed loop."""

from __future__ import annotations

import pytest

from coal.config import load_config
from coal.study.calibration import PAPER_TABLE1
from coal.study.identification.anchors import RTOL, anchor, printed


@pytest.mark.parametrize("steps", [30, 50, 80])
def test_anchor_prints_as_table1(steps: int) -> None:
    a = anchor(load_config(), {"steps": steps})
    assert a.keys == {"steps": steps}
    for value, label in ((a.cen, "CEN"), (a.dec, "DEC")):
        ref = PAPER_TABLE1[label]
        assert abs(value / ref - 1.0) <= RTOL
        assert printed(value) == printed(ref)


def test_closed_form_anchor_misses_the_printed_dec() -> None:
    # the earlier anchor q = DEC / (15 gap^2 T) leaves out the source node's filling cost
    from coal.simulate import simulate

    base = load_config()
    q = PAPER_TABLE1["DEC"] / (15 * 0.25**2 * base.steps)
    dec = simulate(base.replace(state_weight=q), "dec").accumulated_cost
    assert printed(dec) != printed(PAPER_TABLE1["DEC"])


def test_anchor_refuses_keys_it_does_not_solve_for() -> None:
    with pytest.raises(ValueError, match="pairing"):
        anchor(load_config(), {"pairing": "random"})


def test_printed() -> None:
    assert printed(14000.0) == "1.40e+04"
    assert printed(46849.0) == "4.68e+04"
    assert printed(46851.0) == "4.69e+04"
