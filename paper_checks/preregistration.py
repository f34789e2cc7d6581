"""Pre-registration: each claim's definition is committed before the runs it judges.

`paper_checks/preregistered.csv` is the ledger: one row per claim (id, scales, figure, kind,
metric, arms, limit, window and control), generated from `claims.CLAIMS` (the one home of
the definitions) and kept equal to it by a test. Git history then answers, per claim and
scale, whether the definition came first:

- `registered`: the first commit whose ledger holds the claim's row exactly as it is now
  (a definition changed later counts from its change);
- per arm the claim compares (its `a` and `b`; a control's arms are not counted), the first
  commit that added a file of its run folders at that scale;
- `state`: "pre-registered" when every arm's first run comes after the definition (a later
  commit of its history); "pre-registered against committed arms" when some arms had runs
  already and the others came after (a prediction about the new arms, made knowing the
  old); "defined after its runs" when every arm's runs came first or in the same commit;
  "no runs committed" when no arm has a committed run yet; "no git history" outside a
  clone (or in a shallow one that holds neither commit).

    python -m paper_checks.preregistration --write        # regenerate the ledger
    python -m paper_checks.preregistration --check        # exit 1 if it is stale
    python -m paper_checks.preregistration --scale cpu3   # the per-claim record, as a table
"""

from __future__ import annotations

import argparse
import csv
import io
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from .claims import CLAIMS, Claim, claims_for

LEDGER = Path(__file__).with_name("preregistered.csv")
COLUMNS = ("id", "scales", "figure", "kind", "metric", "a", "b", "limit", "window", "control")
STATES = ("pre-registered", "pre-registered against committed arms", "defined after its runs",
          "no runs committed", "no git history")


def row(claim: Claim) -> dict[str, str]:
    """The claim's ledger row: everything that decides its verdict, as text."""
    window = "" if claim.window is None else f"{claim.window[0]:.6g}..{claim.window[1]:.6g}"
    return {"id": claim.id, "scales": " ".join(claim.scales) or "paper", "figure": claim.figure,
            "kind": claim.kind, "metric": claim.metric, "a": claim.a, "b": claim.b,
            "limit": claim.limit(), "window": window,
            "control": claim.control.describe() if claim.control else ""}


def ledger_text(claims=None) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for claim in (CLAIMS if claims is None else claims):
        writer.writerow(row(claim))
    return buf.getvalue()


def _line(claim: Claim) -> str:
    """The claim's row as the ledger file holds it (the text git history is searched for)."""
    return ledger_text([claim]).splitlines()[1]


def _git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


@dataclass(frozen=True)
class Registration:
    claim: str
    scale: str
    state: str
    registered: str = ""
    """Commit (short) and date at which the ledger first held the claim's current row."""
    first_run: str = ""
    """The first committed run of each arm the claim compares: "arm at commit (date)"."""
    known: tuple[str, ...] = ()
    """Arms whose runs were committed before the definition."""

    def describe(self) -> str:
        if self.state == STATES[0]:
            return f"pre-registered: defined at {self.registered}, before its arms' first runs ({self.first_run})"
        if self.state == STATES[1]:
            return (f"pre-registered against committed arms: defined at {self.registered}, before "
                    f"the first runs of its new arms; arms already committed: "
                    f"{', '.join(self.known)} ({self.first_run})")
        if self.state == STATES[2]:
            return f"defined after its runs: defined at {self.registered} ({self.first_run})"
        if self.state == STATES[3]:
            return f"no runs committed yet (defined at {self.registered})"
        return "no git history to tell"


def _first(root: Path, *args: str) -> tuple[str, str] | None:
    """(full hash, 'short (date)') of the oldest commit `git log` lists for `args`."""
    out = _git(root, "log", "--reverse", "--format=%H %h %cs", *args)
    if not out:
        return None
    full, short, date = out.splitlines()[0].split()
    return full, f"{short} ({date})"


def registration(claim: Claim, scale: str, root: Path | None = None,
                 results_dir: str = "results") -> Registration:
    """Whether `claim`'s current definition was committed before the runs of the arms it
    compares at `scale` (its control's arms are not counted: module docstring)."""
    root = Path(root or LEDGER.parent.parent)
    if _git(root, "rev-parse", "--is-inside-work-tree") != "true":
        return Registration(claim.id, scale, STATES[4])
    ledger = LEDGER.relative_to(LEDGER.parent.parent).as_posix()
    reg = _first(root, "-S", _line(claim), "--", ledger)
    if reg is None:
        return Registration(claim.id, scale, STATES[4])
    runs = {arm: _first(root, "--diff-filter=A", "--", f"{results_dir}/{scale}/runs/{arm}/")
            for arm in claim.experiments}
    runs = {arm: run for arm, run in runs.items() if run is not None}
    if not runs:
        return Registration(claim.id, scale, STATES[3], registered=reg[1])
    after = {arm for arm, run in runs.items()
             if run[0] != reg[0] and _git(root, "merge-base", "--is-ancestor", reg[0], run[0]) is not None}
    known = tuple(arm for arm in runs if arm not in after)
    first = "; ".join(f"{arm} at {run[1]}" for arm, run in runs.items())
    state = STATES[0] if not known else STATES[1] if after else STATES[2]
    return Registration(claim.id, scale, state, registered=reg[1], first_run=first, known=known)


def registrations(scale: str, root: Path | None = None) -> list[Registration]:
    return [registration(c, scale, root) for c in claims_for(scale)]


def report_text(scale: str, root: Path | None = None) -> str:
    """The report's pre-registration section (reStructuredText): per claim judged at
    `scale` whose definition git can date, whether it came before its runs."""
    rows = registrations(scale, root)
    if all(r.state == STATES[4] for r in rows):
        return "No git history here: pre-registration cannot be told (a copy without .git)."
    counts = {state: sum(r.state == state for r in rows) for state in STATES}
    head = ", ".join(f"{n} {state}" for state, n in counts.items() if n)
    lines = [f"Of the {len(rows)} claims judged at ``{scale}``: {head} "
             "(``python -m paper_checks.preregistration --scale "
             f"{scale}``; the definitions' ledger is ``paper_checks/{LEDGER.name}``).", ""]
    lines += [f"* ``{r.claim}``: {r.describe()}" for r in rows if r.state in STATES[:3]]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper_checks.preregistration",
                                     description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", action="store_true", help=f"regenerate {LEDGER.name}")
    group.add_argument("--check", action="store_true", help=f"exit 1 if {LEDGER.name} is stale")
    group.add_argument("--scale", help="print each claim's registration at this scale")
    args = parser.parse_args(argv)
    text = ledger_text()
    if args.write:
        LEDGER.write_text(text)
        return 0
    if args.check:
        if not LEDGER.is_file() or LEDGER.read_text() != text:
            print(f"{LEDGER} is stale: python -m paper_checks.preregistration --write", file=sys.stderr)
            return 1
        return 0
    for r in registrations(args.scale):
        print(f"{r.claim}: {r.describe()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
