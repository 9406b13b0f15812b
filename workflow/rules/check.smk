# The checks, part of the default target: a number out of tolerance or a claim
# of the paper that does not hold fails the workflow. Each writes its Markdown
# report as a log, so the report survives the failure that it explains. The
# report page (`make report`) takes both from rule all's input (Snakefile):
# report() reads only inputs and outputs.


rule check:
    """Compare results/table1.json with references.yaml; fail naming each entry out of tolerance."""
    input:
        table="results/table1.json",
        references=REFERENCES,
        sources=sources("coal.study.cli", "coal.study.check"),
    output:
        json="results/check.json",
    log:
        md="results/check.md",
        stderr="results/logs/check.log",
    benchmark:
        "results/benchmarks/rules/check.tsv"
    params:
        python=PY,
        module="coal.study.cli check",
    shell:
        "{params.python} -m {params.module} --table {input.table:q} --references {input.references:q} "
        "--md {log.md:q} --json {output.json:q} 2>&1 | tee {log.stderr:q}"


rule claims:
    """Check the paper's qualitative claims of Sec. V on the simulations."""
    input:
        sims=expand("results/sim/{run}.json", run=RUNS),
        seeds=expand("results/seeds/{run}.json", run=COALITIONAL),
        sources=sources("coal.study.cli", "coal.study.claims"),
    output:
        json="results/claims.json",
    log:
        md="results/claims.md",
        stderr="results/logs/claims.log",
    benchmark:
        "results/benchmarks/rules/claims.tsv"
    params:
        python=PY,
        module="coal.study.cli claims",
    shell:
        "{params.python} -m {params.module} --results {input.sims:q} --seeds {input.seeds:q} "
        "--json {output.json:q} --md {log.md:q} 2>&1 | tee {log.stderr:q}"


rule readme:
    """Inject results/table1.md between the README's table1 markers (never typed by hand)."""
    input:
        table="results/table1.md",
        sources=sources("coal.study.cli", "coal.study.tables"),
    output:
        stamp="results/readme_table1.md",
    log:
        "results/logs/readme.log",
    benchmark:
        "results/benchmarks/rules/readme.tsv"
    params:
        python=PY,
        readme="README.md",
    shell:
        "{params.python} -m coal.study.cli readme --table {input.table:q} --readme {params.readme:q} "
        "--stamp {output.stamp:q} > {log:q} 2>&1"
