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

ROBUSTNESS_PRESET = str(config.get("sweep", "laptop"))
ROBUSTNESS_COMMITTED = "laptop"  # the preset whose outputs are committed and shown in the README
_RB_DIR = f"results/robustness/{ROBUSTNESS_PRESET}"
_RB_FIGS = "figures" if ROBUSTNESS_PRESET == ROBUSTNESS_COMMITTED else f"{_RB_DIR}/figures"
ROBUSTNESS = {
    "json": f"{_RB_DIR}/summary.json",
    "md": f"{_RB_DIR}/summary.md",
    "fig_space": f"{_RB_FIGS}/robustness_space.png",
    "fig_claims": f"{_RB_FIGS}/robustness_claims.png",
    "fig_sensitivity": f"{_RB_FIGS}/sensitivity.png",
    "html": f"results/notebooks/robustness_{ROBUSTNESS_PRESET}.html",
}
ROBUSTNESS_README_STAMP = f"{_RB_DIR}/summary.readme.md"


rule robustness_analysis:
    """The robustness study: consistent set, claim robustness, sensitivity, verdict."""
    input:
        notebook="notebooks/robustness.ipynb",
        points=f"{_RB_DIR}/points.csv",
        space=f"config/sweep/{ROBUSTNESS_PRESET}.yaml",
        references=REFERENCES,
        claims="results/claims.json",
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
        notebook=f"results/notebooks/robustness_{ROBUSTNESS_PRESET}.ipynb",
        stderr=f"results/logs/robustness_{ROBUSTNESS_PRESET}.log",
    benchmark:
        f"results/benchmarks/rules/robustness_analysis_{ROBUSTNESS_PRESET}.tsv"
    params:
        parameters=papermill_args(
            points=f"{_RB_DIR}/points.csv",
            space=f"config/sweep/{ROBUSTNESS_PRESET}.yaml",
            references=REFERENCES,
            claims="results/claims.json",
            out_json=ROBUSTNESS["json"],
            out_md=ROBUSTNESS["md"],
            fig_space=ROBUSTNESS["fig_space"],
            fig_claims=ROBUSTNESS["fig_claims"],
            fig_sensitivity=ROBUSTNESS["fig_sensitivity"],
        ),
    shell:
        NOTEBOOK_SHELL


rule robustness_readme:
    """Inject the laptop preset's summary.md between the README's robustness markers."""
    input:
        summary=f"results/robustness/{ROBUSTNESS_COMMITTED}/summary.md",
        sources=sources("coal.study.cli", "coal.study.robustness"),
    output:
        stamp=f"results/robustness/{ROBUSTNESS_COMMITTED}/summary.readme.md",
    log:
        "results/logs/robustness_readme.log",
    benchmark:
        "results/benchmarks/rules/robustness_readme.tsv"
    params:
        python=PY,
        readme="README.md",
    shell:
        "{params.python} -m coal.study.cli readme --section robustness --table {input.summary:q} "
        "--readme {params.readme:q} --stamp {output.stamp:q} > {log:q} 2>&1"


rule robustness:
    """Target: the robustness study of the preset `--config sweep=...` (default: laptop)."""
    input:
        *ROBUSTNESS.values(),
        *([ROBUSTNESS_README_STAMP] if ROBUSTNESS_PRESET == ROBUSTNESS_COMMITTED else []),
