# The checks, part of the default target: a number out of tolerance or a claim
# of the paper that does not hold fails the workflow (the reference, or an
# experiment run with strict=true). An experiment's checks are reports: written
# the same way, exit 0 (`--report-only`), so that exploring is not an error. Each writes its Markdown
# report as a log, so the report survives the failure that it explains. The
# report page (`make report`) takes both from rule all's input (Snakefile):
# report() reads only inputs and outputs.

import json


rule check:
    """Compare results/table1.json with references.yaml; fail naming each entry out of tolerance."""
    input:
        table=rules.table1.output.json,
        references=REFERENCES,
        code=code("*.py"),
    output:
        json=out("results/check.json"),
    log:
        md=out("results/check.md"),
        stderr=out("results/logs/check.log"),
    benchmark:
        out("results/logs/benchmarks/check.tsv")
    params:
        python=PY,
        module="coal.cli check",
        report_only="" if STRICT else "--report-only",
    shell:
        "{params.python} -m {params.module} --table {input.table:q} --references {input.references:q} "
        "--md {log.md:q} --json {output.json:q} {params.report_only} 2>&1 | tee {log.stderr:q}"


rule claims:
    """Check the paper's qualitative claims of Sec. V on the simulations."""
    input:
        sims=expand(rules.sim.output.json, run=RUNS),
        seeds=expand(rules.seeds.output.json, run=COALITIONAL),
        code=code("*.py", "claims"),
    output:
        json=out("results/claims.json"),
    log:
        md=out("results/claims.md"),
        stderr=out("results/logs/claims.log"),
    benchmark:
        out("results/logs/benchmarks/claims.tsv")
    params:
        python=PY,
        module="coal.cli claims",
        report_only="" if STRICT else "--report-only",
    shell:
        "{params.python} -m {params.module} --results {input.sims:q} --seeds {input.seeds:q} "
        "--json {output.json:q} --md {log.md:q} {params.report_only} 2>&1 | tee {log.stderr:q}"


rule run_config:
    """Record the run's configuration, and what differs from the reference, in its tree."""
    input:
        code=code("*.py"),
    output:
        json=out("results/config.json"),
    log:
        out("results/logs/run_config.log"),
    params:
        python=PY,
        record=shlex.quote(
            json.dumps(
                {"experiment": EXPERIMENT_NAME, "config": RUN_CONFIG, "differs": CONFIG_DIFF},
                sort_keys=True,
            )
        ),
    shell:
        "{params.python} -m coal.cli record --record {params.record} "
        "--out {output.json:q} > {log:q} 2>&1"


# The README shows the reference only: an experiment has no readme rule at all.
if IS_REFERENCE:

    rule readme:
        """Inject results/table1.md between the README's table1 markers (never typed by hand)."""
        input:
            table=rules.table1.output.md,
            code=code("*.py"),
        output:
            stamp="results/readme_table1.md",
        log:
            "results/logs/readme.log",
        benchmark:
            out("results/logs/benchmarks/readme.tsv")
        params:
            python=PY,
            readme="README.md",
        shell:
            "{params.python} -m coal.cli readme --table {input.table:q} --readme {params.readme:q} "
            "--stamp {output.stamp:q} > {log:q} 2>&1"
