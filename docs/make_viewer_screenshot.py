"""Write ``docs/figures/viewer-side-by-side.png``: the episode viewer in headless Chromium.

Three strategies on the paper's scenario against the default ``widest-gap`` evader
(egp-tmpc, voronoi, direct-charge, seed 0), side by side in one viewer page, shown at a
chosen step. Needs Debian's ``chromium`` (``apt-get install chromium``) and Playwright for
Python (``pip install playwright``; no browser download: the system Chromium is driven).

Usage::

    python docs/make_viewer_screenshot.py [--out docs/figures/viewer-side-by-side.png]
                                          [--step 40] [--width 1300] [--html out/viewer.html]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import encircle
from encircle.viz.viewer import write_viewer

#: Chromium flags: headless, no sandbox (root in a container), and nothing that phones home.
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
STRATEGIES = ("egp-tmpc", "voronoi", "direct-charge")
DEFAULT_OUT = Path(__file__).resolve().parent / "figures" / "viewer-side-by-side.png"


def chromium_path() -> str | None:
    """The system Chromium (Debian's package installs ``/usr/bin/chromium``), or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def launch(playwright: Any) -> Any:
    """Launch the system Chromium through Playwright with :data:`CHROMIUM_ARGS`."""
    path = chromium_path()
    if path is None:
        raise RuntimeError("no chromium on PATH: apt-get install chromium")
    return playwright.chromium.launch(executable_path=path, args=list(CHROMIUM_ARGS))


def side_by_side_episodes() -> list[encircle.Episode]:
    """egp-tmpc, voronoi and direct-charge on the paper scenario (widest-gap, seed 0)."""
    scenario = encircle.Scenario.paper()
    return [encircle.simulate(scenario, s, "widest-gap", seed=0) for s in STRATEGIES]


def screenshot(page: Any, html: Path, out: Path, *, step: int = 40) -> Path:
    """Open ``html`` in ``page``, move the slider to ``step`` and save a full-page PNG."""
    page.goto(html.resolve().as_uri())
    page.locator("#step").fill(str(step))
    shown = page.evaluate("window.encircleViewer.state().step")
    if shown != step:
        raise RuntimeError(f"the viewer shows step {shown}, not step {step}")
    page.evaluate("document.activeElement && document.activeElement.blur()")
    out.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(out), full_page=True)
    return out


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--step", type=int, default=40)
    ap.add_argument("--width", type=int, default=1300, help="viewport width in CSS pixels")
    ap.add_argument("--html", type=Path, default=None, help="also keep the viewer page here")
    args = ap.parse_args(argv)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("needs Playwright: pip install playwright", file=sys.stderr)
        return 2
    if chromium_path() is None:
        print("needs Chromium: apt-get install chromium", file=sys.stderr)
        return 2
    episodes = side_by_side_episodes()
    with tempfile.TemporaryDirectory() as tmp:
        html = write_viewer(episodes, args.html or Path(tmp) / "viewer.html")
        with sync_playwright() as pw:
            browser = launch(pw)
            try:
                page = browser.new_page(viewport={"width": args.width, "height": 800})
                screenshot(page, html, args.out, step=args.step)
            finally:
                browser.close()
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
