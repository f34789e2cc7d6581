"""The report opened in a real browser (issue 40): in a fresh clone the pipeline builds the
cpu3 scale from its committed runs (train=false), Snakemake writes the report, and headless
Chromium shows the verdict summary on its landing page.

Chromium is Debian's `chromium`: installed here with apt-get when absent and this is a root
shell with apt (CI's image), else the test is skipped saying so."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCALE = "cpu3"

pytestmark = pytest.mark.slow


def _screenshot_module():
    spec = importlib.util.spec_from_file_location("report_screenshot", ROOT / "benchmarks" / "report_screenshot.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def browser():
    shots = _screenshot_module()
    found = shots.find_browser()
    if found is None and shutil.which("apt-get") and os.geteuid() == 0:
        subprocess.run(["apt-get", "install", "-y", "--no-install-recommends", "chromium"],
                       capture_output=True, timeout=600)
        found = shots.find_browser()
    if found is None:
        pytest.skip(f"no Chromium ({', '.join(shots.BROWSERS)} not on PATH) and it could not be "
                    "installed here (needs a root shell with apt-get: apt-get install chromium)")
    return shots, found


def _bin(name: str) -> str:
    return str(Path(sys.executable).parent / name)


def test_the_landing_page_shows_the_verdict_summary_in_chromium(browser, tmp_path):
    shots, chromium = browser
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    env = {**os.environ, "PYTHONPATH": f"{clone / 'src'}{os.pathsep}{clone}"}
    config = ["--config", f"scale={SCALE}", "train=false"]
    for command in ([_bin("snakemake"), "--cores", "2", *config],
                    [_bin("snakemake"), "--report", "report.html", *config]):
        done = subprocess.run(command, cwd=clone, env=env, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert done.stderr.count("Missing metadata") + done.stderr.count("no Snakemake metadata") <= 1
    claims = (clone / "results" / SCALE / "claims.md").read_text()
    summary = claims.split("<!-- verdicts -->")[1].split("<!-- /verdicts -->")[0].strip().splitlines()
    counts = summary[0].split(": ", 1)[1].split(" of ")[0]  # "7 SUPPORTED, 1 CONTRADICTED, ..."
    dom = shots.rendered_dom(clone / "report.html", chromium)
    assert "<h1>Verdicts</h1>" in dom and counts in dom
    first_claim = summary[2].split(": ", 1)[1].split(" \u2014 ")[0]
    assert first_claim.replace(">", "&gt;").replace("<", "&lt;") in dom
    png = shots.screenshot(clone / "report.html", tmp_path / "report.png", browser=chromium)
    assert png.stat().st_size > 10_000
