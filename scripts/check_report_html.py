#!/usr/bin/env python3
"""Open a fusionkit ``report.html`` (or ``compare.html``) in headless Chromium and check it.

Checks: the page loads with no console error and no failed request (it is self-contained, so
any request to a network is a failure too), every figure (``img.plot``) decoded, at least
``--min-plots`` of them, and a screenshot that is not blank.

    python scripts/check_report_html.py RUN_DIR/report.html [--min-plots N] [--screenshot PNG]

Exit 0 when every check passes, 1 when one fails (each failure on one line), 77 when no
Chromium is found (``chromium``, ``chromium-headless-shell``, ``chromium-browser``,
``google-chrome``; or ``$CHROMIUM``). Debian: ``apt-get install chromium-headless-shell``.
Needs only the standard library and numpy plus matplotlib (to read the screenshot).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

NAMES = ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome")
#: Chromium's own noise on stderr that is not about the page.
_CONSOLE = re.compile(r"CONSOLE\((\d+)\)\]? ?\"?(.*)|:CONSOLE:\d+\] (.*)|Uncaught (.*)")


def find_chromium() -> str | None:
    env = os.environ.get("CHROMIUM")
    if env:
        return env if shutil.which(env) else None
    for n in NAMES:
        p = shutil.which(n)
        if p:
            return p
    return None


def _run(browser: str, args: list[str], profile: str) -> subprocess.CompletedProcess[str]:
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-extensions",
        "--disable-background-networking",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=5000",
        *args,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _blank(png: Path) -> tuple[bool, float]:
    import matplotlib.image as mpimg
    import numpy as np

    img = mpimg.imread(png)[..., :3]
    std = float(np.std(img))
    return std < 0.02, std


def check(page: Path, min_plots: int, screenshot: Path | None) -> list[str]:
    browser = find_chromium()
    if browser is None:
        raise FileNotFoundError("no chromium found")
    url = page.resolve().as_uri()
    errors: list[str] = []
    with tempfile.TemporaryDirectory() as profile:
        dom = _run(browser, ["--dump-dom", url], profile)
        if dom.returncode != 0:
            return [f"chromium --dump-dom exited {dom.returncode}: {dom.stderr.strip()[-300:]}"]
        for line in dom.stderr.splitlines():
            if "CONSOLE" in line or "Uncaught" in line:
                errors.append(f"console: {line.strip()}")
            if "net::ERR" in line:
                errors.append(f"request failed: {line.strip()}")
        m = re.search(r'data-plots-ok="(\d+)"', dom.stdout)
        broken = re.search(r'data-plots-broken="([^"]*)"', dom.stdout)
        n_img = len(re.findall(r'<img class="plot"', dom.stdout))
        if m is None:
            errors.append("the page's check script did not run (no data-plots-ok on <body>)")
        else:
            ok = int(m.group(1))
            if ok < min_plots:
                errors.append(f"{ok} figures decoded, expected at least {min_plots}")
            if ok != n_img:
                errors.append(f"{ok} of {n_img} figures decoded")
        if broken is not None and broken.group(1):
            errors.append(f"figures not decoded: {broken.group(1)}")
        if re.search(r"""(src|href)=["']https?://""", dom.stdout):
            errors.append("the page refers to a network resource")
        shot = screenshot or Path(profile) / "shot.png"
        args = [f"--screenshot={shot}", "--window-size=1280,2400", "--hide-scrollbars", url]
        sh = _run(browser, args, profile)
        if sh.returncode != 0 or not shot.exists():
            errors.append(f"no screenshot (chromium exited {sh.returncode})")
        else:
            blank, std = _blank(shot)
            if blank:
                errors.append(f"the screenshot is blank (pixel std {std:.4f})")
    return errors


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("page", type=Path)
    p.add_argument("--min-plots", type=int, default=1)
    p.add_argument("--screenshot", type=Path, default=None, help="keep the screenshot here")
    args = p.parse_args(argv)
    if not args.page.exists():
        print(f"{args.page}: not found", file=sys.stderr)
        return 1
    try:
        errors = check(args.page, args.min_plots, args.screenshot)
    except FileNotFoundError:
        print("no Chromium found (apt-get install chromium-headless-shell, or set CHROMIUM)", file=sys.stderr)
        return 77
    for e in errors:
        print(e, file=sys.stderr)
    if not errors:
        print(f"{args.page}: ok")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
