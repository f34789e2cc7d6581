# Provenance of every run behind the figures (from run.json), missing runs included.
# The HTML report itself is `snakemake --report report.html`.


rule provenance:
    input:
        lambda wc: runs.run_files(
            config["figures"],
            wc.scale,
            SEEDS,
            name="run.json",
            present_only=not config["train"],
        ),
    output:
        report(
            "results/{scale}/provenance.csv",
            caption="../report/provenance.rst",
            category="Provenance",
            labels={"table": "runs"},
        ),
    params:
        figures=" ".join(config["figures"]),
        seeds="" if SEEDS is None else f"--seeds {SEEDS}",
    log:
        "logs/{scale}/provenance.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "python -m repro.report provenance --scale {wildcards.scale} --figures {params.figures} "
        "{params.seeds} --out {output} > {log} 2>&1"
