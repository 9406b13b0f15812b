# The simulations: each run once, reused by every artifact that needs it.
# Intermediates, not committed (.gitignore): their floats carry every digit, and the
# last ones differ between CPUs (BLAS kernels); the committed artifacts built from
# them are written at a stated precision (coal.study.precision).
# Per-run timings (benchmark:) are logs: results/logs/benchmarks/, not committed.

import yaml as _yaml

from coal.results import atomic_write_text as _atomic_write_text


rule job_config:
    """The validated experiment parameters, the one file every simulation reads (--config)."""
    output:
        yaml=out("results/sim/config.yaml"),
    log:
        out("results/logs/job_config.log"),
    # a plain value, recorded in Snakemake's metadata: a changed parameter rewrites the
    # file, and so reruns the simulations; a workflow key (figures, seeds) does not
    params:
        config=JOB_CONFIG,
    localrule: True
    run:
        _atomic_write_text(output.yaml, _yaml.safe_dump(params.config, sort_keys=False))


rule sim:
    """One closed-loop run of Table I's schemes at the configured pairing seed."""
    input:
        config=rules.job_config.output.yaml,
        code=code(),
    output:
        json=out("results/sim/{run}.json"),
    log:
        out("results/logs/sim_{run}.log"),
    benchmark:
        out("results/logs/benchmarks/sim_{run}.tsv")
    params:
        python=PY,
        scheme=lambda wildcards: scheme_args(wildcards.run),
    wildcard_constraints:
        run="|".join(RUNS),
    shell:
        "{params.python} -m coal.cli run {params.scheme} --config {input.config:q} --no-progress "
        "--out {output.json:q} > {log:q} 2>&1"


rule seeds:
    """A coalitional scheme once per pairing seed: the COO/CIR means of Table I."""
    input:
        config=rules.job_config.output.yaml,
        code=code("__init__.py", "seeds.py", "seeds_cli.py"),
    output:
        json=out("results/seeds/{run}.json"),
    log:
        out("results/logs/seeds_{run}.log"),
    benchmark:
        out("results/logs/benchmarks/seeds_{run}.tsv")
    params:
        python=PY,
        scheme=lambda wildcards: scheme_args(wildcards.run),
        seeds=" ".join(map(str, SEEDS)),
    wildcard_constraints:
        run="|".join(COALITIONAL),
    shell:
        "{params.python} -m coal.cli seeds {params.scheme} --config {input.config:q} "
        "--seeds {params.seeds} --out {output.json:q} > {log:q} 2>&1"
