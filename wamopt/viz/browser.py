"""Screenshots of a meshcat page with headless Chromium (software WebGL, no display needed).

Used by ``wamopt view --screenshot`` and the browser tests. The flags are the ones that make
Debian's ``chromium`` render WebGL through SwiftShader in a container.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from wamopt.errors import BrowserError

__all__ = ["BrowserError", "chromium_path", "screenshot"]


def chromium_path() -> str | None:
    """The Chromium executable (``$WAMOPT_CHROMIUM``, ``chromium`` on ``PATH``,
    ``/usr/bin/chromium``), or ``None``."""
    env = os.environ.get("WAMOPT_CHROMIUM")
    if env:
        return env
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


def screenshot(
    url: str,
    out: str | os.PathLike[str],
    *,
    size: tuple[int, int] = (800, 600),
    budget_ms: int = 5000,
    extra_args: tuple[str, ...] = (),
    timeout: float = 240.0,
) -> float:
    """Render ``url`` in headless Chromium and write a PNG screenshot to ``out``.

    Parameters
    ----------
    url : str
        ``http://`` (live viewer) or ``file://`` (static page) address.
    out : path
        PNG file to write (replaced if it exists).
    size : (width, height)
        Window size [px].
    budget_ms : int
        Chromium's virtual-time budget [ms]: page time allowed before the screenshot.
    extra_args : tuple of str
        More Chromium flags (e.g. a dead proxy to prove a page needs no network).

    Returns
    -------
    float
        Wall-clock seconds Chromium took.

    Raises
    ------
    BrowserError
        Chromium is missing, timed out, or wrote no screenshot.
    """
    exe = chromium_path()
    if exe is None:
        raise BrowserError("chromium is not installed (Debian: apt-get install chromium)")
    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    profile = tempfile.mkdtemp(prefix="wamopt-chromium-")
    args = [
        exe,
        "--headless",
        "--no-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        f"--window-size={size[0]},{size[1]}",
        f"--virtual-time-budget={int(budget_ms)}",
        f"--screenshot={out}",
        *extra_args,
        url,
    ]
    t = time.perf_counter()
    try:
        proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        raise BrowserError(f"chromium took longer than {timeout:g} s for {url}") from None
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    seconds = time.perf_counter() - t
    if not out.is_file():
        tail = "\n".join(proc.stderr.strip().splitlines()[-3:])
        raise BrowserError(
            f"chromium wrote no screenshot of {url} (exit {proc.returncode}): {tail}"
        )
    return seconds
