# Provenance of every run behind the figures (from run.json): done, incomplete, invalid
# and missing runs, with the seeds that diverged.
# The HTML report itself is `snakemake --report report.html`. Its landing page
# (report/workflow.rst, whose template sees only the config) opens with the scale's verdicts:
# repro.pipeline.captions.landing reads them from claims.md's summary block. Snakemake's
# "Missing metadata" warning (one per committed output built in another clone) is kept to
# one line.

from repro.pipeline.captions import REPORT_KEY, landing, quiet_missing_metadata
from repro.pipeline.cluster import slurm_notice

config[REPORT_KEY] = landing(SCALE)
quiet_missing_metadata()

# `snakemake --profile slurm` (and its dry run) says where the training jobs go: partition,
# account, and whether sbatch is here at all.
if workflow.is_main_process:
    _notice = slurm_notice(sys.argv, workflow.resource_settings.default_resources.args,
                           workflow.resource_settings.overwrite_resources)
    if _notice:
        print(_notice, file=sys.stderr)


rule provenance:
    input:
        lambda wc: run_inputs(config["figures"], wc.scale, name="run.json"),
    output:
        report(
            contracts.provenance_csv("{scale}"),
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
        "python -m repro.pipeline.provenance --scale {wildcards.scale} --figures {params.figures} "
        "{params.seeds} --out {output} > {log} 2>&1"
