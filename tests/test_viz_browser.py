"""The viewer in a real browser: headless Chromium (software WebGL) renders the live meshcat
URL and the static page; the screenshots must show the robot (orange) and the obstacle
(translucent green) as pixels of their colours, not just a page that loaded.

Skipped only when Chromium is absent and ``CI`` is unset; in CI a missing browser fails.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from _example_result import write_example_result
from PIL import Image  # Pillow comes with matplotlib

from wamopt.cli import main as view_main
from wamopt.viz import SceneOptions, browser, load_result, view, write_static_html

CHROMIUM = browser.chromium_path()
if CHROMIUM is None:
    if os.environ.get("CI"):
        pytest.fail("CI: /usr/bin/chromium is missing (.ci/run installs it)", pytrace=False)
    pytest.skip("chromium is not installed (apt-get install chromium)", allow_module_level=True)

#: Minimum pixel counts (800×600 screenshot) that count as "visible"; measured counts for the
#: example scene are ~30 000 robot and ~8 300 obstacle pixels.
MIN_ROBOT = 2000
MIN_OBSTACLE = 600


def screenshot(url: str, out: Path, *, budget_ms: int = 5000, extra: tuple[str, ...] = ()) -> float:
    """Render ``url`` into ``out`` (800×600 PNG); seconds taken, 0 if no file was written."""
    try:
        return browser.screenshot(url, out, budget_ms=budget_ms, extra_args=extra)
    except browser.BrowserError as exc:
        print(f"chromium: {exc}")
        return 0.0


def color_counts(png: Path) -> dict[str, int]:
    """Pixels by colour class: ``robot`` (orange, hue 15–40°), ``obstacle`` (green, hue
    90–160°), ``initial`` (blue, hue 210–250°, the translucent initial-motion robot),
    ``waypoint`` (red, hue within 10° of 0°)."""
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=np.float64) / 255.0
    hsv = np.asarray(Image.open(png).convert("RGB").convert("HSV"), dtype=np.float64)
    hue = hsv[..., 0] * 360.0 / 255.0
    sat = hsv[..., 1] / 255.0
    val = rgb.max(axis=-1)
    colored = (sat > 0.25) & (val > 0.3)
    return {
        "robot": int(np.sum(colored & (sat > 0.5) & (hue >= 15) & (hue <= 40))),
        "obstacle": int(np.sum(colored & (hue >= 90) & (hue <= 160))),
        "initial": int(np.sum(colored & (hue >= 210) & (hue <= 250))),
        "waypoint": int(np.sum(colored & (sat > 0.6) & ((hue <= 10) | (hue >= 350)))),
        "total": int(rgb.shape[0] * rgb.shape[1]),
    }


def render_until(url: str, out: Path, ok, *, attempts: int = 3, **kw) -> tuple[dict, float]:
    """Screenshot ``url`` until ``ok(counts)`` holds (slow software rendering may need a
    retry with a longer virtual-time budget); returns the last counts and render time."""
    counts, seconds = {}, 0.0
    budget = kw.pop("budget_ms", 5000)
    for i in range(attempts):
        out.unlink(missing_ok=True)
        seconds = screenshot(url, out, budget_ms=budget * (i + 1), **kw)
        if out.is_file():
            counts = color_counts(out)
            if ok(counts):
                break
    return counts, seconds


def visible(counts: dict) -> bool:
    return counts.get("robot", 0) >= MIN_ROBOT and counts.get("obstacle", 0) >= MIN_OBSTACLE


#: The optimised robot alone: the page opens at t = 0, where both motions stand in the same
#: pose and the translucent blue robot over the orange one leaves no orange pixels.
ORANGE_ONLY = SceneOptions(motion="optimized")


def robot_mask(png: Path) -> np.ndarray:
    """Pixels of the optimised (orange) robot, ``bool array, shape (600, 800)``."""
    hsv = np.asarray(Image.open(png).convert("HSV"), dtype=np.float64)
    hue = hsv[..., 0] * 360 / 255
    return (hsv[..., 1] > 128) & (hue >= 15) & (hue <= 40)


#: Seek the player to ``t`` [s] (scrubbing moves a clip only once it has been started).
SEEK = "a.play(); a.pause(); a.seek({t});"


#: The corner mark a player call leaves once it has run (magenta: no robot's hue).
CALLED_MARK = (
    "const m = document.createElement('div'); m.style.cssText = 'position:fixed;left:0;"
    "top:0;width:4px;height:4px;background:#ff00ff;z-index:99'; document.body.appendChild(m);"
)


def with_player_call(page: Path, out: Path, js: str) -> Path:
    """A copy of the static ``page`` that runs ``js`` on meshcat's animation player
    (``a = viewer.animator``, whose ``play`` the Animations → play control calls) once
    the page has loaded the clip, then draws :data:`CALLED_MARK` in its top-left corner."""
    script = (
        "<script>(function call() { const a = viewer.animator;"
        " if (!a.actions.length) { setTimeout(call, 20); return; } "
        + js
        + " "
        + CALLED_MARK
        + " })();</script>"
    )
    out.write_text(page.read_text().replace("</body>", script + "</body>", 1))
    return out


def player_called(png: Path) -> bool:
    """Whether the screenshot shows :data:`CALLED_MARK`: the page's player call has run."""
    return tuple(np.asarray(Image.open(png).convert("RGB"))[1, 1]) == (255, 0, 255)


def screenshot_sought(url: str, out: Path, *, budget_ms: int, attempts: int = 3) -> None:
    """Screenshot a page of :func:`with_player_call` that seeks (and pauses) its clip, with a
    longer virtual-time budget while the call has not run yet (on a slow machine the clip
    may load after the budget is spent; once sought the page stands still)."""
    for i in range(attempts):
        screenshot(url, out, budget_ms=budget_ms * (i + 1))
        if player_called(out):
            return
    raise AssertionError(f"the player call of {url} did not run in {attempts} renders")


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory) -> Path:
    return write_example_result(tmp_path_factory.mktemp("viz") / "wam4_example")


def test_live_viewer_shows_robot_and_obstacle_at_the_start(result_dir, tmp_path):
    """The live page shows the robot at t = 0: its pixels are the static page's with the
    clip sought to 0 s."""
    session = view(result_dir, options=ORANGE_ONLY)
    proc = session.visualizer.window.server_proc
    try:
        assert session.url.startswith("http://127.0.0.1:")
        assert session.owns_server and proc.poll() is None
        counts, seconds = render_until(session.url, tmp_path / "live.png", visible)
    finally:
        session.close()
    print(f"live: {counts} in {seconds:.1f} s")
    assert counts, "chromium wrote no screenshot"
    assert counts["robot"] >= MIN_ROBOT, counts
    assert counts["obstacle"] >= MIN_OBSTACLE, counts
    # The server this session started is gone.
    assert proc.poll() is not None
    page = write_static_html(result_dir, tmp_path / "static.html", ORANGE_ONLY)
    start = with_player_call(page, tmp_path / "s0.html", SEEK.format(t=0.0))
    screenshot_sought(start.as_uri(), tmp_path / "s0.png", budget_ms=3000)
    changed = int(np.sum(robot_mask(tmp_path / "live.png") ^ robot_mask(tmp_path / "s0.png")))
    print(f"live vs the clip at t = 0: {changed} robot pixels differ")
    assert changed <= 20


def test_static_page_offline_shows_robot_and_obstacle(result_dir, tmp_path):
    page = write_static_html(result_dir, tmp_path / "scene.html", ORANGE_ONLY)
    html = page.read_text()
    assert "<script src" not in html and "<link" not in html  # nothing fetched
    # No server is running now; block the network too, to prove the page is self-contained.
    offline = ("--proxy-server=http://127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND")
    counts, seconds = render_until(page.as_uri(), tmp_path / "static.png", visible, extra=offline)
    print(f"static: {counts} in {seconds:.1f} s")
    assert counts["robot"] >= MIN_ROBOT, counts
    assert counts["obstacle"] >= MIN_OBSTACLE, counts


def test_static_page_initial_motion_switch(result_dir, tmp_path):
    """``motion="initial"`` shows the translucent blue robot instead of the orange one."""
    page = write_static_html(result_dir, tmp_path / "initial.html", SceneOptions(motion="initial"))
    counts, _ = render_until(
        page.as_uri(),
        tmp_path / "initial.png",
        lambda c: c.get("initial", 0) >= MIN_ROBOT and c.get("obstacle", 0) >= MIN_OBSTACLE,
    )
    print(f"initial: {counts}")
    assert counts["initial"] >= MIN_ROBOT, counts
    # The optimised robot is hidden (what is left: meshcat's orange x axis, blended edges).
    assert counts["robot"] < counts["initial"] / 20, counts
    assert counts["obstacle"] >= MIN_OBSTACLE, counts


def test_page_opens_at_the_start_and_the_animation_plays(result_dir, tmp_path):
    """The page stands still at the t = 0 pose: its robot pixels are those of the clip
    sought to 0 s, not to the end, and do not change over 2 s of page time. Pressing play
    (the player's ``play()``) moves the robot. (Only the orange robot is shown: at t = 0
    both motions stand in the same pose, the translucent one over the orange one.)"""
    page = write_static_html(result_dir, tmp_path / "anim.html", ORANGE_ONLY)
    duration = float(load_result(result_dir).times[-1])
    pages = {
        "default": page,
        "seek_start": with_player_call(page, tmp_path / "s0.html", SEEK.format(t=0.0)),
        "seek_end": with_player_call(page, tmp_path / "s1.html", SEEK.format(t=duration)),
        "play": with_player_call(page, tmp_path / "play.html", "a.play();"),
    }
    masks = {}
    # (budgets of 1 s and more: a paused page with a 0.3 s budget never finished in
    # headless Chromium; the example motion lasts 4 s)
    for name, budget in [("default", 1000), ("default", 3000), ("seek_start", 3000),
                         ("seek_end", 3000), ("play", 1000), ("play", 3000)]:  # fmt: skip
        out = tmp_path / f"{name}_{budget}.png"
        if name.startswith("seek"):
            screenshot_sought(pages[name].as_uri(), out, budget_ms=budget)
        else:
            screenshot(pages[name].as_uri(), out, budget_ms=budget)
        masks[name, budget] = robot_mask(out)
        assert masks[name, budget].sum() >= MIN_ROBOT, (name, budget)

    def changed(a, b):
        return int(np.sum(masks[a] ^ masks[b]))

    moved = {
        "paused over 2 s": changed(("default", 1000), ("default", 3000)),
        "default vs t = 0": changed(("default", 3000), ("seek_start", 3000)),
        "default vs end": changed(("default", 3000), ("seek_end", 3000)),
        "playing over 2 s": changed(("play", 1000), ("play", 3000)),
    }
    print(f"changed robot pixels: {moved}")
    assert moved["paused over 2 s"] == 0
    assert moved["default vs t = 0"] <= 20
    assert moved["default vs end"] > 200
    assert moved["playing over 2 s"] > 200


def test_waypoints_show_at_the_start(result_dir, tmp_path):
    """At t = 0 the tool stands on the start waypoint; the markers are drawn over the robot,
    so the default page shows as much waypoint red as a pose mid-motion (measured with
    depth-tested markers: a quarter of it)."""
    counts = {}
    for name, options in (("start", SceneOptions()), ("mid", SceneOptions(still_time=2.0))):
        page = write_static_html(result_dir, tmp_path / f"{name}.html", options)
        counts[name], _ = render_until(
            page.as_uri(), tmp_path / f"{name}.png", lambda c: c.get("waypoint", 0) >= 200
        )
    print(f"waypoint pixels: start {counts['start']}, mid-motion {counts['mid']}")
    assert counts["mid"]["waypoint"] >= 200, counts
    assert counts["start"]["waypoint"] >= 0.8 * counts["mid"]["waypoint"], counts


def test_cli_screenshot_of_a_still_pose(result_dir, tmp_path, capsys):
    """`wamopt view RESULT --at 2 --motion both --screenshot PNG` (the README picture)."""
    png = tmp_path / "shot.png"
    args = ["view", str(result_dir), "--motion", "both", "--at", "2.0", "--screenshot", str(png)]
    assert view_main(args) == 0
    assert "screenshot written" in capsys.readouterr().out
    counts = color_counts(png)
    print(f"cli still: {counts}")
    assert counts["robot"] >= MIN_ROBOT and counts["initial"] >= MIN_ROBOT // 4, counts
    assert counts["obstacle"] >= MIN_OBSTACLE, counts


def test_static_page_of_another_robot_panda(tmp_path):
    """Any robot: a Panda result (mesh geometry) renders with the robot and obstacle."""
    res = write_example_result(tmp_path / "panda", robot="panda", n=40)
    page = write_static_html(res, tmp_path / "panda.html", ORANGE_ONLY)
    counts, seconds = render_until(page.as_uri(), tmp_path / "panda.png", visible)
    print(f"panda: {counts} in {seconds:.1f} s")
    assert counts["robot"] >= MIN_ROBOT, counts
    assert counts["obstacle"] >= MIN_OBSTACLE, counts
