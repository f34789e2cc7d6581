# figures/figN.pdf from the figure CSV of the configured scale (the scale is in the
# figure's title), with a JSON sidecar of the panels and curves drawn.


rule plot:
    input:
        f"results/{SCALE}/{{figure}}.csv",
    output:
        pdf=report(
            "figures/{figure}.pdf",
            caption="../report/figure.rst",
            category="Figures",
            labels={"figure": "{figure}"},
        ),
        curves="figures/{figure}.json",
    params:
        caption=lambda wc: caption(wc.figure),
        scale=SCALE,
    log:
        "logs/plot/{figure}.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "python -m repro.plots --figure {wildcards.figure} --scale {params.scale} "
        "--csv {input} --out {output.pdf} --curves {output.curves} > {log} 2>&1"


# Figure 2 is drawn from the benchmark table that `python -m repro bench` writes on a
# GPU. While it is missing, this job fails with a message saying so and draws nothing.
rule fig2:
    input:
        lambda wc: [BENCH] if Path(BENCH).exists() else [],
    output:
        pdf=report(
            "figures/fig2.pdf",
            caption="../report/figure.rst",
            category="Figures",
            labels={"figure": "fig2"},
        ),
        curves="figures/fig2.json",
    params:
        caption=caption("fig2"),
        bench=BENCH,
    log:
        "logs/plot/fig2.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "python -m repro.plots --figure fig2 --bench {params.bench} --out {output.pdf} "
        "--curves {output.curves} > {log} 2>&1 || (cat {log} >&2; exit 1)"
