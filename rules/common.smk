# Helpers of the rules: which files of which run folders a step needs, under repro.runs.done_rule's
# done rule, and the start-up summary of the runs' states.


TRAIN_STAMP = "logs/{scale}/train/{experiment}/seed{seed}.trained"
"""The train job's only output: a stamp outside the run folder (rules/train.smk says why)."""


def planned_figure(figure, scale):
    """Stop, naming the scale's figures, when `figure` is not one of them nor named by the
    config's `figures` list at the config's scale (before any job)."""
    planned = figures_for(scale) + (config["figures"] if scale == SCALE else [])
    if figure not in planned and figure != "fig2":
        raise WorkflowError(f"scale {scale!r} does not plan figure {figure!r}; its figures: "
                            f"{', '.join(dict.fromkeys(planned))} (`--config scale={scale} "
                            f"figures=[{figure}]` builds it at this scale)")


def has_done_run(figure, scale):
    return any(s.done for s in run_plan.survey([figure], scale, SEEDS).values())


def run_inputs(figures, scale, name="metrics.csv"):
    """The files the figures' steps wait for: a done run's own file; for a run still to
    train or to resume (absent or incomplete), its train job's stamp; nothing for it with
    train=false. An invalid folder stops the workflow (repro.runs.done_rule says why), and
    so does a figure the scale does not plan, or one of no complete run with train=false."""
    for figure in figures:
        planned_figure(figure, scale)
    files = []
    for (experiment, seed), status in run_plan.survey(figures, scale, SEEDS).items():
        folder = contracts.run_dir(scale, experiment, seed)
        if status.done:
            files.append(f"{folder}/{name}")
        elif not config["train"]:
            continue
        elif status.state == "invalid":
            raise WorkflowError(f"{status.describe()}\nMove the folder aside or delete it; "
                                "`python -m repro train --force` replaces it.")
        else:
            files.append(TRAIN_STAMP.format(scale=scale, experiment=experiment, seed=seed))
    if not files and name == "metrics.csv":
        raise WorkflowError(f"{', '.join(figures)} at scale {scale}: no complete run to draw "
                            "(train=false); --config train=true trains them, "
                            f"`snakemake -n --config scale={scale} train=true` lists them")
    return files


def run_folders(figures, scale):
    """The run folders the aggregate and provenance steps read (done once the jobs ran)."""
    return [contracts.run_dir(scale, e, s) for (e, s), status in run_plan.survey(figures, scale, SEEDS).items()
            if config["train"] or status.done]


def announce(scale):
    """Say up front what is done and what is not (fresh clones with committed runs)."""
    survey = run_plan.survey(config["figures"], scale, SEEDS)
    actions = {"absent": "a target trains those it needs",
               "incomplete": "a target resumes those it needs",
               "invalid": "refused: move them aside or delete them"}
    for state, verb in (("absent", "missing"), ("incomplete", "incomplete"), ("invalid", "invalid")):
        listed = [k for k, v in survey.items() if v.state == state]
        if not listed:
            continue
        action = actions[state] if config["train"] else "train=false: figures use the done runs only"
        print(f"results/{scale}: {len(listed)} of {len(survey)} runs of the configured figures "
              f"are {verb} ({action}):", file=sys.stderr)
        print(run_plan.describe_runs(listed), file=sys.stderr)
        if state != "absent":
            for key in listed:
                print(f"    {survey[key].describe()}", file=sys.stderr)
    for (experiment, seed), status in survey.items():
        if status.done and status.diverged:
            print(f"results/{scale}: DIVERGED {experiment} seed {seed} "
                  f"{status.diverged.describe()}", file=sys.stderr)


def figure_of_config_scale_input(wc):
    """figures/<scale>/<the scale's figure for the name asked>.pdf (cpu3: fig6 -> cpu3_fig6)."""
    try:
        return f"figures/{SCALE}/{figure_at(SCALE, wc.figure)}.pdf"
    except ValueError as err:
        raise WorkflowError(str(err)) from None


def unknown_figure_input(wc):
    raise WorkflowError(f"no figure {wc.name!r}: figures/<name>.pdf takes one of "
                        f"{', '.join(figure_names(SCALE))} (scale {SCALE}; another scale: "
                        "--config scale=...)")
