"""StableCRL replication: experiments x seeds -> runs -> figure CSVs -> figures, claims, report.

The grid (which runs each figure needs, how many seeds) comes from repro.registry.experiments, and
what a run folder is and when it is done from repro.runs.done_rule; the rules only call the package.
docs/pipeline.md is the user's guide.

Figures are figures/<scale>/figN.pdf (figures/fig2.pdf for the benchmark figure): a figure
of one scale can never stand for another's, whatever the rerun triggers.
"""

import sys
from pathlib import Path

from snakemake.exceptions import WorkflowError
from snakemake.utils import min_version, validate

from repro import contracts
from repro.pipeline import run_plan
from repro.registry.experiments import (EXPERIMENTS, FIGURES, SCALES, configured_figure, figure_at,
                                        figure_names, figures_for, get_scale)
from repro.pipeline.captions import caption, section

min_version("9.27")


configfile: "config/config.yaml"


# --config reads a value as text unless it is a number or True/False: take null, true
# and false as typed in YAML too, so that `--config seeds=null train=false` works.
YAML_WORDS = {"null": None, "none": None, "true": True, "false": False}
for key, value in list(config.items()):
    if isinstance(value, str) and value.lower() in YAML_WORDS:
        config[key] = YAML_WORDS[value.lower()]

# set_default=False: a key the schema requires must be in the config, never filled in.
validate(config, "config/schema.yaml", set_default=False)

SCALE = config["scale"]
if config["train"] is None:  # the scale's default: committed scales build from their runs
    config["train"] = not get_scale(SCALE).committed
if config["figures"] is None:  # the scale's own figures (the cpu scale names its two)
    config["figures"] = figures_for(SCALE)
try:  # a paper figure's name stands for the scale's analogue (cpu3: fig6 -> cpu3_fig6)
    config["figures"] = list(dict.fromkeys(configured_figure(SCALE, f) for f in config["figures"]))
except ValueError as err:
    raise WorkflowError(f"config figures: {err}") from None
SEEDS = config["seeds"]
TRAINED = [f for f in config["figures"] if f in FIGURES]
BENCH = contracts.BENCH_CSV
RUN = contracts.run_dir_pattern()
"""A run folder with its wildcards: results/{scale}/runs/{experiment}/seed{seed}."""


wildcard_constraints:
    scale="|".join(SCALES),
    experiment="|".join(EXPERIMENTS),
    seed=contracts.SEED_PATTERN,
    figure="|".join(FIGURES),


report: "report/workflow.rst"


include: "rules/common.smk"


if not config["train"]:  # never draw a figure of no run, nor wait for its table
    EMPTY = [f for f in TRAINED if not has_done_run(f, SCALE)]
    if EMPTY:
        print(f"left out (no complete run at scale {SCALE}; --config train=true trains them): "
              f"{', '.join(EMPTY)}", file=sys.stderr)
    TRAINED = [f for f in TRAINED if f not in EMPTY]
    config["figures"] = [f for f in config["figures"] if f not in EMPTY]


# train=false never trains: without the rules that produce run folders, no option
# (--rerun-incomplete, --forcerun) can plan a training job.
if config["train"]:

    include: "rules/train.smk"


include: "rules/aggregate.smk"
include: "rules/plot.smk"
include: "rules/check.smk"
include: "rules/report.smk"


localrules:
    all,
    aggregate,
    plot,
    fig2,
    figure_of_config_scale,
    check,
    provenance,


announce(SCALE)
for copy in Path("figures").glob("*.scale"):
    if copy.read_text().strip() != SCALE:  # figures/figN.pdf holds another scale's figure
        copy.with_suffix(".pdf").unlink(missing_ok=True)
        copy.unlink()
WANTED = [f for f in config["figures"] if f != "fig2" or Path(BENCH).exists()]
if len(WANTED) < len(config["figures"]):
    print(f"fig2 left out: {BENCH} does not exist yet (python -m repro bench).", file=sys.stderr)
CHECK = config["check"] and Path("paper_checks/__main__.py").exists()


rule all:
    input:
        [f"figures/{SCALE}/{f}.pdf" if f != "fig2" else "figures/fig2.pdf" for f in WANTED],
        contracts.provenance_csv(SCALE),
        [contracts.claims_csv(SCALE)] if CHECK else [],
        EPISODES,
