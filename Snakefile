# Reproduces Section V of Fele, Maestre & Camacho, "Coalitional control: a
# bottom-up approach" (ACC 2015, doi:10.1109/ACC.2015.7171966).
#
#   snakemake -j2                         # everything: Table I, Fig. 1, Fig. 2, checks
#   snakemake -j2 --config horizon=12     # an experiment: writes experiments/<hash>/ only
#   snakemake -j2 --config horizon=12 experiment=h12   # ... named: experiments/h12/
#   snakemake -j1 calibration             # the calibration notebook (not in the default target)
#   snakemake -j2 identify                # the identification census, laptop preset (--config preset=full)
#
# Experiment parameters: src/coal/config/defaults.yaml (shared with `coal run`);
# workflow settings: config/workflow.yaml. Both are validated before any job runs.
#
# `snakemake --lint` asks for a conda environment or container per rule: addressed
# instead by environment.lock, which pins (with hashes) the one venv every rule runs in.

configfile: "src/coal/config/defaults.yaml"
configfile: "config/workflow.yaml"


# `make report`: snakemake --report results/report.html (captions in workflow/report/).
report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/notebooks.smk"
include: "workflow/rules/check.smk"
include: "workflow/rules/tutorial.smk"
include: "workflow/rules/robustness.smk"
include: "workflow/rules/robustness_analysis.smk"
include: "workflow/rules/identification_common.smk"
include: "workflow/rules/identification.smk"


rule all:
    default_target: True
    input:
        out("results/config.json"),
        out("results/check.json"),
        out("results/claims.json"),
        out("results/table1.json"),
        out("figures/states.png"),
        out("figures/states.pdf"),
        out("figures/coalitions.png"),
        out("figures/coalitions.pdf"),
        out("results/notebooks/table1.html"),
        out("results/notebooks/fig_states.html"),
        out("results/notebooks/fig_coalitions.html"),
        # The README shows the reference only; the tutorial does not depend on the
        # configuration, so an experiment does not rebuild it.
        ["results/readme_table1.md"] if IS_REFERENCE else [],
        # the tutorial on a network that is not the grid
        **(CUSTOM_NETWORK if IS_REFERENCE else {}),
        # The check's and the claims' Markdown reports are logs of their rules, so that they
        # survive the failure they explain; report() reads only inputs and outputs, so they
        # enter the report page here.
        check_md=report(
            out("results/check.md"), caption="workflow/report/check.rst", category="Checks"
        ),
        claims_md=report(
            out("results/claims.md"), caption="workflow/report/claims.rst", category="Checks"
        ),
