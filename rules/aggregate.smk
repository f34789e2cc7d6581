# Per figure: mean and std over seeds of every metric, long format
# (experiment, env_steps, metric, mean, std, n_seeds). With train=false only the
# run folders present are read.


rule aggregate:
    input:
        lambda wc: runs.run_files(
            [wc.figure], wc.scale, SEEDS, present_only=not config["train"]
        ),
    output:
        report(
            "results/{scale}/{figure}.csv",
            caption="../report/table.rst",
            category="Data",
            labels={"figure": "{figure}", "table": "mean and std over seeds"},
        ),
    log:
        "logs/{scale}/aggregate/{figure}.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "python -m repro.aggregate --figure {wildcards.figure} --out {output} {input} > {log} 2>&1"
