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
from wamopt.viz import SceneOptions, browser, view, write_static_html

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
    90–160°), ``initial`` (blue, hue 210–250°, the translucent initial-motion robot)."""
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


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory) -> Path:
    return write_example_result(tmp_path_factory.mktemp("viz") / "wam4_example")


def test_live_viewer_shows_robot_and_obstacle(result_dir, tmp_path):
    session = view(result_dir)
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


def test_static_page_offline_shows_robot_and_obstacle(result_dir, tmp_path):
    page = write_static_html(result_dir, tmp_path / "scene.html")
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


def test_animation_moves_the_robot(result_dir, tmp_path):
    """Screenshots at two instants of the (autoplaying) animation differ in robot pixels."""
    page = write_static_html(result_dir, tmp_path / "anim.html")
    masks = []
    for budget in (300, 2500):
        out = tmp_path / f"anim_{budget}.png"
        screenshot(page.as_uri(), out, budget_ms=budget)
        rgb = np.asarray(Image.open(out).convert("HSV"), dtype=np.float64)
        hue = rgb[..., 0] * 360 / 255
        masks.append((rgb[..., 1] > 128) & (hue >= 15) & (hue <= 40))
    assert masks[0].sum() >= MIN_ROBOT and masks[1].sum() >= MIN_ROBOT
    changed = np.sum(masks[0] ^ masks[1])
    print(f"animation: {changed} robot pixels changed")
    assert changed > 200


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
    page = write_static_html(res, tmp_path / "panda.html")
    counts, seconds = render_until(page.as_uri(), tmp_path / "panda.png", visible)
    print(f"panda: {counts} in {seconds:.1f} s")
    assert counts["robot"] >= MIN_ROBOT, counts
    assert counts["obstacle"] >= MIN_OBSTACLE, counts
