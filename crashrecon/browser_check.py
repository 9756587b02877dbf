"""Open a report page in headless Chromium, take a screenshot and check that the page loaded.

``python -m crashrecon.browser_check PAGE.html [--screenshot OUT.png]`` exits 0 when the page
loaded without errors and the screenshot shows it (the plate's car colours appear, so the embedded
pictures were decoded); 1 with one line saying what went wrong; 3 when no Chromium is installed
(Debian: ``apt-get install chromium``). A check of what a reader sees, which parsing the HTML
cannot give.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "chrome")
WINDOW = (1280, 4000)
"""Screenshot size, px: tall enough for the speeds, the impacts, the rest poses and the plate."""
TIMEOUT_S = 120
EXIT_NO_BROWSER = 3


class BrowserMissing(RuntimeError):
    """No Chromium on this machine."""


@dataclass(frozen=True)
class Shot:
    """What the browser made of the page."""

    size: tuple[int, int]
    car_pixels: int
    """Pixels of exactly car A's body colour: the plate (and the animation's first frame) drawn."""
    errors: tuple[str, ...]
    """Lines of the browser's log that report a failed load or a console error."""


def find_browser() -> str:
    """The path of a Chromium, or :class:`BrowserMissing`."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    raise BrowserMissing("no Chromium found (tried " + ", ".join(BROWSERS) + "); Debian: apt-get install chromium")


def _command(browser: str, page: Path, out: Path, profile: str) -> list[str]:
    return [browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
            f"--user-data-dir={profile}", f"--window-size={WINDOW[0]},{WINDOW[1]}", f"--screenshot={out}",
            "--virtual-time-budget=5000", "--enable-logging=stderr", "--v=0", page.resolve().as_uri()]


def _load_errors(log: str) -> tuple[str, ...]:
    # the log's own warnings (GPU, D-Bus, fonts) are the machine's; these are the page's
    bad = ("net::ERR_", "CONSOLE", "Failed to load", "Uncaught")
    return tuple(line.strip() for line in log.splitlines() if any(b in line for b in bad))


def screenshot(page: str | os.PathLike, out: str | os.PathLike) -> Shot:
    """Load ``page`` in headless Chromium and write its screenshot to ``out``."""
    from PIL import Image  # noqa: PLC0415

    from render.style import CAR_COLOURS  # noqa: PLC0415

    browser = find_browser()
    out = Path(out)
    with tempfile.TemporaryDirectory() as profile:
        res = subprocess.run(_command(browser, Path(page), out, profile), capture_output=True, text=True,
                             timeout=TIMEOUT_S, stdin=subprocess.DEVNULL)
    if res.returncode != 0 or not out.exists():
        tail = " ".join(res.stderr.split()[-30:])
        raise RuntimeError(f"{browser} exited with status {res.returncode} and no screenshot: {tail}")
    with Image.open(out) as img:
        rgb = img.convert("RGB")
        cars = sum(n for n, colour in rgb.getcolors(maxcolors=1 << 24) or () if colour == CAR_COLOURS[0])
        return Shot(rgb.size, cars, _load_errors(res.stderr))


def problems(shot: Shot) -> list[str]:
    """What is wrong with the screenshot, empty when it shows the page."""
    out = []
    if shot.size != WINDOW:
        out.append(f"screenshot is {shot.size[0]}x{shot.size[1]} px, not the {WINDOW[0]}x{WINDOW[1]} asked for")
    if shot.car_pixels == 0:
        out.append("no pixel of the plate's car colour: the embedded pictures were not drawn")
    out += [f"page error: {e}" for e in shot.errors]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m crashrecon.browser_check", description=__doc__.split("\n")[0])
    ap.add_argument("page", help="a report page written with --report")
    ap.add_argument("--screenshot", metavar="OUT.png", help="keep the screenshot here (default: a temporary file)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.screenshot or Path(tmp) / "page.png")
        try:
            shot = screenshot(args.page, out)
        except BrowserMissing as e:
            print(f"browser_check: skipped: {e}", file=sys.stderr)
            return EXIT_NO_BROWSER
        except (RuntimeError, subprocess.TimeoutExpired, OSError) as e:
            print(f"browser_check: {args.page}: {' '.join(str(e).split())[:300]}", file=sys.stderr)
            return 1
        bad = problems(shot)
        for line in bad:
            print(f"browser_check: {args.page}: {line}", file=sys.stderr)
        if not bad:
            print(f"{args.page}: loaded without errors; screenshot {shot.size[0]}x{shot.size[1]} px, "
                  f"{shot.car_pixels} px of the plate's car colour")
        return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
