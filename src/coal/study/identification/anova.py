"""Functional ANOVA on the lattice: main effects and pairwise interactions, exactly.

On a full factorial the functional ANOVA decomposition of a response ``y`` is computed
from group means: the main effect of a factor is the variance of its level means, the
interaction of two is the variance of ``mean_AB - mean_A - mean_B + mean``, each as a
fraction of the total variance. No sampling: Morris screening has nothing to add here.
Rows with a missing response are left out, which unbalances the design; the function
reports how many rows it used.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["anova"]


def anova(
    rows: Sequence[Mapping[str, Any]], factors: Sequence[str], response: str
) -> dict[str, Any]:
    """Variance fractions of ``response`` by factor and by pair of factors."""
    use = [r for r in rows if isinstance(r.get(response), float) and not math.isnan(r[response])]
    factors = [f for f in factors if len({r[f] for r in use}) > 1]
    if len(use) < 2:
        return {"response": response, "rows": len(use), "main": {}, "interactions": {}}
    y = np.asarray([r[response] for r in use], dtype=float)
    mu, var = float(y.mean()), float(y.var())
    if var == 0:
        return {"response": response, "rows": len(use), "main": {}, "interactions": {}}
    levels = {f: [str(r[f]) for r in use] for f in factors}

    def means(keys: list[tuple[str, ...]]) -> np.ndarray:
        groups: dict[tuple[str, ...], list[float]] = {}
        for k, v in zip(keys, y, strict=True):
            groups.setdefault(k, []).append(float(v))
        m = {k: float(np.mean(v)) for k, v in groups.items()}
        return np.asarray([m[k] for k in keys])

    main_dev = {f: means([(x,) for x in levels[f]]) - mu for f in factors}
    main = {f: float(np.mean(main_dev[f] ** 2) / var) for f in factors}
    inter = {}
    for f, g in itertools.combinations(factors, 2):
        fg = means(list(zip(levels[f], levels[g], strict=True))) - mu
        inter[f"{f} x {g}"] = float(np.mean((fg - main_dev[f] - main_dev[g]) ** 2) / var)
    top = dict(sorted(inter.items(), key=lambda kv: -kv[1])[:10])
    return {
        "response": response,
        "rows": len(use),
        "main": dict(sorted(main.items(), key=lambda kv: -kv[1])),
        "interactions (top 10)": top,
    }
