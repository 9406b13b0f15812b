# The robustness study's analysis (issue 10, items 4-5): notebooks/robustness.ipynb reads
# the sweep's points.csv (workflow/rules/robustness.smk) and writes the summary, three
# figures and its rendered copy; for the laptop preset the summary also goes into the README.
#
#   snakemake -j2 robustness                       # the laptop preset (Morris screening)
#   snakemake -j2 robustness --config sweep=smoke  # another preset: smoke, laptop_free, full
#
# What a preset <p> writes (the reference configuration):
#   results/robustness/<p>/points.csv, summary.json, summary.md    the sweep and its summary
#   figures/robustness_{space,claims}.png, figures/sensitivity.png  laptop only (the README's)
#   results/robustness/<p>/figures/*.png                            any other preset's figures
#   results/notebooks/robustness_<p>.{ipynb,html}                   the executed notebook
#   results/logs/                                                   logs and wall times
# laptop and laptop_free are committed whole; every other preset's outputs are ignored
# whole (results/robustness/.gitignore, .gitignore). smoke is 8 short points that exercise
# every part of the sweep and the analysis in about a minute: for the tests, not for
# conclusions.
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
_RB_INJECTS = IS_REFERENCE and ROBUSTNESS_PRESET == ROBUSTNESS_COMMITTED


_RB_SWEEP = SWEEP_DIR.format(preset=ROBUSTNESS_PRESET)
_RB_FIGURES = "figures" if ROBUSTNESS_PRESET == ROBUSTNESS_COMMITTED else f"{_RB_SWEEP}/figures"
#: Every path of the configured preset's analysis, in one mapping: its inputs (the shared
#: sweep, the run's claims) and its outputs (under OUT).
RB = {
    "points": rules.sweep_merge.output.points.format(preset=ROBUSTNESS_PRESET),
    "space": SWEEP_SPACE.format(preset=ROBUSTNESS_PRESET),
    "claims": str(rules.claims.output.json),  # a plain string: params are pickled for the script
    "json": out(f"{_RB_SWEEP}/summary.json"),
    "md": out(f"{_RB_SWEEP}/summary.md"),
    "fig_space": out(f"{_RB_FIGURES}/robustness_space.png"),
    "fig_claims": out(f"{_RB_FIGURES}/robustness_claims.png"),
    "fig_sensitivity": out(f"{_RB_FIGURES}/sensitivity.png"),
    "html": out(f"results/notebooks/robustness_{ROBUSTNESS_PRESET}.html"),
    "readme_stamp": f"{_RB_SWEEP}/summary.readme.md",
}
#: The outputs of the notebook (the rule's outputs, and the `robustness` target's).
ROBUSTNESS = {k: RB[k] for k in ("json", "md", "fig_space", "fig_claims", "fig_sensitivity", "html")}


use rule notebook as robustness_analysis with:
    input:
        notebook="notebooks/robustness.ipynb",
        runner=NOTEBOOK_RUNNER,
        points=RB["points"],
        space=RB["space"],
        references=REFERENCES,
        claims=RB["claims"],
        code=code("*.py", "robustness", "claims"),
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
            **{
                fig: report(
                    ROBUSTNESS[fig], caption="../report/robustness_figures.rst", category="Robustness"
                )
                for fig in ("fig_space", "fig_claims", "fig_sensitivity")
            },
        },
    log:
        **notebook_log(f"robustness_{ROBUSTNESS_PRESET}"),
    benchmark:
        out(f"results/logs/benchmarks/robustness_analysis_{ROBUSTNESS_PRESET}.tsv")
    params:
        parameters=dict(
            points=RB["points"],
            space=RB["space"],
            references=REFERENCES,
            claims=RB["claims"],
            out_json=RB["json"],
            out_md=RB["md"],
            fig_space=RB["fig_space"],
            fig_claims=RB["fig_claims"],
            fig_sensitivity=RB["fig_sensitivity"],
        ),


if _RB_INJECTS:

    rule robustness_readme:
        """Inject the laptop preset's summary.md between the README's robustness markers."""
        input:
            summary=rules.robustness_analysis.output.md,
            code=code("*.py"),
        output:
            stamp=RB["readme_stamp"],
        log:
            out("results/logs/robustness_readme.log"),
        benchmark:
            out("results/logs/benchmarks/robustness_readme.tsv")
        params:
            python=PY,
            readme="docs/guide/robustness.md",
        shell:
            "{params.python} -m coal.cli readme --section robustness --table {input.summary:q} "
            "--readme {params.readme:q} --stamp {output.stamp:q} > {log:q} 2>&1"


rule robustness:
    """Target: the robustness study of the preset `--config sweep=...` (default: laptop)."""
    input:
        *ROBUSTNESS.values(),
        *([RB["readme_stamp"]] if _RB_INJECTS else []),
