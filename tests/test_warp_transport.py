"""The CPU rehearsal of benchmarks/warp_transport.sh: a wheel cut into parts, each carried
by its own "call" (a fresh copy of the repository holding one part, as a GPU call's copy
does), gathered in a /tmp that outlives the calls, joined, checked and installed; a part
cut short and a part never carried are refused, never installed."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import zipfile

from helpers import REPO

SCRIPT = REPO / "benchmarks" / "warp_transport.sh"


def _wheel(folder, payload: bytes):
    """A real (tiny) wheel of a package `warp` whose module holds the payload's sha256."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "warp_lang-9.9.9-py3-none-any.whl"
    digest = hashlib.sha256(payload).hexdigest()
    info = "warp_lang-9.9.9.dist-info"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        z.writestr("warp/__init__.py", f"PAYLOAD = {digest!r}\n")
        z.writestr("warp/blob.bin", payload)
        z.writestr(f"{info}/METADATA", "Metadata-Version: 2.1\nName: warp-lang\nVersion: 9.9.9\n")
        z.writestr(f"{info}/WHEEL", "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\nTag: py3-none-any\n")
        z.writestr(f"{info}/RECORD", "")
    return path, digest


def _run(cwd, *args, **env):
    return subprocess.run(["bash", "benchmarks/warp_transport.sh", *args], cwd=cwd,
                          env={**os.environ, **env}, capture_output=True, text=True, timeout=120)


def _call_copy(tmp_path, k, parts, names):
    """A GPU call's copy of the repository: the script and the carried paths only."""
    dest = tmp_path / f"call{k}"
    (dest / "benchmarks").mkdir(parents=True)
    shutil.copy(SCRIPT, dest / "benchmarks" / SCRIPT.name)
    (dest / "w" / "parts").mkdir(parents=True)
    for name in names:
        shutil.copy(parts / name, dest / "w" / "parts" / name)
    return dest


def test_parts_carried_call_by_call_join_into_the_wheel(tmp_path):
    here = tmp_path / "here"
    (here / "benchmarks").mkdir(parents=True)
    shutil.copy(SCRIPT, here / "benchmarks" / SCRIPT.name)
    wheel, digest = _wheel(here / "w", os.urandom(2_500_000))
    done = _run(here, "split", WHEEL_DIR="w", PART_MB="1")
    assert done.returncode == 0, done.stderr
    parts = here / "w" / "parts"
    names = sorted(p.name for p in parts.glob("part*"))
    assert len(names) == 3 and all((parts / n).stat().st_size <= 1_000_000 for n in names)
    manifest = (parts / "MANIFEST").read_text()
    assert hashlib.sha256(wheel.read_bytes()).hexdigest() in manifest

    env = {"WHEEL_DIR": "w", "PARTS_DIR": str(tmp_path / "tmp" / "parts"), "SITE": str(tmp_path / "tmp" / "site")}
    # a join before every part came is refused, naming what is missing
    first = _call_copy(tmp_path, 0, parts, ["MANIFEST", names[0]])
    done = _run(first, "receive", **env)
    assert done.returncode == 0 and "1 of 3" in done.stdout and names[1] in done.stdout, done.stdout + done.stderr
    refused = _run(first, "join", **env)
    assert refused.returncode != 0 and not (tmp_path / "tmp" / "site").exists()
    for k, name in enumerate(names[1:], start=1):
        done = _run(_call_copy(tmp_path, k, parts, ["MANIFEST", name]), "receive", **env)
        assert done.returncode == 0, done.stderr
    assert "3 of 3" in done.stdout
    last = _call_copy(tmp_path, 9, parts, [])
    done = _run(last, "join", **env)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "matches the manifest" in done.stdout
    got = subprocess.run([sys.executable, "-c", "import warp; print(warp.PAYLOAD)"],
                         env={**os.environ, "PYTHONPATH": env["SITE"]}, capture_output=True, text=True)
    assert got.stdout.strip() == digest


def test_a_part_cut_short_is_refused(tmp_path):
    here = tmp_path / "here"
    (here / "benchmarks").mkdir(parents=True)
    shutil.copy(SCRIPT, here / "benchmarks" / SCRIPT.name)
    _wheel(here / "w", os.urandom(1_500_000))
    assert _run(here, "split", WHEEL_DIR="w", PART_MB="1").returncode == 0
    parts = here / "w" / "parts"
    call = _call_copy(tmp_path, 0, parts, ["MANIFEST", "part01"])
    data = (call / "w" / "parts" / "part01").read_bytes()
    (call / "w" / "parts" / "part01").write_bytes(data[:-10])
    done = _run(call, "receive", WHEEL_DIR="w", PARTS_DIR=str(tmp_path / "p"))
    assert done.returncode != 0 and "sha256" in done.stderr
    # and a joined wheel that is not the manifest's is never installed
    (tmp_path / "p").mkdir(exist_ok=True)
    shutil.copy(parts / "MANIFEST", tmp_path / "p" / "MANIFEST")
    shutil.copy(parts / "part00", tmp_path / "p" / "part00")
    (tmp_path / "p" / "part01").write_bytes(data[:-10])
    done = _run(call, "join", WHEEL_DIR="w", PARTS_DIR=str(tmp_path / "p"), SITE=str(tmp_path / "site"))
    assert done.returncode != 0 and not (tmp_path / "site").exists()
