"""Headless Chromium for the HTML reports: screenshots (``reports/*.png``) and the rendered DOM (tests).

Not used when writing a report; ``tools/make_reports.py`` and ``tests/output`` call it. Debian's package is
``chromium`` (``apt-get install -y chromium``); the command line is the one verified in
``shared/notes/rerun-and-html-reports.md``: ``--disable-gpu`` falls back to SwiftShader for WebGL, and
``--enable-unsafe-swiftshader`` keeps that fallback available (the page is our own local file);
``--virtual-time-budget`` lets the page's scripts finish before the shot or the DOM dump.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "chrome", "chromium-headless-shell")

_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--hide-scrollbars",
    "--no-first-run",
    "--disable-extensions",
    "--disable-background-networking",
    "--mute-audio",
)


def find_chromium() -> str | None:
    """Path of a Chromium executable (``$CHROMIUM`` first), or None."""
    env = os.environ.get("CHROMIUM")
    if env and Path(env).exists():
        return env
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    return None


def _run(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("no chromium executable found (apt-get install -y chromium, or set $CHROMIUM)")
    return subprocess.run(  # our own local file in a headless browser
        [exe, *_FLAGS, *args], capture_output=True, text=True, timeout=timeout, check=False
    )


def dump_dom(html_path: str | os.PathLike[str], *, budget_ms: int = 20000, timeout: float = 120.0) -> tuple[str, str]:
    """Render a page headless and return ``(serialised DOM after the scripts ran, browser stderr)``."""
    url = Path(html_path).resolve().as_uri()
    proc = _run(
        ["--window-size=1200,1600", f"--virtual-time-budget={budget_ms}", "--enable-logging=stderr", "--v=0",
         "--dump-dom", url],
        timeout,
    )  # fmt: skip
    return proc.stdout, proc.stderr


def page_height(html_path: str | os.PathLike[str], *, budget_ms: int = 20000) -> int | None:
    """The rendered page's height [CSS px] as the report records it (``data-page-height``), or None."""
    import re

    dom, _ = dump_dom(html_path, budget_ms=budget_ms)
    found = re.search(r'<html[^>]*\sdata-page-height="(\d+)"', dom)
    return int(found.group(1)) if found else None


def screenshot(
    html_path: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    *,
    width: int = 1200,
    height: int | None = None,
    budget_ms: int = 20000,
    timeout: float = 120.0,
) -> Path:
    """Save a PNG of a page (``width × height`` CSS pixels) after its scripts ran.

    Without ``height``, the whole page (:func:`page_height`, 3200 px if the page does not say).

    Raises
    ------
    RuntimeError
        When Chromium wrote no PNG (its stderr is in the message).
    """
    if height is None:
        height = page_height(html_path, budget_ms=budget_ms) or 3200
    target = Path(png_path).resolve()
    target.unlink(missing_ok=True)
    url = Path(html_path).resolve().as_uri()
    proc = _run(
        [f"--window-size={width},{height}", f"--virtual-time-budget={budget_ms}", f"--screenshot={target}", url],
        timeout,
    )
    if not target.exists():
        raise RuntimeError(f"chromium wrote no screenshot of {html_path}: {proc.stderr[-2000:]}")
    return target
