# Per figure: mean and std over seeds of every metric, long format
# (experiment, env_steps, metric, mean, std, n_seeds, diverged). Only runs that
# repro.runs.done_rule calls done are read; with train=false the others are left out (and listed
# at start-up and in the provenance table).


rule aggregate:
    input:
        lambda wc: run_inputs([wc.figure], wc.scale),
    output:
        report(
            contracts.figure_csv("{scale}", "{figure}"),
            caption="../report/table.rst",
            category="Data",
            labels={"figure": "{figure}", "table": "mean and std over seeds"},
        ),
    params:
        runs=lambda wc: " ".join(run_folders([wc.figure], wc.scale)),
    log:
        "logs/{scale}/aggregate/{figure}.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "python -m repro.pipeline.aggregate --figure {wildcards.figure} --scale {wildcards.scale} "
        "--out {output} {params.runs} > {log} 2>&1 || (cat {log} >&2; exit 1)"
