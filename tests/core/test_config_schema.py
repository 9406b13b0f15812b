"""coal's own schema check accepts and refuses exactly what jsonschema does.

coal validates ``schema.yaml`` itself (importing jsonschema costs seconds per
workflow job); the Snakefile validates the same file with jsonschema. These
tests keep the two in agreement.
"""

from __future__ import annotations

from typing import Any

import jsonschema
import pytest
from hypothesis import given
from hypothesis import strategies as st

from coal.config import SUPPORTED_KEYWORDS, load_schema, violation

PROPS: dict[str, Any] = load_schema()["properties"]

values = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-10, max_value=10),
    st.floats(allow_nan=False, allow_infinity=False, min_value=-10, max_value=10),
    st.sampled_from([0, 0.0, 1, 1.0, 2.5, -0.0, 1e-300]),
    st.text(max_size=5),
    st.sampled_from(["random", "imbalance", "sequential", "index", "zero", "stage", "a"]),
    st.lists(st.integers(), max_size=2),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=1),
)


@pytest.mark.parametrize("key", sorted(PROPS))
@given(value=values)
def test_coal_and_jsonschema_agree(key: str, value: Any) -> None:
    expected = jsonschema.Draft202012Validator(PROPS[key]).is_valid(value)
    assert (violation(value, PROPS[key]) is None) == expected


def test_schema_uses_only_supported_keywords() -> None:
    for key, prop in PROPS.items():
        assert set(prop) <= SUPPORTED_KEYWORDS, key
        assert prop.get("description"), f"{key} has no description"


def test_the_checker_refuses_what_it_should() -> None:
    horizon = PROPS["horizon"]
    assert violation(0, horizon) == "must be >= 1"
    assert violation(2.5, horizon) == "must be an integer"
    assert violation(True, horizon) == "must be an integer"
    assert violation(None, PROPS["input_max"]) is None
    assert violation(-1.0, PROPS["input_max"]) == "must be > 0"
    assert violation("x", PROPS["pairing"]).startswith("must be one of")
