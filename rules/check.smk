# The paper's claims as threshold asserts over the figure CSVs (paper_checks), one
# verdict per claim; the report shows the table.


rule check:
    input:
        expand("results/{{scale}}/{figure}.csv", figure=TRAINED),
        [BENCH] if Path(BENCH).exists() else [],
    output:
        report(
            "results/{scale}/claims.csv",
            caption="../report/claims.rst",
            category="Claims",
            labels={"table": "claim verdicts"},
        ),
    log:
        "logs/{scale}/check.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "python -m paper_checks --scale {wildcards.scale} --results-dir results "
        "--out {output} > {log} 2>&1"
