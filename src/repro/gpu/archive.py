"""`repro import ARCHIVE`: the one supported way to bring run folders back from another
machine (a campaign's `campaign.tar.gz`, docs/gpu.md).

An archive is untrusted until every check has passed:

1. **Members**: every name is relative to the results root and inside the run layout:
   `<scale>/runs/<experiment>/seed<k>/<file>` with a registered scale and experiment, a
   seed folder name of the layout and a file a run folder publishes (metrics.csv,
   run.json, policy.msgpack, episode.gif); besides runs only `campaign.json` and
   `<scale>/campaign_calibration.json`. No absolute name, no `..`, no link, device or
   other special member, nothing twice. One bad member refuses the whole archive before
   anything is written.
2. **Staging**: the members are extracted with `tarfile`'s `filter="data"` into a staging
   folder under the results root (`<root>/.import-<random>/`), never into the tree.
3. **Runs**: each staged run folder must be complete under the done rule
   (`repro.runs.done_rule.inspect_run`, with the identity its path names), every file run.json lists that
   the archive carries must have the listed SHA-256 (the policy included; a policy left out
   of the archive is allowed and reported), and no file beside them may be unlisted (but a
   rendered episode.gif).
4. **Replacing**: an absent or incomplete destination is written; a complete one is kept
   when identical (same run.json), and replaced only with `--force`; an invalid one only
   with `--force`; a locked one never (its writer owns it). The destination is written
   under its lock (`repro.runs.folder.RunFolder.locked`): the new files staged first, the old run.json
   removed, every file of the old run (its policy, checkpoint, episode) removed, the new
   files copied, run.json last. A folder never holds a new run.json beside an old policy.
5. **Report**: one line per run (imported, replaced, unchanged, refused and why), and what
   the archive left out.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tarfile
import tempfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from repro import atomic, contracts
from repro.runs import formats
from repro.runs.folder import RunFolder
from repro.registry import experiments
from repro.gpu.calibration import CALIBRATION, valid_calibration
from repro.contracts import EPISODE, POLICY, RUN_FILES

UNLISTED = (EPISODE,)
"""Files of a run folder that its run.json does not list (rendered after publishing)."""
CAMPAIGN_JSON = "campaign.json"


class ImportError_(formats.RunError):
    """An archive refused as a whole (the message names the member and the rule)."""


@dataclass
class Outcome:
    """What happened to one run of the archive."""

    folder: str
    action: str  # imported, replaced, unchanged, refused
    detail: str = ""


@dataclass
class Report:
    archive: str
    runs: list[Outcome] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def refused(self) -> list[Outcome]:
        return [o for o in self.runs if o.action == "refused"]

    def describe(self) -> str:
        lines = [f"{self.archive}: {len(self.runs)} runs"]
        for outcome in self.runs:
            lines.append(f"  {outcome.action:<9} {outcome.folder}"
                         + (f" ({outcome.detail})" if outcome.detail else ""))
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


# ---------------------------------------------------------------- 1. members


def member_problem(member: tarfile.TarInfo) -> str | None:
    """Why `member` may not be in an archive of runs (None: it may)."""
    name = member.name
    path = PurePosixPath(name)
    if name.startswith("/") or path.is_absolute() or "\\" in name:
        return "an absolute name"
    if any(part in ("..", "") for part in name.rstrip("/").split("/")) or name.startswith("./"):
        return "a name with '..', '.' or an empty part"
    if member.issym() or member.islnk():
        return f"a link (to {member.linkname!r})"
    if not (member.isfile() or member.isdir()):
        return "neither a file nor a folder (a device, fifo or other special member)"
    parts = path.parts
    if member.isdir():
        if _layout_prefix(parts):
            return None
        return "a folder outside <scale>/runs/<experiment>/seed<k>"
    if parts == (CAMPAIGN_JSON,):
        return None
    if len(parts) == 2 and parts[1] == CALIBRATION and parts[0] in experiments.SCALES:
        return None
    if len(parts) != 5 or not _layout_prefix(parts[:4]) or len(parts[:4]) != 4:
        return ("a file outside a run folder (allowed: <scale>/runs/<experiment>/seed<k>/<file>, "
                f"{CAMPAIGN_JSON}, <scale>/{CALIBRATION})")
    if parts[4] not in RUN_FILES:
        return f"a file a run folder does not hold (allowed: {', '.join(RUN_FILES)})"
    return None


def _layout_prefix(parts: tuple[str, ...]) -> bool:
    """Whether `parts` is a prefix of <scale>/runs/<experiment>/seed<k> (registered names)."""
    checks = (lambda p: p in experiments.SCALES, lambda p: p == contracts.RUNS,
              lambda p: p in experiments.EXPERIMENTS, lambda p: contracts.seed_of_dir(p) is not None)
    return 1 <= len(parts) <= 4 and all(check(p) for check, p in zip(checks, parts))


def check_members(tar: tarfile.TarFile) -> list[tarfile.TarInfo]:
    """Every member of `tar` if all are allowed, else an ImportError_ naming each bad one."""
    members, seen, bad = tar.getmembers(), set(), []
    for member in members:
        problem = member_problem(member)
        if problem is None and member.name.rstrip("/") in seen:
            problem = "given twice"
        seen.add(member.name.rstrip("/"))
        if problem:
            bad.append(f"{member.name!r}: {problem}")
    if bad:
        raise ImportError_(f"refused the whole archive, nothing was written: "
                           f"{'; '.join(bad[:10])}" + (f"; and {len(bad) - 10} more" if len(bad) > 10 else ""))
    return members


# ---------------------------------------------------------------- 3. staged runs


def staged_problem(folder: Path, identity: contracts.Identity) -> str | None:
    """Why a staged run folder may not be imported (None: it may)."""
    status = RunFolder(folder, identity).inspect()
    if not status.done:
        return f"not a complete run: {'; '.join(status.reasons) or status.state}"
    listed = status.record["files"]
    for name in sorted(p.name for p in folder.iterdir()):
        if name not in listed and name not in UNLISTED and name != contracts.MANIFEST:
            return f"{name} is not listed in its run.json"
    for name, digest in listed.items():
        path = folder / name
        if path.is_file() and formats.sha256_file(path) != digest:
            return f"{name} is not the file its run.json lists ({formats.sha256_file(path)} != {digest})"
    return None


def _files(folder: Path) -> dict[str, bytes]:
    """The run's files of a folder (not its lock, staging or temporaries: dot names)."""
    return {p.name: p.read_bytes() for p in folder.iterdir()
            if p.is_file() and not p.name.startswith(".")}


# ---------------------------------------------------------------- 4. replacing


def install(staged: Path, dst: Path, identity: contracts.Identity, force: bool) -> Outcome:
    """Write the verified run `staged` into `dst` under its lock (module doc, 4)."""
    new = _files(staged)
    run = RunFolder(dst, identity)
    try:
        with run.locked():
            status = run.inspect()
            if status.done and run.record_path.read_bytes() == new[contracts.MANIFEST]:
                added = [n for n in new if not (dst / n).is_file()]
                for name in added:  # the same run: only files it lacked (a policy left out before)
                    atomic.atomic_write_bytes(dst / name, new[name])
                return Outcome(str(dst), "unchanged",
                               f"identical run already there{'; added ' + ', '.join(added) if added else ''}")
            if status.state in ("complete", "invalid") and not force:
                what = "a complete run of other files" if status.done else f"an invalid folder ({'; '.join(status.reasons)})"
                return Outcome(str(dst), "refused", f"holds {what}; pass --force to replace it")
            run.replace(new)
            action = "replaced" if status.state in ("complete", "invalid") else "imported"
            detail = "" if POLICY in new else f"its {POLICY} was left out of the archive"
            return Outcome(str(dst), action, detail)
    except formats.RunLocked as err:
        return Outcome(str(dst), "refused", str(err))


# ---------------------------------------------------------------- the import


def import_archive(archive: str | os.PathLike, root: str | os.PathLike = contracts.RESULTS,
                   force: bool = False) -> Report:
    """Import the runs of `archive` into the results root `root` (module doc). An archive
    with any bad member raises ImportError_ before anything is written; a run that fails
    its checks is refused (in the report) and the others are imported."""
    archive, root = Path(archive), Path(root)
    report = Report(str(archive))
    try:
        tar = tarfile.open(archive, "r:*")
    except (OSError, tarfile.TarError) as err:
        raise ImportError_(f"{archive}: not a readable archive ({err})") from None
    with tar:
        members = check_members(tar)
        root.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".import-", dir=root))
        try:
            try:
                tar.extractall(staging, members=members, filter="data")
            except (OSError, tarfile.TarError) as err:
                raise ImportError_(f"{archive}: extraction failed ({err}); nothing was written") from None
            _import_staged(staging, root, force, report)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return report


def _import_staged(staging: Path, root: Path, force: bool, report: Report) -> None:
    for scale_dir in sorted(p for p in staging.iterdir() if p.is_dir()):
        scale = scale_dir.name
        for seed_dir in sorted(scale_dir.glob(f"{contracts.RUNS}/*/{contracts.SEED_PREFIX}*")):
            identity = contracts.Identity(scale, seed_dir.parent.name, contracts.seed_of_dir(seed_dir.name))
            dst = Path(contracts.run_dir(scale, identity.experiment, identity.seed, root))
            problem = staged_problem(seed_dir, identity)
            if problem:
                report.runs.append(Outcome(str(dst), "refused", problem))
                continue
            report.runs.append(install(seed_dir, dst, identity, force))
        calibration = scale_dir / CALIBRATION
        if calibration.is_file():
            entries, dropped = valid_calibration(_json(calibration))
            if entries:
                atomic.atomic_write_json(root / scale / CALIBRATION, entries)
                report.notes.append(f"wrote {root / scale / CALIBRATION} ({len(entries)} entries)")
            report.notes += [f"{CALIBRATION}: ignored {d}" for d in dropped]
    summary = staging / CAMPAIGN_JSON
    if summary.is_file():
        data = _json(summary)
        left_out = data.get("policies_left_out") if isinstance(data, dict) else None
        if isinstance(left_out, list) and left_out:
            report.notes.append(f"{CAMPAIGN_JSON}: {len(left_out)} policies were left out of the archive")


def _json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None


def main(argv: list[str] | None = None) -> int:
    """`python -m repro import ARCHIVE [--root results] [--force]`: exit 0 when every run
    was imported (or already there), 1 when some were refused, 2 for a refused archive."""
    parser = argparse.ArgumentParser(prog="python -m repro import", description=__doc__.split("\n\n")[0])
    parser.add_argument("archive", help="a .tar.gz of run folders (repro campaign's campaign.tar.gz)")
    parser.add_argument("--root", default=contracts.RESULTS, help="the results root (default results)")
    parser.add_argument("--force", action="store_true",
                        help="replace complete runs of other files and invalid folders")
    args = parser.parse_args(argv)
    try:
        report = import_archive(args.archive, args.root, args.force)
    except formats.RunError as err:
        parser.exit(2, f"{parser.prog}: error: {err}\n")
    print(report.describe())
    return 1 if report.refused else 0
