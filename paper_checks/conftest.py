"""Options of the user's check: which scale and results to judge; the table at the end.

    pytest paper_checks --scale paper --results-dir results      # from a checkout
    PAPER_CHECKS_SCALE=paper PAPER_CHECKS_RESULTS=results pytest --pyargs paper_checks

(`--pyargs` loads this file too late for command-line options, hence the environment
variables for the installed package.) The repository's own test run (testpaths = tests)
never collects this package.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from repro.registry.experiments import SCALES


def pytest_addoption(parser):
    group = parser.getgroup("paper_checks")
    options = [
        ("--scale", dict(default=os.environ.get("PAPER_CHECKS_SCALE", "gpu"), choices=sorted(SCALES),
                         help="scale whose results are judged (default $PAPER_CHECKS_SCALE or gpu)")),
        ("--results-dir", dict(default=os.environ.get("PAPER_CHECKS_RESULTS", "results"),
                               help="results folder (default $PAPER_CHECKS_RESULTS or ./results)")),
        ("--bench", dict(default=None, help="throughput table (default RESULTS_DIR/bench/sps.csv)")),
    ]
    for name, kwargs in options:
        try:
            group.addoption(name, **kwargs)
        except ValueError:
            pass  # another conftest already defines it: share it


_VERDICTS: dict = {}


@pytest.fixture(scope="session")
def verdicts(request):
    """Every claim's verdict at the chosen scale, judged once per session."""
    from paper_checks.claims import judge_all

    config = request.config
    bench = config.getoption("--bench")
    found = judge_all(Path(config.getoption("--results-dir")), config.getoption("--scale"),
                      bench=Path(bench) if bench else None)
    _VERDICTS["scale"] = config.getoption("--scale")
    _VERDICTS["list"] = found
    return {v.claim.id: v for v in found}


def pytest_terminal_summary(terminalreporter):
    if "list" not in _VERDICTS:
        return
    from paper_checks import tables

    terminalreporter.write_sep("=", "paper claims")
    terminalreporter.write_line(tables.to_markdown(_VERDICTS["list"], _VERDICTS["scale"]))
