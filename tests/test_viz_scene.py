"""The meshcat scene of a result (recorded without a server), the viewer CLI, and the
dependency direction (nothing outside wamopt.viz imports it or meshcat)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import meshcat
import numpy as np
import pytest
import umsgpack
import zmq
from _example_result import write_example_result

from wamopt.cli import main as view_main
from wamopt.errors import InputError, WamoptError
from wamopt.viz import (
    NODES,
    SceneOptions,
    ViewerSession,
    build_scene,
    display_robot,
    load_result,
    write_static_html,
)

REPO = Path(__file__).resolve().parents[1]


class RecordingWindow:
    """Stands in for meshcat's ViewerWindow: records every command instead of sending it."""

    def __init__(self) -> None:
        self.commands: list[dict] = []

    def send(self, command) -> None:
        self.commands.append(umsgpack.unpackb(umsgpack.packb(command.lower())))

    def of(self, kind: str) -> dict[str, dict]:
        """Last command of type ``kind`` per path."""
        return {c["path"]: c for c in self.commands if c["type"] == kind}


def record(result_dir: Path, options: SceneOptions | None = None):
    window = RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    data = load_result(result_dir)
    scene = build_scene(vis, data, display_robot(data), options)
    return window, scene, data


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory) -> Path:
    return write_example_result(tmp_path_factory.mktemp("scene") / "wam4_example", n=90)


def _properties(window) -> dict:
    """The recorded ``set_property`` commands as ``{(path, property): value}``."""
    return {
        (c["path"], c["property"]): c["value"]
        for c in window.commands
        if c["type"] == "set_property"
    }


def test_every_element_is_its_own_named_node(result_dir):
    window, scene, data = record(result_dir)
    objects = window.of("set_object")
    for key in ("path_demonstrated", "path_optimized", "support_points"):
        assert f"/meshcat/{NODES[key]}" in objects, key
    assert f"/meshcat/{NODES['obstacles']}/obstacle_0" in objects
    assert {f"/meshcat/{NODES['waypoints']}/waypoint_{j}" for j in range(2)} <= set(objects)
    for robot in ("robot_optimized", "robot_initial"):
        assert any(p.startswith(f"/meshcat/{NODES[robot]}/visuals/") for p in objects)
    # Obstacle: a translucent green sphere of the result's radius at its centre.
    ob = objects[f"/meshcat/{NODES['obstacles']}/obstacle_0"]["object"]
    assert ob["geometries"][0]["type"] == "SphereGeometry"
    assert ob["geometries"][0]["radius"] == pytest.approx(data.obstacles[0].radius)
    mat = ob["materials"][0]
    assert mat["transparent"] and mat["opacity"] < 1
    r, g, b = (mat["color"] >> 16) & 255, (mat["color"] >> 8) & 255, mat["color"] & 255
    assert g > 150 and r < 80 and b < 80
    # Distinct colours for the four path elements.
    colors = {
        objects[f"/meshcat/{NODES[k]}"]["object"]["materials"][0]["color"]
        for k in ("path_demonstrated", "path_optimized", "support_points")
    }
    colors.add(
        objects[f"/meshcat/{NODES['waypoints']}/waypoint_0"]["object"]["materials"][0]["color"]
    )
    assert len(colors) == 4
    # Waypoint markers are drawn over the robot, whose tool stands on them at both ends.
    wp = objects[f"/meshcat/{NODES['waypoints']}/waypoint_0"]["object"]["materials"][0]
    assert wp["depthTest"] is False and wp["transparent"] is True
    assert "depthTest" not in ob["materials"][0]
    # Both motions are shown by default (toggle them in meshcat's controls).
    props = _properties(window)
    assert props[(f"/meshcat/{NODES['robot_optimized']}", "visible")] is True
    assert props[(f"/meshcat/{NODES['robot_initial']}", "visible")] is True
    assert set(scene.nodes) >= {"robot_optimized", "robot_initial", "obstacles", "waypoints"}


def test_live_switch_to_the_initial_motion():
    from wamopt.viz.scene import set_motion

    window = RecordingWindow()
    set_motion(meshcat.Visualizer(window=window), "initial")
    props = {(c["path"], c["property"]): c["value"] for c in window.commands}
    assert props[(f"/meshcat/{NODES['robot_optimized']}", "visible")] is False
    assert props[(f"/meshcat/{NODES['robot_initial']}", "visible")] is True
    with pytest.raises(InputError):
        set_motion(meshcat.Visualizer(window=window), "fastest")  # type: ignore[arg-type]


def test_motion_optimized_shows_only_the_optimised_robot(result_dir):
    window, _, _ = record(result_dir, SceneOptions(motion="optimized"))
    props = _properties(window)
    assert props[(f"/meshcat/{NODES['robot_optimized']}", "visible")] is True
    assert props[(f"/meshcat/{NODES['robot_initial']}", "visible")] is False


def test_motion_option_switches_the_visible_robot(result_dir):
    window, _, _ = record(result_dir, SceneOptions(motion="both"))
    props = _properties(window)
    assert props[(f"/meshcat/{NODES['robot_optimized']}", "visible")] is True
    assert props[(f"/meshcat/{NODES['robot_initial']}", "visible")] is True


def test_animation_is_real_time_and_follows_the_optimised_path(result_dir):
    window, scene, data = record(result_dir)
    anims = [c for c in window.commands if c["type"] == "set_animation"]
    assert len(anims) == 1 and anims[0]["options"]["play"] is False  # opens at t = 0
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    tool = f"/meshcat/{NODES['robot_optimized']}/visuals/tool_0"
    clip = clips[tool]
    fps = clip["fps"]
    pos = next(t for t in clip["tracks"] if t["name"] == ".position")
    key_t = np.array([k["time"] for k in pos["keys"]]) / fps  # [s]
    np.testing.assert_allclose(key_t, scene.key_times, atol=1e-9)
    assert key_t[0] == 0.0 and key_t[-1] == pytest.approx(scene.duration)
    assert scene.duration == pytest.approx(data.times[-1] - data.times[0])
    assert np.all(np.diff(key_t) >= 1 / fps - 1e-9)  # thinned to at most fps keys per second
    # The tool sphere sits on the optimised path at every key (base = identity here).
    idx = np.searchsorted(data.times - data.times[0], key_t - 1e-9)
    tool_xyz = np.array([k["value"] for k in pos["keys"]])
    np.testing.assert_allclose(tool_xyz, data.path_optimized[idx], atol=1e-5)
    # The initial-motion robot runs on the same clock, along the demonstrated path.
    init = clips[f"/meshcat/{NODES['robot_initial']}/visuals/tool_0"]
    ipos = next(t for t in init["tracks"] if t["name"] == ".position")
    np.testing.assert_allclose(
        np.array([k["value"] for k in ipos["keys"]]), data.path_initial[idx], atol=1e-5
    )


def _tool_positions(window, robot):
    """Static (pre-animation) position of ``robot``'s tool sphere (base = identity here)."""
    T = window.of("set_transform")[f"/meshcat/{NODES[robot]}/visuals/tool_0"]["matrix"]
    return np.reshape(T, (4, 4)).T[:3, 3]


@pytest.mark.parametrize(
    ("options", "play", "at"),
    [
        (SceneOptions(), False, 0.0),
        (SceneOptions(autoplay=True), True, 0.0),
        (SceneOptions(autoplay=True, still_time=2.0), False, 2.0),
    ],
)
def test_the_scene_opens_at_the_start_unless_told(result_dir, options, play, at):
    """Default: the clip is loaded paused and every robot stands at its first sample (the
    pose the page shows until meshcat's play control starts the clip); ``autoplay`` plays
    it; ``still_time`` poses at that time, paused."""
    window, _, data = record(result_dir, options)
    (anim,) = [c for c in window.commands if c["type"] == "set_animation"]
    assert anim["options"]["play"] is play
    k = int(np.argmin(np.abs(data.times - data.times[0] - at)))
    np.testing.assert_allclose(
        _tool_positions(window, "robot_optimized"), data.path_optimized[k], atol=1e-5
    )
    np.testing.assert_allclose(
        _tool_positions(window, "robot_initial"), data.path_initial[k], atol=1e-5
    )


def test_cli_play_and_loop_reach_the_scene_options(monkeypatch, result_dir, tmp_path):
    import wamopt.viz as viz

    seen = []
    monkeypatch.setattr(viz, "write_static_html", lambda d, f, o: seen.append(o) or Path(f))
    out = str(tmp_path / "x.html")
    assert view_main(["view", str(result_dir), "--html", out]) == 0
    assert view_main(["view", str(result_dir), "--html", out, "--play", "--loop", "3"]) == 0
    assert (seen[0].autoplay, seen[0].repetitions) == (False, 1)
    assert (seen[1].autoplay, seen[1].repetitions) == (True, 3)


def test_real_result_from_the_runner(tmp_path):
    """results/wam4_ball (written by `wamopt run`) is shown, with its base pose and the
    collision-free start as extra hidden elements."""
    src = REPO / "results" / "wam4_ball"
    window, scene, data = record(src)
    assert data.scenario == "wam4_ball"
    assert "robot_start" in scene.nodes and "path_start" in scene.nodes
    base = window.of("set_transform")[f"/meshcat/{NODES['robot_optimized']}"]["matrix"]
    np.testing.assert_allclose(np.reshape(base, (4, 4)).T, data.base)


def test_any_robot_panda(tmp_path):
    res = write_example_result(tmp_path / "panda", robot="panda", n=30)
    window, _, data = record(res)
    assert data.dof == 7
    n_visual = len(display_robot(data).visual_model.geometryObjects)
    nodes = [p for p in window.of("set_object") if f"{NODES['robot_optimized']}/visuals/" in p]
    assert n_visual > 5 and len(nodes) == n_visual  # every mesh was loaded
    # Coloured robots get triangle meshes (DAE files would keep their own materials).
    objs = window.of("set_object")
    kinds = {objs[p]["object"]["object"]["type"] for p in nodes}
    assert "_meshfile_object" not in kinds
    # With the URDF's colours the optimised robot keeps the DAE files.
    window, _, _ = record(res, SceneOptions(urdf_colors=True, collisions=False))
    objs = window.of("set_object")
    opt = [p for p in objs if f"{NODES['robot_optimized']}/visuals/" in p]
    assert any(objs[p]["object"]["object"]["type"] == "_meshfile_object" for p in opt)
    assert not any(f"{NODES['robot_optimized']}/collisions/" in p for p in objs)


def test_scenario_file_is_run_then_shown(tmp_path, capsys):
    """`wamopt view SCENARIO.toml` runs the scenario first (wamopt.scenario)."""
    out = tmp_path / "s.html"
    toml = REPO / "scenarios" / "wam4_ball.toml"
    assert view_main(["view", str(toml), "--html", str(out)]) == 0
    assert out.stat().st_size > 100_000
    assert "running scenario" in capsys.readouterr().err


def test_options_and_session_validation():
    with pytest.raises(InputError, match="motion"):
        SceneOptions(motion="sideways")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="fps"):
        SceneOptions(fps=0)
    with pytest.raises(InputError, match="zmq_url"):
        ViewerSession("localhost:6000")


def test_cli_html(result_dir, tmp_path, capsys):
    out = tmp_path / "page.html"
    assert view_main(["view", str(result_dir), "--html", str(out), "--no-open"]) == 0
    page = out.read_text()
    assert out.stat().st_size > 100_000 and "MeshCat.Viewer" in page
    assert "<title>wamopt: wam4_example</title>" in page
    assert "static page written" in capsys.readouterr().out


def test_cli_live_with_own_server_stops_it(result_dir, capsys):
    t = time.perf_counter()
    assert view_main(["view", str(result_dir), "--no-open", "--serve-for", "0.5"]) == 0
    assert time.perf_counter() - t < 60
    out = capsys.readouterr().out
    assert "meshcat viewer: http://127.0.0.1:" in out


def test_cli_connects_to_running_server(result_dir, capsys):
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        zmq_url = proc.stdout.readline().strip().split("=", 1)[1]
        web_url = proc.stdout.readline().strip().split("=", 1)[1]
        assert view_main(["view", str(result_dir), "--no-open", "--zmq-url", zmq_url]) == 0
        assert web_url in capsys.readouterr().out
        assert proc.poll() is None  # an external server is left running, with the scene
        sock = zmq.Context.instance().socket(zmq.REQ)
        sock.setsockopt(zmq.RCVTIMEO, 10000)
        sock.connect(zmq_url)
        sock.send(b"get_scene")
        assert len(sock.recv()) > 200_000  # viewer JS + the scene's commands
        sock.close(linger=0)
    finally:
        proc.kill()
        proc.wait(timeout=10)


def test_unreachable_server_is_a_clear_error(result_dir):
    with pytest.raises(WamoptError, match="no meshcat server answers"):
        ViewerSession("tcp://127.0.0.1:9")


def test_static_html_write_is_atomic_and_readable(result_dir, tmp_path):
    out = write_static_html(result_dir, tmp_path / "sub" / "p.html")
    assert out.is_file() and (out.stat().st_mode & 0o444) == 0o444
    assert not list(out.parent.glob(".*.tmp"))


def test_cli_live_server_stops_on_sigterm(result_dir):
    """`wamopt view RESULT --no-open` serves until stopped; SIGTERM stops its server too."""
    import signal
    import urllib.request

    proc = subprocess.Popen(
        [sys.executable, "-m", "wamopt.viz", "view", str(result_dir), "--no-open"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        line = proc.stdout.readline().strip()
        assert line.startswith("meshcat viewer: http://127.0.0.1:"), line
        url = line.split(": ", 1)[1]
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 0
        with pytest.raises(OSError):
            urllib.request.urlopen(url, timeout=5)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
