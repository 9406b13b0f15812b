# The simulations: each run once, reused by every artifact that needs it.
# Intermediates, not committed (.gitignore): their floats carry every digit, and the
# last ones differ between CPUs (BLAS kernels); the committed artifacts built from
# them are written at a stated precision (coal.study.precision).
# Per-run timings (benchmark:) are logs: results/logs/benchmarks/, not committed.


rule sim:
    """One closed-loop run of Table I's schemes at the configured pairing seed."""
    input:
        sources=sources("coal.cli"),
    output:
        json=out("results/sim/{run}.json"),
    log:
        out("results/logs/sim_{run}.log"),
    benchmark:
        out("results/logs/benchmarks/sim_{run}.tsv")
    params:
        python=PY,
        scheme=lambda wildcards: scheme_args(wildcards.run),
        experiment=SET_ARGS,
    wildcard_constraints:
        run="|".join(RUNS),
    shell:
        "{params.python} -m coal.cli run {params.scheme} {params.experiment} --no-progress "
        "--out {output.json:q} > {log:q} 2>&1"


rule seeds:
    """A coalitional scheme once per pairing seed: the COO/CIR means of Table I."""
    input:
        sources=sources("coal.cli", "coal.study.seeds_cli"),
    output:
        json=out("results/seeds/{run}.json"),
    log:
        out("results/logs/seeds_{run}.log"),
    benchmark:
        out("results/logs/benchmarks/seeds_{run}.tsv")
    params:
        python=PY,
        scheme=lambda wildcards: scheme_args(wildcards.run),
        experiment=SET_ARGS,
        seeds=" ".join(map(str, SEEDS)),
    wildcard_constraints:
        run="|".join(COALITIONAL),
    shell:
        "{params.python} -m coal.cli seeds {params.scheme} {params.experiment} --seeds {params.seeds} "
        "--out {output.json:q} > {log:q} 2>&1"
