# The paper's claims as threshold asserts over the figure CSVs (paper_checks), one
# verdict per claim; the report shows the table.


rule check:
    input:
        [contracts.figure_csv("{scale}", f) for f in TRAINED],
        [BENCH] if Path(BENCH).exists() else [],
    output:
        report(
            contracts.claims_csv("{scale}"),
            caption="../report/claims.rst",
            category="Claims",
            labels={"table": "claim verdicts"},
        ),
    params:
        seeds="" if SEEDS is None else f"--seeds {SEEDS}",
    log:
        "logs/{scale}/check.log",
    conda:
        "../envs/repro.yaml"
    shell:
        f"python -m paper_checks --scale {{wildcards.scale}} --results-dir {contracts.RESULTS} "
        "{params.seeds} --out {output} > {log} 2>&1"
