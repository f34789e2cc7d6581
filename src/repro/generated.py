"""Generated blocks of the docs and configs: text between `<!-- NAME:begin -->` and
`<!-- NAME:end -->` (`# NAME:begin` and `# NAME:end` in a YAML file) that a command writes
from run folders, CSVs or the code, so no page holds a number, name or signature typed by
hand.

One command line for each block's generator (`python -m repro.pipeline.status`,
`python -m repro.docgen.cpu_summary`, `python -m repro.docgen.config_schema`, `python -m repro.interfaces`):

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


def main(block: Block, make: Callable[[str | None], str], prog: str, description: str,
         default_root: str | None, argv=None) -> int:
    """The generator's command line: `make(root)` gives the block's current text (a block
    generated from the code, not from a results tree, has no `--root`: None)."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    if default_root is not None:
        parser.add_argument("--root", default=default_root, help=f"results tree (default {default_root})")
    what = parser.add_mutually_exclusive_group()
    what.add_argument("--check", metavar="FILE",
                      help=f"exit 1 when FILE's block (between {block.begin} and {block.end}) differs")
    what.add_argument("--write", metavar="FILE", help="replace FILE's block with the current one")
    args = parser.parse_args(argv)

    current = make(getattr(args, "root", None))
    path = args.check or args.write
    if path is None:
        print(current)
        return 0
    try:
        text = Path(path).read_text()
        if args.check:
            if block.of(text, path) == current.strip("\n"):
                print(f"{path}: the {block.name} block is current", file=sys.stderr)
                return 0
            print(f"{path}: the {block.name} block differs from what it is generated from; run "
                  f"`{prog} --write {path}`. Current block:\n{current}", file=sys.stderr)
            return 1
        new = block.replace(text, current, path)
    except (OSError, BlockError) as err:
        parser.exit(2, f"{prog}: error: {err}\n")
    if new != text:
        atomic_write_text(path, new)
        print(f"{path}: {block.name} block updated", file=sys.stderr)
    else:
        print(f"{path}: the {block.name} block is current", file=sys.stderr)
    return 0
