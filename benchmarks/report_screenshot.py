"""Open the HTML report in headless Chromium: a screenshot for people, the rendered page for tests.

    snakemake --report report.html
    python benchmarks/report_screenshot.py report.html --out report.png          # the landing page
    python benchmarks/report_screenshot.py report.html --dom rendered.html       # the page after its scripts ran

Snakemake's report is a single page whose content its scripts draw, so a plain read of
report.html shows none of it; the browser runs them (`--virtual-time-budget`). Chromium is
Debian's `chromium` package (`apt-get install chromium`); `find_browser` names what it
looked for when none is found.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
"""Executables tried, in order."""

BUDGET_MS = 8000
"""Virtual time the page's scripts get before the page is read or shot."""


def find_browser() -> str | None:
    """The first of `BROWSERS` on PATH, or None."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(browser: str, report: Path, *flags: str, timeout: int = 120) -> subprocess.CompletedProcess:
    command = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
               f"--virtual-time-budget={BUDGET_MS}", *flags, report.resolve().as_uri()]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def rendered_dom(report: Path, browser: str | None = None) -> str:
    """The report's DOM after its scripts ran, less every <script> (whose data holds the
    page's text before it is drawn)."""
    browser = browser or _need_browser()
    done = _run(browser, report, "--dump-dom")
    if done.returncode != 0 or not done.stdout:
        raise RuntimeError(f"{browser} could not render {report}: {done.stderr[-2000:]}")
    return re.sub(r"<script\b.*?</script>", "", done.stdout, flags=re.S | re.I)


def screenshot(report: Path, out: Path, width: int = 1400, height: int = 3000,
               browser: str | None = None, trim: bool = True) -> Path:
    """A PNG of the report's landing page. The report centres its page vertically in the
    window, so the window is tall and `trim` cuts the blank rows above and below the page
    (those where the pane right of the sidebar is all background)."""
    browser = browser or _need_browser()
    out.parent.mkdir(parents=True, exist_ok=True)
    done = _run(browser, report, f"--window-size={width},{height}", f"--screenshot={out.resolve()}")
    if done.returncode != 0 or not out.is_file():
        raise RuntimeError(f"{browser} wrote no screenshot of {report}: {done.stderr[-2000:]}")
    if trim:
        _trim(out)
    return out


SIDEBAR = 0.25
"""Share of the width the report's sidebar takes (left of the page; never blank)."""

MARGIN = 24
"""Pixels kept above and below the page when trimming."""


def _trim(png: Path) -> None:
    import numpy as np
    from PIL import Image

    image = Image.open(png).convert("RGB")
    pixels = np.asarray(image)
    pane = pixels[:, int(SIDEBAR * pixels.shape[1]):]
    background = pane[0, -1]
    rows = np.flatnonzero((pane != background).any(axis=(1, 2)))
    if rows.size:
        top, bottom = max(0, rows[0] - MARGIN), min(pixels.shape[0], rows[-1] + MARGIN)
        image.crop((0, top, pixels.shape[1], bottom)).save(png)


def _need_browser() -> str:
    browser = find_browser()
    if browser is None:
        raise SystemExit(f"no browser found (looked for {', '.join(BROWSERS)} on PATH); on Debian: "
                         "apt-get install chromium")
    return browser


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("report", type=Path, help="the report (snakemake --report report.html)")
    parser.add_argument("--out", type=Path, help="PNG of the landing page to write")
    parser.add_argument("--dom", type=Path, help="the rendered page (HTML, scripts removed) to write")
    parser.add_argument("--size", default="1400x3000", help="window WIDTHxHEIGHT (default 1400x3000; "
                        "the PNG is trimmed to the page)")
    args = parser.parse_args(argv)
    if not args.report.is_file():
        parser.error(f"{args.report}: no such report; make it with snakemake --report {args.report}")
    if not (args.out or args.dom):
        parser.error("say what to write: --out PNG and/or --dom HTML")
    try:
        width, height = (int(x) for x in args.size.lower().split("x"))
    except ValueError:
        parser.error(f"--size {args.size!r}: expected WIDTHxHEIGHT, e.g. 1400x1800")
    if args.out:
        print(screenshot(args.report, args.out, width, height))
    if args.dom:
        args.dom.write_text(rendered_dom(args.report))
        print(args.dom)
    return 0


if __name__ == "__main__":
    sys.exit(main())
