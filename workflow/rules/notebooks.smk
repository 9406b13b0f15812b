# One parameterised notebook per artifact, executed by papermill. The executed
# copy is the rule's `log.notebook` (kept even when the notebook fails) and is
# rendered to HTML next to it.
#
# The papermill parameters are built from the same path constants as the rule's
# input and output, not from a function of them: a plain value is recorded in
# Snakemake's metadata, so changing one (say `--config n_snapshots=4`) reruns
# the notebook.
#
# Every path is under OUT (common.smk): the reference's results/ and figures/, or an
# experiment's experiments/<name>/. Each notebook gets the run's configuration
# (`config`, `experiment`) and shows it at the top, flagging what differs from the
# reference (coal.study.notebook.configuration).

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


rule table1:
    """Table I: paper vs reproduced accumulated costs (notebooks/table1.ipynb)."""
    input:
        notebook="notebooks/table1.ipynb",
        sims=list(SIMS.values()),
        seeds=list(SEED_SUMMARIES.values()),
        references=REFERENCES,
        sources=notebook_sources("notebooks/table1.ipynb"),
        renderer=RENDERER,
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
        notebook=out("results/notebooks/table1.ipynb"),
        stderr=out("results/logs/table1.log"),
    benchmark:
        out("results/logs/benchmarks/table1.tsv")
    params:
        parameters=papermill_args(
            sims=SIMS,
            config=RUN_CONFIG,
            experiment=EXPERIMENT_NAME,
            seeds=SEED_SUMMARIES,
            references=REFERENCES,
            out_json=TABLE1["json"],
            out_csv=TABLE1["csv"],
            out_md=TABLE1["md"],
        ),
    shell:
        NOTEBOOK_SHELL


rule fig_states:
    """Fig. 1: the 16 states under CEN, DEC, COO(a), COO(b) (notebooks/fig_states.ipynb)."""
    input:
        notebook="notebooks/fig_states.ipynb",
        sims=[SIMS[run] for run in FIG1_RUNS],
        sources=notebook_sources("notebooks/fig_states.ipynb"),
        renderer=RENDERER,
    output:
        png=report(FIG_STATES["png"], caption=f"{CAPTIONS}/fig_states.rst", category="Figures"),
        pdf=FIG_STATES["pdf"],
        html=report(
            FIG_STATES["html"],
            caption=f"{CAPTIONS}/notebook_fig_states.rst",
            category="Rendered notebooks",
        ),
    log:
        notebook=out("results/notebooks/fig_states.ipynb"),
        stderr=out("results/logs/fig_states.log"),
    benchmark:
        out("results/logs/benchmarks/fig_states.tsv")
    params:
        parameters=papermill_args(
            sims={run: SIMS[run] for run in FIG1_RUNS},
            config=RUN_CONFIG,
            experiment=EXPERIMENT_NAME,
            out_png=FIG_STATES["png"],
            out_pdf=FIG_STATES["pdf"],
        ),
    shell:
        NOTEBOOK_SHELL


rule fig_coalitions:
    """Fig. 2: coalitions and enabled links over time under COO(b)."""
    input:
        notebook="notebooks/fig_coalitions.ipynb",
        sim=SIMS["coo_b"],
        sources=notebook_sources("notebooks/fig_coalitions.ipynb"),
        renderer=RENDERER,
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
        notebook=out("results/notebooks/fig_coalitions.ipynb"),
        stderr=out("results/logs/fig_coalitions.log"),
    benchmark:
        out("results/logs/benchmarks/fig_coalitions.tsv")
    params:
        parameters=papermill_args(
            sim=SIMS["coo_b"],
            config=RUN_CONFIG,
            experiment=EXPERIMENT_NAME,
            n_snapshots=int(config["n_snapshots"]),
            out_png=FIG_COALITIONS["png"],
            out_pdf=FIG_COALITIONS["pdf"],
        ),
    shell:
        NOTEBOOK_SHELL


rule calibration:
    """The calibration of the parameters the paper leaves unstated (not in the default target)."""
    input:
        notebook="notebooks/calibration.ipynb",
        sources=notebook_sources("notebooks/calibration.ipynb"),
        renderer=RENDERER,
    output:
        **CALIBRATION,
    log:
        notebook=out("results/notebooks/calibration.ipynb"),
        stderr=out("results/logs/calibration.log"),
    benchmark:
        out("results/logs/benchmarks/calibration.tsv")
    threads: CALIBRATION_PROCESSES
    params:
        parameters=papermill_args(
            out_json=CALIBRATION["json"],
            quick=bool(config["calibration_quick"]),
            processes=CALIBRATION_PROCESSES,
        ),
    shell:
        NOTEBOOK_SHELL
