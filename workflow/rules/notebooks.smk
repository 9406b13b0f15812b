# One parameterised notebook per artifact, executed by papermill. The executed
# copy is the rule's `log.notebook` (kept even when the notebook fails) and is
# rendered to HTML next to it.


rule table1:
    """Table I: paper vs reproduced accumulated costs (notebooks/table1.ipynb)."""
    input:
        notebook="notebooks/table1.ipynb",
        sims=expand("results/sim/{run}.json", run=RUNS),
        seeds=expand("results/seeds/{run}.json", run=COALITIONAL),
        references=REFERENCES,
        sources=notebook_sources("notebooks/table1.ipynb"),
    output:
        json="results/table1.json",
        csv="results/table1.csv",
        md="results/table1.md",
        html="results/notebooks/table1.html",
    log:
        notebook="results/notebooks/table1.ipynb",
        stderr="results/logs/table1.log",
    benchmark:
        "results/benchmarks/rules/table1.tsv"
    params:
        parameters=lambda wildcards, input, output: papermill_args(
            sims=dict(zip(RUNS, input.sims)),
            seeds=dict(zip(COALITIONAL, input.seeds)),
            references=input.references,
            out_json=output.json,
            out_csv=output.csv,
            out_md=output.md,
        ),
    shell:
        NOTEBOOK_SHELL


rule fig_states:
    """Fig. 1: the 16 states under CEN, DEC, COO(a), COO(b) (notebooks/fig_states.ipynb)."""
    input:
        notebook="notebooks/fig_states.ipynb",
        sims=expand("results/sim/{run}.json", run=["cen", "dec", "coo_a", "coo_b"]),
        sources=notebook_sources("notebooks/fig_states.ipynb"),
    output:
        png="figures/states.png",
        pdf="figures/states.pdf",
        html="results/notebooks/fig_states.html",
    log:
        notebook="results/notebooks/fig_states.ipynb",
        stderr="results/logs/fig_states.log",
    benchmark:
        "results/benchmarks/rules/fig_states.tsv"
    params:
        parameters=lambda wildcards, input, output: papermill_args(
            sims=dict(zip(["cen", "dec", "coo_a", "coo_b"], input.sims)),
            out_png=output.png,
            out_pdf=output.pdf,
        ),
    shell:
        NOTEBOOK_SHELL


rule fig_coalitions:
    """Fig. 2: coalitions and enabled links over time under COO(b)."""
    input:
        notebook="notebooks/fig_coalitions.ipynb",
        sim="results/sim/coo_b.json",
        sources=notebook_sources("notebooks/fig_coalitions.ipynb"),
    output:
        png="figures/coalitions.png",
        pdf="figures/coalitions.pdf",
        html="results/notebooks/fig_coalitions.html",
    log:
        notebook="results/notebooks/fig_coalitions.ipynb",
        stderr="results/logs/fig_coalitions.log",
    benchmark:
        "results/benchmarks/rules/fig_coalitions.tsv"
    params:
        parameters=lambda wildcards, input, output: papermill_args(
            sim=input.sim,
            n_snapshots=int(config["n_snapshots"]),
            out_png=output.png,
            out_pdf=output.pdf,
        ),
    shell:
        NOTEBOOK_SHELL


rule calibration:
    """The calibration of the parameters the paper leaves unstated (not in the default target)."""
    input:
        notebook="notebooks/calibration.ipynb",
        sources=notebook_sources("notebooks/calibration.ipynb"),
    output:
        json="results/calibration.json",
        html="results/notebooks/calibration.html",
    log:
        notebook="results/notebooks/calibration.ipynb",
        stderr="results/logs/calibration.log",
    benchmark:
        "results/benchmarks/rules/calibration.tsv"
    params:
        parameters=lambda wildcards, input, output: papermill_args(
            out_json=output.json,
            quick=bool(config["calibration_quick"]),
        ),
    shell:
        NOTEBOOK_SHELL
