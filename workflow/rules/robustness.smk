# The robustness study's sweep (issue 10, items 1-2 and 6): every point of a parameter
# space (config/sweep/<preset>.yaml) is evaluated by `coal.study.robustness.sweep` (Table I, the
# errors against references.yaml, the claims' margins), in chunks, then merged.
#
#   snakemake -j2 results/robustness/laptop/points.csv
#   snakemake -j2 results/robustness/smoke/points.csv --config sweep_chunk_size=3
#
# Not part of the default target. The design is drawn once (rule sweep_design, the
# Morris or Saltelli sample: SALib is imported there only) and split into chunks of `sweep_chunk_size`
# consecutive points, each one job writing chunks/<start>-<stop>.csv atomically; a chunk
# is named by its point range, so changing the chunk size never reuses a chunk of another
# size. A killed run resumes: the finished chunks stay, only the others run again. The
# merged points.csv (coal.study.robustness.points) depends only on the rows (sorted by point;
# every float at 6 significant digits, coal.study.precision), so it is byte-identical whatever
# the chunk size, -j, or interruptions. Wall and CPU times go to
# results/logs/sweep_<preset>.timings.csv, apart from the results and never committed (they
# differ on every run).
#
# The chunk list is computed by an input function, so a space file is read (and fully
# validated, naming the bad key) only when its points.csv is requested: the default target
# does not pay for it.

# SWEEP_DIR, SWEEP_SPACE and the chunk functions live in common.smk (Snakemake's lint
# wants rules and functions in separate files).

#: The sweep's code: the study's modules, the sweep's and the claims' (each row holds margins).
SWEEP_CODE = code("*.py", "robustness", "claims")


# On a cluster the design is drawn on the submit host: a second of CPU, not worth a job
# in the queue ahead of the chunks.
localrules:
    sweep_design,


rule sweep_design:
    """The space's design, drawn once: a chunk reads it rather than importing SALib (0.6 CPU-s)."""
    input:
        space=SWEEP_SPACE,
        code=SWEEP_CODE,
    output:
        f"{SWEEP_DIR}/chunks/design.json",
    log:
        # not beside the chunks' logs, which count the chunks started
        "results/logs/sweep_design_{preset}.log",
    params:
        python=PY,
    wildcard_constraints:
        preset=r"[A-Za-z0-9_-]+",
    shell:
        "{params.python} -m coal.cli design --space {input.space:q} --out {output:q} > {log:q} 2>&1"


rule sweep_chunk:
    """Points start..stop-1 of a space: one row each (Table I, errors, claim margins)."""
    input:
        space=SWEEP_SPACE,
        design=f"{SWEEP_DIR}/chunks/design.json",
        references=REFERENCES,
        code=SWEEP_CODE,
    output:
        csv=f"{SWEEP_DIR}/chunks/{{start}}-{{stop}}.csv",
        timings=f"{SWEEP_DIR}/chunks/{{start}}-{{stop}}.timings.csv",
    log:
        f"{SWEEP_DIR}/chunks/{{start}}-{{stop}}.log",
    benchmark:
        f"{SWEEP_DIR}/chunks/{{start}}-{{stop}}.benchmark.tsv"
    params:
        python=PY,
    # For a cluster (profiles/slurm): a chunk of 10 laptop points peaks at about 320 MiB
    # RSS (bounded banks and polish caches, issue 16) and takes ~0.5-1 CPU minute.
    resources:
        mem_mb=1024,
        runtime=30,
    wildcard_constraints:
        preset=r"[A-Za-z0-9_-]+",
        start=r"\d+",
        stop=r"\d+",
    shell:
        "{params.python} -m coal.cli sweep --space {input.space:q} --design {input.design:q} "
        "--points {wildcards.start}:{wildcards.stop} --out {output.csv:q} "
        "--timings {output.timings:q} --no-progress > {log:q} 2>&1"


rule sweep_merge:
    """The preset's points.csv: every chunk's rows, in point order (and their timings)."""
    input:
        space=SWEEP_SPACE,
        chunks=sweep_chunk_files(".csv"),
        timings=sweep_chunk_files(".timings.csv"),
        code=SWEEP_CODE,
    output:
        points=f"{SWEEP_DIR}/points.csv",
        # wall and CPU times differ on every run: a log, never a committed result
        timings="results/logs/sweep_{preset}.timings.csv",
    log:
        "results/logs/sweep_merge_{preset}.log",
    params:
        python=PY,
    wildcard_constraints:
        preset=r"[A-Za-z0-9_-]+",
    shell:
        "{params.python} -m coal.cli merge --space {input.space:q} "
        "--out {output.points:q} --timings-out {output.timings:q} "
        "--timings {input.timings:q} --chunks {input.chunks:q} > {log:q} 2>&1"
