"""Options of `pytest paper_checks`: which scale and results to judge; the table at the end.

    pytest paper_checks                       # scale gpu, results/ (or $PAPER_CHECKS_SCALE)
    pytest paper_checks --scale paper --results-dir /path/to/results

Only `pytest paper_checks` reads this file; the repository's own test run (testpaths =
tests) never collects this folder.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from repro.experiments import SCALES

ROOT = Path(__file__).resolve().parents[1]


def pytest_addoption(parser):
    group = parser.getgroup("paper_checks")
    options = [
        ("--scale", dict(default=os.environ.get("PAPER_CHECKS_SCALE", "gpu"), choices=sorted(SCALES),
                         help="scale whose results are judged (default $PAPER_CHECKS_SCALE or gpu)")),
        ("--results-dir", dict(default=os.environ.get("PAPER_CHECKS_RESULTS", str(ROOT / "results")),
                               help="results folder (default $PAPER_CHECKS_RESULTS or <repo>/results)")),
        ("--bench", dict(default=None, help="throughput table (default RESULTS_DIR/bench/sps.csv)")),
    ]
    for name, kwargs in options:
        try:
            group.addoption(name, **kwargs)
        except ValueError:
            pass  # another conftest already defines it (pytest paper_checks tests/...): share it


_VERDICTS: dict = {}


@pytest.fixture(scope="session")
def verdicts(request):
    """Every claim's verdict at the chosen scale, judged once per session."""
    from paper_checks.claims import judge_all

    config = request.config
    bench = config.getoption("--bench")
    found = judge_all(config.getoption("--results-dir"), config.getoption("--scale"),
                      bench=Path(bench) if bench else None)
    _VERDICTS["scale"] = config.getoption("--scale")
    _VERDICTS["list"] = found
    return {v.claim.id: v for v in found}


def pytest_terminal_summary(terminalreporter):
    if "list" not in _VERDICTS:
        return
    from paper_checks import report

    terminalreporter.write_sep("=", "paper claims")
    terminalreporter.write_line(report.to_markdown(_VERDICTS["list"], _VERDICTS["scale"]))
