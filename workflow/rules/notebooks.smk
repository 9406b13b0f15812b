# One parameterised notebook per artifact, executed by papermill through
# workflow/scripts/run_notebook.py. The executed copy is the rule's `log.notebook` (kept
# even when the notebook fails) and is rendered to `output.html`.
#
# Every notebook rule is `use rule notebook as NAME with:` its own inputs, outputs, log and
# `params.parameters`, the papermill parameters. Those are built from the same path
# constants as the rule's input and output, not from a function of them: a plain value is
# recorded in Snakemake's metadata, so changing one (say `--config n_snapshots=4`) reruns
# the notebook.
#
# Every path is under OUT (common.smk): the reference's results/ and figures/, or an
# experiment's experiments/<name>/. Each notebook gets the run's configuration
# (`config`, `experiment`) and shows it at the top, flagging what differs from the
# reference (coal.study.notebook.configuration).


# The shape of every notebook rule; it builds nothing itself (its wildcard matches no name).
rule notebook:
    input:
        notebook="notebooks/{notebook}.ipynb",
        runner=NOTEBOOK_RUNNER,
    output:
        html=out("results/notebooks/{notebook}.html"),
    log:
        **notebook_log("{notebook}"),
    params:
        parameters={},
    wildcard_constraints:
        notebook="(?!)",
    script:
        "../scripts/run_notebook.py"


SIMS = {run: out(f"results/sim/{run}.json") for run in RUNS}
SEED_SUMMARIES = {run: out(f"results/seeds/{run}.json") for run in COALITIONAL}
FIG1_RUNS = ["cen", "dec", "coo_a", "coo_b"]

TABLE1 = {
    "json": out("results/table1.json"),
    "csv": out("results/table1.csv"),
    "md": out("results/table1.md"),
    "html": out("results/notebooks/table1.html"),
}
FIG_STATES = {
    "png": out("figures/states.png"),
    "pdf": out("figures/states.pdf"),
    "html": out("results/notebooks/fig_states.html"),
}
FIG_COALITIONS = {
    "png": out("figures/coalitions.png"),
    "pdf": out("figures/coalitions.pdf"),
    "html": out("results/notebooks/fig_coalitions.html"),
}
CALIBRATION_PROCESSES = 2  # the notebook's worker processes; the target machine has 2 cores
CALIBRATION = {
    "json": out("results/calibration.json"),
    "html": out("results/notebooks/calibration.html"),
}
# `make report` (snakemake --report): each artifact shown on the page has a caption here.
CAPTIONS = "../report"


use rule notebook as table1 with:
    input:
        notebook="notebooks/table1.ipynb",
        runner=NOTEBOOK_RUNNER,
        sims=list(SIMS.values()),
        seeds=list(SEED_SUMMARIES.values()),
        references=REFERENCES,
        code=code("*.py"),
    output:
        json=TABLE1["json"],
        csv=TABLE1["csv"],
        md=report(TABLE1["md"], caption=f"{CAPTIONS}/table1.rst", category="Table I"),
        html=report(
            TABLE1["html"],
            caption=f"{CAPTIONS}/notebook_table1.rst",
            category="Rendered notebooks",
        ),
    log:
        **notebook_log("table1"),
    benchmark:
        out("results/logs/benchmarks/table1.tsv")
    params:
        parameters=dict(
            sims=SIMS,
            config=RUN_CONFIG,
            experiment=EXPERIMENT_NAME,
            seeds=SEED_SUMMARIES,
            references=REFERENCES,
            out_json=TABLE1["json"],
            out_csv=TABLE1["csv"],
            out_md=TABLE1["md"],
        ),


use rule notebook as fig_states with:
    input:
        notebook="notebooks/fig_states.ipynb",
        runner=NOTEBOOK_RUNNER,
        sims=[SIMS[run] for run in FIG1_RUNS],
        code=code("*.py"),
    output:
        png=report(FIG_STATES["png"], caption=f"{CAPTIONS}/fig_states.rst", category="Figures"),
        pdf=FIG_STATES["pdf"],
        html=report(
            FIG_STATES["html"],
            caption=f"{CAPTIONS}/notebook_fig_states.rst",
            category="Rendered notebooks",
        ),
    log:
        **notebook_log("fig_states"),
    benchmark:
        out("results/logs/benchmarks/fig_states.tsv")
    params:
        parameters=dict(
            sims={run: SIMS[run] for run in FIG1_RUNS},
            config=RUN_CONFIG,
            experiment=EXPERIMENT_NAME,
            out_png=FIG_STATES["png"],
            out_pdf=FIG_STATES["pdf"],
        ),


use rule notebook as fig_coalitions with:
    input:
        notebook="notebooks/fig_coalitions.ipynb",
        runner=NOTEBOOK_RUNNER,
        sim=SIMS["coo_b"],
        code=code("*.py"),
    output:
        png=report(
            FIG_COALITIONS["png"], caption=f"{CAPTIONS}/fig_coalitions.rst", category="Figures"
        ),
        pdf=FIG_COALITIONS["pdf"],
        html=report(
            FIG_COALITIONS["html"],
            caption=f"{CAPTIONS}/notebook_fig_coalitions.rst",
            category="Rendered notebooks",
        ),
    log:
        **notebook_log("fig_coalitions"),
    benchmark:
        out("results/logs/benchmarks/fig_coalitions.tsv")
    params:
        parameters=dict(
            sim=SIMS["coo_b"],
            config=RUN_CONFIG,
            experiment=EXPERIMENT_NAME,
            n_snapshots=int(config["n_snapshots"]),
            out_png=FIG_COALITIONS["png"],
            out_pdf=FIG_COALITIONS["pdf"],
        ),


use rule notebook as calibration with:
    input:
        notebook="notebooks/calibration.ipynb",
        runner=NOTEBOOK_RUNNER,
        references=REFERENCES,
        code=code("*.py", "claims"),
    output:
        **CALIBRATION,
    log:
        **notebook_log("calibration"),
    benchmark:
        out("results/logs/benchmarks/calibration.tsv")
    threads: CALIBRATION_PROCESSES
    params:
        parameters=dict(
            out_json=CALIBRATION["json"],
            quick=bool(config["calibration_quick"]),
            processes=CALIBRATION_PROCESSES,
            references=REFERENCES,
        ),
