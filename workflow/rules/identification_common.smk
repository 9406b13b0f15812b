# Paths and chunk lists of the identification census (rules in identification.smk; kept
# apart because Snakemake's lint wants rules and functions in different files).

import yaml as _ident_yaml

IDENT_DIR = "results/identification/{preset}"
IDENT_PRESET = "config/identification/{preset}.yaml"
# The census's code: the study's modules, its own subpackage and the claims (each cell
# holds a claim margin).
IDENT_CODE = code("*.py", "identification", "claims")
_IDENT_WC = {"preset": r"[A-Za-z0-9_-]+", "a": r"\d+", "b": r"\d+", "i": r"\d+", "n": r"\d+"}


def _ident_preset(preset):
    path = Path(IDENT_PRESET.format(preset=preset))
    if not path.is_file():
        raise WorkflowError(
            f"invalid configuration: preset = {preset!r} is not allowed: no lattice file {path}"
        )
    with path.open() as fh:
        return _ident_yaml.safe_load(fh)


def ident_stage1_chunks(wildcards, suffix=".csv"):
    """Stage-1 chunk files: plant ranges of `chunk_size` (plants = steps x Np x R x bound)."""
    d = _ident_preset(wildcards.preset)
    ax = d["axes"]
    n = len(ax["steps"]) * len(ax["horizon"]) * len(ax["input_weight"]) * len(ax["input_max"])
    size = int(d.get("chunk_size", 4))
    return [
        f"{IDENT_DIR.format(preset=wildcards.preset)}/chunks/stage1/{a}-{min(a + size, n)}{suffix}"
        for a in range(0, n, size)
    ]


def ident_stage2_chunks(wildcards, suffix=".csv"):
    """Stage-2 part files: `stage2_parts` of them."""
    n = int(_ident_preset(wildcards.preset).get("stage2_parts", 1))
    return [
        f"{IDENT_DIR.format(preset=wildcards.preset)}/chunks/stage2/{i}-of-{n}{suffix}"
        for i in range(n)
    ]


#: The census whose figures figures/ shows (and the docs' block): the laptop preset until
#: the full census has finished.
IDENT_SHOWN = "laptop"
