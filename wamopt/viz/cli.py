"""``wamopt view``: the command-line front of :mod:`wamopt.viz`.

Register it in the main parser with::

    from wamopt.viz.cli import add_view_parser
    add_view_parser(sub)            # sub = parser.add_subparsers(...)

The handler is set as ``func`` on the sub-parser, like the other ``wamopt`` commands, and
raises :class:`~wamopt.errors.WamoptError` for bad input (the main CLI prints one line and
exits with status 2). :func:`show_result` is what ``wamopt run ... --view`` calls.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wamopt.errors import InputError

if TYPE_CHECKING:  # types only: at run time these load lazily, meshcat only when needed
    from wamopt.viz.loader import ResultData
    from wamopt.viz.scene import SceneOptions
    from wamopt.viz.viewer import ViewerSession

__all__ = ["add_view_parser", "check_host", "cmd_view", "serve", "show_result"]


def add_view_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``view`` sub-command to ``subparsers`` (from ``add_subparsers``)."""
    p = subparsers.add_parser(
        "view",
        help="show a result (or a scenario) in the meshcat browser viewer",
        description=(
            "Show a result directory written by `wamopt run` (or run a scenario .toml file "
            "first) in meshcat: the robot, the obstacles, the demonstrated and optimised "
            "paths, support points and waypoints, and both motions (the optimised robot "
            "orange, the initial one translucent blue). The page opens at the start of the "
            "motion; meshcat's Animations > play control plays it (or pass --play). "
            "Each element is a scene node that meshcat's controls can show or hide."
        ),
    )
    p.add_argument("source", metavar="RESULT_DIR_OR_SCENARIO", help="result directory or .toml")
    p.add_argument(
        "--html",
        metavar="FILE",
        help="write a self-contained static page (no server or network needed) and exit",
    )
    p.add_argument(
        "--screenshot",
        metavar="PNG",
        help="render the static page in headless Chromium into PNG (800x600) and exit",
    )
    p.add_argument(
        "--at",
        type=float,
        default=None,
        metavar="SECONDS",
        help="pose the robots at this time of the motion, animation paused (for screenshots)",
    )
    p.add_argument("--no-open", action="store_true", help="do not open a web browser")
    p.add_argument(
        "--zmq-url",
        metavar="URL",
        help="use a running meshcat server (e.g. tcp://127.0.0.1:6000) instead of starting one",
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        metavar="ADDRESS",
        help="address the viewer's own server listens on (default: %(default)s, this machine "
        "only; 0.0.0.0 shares it with the network, with a warning)",
    )
    p.add_argument(
        "--motion",
        choices=("optimized", "initial", "both"),
        default="both",
        help="which motion is shown at first (default: %(default)s)",
    )
    p.add_argument(
        "--urdf-colors",
        action="store_true",
        help="draw the optimised robot in the URDF's own colours (default: orange)",
    )
    p.add_argument(
        "--play",
        action="store_true",
        help="start the animation when the page loads (default: paused at the start)",
    )
    p.add_argument(
        "--loop",
        type=int,
        default=1,
        metavar="N",
        help="play the animation N times once started (default: 1)",
    )
    p.add_argument(
        "--serve-for",
        type=float,
        default=None,
        metavar="SECONDS",
        help="stop the viewer's own server after SECONDS (default: until Ctrl-C)",
    )
    p.set_defaults(func=cmd_view)
    return p


def _load(source: str) -> ResultData:
    """A :class:`~wamopt.viz.ResultData` from a result directory, a result.json, or a
    scenario ``.toml`` file (which is run first)."""
    from wamopt.viz import load_result, parse_result

    path = Path(source)
    if path.suffix.lower() != ".toml":
        return load_result(path)
    if not path.is_file():
        raise InputError(str(path), "an existing scenario file", detail="not found")
    try:
        from wamopt.scenario import load_scenario, run_scenario
    except ImportError:  # pragma: no cover - the scenario runner ships with wamopt
        raise InputError(
            str(path), "a result directory (this wamopt has no scenario runner)"
        ) from None
    print(f"running scenario {path} ...", file=sys.stderr)
    run = run_scenario(load_scenario(path))
    return parse_result(run.result, path)


def _screenshot(data: ResultData, png: Path, options: SceneOptions, html: Path | None) -> None:
    """Render the static page (``html`` if just written, else a temporary one) into ``png``."""
    import tempfile

    from wamopt.io import write_atomic
    from wamopt.outputs import mark_png
    from wamopt.viz import write_static_html
    from wamopt.viz.browser import screenshot

    with tempfile.TemporaryDirectory(prefix="wamopt-view-") as tmp:
        page = Path(html) if html else write_static_html(data, Path(tmp) / "scene.html", options)
        shot = Path(tmp) / "shot.png"
        budget = 1500 if options.still_time is not None else 5000
        seconds = screenshot(page.resolve().as_uri(), shot, budget_ms=budget)
        write_atomic(png, lambda fh: fh.write(mark_png(shot.read_bytes())), binary=True)
    print(f"screenshot written to {png} ({seconds:.1f} s in chromium)")


def cmd_view(args: argparse.Namespace) -> int:
    """Handler of ``wamopt view``."""
    from wamopt.outputs import check_output_file
    from wamopt.viz import SceneOptions, view, write_static_html

    if args.loop < 1:
        raise InputError("--loop", "a positive number of repetitions", args.loop)
    options = SceneOptions(
        motion=args.motion,
        repetitions=args.loop,
        autoplay=args.play,
        still_time=args.at,
        urdf_colors=args.urdf_colors,
    )
    if args.zmq_url is not None and args.host != "127.0.0.1":
        raise InputError("--host", "no --host with --zmq-url (that server chose its address)")
    if not (args.html or args.screenshot):  # static pages use a private loopback server
        check_host(args.host)
    # both outputs are checked before a scenario source is solved
    html = check_output_file(args.html, argument="--html") if args.html else None
    png = check_output_file(args.screenshot, argument="--screenshot") if args.screenshot else None
    data = _load(args.source)
    if html or png:
        if html:
            print(f"static page written to {write_static_html(data, html, options)}")
        if png:
            _screenshot(data, png, options, html)
        return 0
    session = view(
        data, zmq_url=args.zmq_url, open_browser=not args.no_open, options=options, host=args.host
    )
    if not session.owns_server:
        print(f"meshcat viewer: {session.url}", flush=True)
        session.close()  # the external server keeps the scene
        return 0
    serve(session, args.serve_for, announce=f"meshcat viewer: {session.url}")
    return 0


def check_host(host: str) -> None:
    """Check ``--host`` (an :class:`InputError` naming it if the name does not resolve) and
    warn on stderr, in one line, if the viewer would be reachable from other machines."""
    from wamopt.viz.viewer import is_loopback

    try:
        shared = not is_loopback(host)
    except InputError as exc:
        raise exc.with_argument("--host") from None
    if shared:
        print(
            f"wamopt: warning: the viewer listens on {host}, not only on this machine: "
            "anyone who can reach it sees the scene",
            file=sys.stderr,
            flush=True,
        )


def show_result(
    result_dir: str | Path,
    *,
    open_browser: bool = True,
    zmq_url: str | None = None,
    host: str = "127.0.0.1",
) -> None:
    """Show a result directory live (prints the URL) and serve until Ctrl-C; for
    ``wamopt run ... --view``. The viewer's own server listens on ``host``, which the caller
    has passed through :func:`check_host` before its work."""
    from wamopt.viz import view

    session = view(result_dir, zmq_url=zmq_url, open_browser=open_browser, host=host)
    if session.owns_server:
        serve(session, announce=f"meshcat viewer: {session.url}")
    else:
        print(f"meshcat viewer: {session.url}", flush=True)
        session.close()


def serve(
    session: ViewerSession, seconds: float | None = None, *, announce: str | None = None
) -> None:
    """Keep ``session``'s meshcat server running for ``seconds`` (``None``: until Ctrl-C or
    SIGTERM), then stop it. ``announce`` is printed once the signal handler is in place."""

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    # The meshcat server runs in its own session: stop it on SIGTERM too, not only Ctrl-C.
    previous = signal.signal(signal.SIGTERM, stop)
    try:
        if announce:
            print(announce, flush=True)
        if seconds is None:
            print("serving; press Ctrl-C to stop", file=sys.stderr, flush=True)
        deadline = None if seconds is None else time.monotonic() + seconds
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2 if deadline is None else min(0.2, max(0.0, deadline - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        session.close()
