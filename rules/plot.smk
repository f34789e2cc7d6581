# figures/<scale>/figN.pdf from the figure CSV of that scale, with a JSON sidecar of the
# panels and curves drawn and a PNG of the same figure (for pages: the README shows the cpu
# scale's). The scale is in the path (a figure of one scale never stands for
# another's, whatever the rerun triggers), in the title and in the PDF's metadata, and
# repro.pipeline.plots refuses a CSV of another scale than the one it is asked to draw.


rule plot:
    input:
        contracts.figure_csv("{scale}", "{figure}"),
    output:
        pdf=report(
            "figures/{scale}/{figure}.pdf",
            caption="../report/figure.rst",
            category=lambda wc: section(wc.figure),
            labels={"figure": "{figure}"},
        ),
        curves="figures/{scale}/{figure}.json",
        png="figures/{scale}/{figure}.png",
    params:
        caption=lambda wc: caption(wc.figure),
    log:
        "logs/{scale}/plot/{figure}.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "python -m repro.pipeline.plots --figure {wildcards.figure} --scale {wildcards.scale} "
        "--csv {input} --out {output.pdf} --curves {output.curves} --png {output.png} > {log} 2>&1 "
        "|| (cat {log} >&2; exit 1)"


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
        "python -m repro.pipeline.plots --figure fig2 --bench {params.bench} --out {output.pdf} "
        "--curves {output.curves} > {log} 2>&1 || (cat {log} >&2; exit 1)"


# figures/figN.pdf: the figure of the config's scale under the short name that
# `snakemake figures/fig6.pdf` asks for: the figure itself, or the scale's analogue of the
# paper's Figure N (`Figure.analogue_of`). figures/figN.scale records which scale the copy
# holds; the Snakefile deletes a copy of another scale at start-up, so a switch of
# `scale` always redraws it, whatever the rerun triggers.
rule figure_of_config_scale:
    input:
        figure_of_config_scale_input,
    output:
        pdf="figures/{figure}.pdf",
        scale="figures/{figure}.scale",
    wildcard_constraints:
        figure="|".join(f for f in FIGURES if f != "fig2"),
    params:
        scale=SCALE,
    log:
        "logs/plot/{figure}.alias.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "(cp {input} {output.pdf} && echo {params.scale} > {output.scale}) > {log} 2>&1"


# Any other figures/<name>.pdf: stop while the DAG is built, naming the figures there are.
rule unknown_figure:
    input:
        unknown_figure_input,
    output:
        "figures/{name}.pdf",
    wildcard_constraints:
        name="(?!(" + "|".join(FIGURES) + r"|fig2)\.pdf$)[^/]+",
    log:
        "logs/plot/{name}.unknown.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "exit 1"
