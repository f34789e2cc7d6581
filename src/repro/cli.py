"""`python -m repro ...`: the package's command line (docs/interfaces.md).

    python -m repro train --experiment NAME --seed K --scale SCALE [--out DIR]
    python -m repro train --experiment NAME --seeds 0-2 --scale SCALE [--out-root DIR]
    python -m repro list
    python -m repro eval --run DIR [--episodes N] [--seed K]     (repro.driver.policy)
    python -m repro render --run DIR --out video.gif [--seed K]
    python -m repro campaign --scale gpu --figures fig6,fig3 --budget-minutes 9   (repro.gpu.campaign)
    python -m repro import campaign.tar.gz [--root results] [--force]   (repro.gpu.archive)
    python -m repro bench-env ... / python -m repro bench ...   (repro.bench.throughput)

Bad arguments (unknown experiment or scale, a seed outside 0 <= seed < 2**32, an --out that
is a file, cannot be written or names another run's folder) print an error naming the
allowed values and exit with status 2, as argparse does for its own errors, before anything
is compiled or created. So does a refused run folder (repro.runs.folder): one that holds a complete
run or a checkpoint of another config (`--force` overrides), or that another process is
writing.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from repro.gpu import archive
from repro import atomic, contracts
from repro.registry import experiments
from repro.runs import formats, preflight, run_request
from repro.runs.folder import RunFolder
from repro.pipeline import status

EXIT_USAGE = 2
SEED_RANGE = "an integer 0 <= seed < 2**32 (4294967296) is allowed"


def default_out_dir(experiment: str, scale: str, seed: int) -> Path:
    """The run folder of the pipeline's path contract (repro.contracts.run_dir)."""
    return RunFolder.of(scale, experiment, seed).path


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid seed {text!r}: {SEED_RANGE}") from None
    try:
        return run_request.check_seed(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid seed {value}: {SEED_RANGE}") from None


# ---------------------------------------------------------------- train


def cmd_train(args, parser: argparse.ArgumentParser) -> int:
    if args.experiment not in experiments.EXPERIMENTS:
        parser.error(
            f"unknown experiment {args.experiment!r}; allowed: {', '.join(sorted(experiments.EXPERIMENTS))}"
        )
    if args.scale not in experiments.SCALES:
        parser.error(f"unknown scale {args.scale!r}; allowed: {', '.join(experiments.SCALES)}")
    if args.checkpoint_every is None:  # one seed: every evaluation; a seed group: none
        args.checkpoint_every = 1 if args.seeds is None else 0
    if args.checkpoint_every < 0:
        parser.error(f"--checkpoint-every must be >= 0, got {args.checkpoint_every}")
    if args.stop_at is not None and not args.stop_at > 0:
        parser.error(f"--stop-at is a time in seconds since the epoch (> 0), got {args.stop_at}")
    if args.stop_at is not None and args.seeds is None and args.checkpoint_every == 0:
        parser.error("--stop-at checkpoints to resume later: it needs --checkpoint-every >= 1 "
                     "with --seed K")
    if (args.seed is None) == (args.seeds is None):
        parser.error("give one of --seed K (one run) or --seeds A-B (a vmapped seed group)")
    if args.out_root is not None and args.seeds is None:
        parser.error("--out-root is the folder of a seed group's <experiment>/seed<k> folders: "
                     "give it with --seeds A-B; with --seed K use --out (one run folder)")
    if args.seeds is not None and args.out:
        parser.error("--out names one run folder; with --seeds use --out-root "
                     "(folders <out-root>/<experiment>/seed<k>)")
    if args.seeds is not None and args.allow_code_change and not (args.checkpoint_every or args.stop_at):
        parser.error("--allow-code-change resumes a checkpoint; a seed group keeps one only "
                     "with --checkpoint-every N or --stop-at T")
    config = _run_config(args, parser)
    request = _run_request(args, parser, config)
    from repro.driver import training  # imports JAX: only for commands that train

    progress = None if args.quiet else training.print_to_stderr
    try:
        training.train(request, progress, checkpoint_every=args.checkpoint_every,
                       force=args.force, allow_code_change=args.allow_code_change,
                       stop_at=args.stop_at)
    except formats.RunError as err:
        parser.exit(EXIT_USAGE, f"{parser.prog}: error: {err}\n")
    except training.Stopped as stopped:
        parser.exit(training.STOPPED_EXIT, f"{stopped}\n")
    if not args.quiet:
        if request.batched:
            print(f"wrote {len(request.seeds)} run folders under {request.where}", file=sys.stderr)
        else:
            out = RunFolder(request.folders[args.seed])
            print(f"wrote {out.metrics_path} and {out.record_path}", file=sys.stderr)
    return 0


def _run_config(args, parser):
    """The run config of `train`'s arguments, with its `--set` overrides (usage errors name
    the field and what it takes)."""
    from repro.registry import config as run_config  # imports the agent table, hence JAX

    try:
        return run_config.resolve(args.experiment, args.scale, args.set or ())
    except ValueError as err:
        parser.error(f"--set: {err}")


def _run_request(args, parser, config) -> run_request.RunRequest:
    """The checked request of `train`'s arguments (repro.runs.run_request): one seed into --out
    (default: its folder of the results layout), or a seed group (`--seeds A-B`, one
    vmapped program) into --out-root; usage errors before anything is compiled or created."""
    try:
        if args.seeds is None:
            out = Path(args.out) if args.out else default_out_dir(args.experiment, args.scale, args.seed)
            return run_request.one_seed(config.to_dict(), args.seed, out)
        seeds = run_request.parse_seeds(args.seeds)
        out_root = Path(args.out_root) if args.out_root else Path(contracts.runs_root(args.scale))
        return run_request.seed_group(config.to_dict(), seeds, out_root)
    except run_request.RequestError as err:
        parser.error(f"{err.option} {err}" if err.option else str(err))
    except ValueError as err:
        parser.error(str(err))


# ---------------------------------------------------------------- list


def _describe(exp: experiments.Experiment) -> str:
    tower = exp.architecture
    if exp.depth is not None or exp.width is not None:
        tower += f" {exp.depth or 'default'} x {exp.width or 'default'}"
    parts = [exp.agent, exp.task.label, tower]
    if exp.repetition_factor != 1:
        parts.append(f"r = {exp.repetition_factor}")
    if exp.entropy_cost is not None:
        parts.append(f"entropy {exp.entropy_cost:g}")
    parts.append(f"{exp.paper_seeds} paper seeds")
    return ", ".join(parts)


def list_text() -> str:
    """The text of `repro list`: experiments, then per figure the experiments it plots."""
    lines = ["Experiments:"]
    width = max(len(n) for n in experiments.EXPERIMENTS)
    for name, exp in experiments.EXPERIMENTS.items():
        figs = ",".join(experiments.figures_of(name)) or "-"
        lines.append(f"  {name:<{width}}  {_describe(exp)}  [{figs}]")
    lines += ["", "Figures:"]
    for fig in experiments.ALL_FIGURES:
        exps = experiments.experiments_for(fig)
        lines.append(f"  {fig}: {' '.join(exps) if exps else '(throughput benchmark: repro bench)'}")
    lines += ["", "Scales:"]
    for name, sc in experiments.SCALES.items():
        lines.append(f"  {name}: {sc.env_steps:,} steps, {sc.num_evals} evaluations, {sc.doc}")
    if experiments.CHOICES:
        lines += ["", "Choices where the paper is silent:"]
        lines += [f"  {k}: {v}" for k, v in experiments.CHOICES.items()]
    return "\n".join(lines) + "\n"


def cmd_list(args, parser) -> int:
    sys.stdout.write(list_text())
    return 0


# ---------------------------------------------------------------- bench (repro.bench.throughput)


def _bench_command(function: str):
    """Dispatch to repro.bench.throughput.<function>(args), imported only when the command runs."""

    def run(args, parser) -> int:
        from repro.bench import throughput as bench  # imports JAX and MuJoCo: only when a benchmark runs

        return int(getattr(bench, function)(args) or 0)

    return run


# ---------------------------------------------------------------- eval, render (repro.driver.policy)


def _run_folder(args, parser) -> Path:
    """--run: a complete run folder whose policy is the one its run.json lists."""
    run = Path(args.run)
    try:
        RunFolder(run).kept_policy()
    except formats.PolicyError as err:
        parser.error(f"--run {err}")
    return run


def _json_out_problem(path: Path) -> str | None:
    """Why `eval --json` must not write `path`: a file inside a run folder (its manifest,
    metrics or policy, or any other) belongs to that run."""
    folder = formats.enclosing_run(path)
    if folder is not None:
        return (f"--json {path} is inside the run folder {folder}; a run folder holds only "
                "its own files: write the report elsewhere")
    return None


def cmd_eval(args, parser) -> int:
    if args.episodes is not None and args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.json:
        problem = _json_out_problem(Path(args.json).absolute())
        if problem:
            parser.error(problem)
    run = _run_folder(args, parser)
    from repro.driver import policy  # imports JAX: only once the request is checked

    try:
        report = policy.eval_report(run, args.episodes, args.seed)
    except formats.PolicyError as err:
        parser.error(str(err))
    print(policy.format_eval(report))
    if args.json:
        atomic.atomic_write_json(args.json, report)
    return 0


def cmd_render(args, parser) -> int:
    suffix = Path(args.out).suffix.lower()
    if suffix not in preflight.VIDEO_SUFFIXES:
        parser.error(f"--out {args.out}: allowed suffixes {', '.join(preflight.VIDEO_SUFFIXES)}")
    run = _run_folder(args, parser)
    backend = preflight.gl_backend()  # before anything imports mujoco, which reads MUJOCO_GL once
    if backend is None:
        tried = os.environ.get("MUJOCO_GL") or ", ".join(preflight.GL_BACKENDS)
        print(f"error: no MuJoCo GL backend renders on this machine (tried MUJOCO_GL={tried}); "
              "on Debian install libegl1 and libegl-mesa0 (egl) or libosmesa6 (osmesa)", file=sys.stderr)
        return 1
    os.environ["MUJOCO_GL"] = backend
    from repro.driver import policy  # imports JAX and MuJoCo: only once MUJOCO_GL is set

    try:
        kept = policy.load(run)
    except formats.PolicyError as err:
        parser.error(str(err))
    info = policy.render(kept, args.out, policy.episode_key(kept, args.seed),
                         size=(args.width, args.height))
    print(f"wrote {info['path']}: {info['frames']} frames at {info['fps']:.0f} fps, "
          f"{'successful' if info['success'] else 'unsuccessful'} episode (MUJOCO_GL={backend})",
          file=sys.stderr)
    return 0


def cmd_campaign(args, parser) -> int:
    from repro.gpu import campaign

    return campaign.main(list(args.forwarded))


def cmd_import(args, parser) -> int:
    return archive.main(list(args.forwarded))


def cmd_status(args, parser) -> int:
    return status.main(list(args.forwarded))


# ---------------------------------------------------------------- parser


def _policy_parser(sub, name: str, text: str, seed_text: str) -> argparse.ArgumentParser:
    """A command that reads a finished run's kept policy: --run, --seed."""
    p = sub.add_parser(name, help=text)
    p.add_argument("--run", required=True, help=f"run folder holding {contracts.POLICY}")
    p.add_argument("--seed", type=_seed, help=seed_text)
    return p


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m repro", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    train = sub.add_parser("train", help="train one seed of one experiment")
    train.add_argument("--experiment", required=True, help="registry name (see `list`)")
    train.add_argument("--seed", type=_seed, help="integer, 0 <= seed < 2**32 (or --seeds)")
    train.add_argument("--seeds", help="a seed group trained as one vmapped program: 0-2, 0,3,5")
    train.add_argument("--out-root", help="with --seeds: folder of <experiment>/seed<k> "
                                          "(default results/<scale>/runs)")
    train.add_argument("--scale", required=True, help=f"one of: {', '.join(experiments.SCALES)}")
    train.add_argument("--out", help="run folder (default results/<scale>/runs/<experiment>/seed<k>)")
    train.add_argument("--checkpoint-every", type=int, default=None,
                       help="evaluations between checkpoints; 0 disables checkpoints and resume "
                            "(default 1 with --seed, 0 with --seeds)")
    train.add_argument("--stop-at", type=float, default=None, metavar="EPOCH_S",
                       help="stop, checkpointed, at the first evaluation after which the next "
                            "chunk would end past this time (seconds since the epoch); exit "
                            "status 3; the same command resumes")
    train.add_argument("--force", action="store_true",
                       help="retrain over a complete run, an invalid folder or a checkpoint of "
                            "another config (the old files stay until the new run is published)")
    train.add_argument("--allow-code-change", action="store_true",
                       help="resume a checkpoint written by another commit or package source "
                            "(refused otherwise); run.json records every code and the chunk "
                            "where it changed")
    train.add_argument("--set", action="append", metavar="FIELD=VALUE",
                       help="override a field of the agent's config (repeatable), e.g. --set "
                            "learning_rate=3e-4; recorded in run.json's config as 'overrides'; "
                            "needs --out / --out-root outside results/<scale>/runs")
    train.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    train.set_defaults(handler=cmd_train, subparser=train)

    evaluate = _policy_parser(sub, "eval", "re-evaluate the kept policy of a finished run",
                              "fresh episodes from this seed (default: the episodes of the run's last row)")
    evaluate.add_argument("--episodes", type=int, help="episodes (default: the run's per evaluation)")
    evaluate.add_argument("--json", help="also write the result to this JSON file")
    evaluate.set_defaults(handler=cmd_eval, subparser=evaluate)

    render = _policy_parser(sub, "render", "render one episode of a finished run's policy",
                            "episode from this seed (default: the first episode of the last evaluation)")
    render.add_argument("--out", required=True, help="video file: .gif (pillow) or .mp4 (imageio)")
    render.add_argument("--width", type=int, default=480)
    render.add_argument("--height", type=int, default=360)
    render.set_defaults(handler=cmd_render, subparser=render)

    lister = sub.add_parser("list", help="experiments and the figures that plot them")
    lister.set_defaults(handler=cmd_list, subparser=lister)

    campaign = sub.add_parser("campaign", add_help=False,
                              help="train a figure's missing runs inside a time budget (repro.gpu.campaign)")
    campaign.add_argument("forwarded", nargs=argparse.REMAINDER)  # the campaign parses them
    campaign.set_defaults(handler=cmd_campaign, subparser=campaign)

    importer = sub.add_parser("import", add_help=False,
                              help="bring run folders back from an archive, checked (repro.gpu.archive)")
    importer.add_argument("forwarded", nargs=argparse.REMAINDER)
    importer.set_defaults(handler=cmd_import, subparser=importer)

    state = sub.add_parser("status", add_help=False,
                           help="which runs each figure has, per scale (repro.pipeline.status; --check/--write README.md)")
    state.add_argument("forwarded", nargs=argparse.REMAINDER)
    state.set_defaults(handler=cmd_status, subparser=state)

    # The benchmarks own their arguments: everything after the command goes to repro.bench.throughput.
    for name, function, text in (
        ("bench-env", "main_env", "physics-only throughput of the environment"),
        ("bench", "main", "training throughput (Figure 2)"),
        ("bench-render", "main_render", "images of the 3- and 8-cube scenes (Figure 2, left)"),
    ):
        bench = sub.add_parser(name, help=text, add_help=False)
        bench.add_argument("forwarded", nargs=argparse.REMAINDER)
        bench.set_defaults(handler=_bench_command(function), subparser=bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    # argparse's REMAINDER does not take leading options (`bench-env --cubes 3`), so the
    # commands that parse their own arguments (campaign, import, status, the benchmarks)
    # receive whatever the main parser does not know, as `forwarded`.
    args, extra = parser.parse_known_args(argv)
    if extra and not hasattr(args, "forwarded"):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if hasattr(args, "forwarded"):
        args.forwarded = extra + list(args.forwarded)
    return args.handler(args, args.subparser)


if __name__ == "__main__":
    raise SystemExit(main())
