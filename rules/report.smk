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
# Whether each claim's definition came before its runs: about 250 git calls, so only when
# this invocation writes the report (the landing page is all that reads it).
if "--report" in sys.argv and config["check"] and Path("paper_checks/__main__.py").exists():
    from paper_checks.preregistration import report_text as _preregistration

    config[REPORT_KEY]["preregistration"] = _preregistration(SCALE)
quiet_missing_metadata()

# `snakemake --profile slurm` (and its dry run) says where the training jobs go: partition,
# account, and whether sbatch is here at all.
if workflow.is_main_process:
    _defaults = workflow.resource_settings.default_resources  # None without --default-resources
    _notice = slurm_notice(sys.argv, getattr(_defaults, "args", None) or [],
                           workflow.resource_settings.overwrite_resources or {})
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


# One rendered episode per 3-cube arm of the configured figures, for the report: the kept
# policy of the arm's best seed (repro.pipeline.episodes), its reward and success beside it.
# The policy is committed and never changes, so it is `ancient`: a fresh clone's checkout
# order (figures/ before results/) does not make a committed GIF look stale. The report shows
# them once `all` asks for EPISODES (episode_targets).

from repro.pipeline import episodes as _episodes

EPISODES = _episodes.episode_targets(config["figures"], SCALE, SEEDS)


rule episode:
    input:
        lambda wc: ancient(_episodes.policy_input(wc.scale, wc.experiment, SEEDS)),
    output:
        gif=report(
            "figures/{scale}/episodes/{experiment}.gif",
            caption="../report/episode.rst",
            category="Episodes",
            labels=lambda wildcards, output: _episodes.labels(output.json),
        ),
        json="figures/{scale}/episodes/{experiment}.json",
    log:
        "logs/{scale}/episode/{experiment}.log",
    conda:
        "../envs/repro.yaml"
    shell:
        "python -m repro.pipeline.episode_render --scale {wildcards.scale} --experiment {wildcards.experiment} "
        "--out {output.gif} > {log} 2>&1 || (cat {log} >&2; exit 1)"
