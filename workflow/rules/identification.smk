# The identification census (issue 17): which readings of the paper reproduce Table I.
# `coal.study.identification` walks the lattice of config/identification/<preset>.yaml:
#
#   snakemake -j2 identify                       # the laptop preset (<= 20 min on 2 cores)
#   snakemake -j2 identify --config preset=full  # the whole census, in chunks (resumable)
#   snakemake --profile profiles/slurm identify --config preset=full
#
# Stage 0 + 1: one job per chunk of `chunk_size` whole plants (the keys CEN and DEC read),
# so that each plant's anchor is solved once; chunks/stage1/<a>-<b>.csv. Stage 2 (the
# refinement of the cells within 2 % over R x input_max) needs the merged stage1.csv:
# `stage2_parts` jobs share its plants round robin. A chunk's first output is written
# last and atomically, so a killed job leaves nothing that looks finished; a rerun
# resumes with the missing chunks. The merged files sort their rows by cell, so they are
# byte-identical whatever the chunk size, -j or interruptions. Run snakemake itself under
# `nice` on a shared machine (the jobs inherit it). Timings and logs are not
# results (.gitignore).

# Paths and chunk functions: identification_common.smk.

rule identification_stage1:
    """Stage 0 (anchors) and stage 1 (every cell) for plants a..b-1 of a preset."""
    input:
        preset=IDENT_PRESET,
        references=REFERENCES,
        code=IDENT_CODE,
    output:
        csv=f"{IDENT_DIR}/chunks/stage1/{{a}}-{{b}}.csv",
        anchors=f"{IDENT_DIR}/chunks/stage1/{{a}}-{{b}}.anchors.csv",
        timings=f"{IDENT_DIR}/chunks/stage1/{{a}}-{{b}}.timings.csv",
    log:
        f"{IDENT_DIR}/chunks/stage1/{{a}}-{{b}}.log",
    params:
        python=PY,
    # a chunk of 4 plants: ~100-400 cells, ~5-30 CPU minutes, < 2 GB
    resources:
        mem_mb=3072,
        runtime=90,
    wildcard_constraints:
        **_IDENT_WC,
    shell:
        "{params.python} -m coal.study.identification.cli chunk --preset {input.preset:q} "
        "--stage 1 --plants {wildcards.a}:{wildcards.b} --out {output.csv:q} "
        "--anchors {output.anchors:q} --timings {output.timings:q} > {log:q} 2>&1"


rule identification_stage1_merge:
    """Every stage-1 chunk's rows, sorted by cell."""
    input:
        chunks=ident_stage1_chunks,
        code=IDENT_CODE,
    output:
        csv=f"{IDENT_DIR}/stage1.csv",
    log:
        "results/logs/identification_stage1_merge_{preset}.log",
    params:
        python=PY,
    wildcard_constraints:
        **_IDENT_WC,
    shell:
        "{params.python} -m coal.study.identification.cli merge --kind cells "
        "--chunks {input.chunks:q} --out {output.csv:q} > {log:q} 2>&1"


rule identification_stage2:
    """Stage 2: part i of n of the refinement of the cells near Table I."""
    input:
        preset=IDENT_PRESET,
        stage1=f"{IDENT_DIR}/stage1.csv",
        code=IDENT_CODE,
    output:
        csv=f"{IDENT_DIR}/chunks/stage2/{{i}}-of-{{n}}.csv",
        anchors=f"{IDENT_DIR}/chunks/stage2/{{i}}-of-{{n}}.anchors.csv",
        timings=f"{IDENT_DIR}/chunks/stage2/{{i}}-of-{{n}}.timings.csv",
    log:
        f"{IDENT_DIR}/chunks/stage2/{{i}}-of-{{n}}.log",
    params:
        python=PY,
    resources:
        mem_mb=3072,
        runtime=120,
    wildcard_constraints:
        **_IDENT_WC,
    shell:
        "{params.python} -m coal.study.identification.cli chunk --preset {input.preset:q} "
        "--stage 2 --stage1 {input.stage1:q} --part {wildcards.i}/{wildcards.n} "
        "--out {output.csv:q} --anchors {output.anchors:q} --timings {output.timings:q} "
        "> {log:q} 2>&1"


rule identification_summary:
    """cells.csv, anchors.csv, consistent.csv, summary.{json,md} and the two figures."""
    input:
        preset=IDENT_PRESET,
        stage1=f"{IDENT_DIR}/stage1.csv",
        stage2=ident_stage2_chunks,
        anchors1=lambda wc: ident_stage1_chunks(wc, ".anchors.csv"),
        anchors2=lambda wc: ident_stage2_chunks(wc, ".anchors.csv"),
        code=IDENT_CODE,
    output:
        cells=f"{IDENT_DIR}/cells.csv",
        anchors=f"{IDENT_DIR}/anchors.csv",
        consistent=f"{IDENT_DIR}/consistent.csv",
        json=f"{IDENT_DIR}/summary.json",
        md=f"{IDENT_DIR}/summary.md",
        curve=f"{IDENT_DIR}/figures/identification_curve.png",
        islands=f"{IDENT_DIR}/figures/identification_islands.png",
    log:
        "results/logs/identification_summary_{preset}.log",
    params:
        python=PY,
    wildcard_constraints:
        **_IDENT_WC,
    shell:
        "{params.python} -m coal.study.identification.cli summarize --preset {input.preset:q} "
        "--cells {input.stage1:q} {input.stage2:q} --anchors {input.anchors1:q} "
        "{input.anchors2:q} --dir $(dirname {output.cells:q}) --curve {output.curve:q} "
        "--islands {output.islands:q} > {log:q} 2>&1"


rule identification_figures:
    """figures/identification_*.png: the shown census's figures (IDENT_SHOWN)."""
    input:
        f"results/identification/{IDENT_SHOWN}/figures/identification_{{kind}}.png",
    output:
        "figures/identification_{kind}.png",
    log:
        "results/logs/identification_figures_{kind}.log",
    wildcard_constraints:
        kind="curve|islands",
    shell:
        "(cp {input:q} {output:q}.tmp && mv {output:q}.tmp {output:q}) > {log:q} 2>&1"


rule identify:
    """The census of config["preset"] (default laptop): summary, consistent set, figures."""
    input:
        expand(
            f"{IDENT_DIR}/{{f}}",
            preset=config["preset"],
            f=["cells.csv", "consistent.csv", "summary.json", "summary.md"],
        ),
        ["figures/identification_curve.png", "figures/identification_islands.png"]
        if config["preset"] == IDENT_SHOWN
        else [],


rule identification_timings:
    """The preset's measured cost: every chunk's timings (not a result: not committed)."""
    input:
        t1=lambda wc: ident_stage1_chunks(wc, ".timings.csv"),
        t2=lambda wc: ident_stage2_chunks(wc, ".timings.csv"),
    output:
        f"{IDENT_DIR}/timings.csv",
    log:
        "results/logs/identification_timings_{preset}.log",
    params:
        python=PY,
    wildcard_constraints:
        **_IDENT_WC,
    shell:
        "{params.python} -m coal.study.identification.cli merge --kind timings "
        "--chunks {input.t1:q} {input.t2:q} --out {output:q} > {log:q} 2>&1"
