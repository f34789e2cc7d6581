"""Generated blocks of the docs and configs: text between `<!-- NAME:begin -->` and
`<!-- NAME:end -->` (`# NAME:begin` and `# NAME:end` in a YAML file) that a command writes
from run folders, CSVs or the code, so no page holds a number, name or signature typed by
hand.

One command line for each block's generator (`python -m repro.pipeline.status`,
`python -m repro.docgen.cpu_summary`, `python -m repro.docgen.config_schema`,
`python -m repro.docgen.interface_docs`):

    python -m MODULE                  # print the block
    python -m MODULE --check FILE     # exit 1 when FILE's block differs
    python -m MODULE --write FILE     # replace FILE's block (atomically)
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from repro.atomic import atomic_write_text


class BlockError(Exception):
    """A file whose block cannot be checked or written; the message says why."""


@dataclass(frozen=True)
class Block:
    """The markers of one generated block."""

    name: str
    comment: str = "<!-- {} -->"
    """How the file's format writes a comment around the marker ("# {}" for YAML)."""

    @property
    def begin(self) -> str:
        return self.comment.format(f"{self.name}:begin")

    @property
    def end(self) -> str:
        return self.comment.format(f"{self.name}:end")

    def _span(self, text: str, path: str) -> tuple[int, int]:
        begins, ends = text.count(self.begin), text.count(self.end)
        if begins != 1 or ends != 1:
            raise BlockError(f"{path}: needs exactly one {self.begin} and one {self.end} line "
                             f"(found {begins} and {ends})")
        start, end = text.index(self.begin) + len(self.begin), text.index(self.end)
        if end < start:
            raise BlockError(f"{path}: {self.end} comes before {self.begin}")
        return start, end

    def of(self, text: str, path: str = "the page") -> str:
        """The text between the markers, without its surrounding blank lines."""
        start, end = self._span(text, path)
        return text[start:end].strip("\n")

    def replace(self, text: str, block: str, path: str = "the page") -> str:
        """`text` with the text between the markers replaced by `block`."""
        start, end = self._span(text, path)
        return text[:start] + "\n" + block + "\n" + text[end:]


def main(block: Block | tuple[Block, ...], make: Callable[[str | None], str | tuple[str, ...]],
         prog: str, description: str, default_root: str | None, argv=None) -> int:
    """The generator's command line: `make(root)` gives the block's current text (a block
    generated from the code, not from a results tree, has no `--root`: None). A generator of
    several blocks of one page passes them as a tuple and `make` returns their texts in
    that order; `--check` and `--write` then cover every one."""
    blocks = block if isinstance(block, tuple) else (block,)
    parser = argparse.ArgumentParser(prog=prog, description=description)
    if default_root is not None:
        parser.add_argument("--root", default=default_root, help=f"results tree (default {default_root})")
    what = parser.add_mutually_exclusive_group()
    names = " and ".join(f"{b.begin} ... {b.end}" for b in blocks)
    what.add_argument("--check", metavar="FILE", help=f"exit 1 when FILE's block(s) ({names}) differ")
    what.add_argument("--write", metavar="FILE", help="replace FILE's block(s) with the current text")
    args = parser.parse_args(argv)
    made = make(getattr(args, "root", None))
    currents = made if isinstance(made, tuple) else (made,)
    path = args.check or args.write
    if path is None:
        print("\n\n".join(currents))
        return 0
    try:
        text = Path(path).read_text()
        new = text
        for b, current in zip(blocks, currents):
            if args.check:
                if b.of(text, path) != current.strip("\n"):
                    print(f"{path}: the {b.name} block differs from what it is generated from; run "
                          f"`{prog} --write {path}`. Current block:\n{current}", file=sys.stderr)
                    return 1
            else:
                new = b.replace(new, current, path)
        if args.check:
            print(f"{path}: the {', '.join(b.name for b in blocks)} block is current", file=sys.stderr)
            return 0
    except (OSError, BlockError) as err:
        parser.exit(2, f"{prog}: error: {err}\n")
    names = ", ".join(b.name for b in blocks)
    if new != text:
        atomic_write_text(path, new)
        print(f"{path}: {names} block updated", file=sys.stderr)
    else:
        print(f"{path}: the {names} block is current", file=sys.stderr)
    return 0
