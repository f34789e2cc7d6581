"""StableCRL replication: experiments x seeds -> runs -> figure CSVs -> figures, claims, report.

The grid (which runs each figure needs, how many seeds) comes from repro.experiments; the
rules only call the package. docs/pipeline.md is the user's guide.
"""

import sys
from pathlib import Path

from snakemake.utils import min_version, validate

from repro import aggregate as runs
from repro.experiments import EXPERIMENTS, FIGURES, SCALES, get_scale
from repro.report import caption

min_version("9.27")


configfile: "config/config.yaml"


# --config reads a value as text unless it is a number or True/False: take null, true
# and false as typed in YAML too, so that `--config seeds=null train=false` works.
YAML_WORDS = {"null": None, "none": None, "true": True, "false": False}
for key, value in list(config.items()):
    if isinstance(value, str) and value.lower() in YAML_WORDS:
        config[key] = YAML_WORDS[value.lower()]

validate(config, "config/schema.yaml")

SCALE = config["scale"]
SEEDS = config["seeds"]
TRAINED = [f for f in config["figures"] if f in FIGURES]
BENCH = "results/bench/sps.csv"


wildcard_constraints:
    scale="|".join(SCALES),
    experiment="|".join(EXPERIMENTS),
    seed=r"\d+",
    figure="|".join(FIGURES),


report: "report/workflow.rst"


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
    check,
    provenance,


# Say up front what is done and what is not (fresh clones with committed runs).
MISSING = runs.missing_runs(config["figures"], SCALE, SEEDS)
if MISSING:
    PLANNED = runs.planned_runs(config["figures"], SCALE, SEEDS)
    print(
        f"results/{SCALE}: {len(MISSING)} of {len(PLANNED)} runs of the configured figures "
        f"are missing ({'a target trains those it needs' if config['train'] else 'train=false: figures use the runs present'}):\n"
        + runs.describe_missing(MISSING),
        file=sys.stderr,
    )
WANTED = [f for f in config["figures"] if f != "fig2" or Path(BENCH).exists()]
if len(WANTED) < len(config["figures"]):
    print(f"fig2 left out: {BENCH} does not exist yet (python -m repro bench).", file=sys.stderr)
CHECK = config["check"] and Path("paper_checks/__main__.py").exists()


rule all:
    input:
        expand("figures/{figure}.pdf", figure=WANTED),
        f"results/{SCALE}/provenance.csv",
        [f"results/{SCALE}/claims.csv"] if CHECK else [],
