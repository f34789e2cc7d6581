"""What a training request may ask for, checked once, before anything is compiled or
created: its seeds (0 <= seed < 2**32; a seed group of at most MAX_GROUP), its output (a
folder that can be a run folder, the run folder of this very run if it is one of the
results layout) and its overrides (none inside the layout). `one_seed` and `seed_group`
return the checked `RunRequest` that the driver (`repro.driver.training.train`) trains.

This module imports no JAX.
"""

from __future__ import annotations

import operator
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

from repro.contracts import Identity, identity_of, run_dir, run_dir_in
from repro.runs.done_rule import overrides_problem
from repro.runs.formats import RunError, identity_mismatch, out_dir_problem

SEED_LIMIT = 2**32
"""Seeds are 0 <= seed < 2**32: jax.random.PRNGKey(seed) is the key [0, seed] there, one
key per seed; larger integers wrap around onto those keys."""


def check_seed(seed) -> int:
    """`seed` as an int, or a ValueError naming the allowed range."""
    try:
        value = None if isinstance(seed, bool) else operator.index(seed)  # int, numpy ints
    except TypeError:
        value = None
    if value is None:
        raise ValueError(f"seed must be an integer in 0 <= seed < 2**32, got {seed!r}")
    if not 0 <= value < SEED_LIMIT:
        raise ValueError(f"seed must be an integer in 0 <= seed < 2**32 (4294967296), got {value}")
    return value


MAX_GROUP = 1024
"""The most seeds one vmapped group may train (each is a copy of the whole training state on
one device; the paper's largest figure has 10)."""


def parse_seeds(text: str) -> list[int]:
    """"0-2" -> [0, 1, 2]; "0,3,5" -> [0, 3, 5]; ranges and lists mix ("0-1,4").

    Every bound is checked (0 <= seed < 2**32) and the group's size counted (at most
    MAX_GROUP seeds) before any range is expanded: `0-4294967296` is refused at once."""
    bounds: list[tuple[int, int]] = []
    for part in str(text).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d{1,20})(?:-(\d{1,20}))?", part)
        if not m:
            raise ValueError(f"invalid seeds {text!r}: use a range 0-2, a list 0,3,5 or both (0-1,4)")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise ValueError(f"invalid seed range {part!r}: the end is below the start")
        if hi >= SEED_LIMIT:
            raise ValueError(f"invalid seeds {text!r}: seeds must be below 2**32 (4294967296)")
        bounds.append((lo, hi))
    size = sum(hi - lo + 1 for lo, hi in bounds)
    if size > MAX_GROUP:
        raise ValueError(f"invalid seeds {text!r}: {size:,} seeds, more than the {MAX_GROUP} one "
                         "vmapped group may train; split them into several --seeds groups")
    seeds = [s for lo, hi in bounds for s in range(lo, hi + 1)]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"invalid seeds {text!r}: a seed appears twice")
    return seeds


def check_seeds(seeds) -> list[int]:
    """A seed group as distinct checked ints (at least one, at most MAX_GROUP), or a
    ValueError naming what is wrong."""
    seeds = [check_seed(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct, at least one, got {seeds}")
    if len(seeds) > MAX_GROUP:
        raise ValueError(f"{len(seeds):,} seeds, more than the {MAX_GROUP} one vmapped group may train")
    return seeds


# ---------------------------------------------------------------- the request


class RequestError(RunError):
    """A training request that cannot be run as asked (a seed, an output folder, overrides
    inside the results layout); `option` names the command-line option it came from."""

    def __init__(self, message: str, option: str | None = None):
        super().__init__(message)
        self.option = option


@dataclass(frozen=True)
class RunRequest:
    """A checked training request: the resolved config (run.json's `config`), the run
    folder of each seed, and whether the seeds train as one vmapped program (a seed group,
    `repro train --seeds`) or as one seed's own program (`repro train --seed`)."""

    config: Mapping
    folders: dict[int, Path]
    batched: bool
    where: Path
    """The folder a full disk is reported for: the run folder, or a group's experiment folder."""

    @property
    def seeds(self) -> list[int]:
        return list(self.folders)

    @property
    def experiment(self) -> str:
        return self.config["experiment"]["name"]

    @property
    def scale(self) -> str:
        return self.config["scale"]["name"]

    def identity(self, seed: int) -> Identity:
        return Identity(self.scale, self.experiment, seed)


def one_seed(config: Mapping, seed, out_dir: str | os.PathLike) -> RunRequest:
    """The request to train `seed` of a resolved config into the run folder `out_dir`
    (`repro train --seed K [--out DIR]`): a ValueError for a bad seed, a RequestError naming
    what is wrong with the output, before anything is created or compiled."""
    seed = check_seed(seed)
    out_dir = Path(out_dir)
    request = RunRequest(config, {seed: out_dir}, batched=False, where=out_dir)
    _check_folder(request, seed, out_dir, "--out")
    return request


def seed_group(config: Mapping, seeds, out_root: str | os.PathLike) -> RunRequest:
    """The request to train `seeds` of a resolved config as one vmapped program into
    `out_root/<experiment>/seed<k>` (`repro train --seeds A-B [--out-root DIR]`)."""
    seeds = check_seeds(seeds)
    experiment = config["experiment"]["name"]
    folders = {s: run_dir_in(out_root, experiment, s) for s in seeds}
    request = RunRequest(config, folders, batched=True, where=Path(out_root) / experiment)
    for seed, folder in folders.items():
        _check_folder(request, seed, folder, "--out-root")
    return request


def _check_folder(request: RunRequest, seed: int, folder: Path, option: str) -> None:
    """The output rules: a folder that can be a run folder (`out_dir_problem`), the run
    folder of this run if it is one of the results layout, and no `--set` overrides in the
    layout (`overrides_problem`)."""
    problem = out_dir_problem(folder)
    if problem:
        raise RequestError(problem, option)
    named, wanted = identity_of(folder), request.identity(seed)
    if named is not None and named != wanted:
        raise RequestError(
            f"{folder} is the run folder of {named}, not of {wanted} "
            f"({', '.join(identity_mismatch(named, wanted))}); give the folder "
            f"{run_dir(wanted.scale, wanted.experiment, seed)} or one outside the "
            "results/<scale>/runs/<experiment>/seed<k> layout", option)
    problem = overrides_problem(folder, request.config)
    if problem:
        raise RequestError(problem)
