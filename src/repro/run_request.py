"""What a training request may ask for, checked before anything is compiled or created:
its seeds (0 <= seed < 2**32; a seed group of at most MAX_GROUP).

This module imports no JAX.
"""

from __future__ import annotations

import operator
import re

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
