# The robustness study's analysis (issue 10, items 4-5): notebooks/robustness.ipynb reads
# the sweep's points.csv (workflow/rules/robustness.smk) and writes the summary, three
# figures and its rendered copy; for the laptop preset the summary also goes into the README.
#
#   snakemake -j2 robustness                       # the laptop preset (Morris screening)
#   snakemake -j2 robustness --config sweep=smoke  # another preset: smoke, laptop, full
#
# The preset is read at parse time, so every path below is a plain string (recorded in
# Snakemake's metadata, like the other notebooks' parameters). Only the laptop preset writes
# figures/ and the README: those are the committed outputs, and a smoke run (the test
# suite's) must not overwrite them. Any other preset keeps its figures next to its summary.

#
# The sweep's points depend only on the space file, so points.csv is read from the shared
# results/robustness/<preset>/; the analysis writes under out() like every other rule, so an
# experiment (a changed configuration) never touches the reference, and only the reference
# run injects the README.

ROBUSTNESS_PRESET = str(config.get("sweep", "laptop"))
ROBUSTNESS_COMMITTED = "laptop"  # the preset whose outputs are committed and shown in the README
_RB_DIR = f"results/robustness/{ROBUSTNESS_PRESET}"
_RB_FIGS = "figures" if ROBUSTNESS_PRESET == ROBUSTNESS_COMMITTED else f"{_RB_DIR}/figures"
ROBUSTNESS = {
    "json": out(f"{_RB_DIR}/summary.json"),
    "md": out(f"{_RB_DIR}/summary.md"),
    "fig_space": out(f"{_RB_FIGS}/robustness_space.png"),
    "fig_claims": out(f"{_RB_FIGS}/robustness_claims.png"),
    "fig_sensitivity": out(f"{_RB_FIGS}/sensitivity.png"),
    "html": out(f"results/notebooks/robustness_{ROBUSTNESS_PRESET}.html"),
}
ROBUSTNESS_README_STAMP = f"{_RB_DIR}/summary.readme.md"
_RB_INJECTS = IS_REFERENCE and ROBUSTNESS_PRESET == ROBUSTNESS_COMMITTED


rule robustness_analysis:
    """The robustness study: consistent set, claim robustness, sensitivity, verdict."""
    input:
        notebook="notebooks/robustness.ipynb",
        points=f"{_RB_DIR}/points.csv",
        space=f"config/sweep/{ROBUSTNESS_PRESET}.yaml",
        references=REFERENCES,
        claims=out("results/claims.json"),
        sources=notebook_sources("notebooks/robustness.ipynb"),
        renderer=RENDERER,
    output:
        **{
            **ROBUSTNESS,
            # `make report`: the summary and the rendered notebook on the report page
            "md": report(
                ROBUSTNESS["md"], caption="../report/robustness.rst", category="Robustness"
            ),
            "html": report(
                ROBUSTNESS["html"],
                caption="../report/notebook_robustness.rst",
                category="Rendered notebooks",
            ),
        },
    log:
        notebook=out(f"results/notebooks/robustness_{ROBUSTNESS_PRESET}.ipynb"),
        stderr=out(f"results/logs/robustness_{ROBUSTNESS_PRESET}.log"),
    benchmark:
        out(f"results/logs/benchmarks/robustness_analysis_{ROBUSTNESS_PRESET}.tsv")
    params:
        parameters=papermill_args(
            points=f"{_RB_DIR}/points.csv",
            space=f"config/sweep/{ROBUSTNESS_PRESET}.yaml",
            references=REFERENCES,
            claims=out("results/claims.json"),
            out_json=ROBUSTNESS["json"],
            out_md=ROBUSTNESS["md"],
            fig_space=ROBUSTNESS["fig_space"],
            fig_claims=ROBUSTNESS["fig_claims"],
            fig_sensitivity=ROBUSTNESS["fig_sensitivity"],
        ),
    shell:
        NOTEBOOK_SHELL


if _RB_INJECTS:

    rule robustness_readme:
        """Inject the laptop preset's summary.md between the README's robustness markers."""
        input:
            summary=f"results/robustness/{ROBUSTNESS_COMMITTED}/summary.md",
            sources=sources("coal.study.cli", "coal.study.robustness"),
        output:
            stamp=f"results/robustness/{ROBUSTNESS_COMMITTED}/summary.readme.md",
        log:
            out("results/logs/robustness_readme.log"),
        benchmark:
            out("results/logs/benchmarks/robustness_readme.tsv")
        params:
            python=PY,
            readme="docs/guide/robustness.md",
        shell:
            "{params.python} -m coal.study.cli readme --section robustness --table {input.summary:q} "
            "--readme {params.readme:q} --stamp {output.stamp:q} > {log:q} 2>&1"


rule robustness:
    """Target: the robustness study of the preset `--config sweep=...` (default: laptop)."""
    input:
        *ROBUSTNESS.values(),
        *([ROBUSTNESS_README_STAMP] if _RB_INJECTS else []),
