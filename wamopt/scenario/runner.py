"""Run a scenario end to end (the paper's §4.2 experiment) and write its results.

Stages (timed in ``result["timing"]``): ``setup`` (robot, demonstrated path, lower level),
``checks`` (waypoints reachable and outside the obstacles), ``initialisation`` (the
collision-free start) and ``optimisation`` (the upper level), both by the method
``optimizer.method`` (:data:`wamopt.optimize.METHODS`), ``final_check`` (python-fcl
distances of the final motion, joint limits, waypoints) and ``writing``.

Frames: the scenario is given in the world frame; the robot stands at ``robot.base_*``.
Everything is solved in the robot's base frame and reported in the world frame.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from wamopt.errors import InfeasibleError, InputError
from wamopt.io import write_csv_to, write_json_to
from wamopt.jit import CompileMonitor, KernelSpec
from wamopt.outputs import RUN, open_result_dir
from wamopt.plotting import FigureProcess, equal_aspect_3d
from wamopt.robot.obstacles import obstacle_points, plot_obstacle
from wamopt.scenario.config import ScenarioConfig
from wamopt.scenario.path import demonstrated_path
from wamopt.so3 import rpy_matrix

if TYPE_CHECKING:  # types only: the runner loads the optimiser and the robot layer lazily
    from wamopt.optimize import Problem
    from wamopt.robot import IKOptions, RobotModel

__all__ = [
    "ScenarioRun",
    "Setup",
    "format_summary",
    "prepare",
    "prepare_figure",
    "run_scenario",
    "write_results",
]

#: Layout version of ``result.json`` (readers check it).
RESULT_FORMAT = "wamopt-result/1"


#: The scenario keys behind the arguments of :class:`~wamopt.robot.RobotModel`, so that its
#: errors name what the user wrote.
_ROBOT_KEYS = {"urdf_path": "robot.urdf", "ee_frame": "robot.ee_frame"}


def load_robot(cfg: ScenarioConfig) -> RobotModel:
    """The scenario's :class:`~wamopt.robot.RobotModel`; errors name the ``robot.*`` key."""
    from wamopt.robot import EXAMPLE_ROBOTS, RobotModel

    spec = cfg.robot.urdf
    frame = cfg.robot.ee_frame or None
    try:
        if spec == "wam4":
            robot = RobotModel.wam4()
            if frame and frame != robot.ee_frame:
                robot = RobotModel(robot.urdf_path, frame, q_home=robot.q_home, name="wam4")
            return robot
        if spec.startswith("example-robot-data:"):
            name = spec.split(":", 1)[1]
            if name not in EXAMPLE_ROBOTS:
                raise InputError(
                    "robot.urdf",
                    "example-robot-data:NAME with NAME one of "
                    + ", ".join(repr(k) for k in sorted(EXAMPLE_ROBOTS)),
                    spec,
                )
            return RobotModel.from_example_robot_data(name, ee_frame=frame)
        path = cfg.resolve(spec)
        if frame is None:
            if not path.is_file():  # the missing file is the first thing to fix
                raise InputError("robot.urdf", "an existing URDF file", str(path))
            raise InputError("robot.ee_frame", "an end-effector frame name for a URDF file", "")
        return RobotModel(path, frame)
    except InputError as exc:
        key = _ROBOT_KEYS.get(exc.argument)
        raise (exc if key is None else exc.with_argument(key)) from None


@dataclass
class ScenarioRun:
    """Everything a run produced: ``result`` (the JSON document) and the arrays behind it."""

    result: dict
    q_initial: np.ndarray
    q_start: np.ndarray
    q_optimized: np.ndarray
    path_start: np.ndarray
    history: list


@dataclass
class Setup:
    """A scenario turned into solver objects (robot base frame) plus the world-frame data."""

    robot: RobotModel
    problem: Problem
    times: np.ndarray
    P_world: np.ndarray
    waypoints: list  # (label, sample, world position)
    obstacles_world: list  # robot-layer obstacles in the world frame
    obstacles: list  # the same in the robot's base frame
    ik: IKOptions
    to_base: Callable[[np.ndarray], np.ndarray]
    to_world: Callable[[np.ndarray], np.ndarray]


def prepare(cfg: ScenarioConfig) -> Setup:
    """Load the robot and the demonstrated path and build the :class:`~wamopt.optimize.Problem`."""
    from wamopt.optimize import Problem

    robot = load_robot(cfg)
    times, P_world = demonstrated_path(cfg)
    n = times.size
    R_base = rpy_matrix(cfg.robot.base_rpy)
    p_base = np.array(cfg.robot.base_position)

    def to_base(X: np.ndarray) -> np.ndarray:
        return (np.asarray(X) - p_base) @ R_base

    def to_world(X: np.ndarray) -> np.ndarray:
        return np.asarray(X) @ R_base.T + p_base

    # fixed waypoints: (label, sample, world position)
    wps: list[tuple[str, int, np.ndarray]] = []
    if cfg.waypoints.start:
        wps.append(("start", 0, P_world[0]))
    for i, v in enumerate(cfg.waypoints.via):
        if not 0.0 < v.time < times[-1]:
            raise InputError(
                f"waypoints.via[{i}].time", f"a time in (0, {times[-1]:g}) [s]", v.time
            )
        k = int(np.argmin(np.abs(times - v.time)))
        pos = P_world[k] if v.position is None else np.array(v.position)
        wps.append((f"via[{i}]", k, pos))
    if cfg.waypoints.end:
        wps.append(("end", n - 1, P_world[-1]))
    idx = [k for _, k, _ in wps]
    if len(set(idx)) != len(idx):
        raise InputError("waypoints", "waypoints at distinct samples", idx)
    obstacles_world = _world_obstacles(cfg)
    obstacles = [ob.transformed(R_base, p_base) for ob in obstacles_world]
    q0 = cfg.robot.q0 if cfg.robot.q0 else None
    ik = cfg.ik.to_options()
    o = cfg.optimizer
    problem = Problem(
        robot,
        times,
        to_base(P_world),
        idx,
        to_base(np.array([p for _, _, p in wps]).reshape(-1, 3)),
        obstacles,
        margin=cfg.safety_margin,
        deformation=cfg.deformation.to_options(),  # its support points: chosen by Problem
        ik_options=ik,
        q0=q0,
        penalty_weight=o.penalty_weight,
        clearance=o.clearance,
        arm_clearance=o.arm_clearance,
    )
    return Setup(robot, problem, times, P_world, wps, obstacles_world, obstacles, ik, to_base,
                 to_world)  # fmt: skip


#: Kernels a first run compiles in a second process (:class:`wamopt.jit.CompileMonitor`),
#: with the argument types a run passes: the c2 join's Jacobian of the deformation, needed
#: late, takes about as long to compile (with the kernels it calls) as everything before it.
FIRST_RUN_BACKGROUND: tuple[KernelSpec, ...] = (
    (
        "wamopt.deformation.jacobian",
        "_c2_kernel",
        "F2 I1 F2 F1 F2 F2 F1 F2 F1 b b F1 F1 F1 F1 B1 F2",
    ),
)
#: Kernels the run compiles while it waits for that process: the ones it needs after it.
FIRST_RUN_WHILE_WAITING: tuple[KernelSpec, ...] = (
    ("wamopt.robot.sensitivity", "_jvp_kernel", "F3 F3 F3 F3"),
    (
        "wamopt.robot.collision.closed_form",
        "distance_gradient_kernel",
        "F2 F3 F2 F2 I1 I1 F2 F1 I1 F3 F2 I1 F2 F2 F1 I2 F1 F2 B1",
    ),
    ("wamopt.deformation.rings", "ring_energy", "F2 F2 F1 b"),
    (
        "wamopt.robot.collision.closed_form",
        "candidate_pairs_kernel",
        "F4 F3 F2A F2A F1 I1 i F2 F1 F1 I1 F2 F3 f B3 F3",
    ),
    (
        "wamopt.robot.collision.closed_form",
        "geometry_poses_kernel",
        "F2 F3 F2 F2 I1 I1 F2 F1 I1 F3 F2 F4 F3",
    ),
    ("wamopt.robot.collision.closed_form", "quaternion_kernel", "F3 F2"),
)


def run_scenario(
    cfg: ScenarioConfig,
    progress: Callable[[dict], None] | None = None,
    *,
    compile_stream: TextIO | None = None,
    background_compile: bool = False,
) -> ScenarioRun:
    """Solve the scenario: collision-free start, then the upper level under the E′ limit.
    ``result["timing"]["compile_s"]`` is the part of the time spent compiling numba kernels
    (a first run on a machine only); ``compile_stream`` receives progress lines while they
    compile (:class:`wamopt.jit.CompileMonitor`), and ``background_compile`` lets a first
    run compile part of them in a second process, in parallel (the command line does).

    Raises
    ------
    InputError
        Bad robot/path/waypoint specification (exit status 2 in the CLI).
    InfeasibleError
        Unreachable waypoint, obstacle covering a fixed waypoint, no collision-free path,
        E′ limit below the collision-free start, or a failed final check (exit status 1).
    """
    background = FIRST_RUN_BACKGROUND if background_compile else ()
    with CompileMonitor(
        compile_stream, background=background, while_waiting=FIRST_RUN_WHILE_WAITING
    ) as jit:
        run = _solve(cfg, progress)
    run.result["timing"]["compile_s"] = jit.seconds
    return run


def _solve(cfg: ScenarioConfig, progress: Callable[[dict], None] | None) -> ScenarioRun:
    from wamopt.optimize import METHODS, motion_quality
    from wamopt.robot import CollisionChecker, joint_velocity_cost, track_path

    timing: dict[str, float] = {}
    t_all = t0 = time.perf_counter()
    st = prepare(cfg)
    robot, problem, times, P_world, wps = st.robot, st.problem, st.times, st.P_world, st.waypoints
    obstacles_world, obstacles, ik = st.obstacles_world, st.obstacles, st.ik
    to_base, to_world = st.to_base, st.to_world
    idx = [k for _, k, _ in wps]
    o = cfg.optimizer
    timing["setup_s"] = time.perf_counter() - t0

    # --- feasibility of the fixed waypoints ---------------------------------------------------
    t0 = time.perf_counter()
    for label, k, pos in wps:
        for j, ob in enumerate(obstacles_world):
            dist = float(ob.signed_distance(pos[None])[0])
            if dist <= cfg.safety_margin:
                raise InfeasibleError(
                    "waypoint_in_obstacle",
                    f"obstacle {j} ({_obstacle_label(ob)}) covers the fixed waypoint "
                    f"{label} (sample {k}, {pos.tolist()}): the tool is {dist:.4f} m from its "
                    f"surface, safety margin {cfg.safety_margin} m",
                )
        single = track_path(robot, to_base(pos[None]), [0.0], q0=problem.q0, options=ik)
        if not single.success:
            raise InfeasibleError(
                "unreachable_waypoint",
                f"the fixed waypoint {label} (sample {k}, {pos.tolist()}) is unreachable for "
                f"{robot.name}: IK residual {single.failures[0].residual:.3e} m",
            )
    initial = track_path(robot, problem.P, times, q0=problem.q0, options=ik)  # the demonstration
    timing["checks_s"] = time.perf_counter() - t0

    # --- collision-free start, then the upper level ----------------------------------------
    sol = METHODS.get(o.method)(problem, o, progress)
    start, rounds, descent = sol.start, sol.rounds, sol.result
    timing["initialisation_s"] = sol.initialisation_s
    timing["optimisation_s"] = sol.optimisation_s

    # --- the final verdict: python-fcl, joint limits, waypoints -------------------------------
    t0 = time.perf_counter()
    final = descent.evaluation
    Q = final.tracking.q
    if obstacles:
        fcl_checker = CollisionChecker(
            robot, obstacles, backend="fcl", tool_point=problem.tool_point
        )
        min_distance = float(fcl_checker.distances(Q).min_distance.min())
        min_distance_demonstrated = float(fcl_checker.distances(initial.q).min_distance.min())
        # the tool point itself (covered by the arm's geometry on the shipped robots)
        tool = min(float(ob.signed_distance(final.X).min()) for ob in obstacles)
    else:
        min_distance = min_distance_demonstrated = tool = float("inf")
    collision_free = min_distance > cfg.safety_margin
    if tool <= cfg.safety_margin:
        raise InfeasibleError(
            "final_check",
            f"the final tool path comes {tool:.4f} m close to an obstacle, below the safety "
            f"margin {cfg.safety_margin} m",
        )
    within_limits = bool(np.all((robot.lower <= Q) & (robot.upper >= Q)))
    wp_err = float(np.abs(final.X[idx] - problem.waypoint_positions).max()) if idx else 0.0
    if not collision_free:
        raise InfeasibleError(
            "final_check",
            f"the final motion comes {min_distance:.4f} m close to an obstacle (python-fcl), "
            f"below the safety margin {cfg.safety_margin} m",
        )
    if not within_limits or wp_err > 1e-6:
        raise InfeasibleError(
            "final_check",
            f"final check failed: joint limits kept {within_limits}, waypoint error {wp_err:.2e} m",
        )
    timing["final_check_s"] = time.perf_counter() - t0
    timing["total_s"] = time.perf_counter() - t_all

    X_init_world = to_world(start.X)
    # motion quality in the base frame: every figure is invariant under the base placement
    quality = motion_quality(Q, final.X, problem.P, times)
    result = {
        # Versioned so that readers (wamopt.viz) can reject files of another layout.
        "format": RESULT_FORMAT,
        "scenario": cfg.name,
        "description": cfg.description,
        "robot": robot.name,
        "urdf": _display_path(robot.urdf_path),
        "ee_frame": robot.ee_frame,
        "base_position": list(cfg.robot.base_position),
        "base_rpy": list(cfg.robot.base_rpy),
        "joint_names": list(robot.joint_names),
        "times": times,
        "path_initial": P_world,
        "path_collision_free_start": X_init_world,
        "path_optimized": to_world(final.X),
        "q_initial": initial.q,
        "q_collision_free_start": start.tracking.q,
        "q_optimized": Q,
        "support_indices": problem.S,
        "waypoint_indices": np.array(idx, dtype=np.int64),
        "waypoints": [{"label": lab, "index": k, "position": p} for lab, k, p in wps],
        "obstacles": [ob.parameters() for ob in obstacles_world],
        "safety_margin": cfg.safety_margin,
        "cost_demonstrated": joint_velocity_cost(initial.q, times),  # colliding
        "cost_initial": start.c_tau,
        "cost_final": final.c_tau,
        "penalty_initial": start.penalty,
        "penalty_final": final.penalty,
        "e_prime": final.e_prime,
        "e_prime_initial": start.e_prime,
        "e_prime_limit": o.e_prime_limit,
        "method": o.method,
        "min_distance": min_distance,
        "min_distance_initial": start.min_distance,
        "min_distance_demonstrated": min_distance_demonstrated,
        **quality,
        "quality_demonstration": motion_quality(initial.q, problem.P, problem.P, times),
        "quality_collision_free_start": motion_quality(start.tracking.q, start.X, problem.P, times),
        "collision_free": collision_free,
        "within_joint_limits": within_limits,
        "waypoint_error_max": wp_err,
        "tracking_error_max": float(final.tracking.max_error),
        "iterations": descent.iterations,
        "evaluations": descent.evaluations,
        "initialisation_rounds": rounds,
        "stop_reason": descent.stop_reason,
        "history": descent.history,
        "timing": timing,
    }
    # strict JSON: without obstacles the distances are infinite -> null
    for row in (result, *result["history"]):
        for key in ("min_distance", "min_distance_initial", "min_distance_demonstrated"):
            if key in row and not np.isfinite(row[key]):
                row[key] = None
    return ScenarioRun(result, initial.q, start.tracking.q, Q, X_init_world, descent.history)


def _world_obstacles(cfg: ScenarioConfig) -> list:
    """The scenario's robot-layer obstacles in the world frame."""
    return [o.obstacle for o in cfg.obstacles]


def _obstacle_label(ob: Any) -> str:
    """``"centre [...], radius r m"`` of a ball, ``"box 'name', centre [...]"`` otherwise."""
    c = list(ob.center)
    if ob.shape == "sphere":
        return f"centre {c}, radius {ob.radius} m"
    name = f" {ob.name!r}" if ob.name else ""
    return f"{ob.shape}{name}, centre {c}"


def _display_path(p: Path) -> str:
    """``p`` relative to the working directory when it lies below it (portable results)."""
    try:
        return str(Path(p).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(p)


def optimization_frame(scenario: str, obstacles: list[dict]) -> Any:
    """The part of :func:`optimization_figure` known before the solve (a
    :class:`matplotlib.figure.Figure`): the four panels with their fixed labels and titles,
    and the obstacles (``result.json``'s ``obstacles``), so that a
    :class:`~wamopt.plotting.FigureProcess` can build it while the run solves."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 8))
    # fixed margins: the constrained layout measured every label and took half the PNG's time
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.07, top=0.95, wspace=0.22, hspace=0.3)
    ax = fig.add_subplot(2, 2, 1, projection="3d")
    for ob in obstacles:
        plot_obstacle(ax, ob, alpha=0.35, resolution=24)
    ax.set_title(f"{scenario}: end-effector paths")
    ax2 = fig.add_subplot(2, 2, 2)
    ax2.set(xlabel="t [s]", ylabel="Σ_j |joint velocity| [rad/s]")
    # titles at a fixed height (y): else every draw measures the tick labels to lift them
    # clear of top ticks, which these panels have none of (the same picture, sooner)
    ax2.set_title("summed absolute joint velocity (c: Eq. 19)", y=1.0)
    ax3, ax4 = fig.add_subplot(2, 2, 3), fig.add_subplot(2, 2, 4)
    ax3.set(xlabel="t [s]", ylabel="joint velocity [rad/s]")
    ax3.set_title("joint velocities (dashed: demonstrated)", y=1.0)
    ax4.set(xlabel="t [s]", ylabel="joint acceleration [rad/s²]")
    return fig


def optimization_figure(run: ScenarioRun, fig: Any = None) -> Any:
    """The run's figure (a :class:`matplotlib.figure.Figure`), in the style of the paper's
    Fig. 6 plus what a roboticist checks before sending the motion to an arm: the paths with
    the obstacles (true proportions), the summed absolute joint velocity of Eq. (19), and the
    optimised motion's joint velocities and accelerations against the demonstration's.
    ``fig``: the run's :func:`optimization_frame`, if built already (else built here)."""
    from wamopt.robot import summed_abs_joint_velocity

    r = run.result
    t = np.asarray(r["times"])
    if fig is None:
        fig = optimization_frame(r["scenario"], r["obstacles"])
    ax, ax2, ax3, ax4 = fig.axes
    paths = ("path_initial", "path_collision_free_start", "path_optimized")
    for key, label, style in zip(
        paths,
        ("demonstrated", "collision-free start", f"optimised (E' = {r['e_prime']:.2g})"),
        ("k--", "C1-", "C0-"),
        strict=True,
    ):
        ax.plot(*np.asarray(r[key]).T, style, label=label, lw=1.5)
    X = np.asarray(r["path_optimized"])
    W = X[np.asarray(r["waypoint_indices"], dtype=int)]
    if W.size:
        ax.scatter(*W.T, c="k", s=20, label="waypoints")
    S = X[np.asarray(r["support_indices"], dtype=int)]
    ax.scatter(*S.T, c="C0", s=6, label="support points")
    boxes = [obstacle_points(ob) for ob in r["obstacles"]]
    equal_aspect_3d(ax, np.vstack([*(np.asarray(r[k]) for k in paths), *boxes]))
    ax.legend(loc="upper left", fontsize=7)

    for q, label, style in (
        (run.q_initial, f"demonstrated (c = {r['cost_demonstrated']:.3g})", "k--"),
        (run.q_start, f"collision-free start (c = {r['cost_initial']:.3g})", "C1-"),
        (run.q_optimized, f"optimised (c = {r['cost_final']:.3g})", "C0-"),
    ):
        ax2.plot(t, summed_abs_joint_velocity(q, t), style, label=label)
    ax2.legend(fontsize=8)

    # per joint: optimised solid, demonstrated dashed, one colour per joint
    dq_demo = np.gradient(run.q_initial, t, axis=0)
    dq = np.gradient(run.q_optimized, t, axis=0)
    for j, name in enumerate(r["joint_names"]):
        c = f"C{j % 10}"
        ax3.plot(t, dq[:, j], color=c, label=name)
        ax3.plot(t, dq_demo[:, j], color=c, ls="--", lw=0.8)
        ax4.plot(t, np.gradient(dq[:, j], t), color=c, label=name)
        ax4.plot(t, np.gradient(dq_demo[:, j], t), color=c, ls="--", lw=0.8)
    ax3.legend(fontsize=7, ncol=2)
    peak = r["peak_joint_acceleration"]
    # a smaller title: at the default size it runs past the figure's right edge
    ax4.set_title(
        f"joint accelerations, peak {peak:.2f} rad/s² (dashed: demonstrated)", fontsize=10, y=1.0
    )
    return fig


def prepare_figure(figures: FigureProcess, cfg: ScenarioConfig) -> None:
    """Have ``figures`` build the run's :func:`optimization_frame` while the run solves
    (:meth:`~wamopt.plotting.FigureProcess.prepare`); :func:`write_results` adds the result."""
    obstacles = [ob.parameters() for ob in _world_obstacles(cfg)]
    figures.prepare(optimization_frame, cfg.name, obstacles)


def write_results(
    run: ScenarioRun,
    out_dir: str | os.PathLike,
    *,
    plot: bool = True,
    figures: FigureProcess | None = None,
) -> Path:
    """Write ``result.json``, the CSVs and the plot into ``out_dir`` under the output-safety
    rule of :mod:`wamopt.outputs`: only a new or empty folder or an earlier run result is
    written, only a result's own files are replaced, and a failed or killed write leaves the
    folder as it was. With ``figures`` (a :class:`~wamopt.plotting.FigureProcess` started
    before the run, given the run's frame by :func:`prepare_figure` if at all), the plot is
    drawn there while this process writes the CSVs. Returns the absolute folder path."""
    t_write = time.perf_counter()
    r = run.result
    t = np.asarray(r["times"])[:, None]
    xyz = ["t", "x", "y", "z"]
    names = ["t", *r["joint_names"]]
    if plot:
        figures = figures or FigureProcess.here()
        figures.submit(optimization_figure, run)
    with open_result_dir(out_dir, RUN) as w:
        for name, table, header in (
            ("path_initial.csv", r["path_initial"], xyz),
            ("path_collision_free_start.csv", r["path_collision_free_start"], xyz),
            ("path_optimized.csv", r["path_optimized"], xyz),
            ("q_initial.csv", run.q_initial, names),
            ("q_optimized.csv", run.q_optimized, names),
        ):
            w.write(name, partial(write_csv_to, array=np.hstack([t, table]), header=header))
        if plot:
            png = figures.png()
            w.write("optimization.png", lambda fh: fh.write(png), binary=True)
        r["timing"]["writing_s"] = time.perf_counter() - t_write
        w.write("result.json", partial(write_json_to, data=r))
    return w.folder


def _compile_note(seconds: float) -> str:
    return f" (of them {seconds:.1f} compiling kernels, first run only)" if seconds > 0.05 else ""


def _fmt(distance: float | None) -> str:
    return "no obstacles" if distance is None else f"{distance:.4f}"


def _quality_rows(result: dict) -> list[tuple[str, str]]:
    """The motion-quality figures: optimised (demonstration) per row."""
    demo = result["quality_demonstration"]
    rows = []
    for key, label, fmt in (
        ("jerk_integral", "jerk integral [rad^2/s^5]", ".4g"),
        ("peak_joint_acceleration", "peak |joint acc.| [rad/s^2]", ".3g"),
        ("ripple_index", "ripple index", ".3g"),
        ("max_turning_deg", "max turning [deg]", ".3g"),
        ("max_deviation", "max deviation [m]", ".4f"),
    ):
        rows.append((label, f"{result[key]:{fmt}} (demonstrated {demo[key]:{fmt}})"))
    return rows


def format_summary(result: dict) -> str:
    """A short table of the run's key numbers."""
    tm = result["timing"]
    rows = [
        ("c_tau demonstrated", f"{result['cost_demonstrated']:.4g}"),
        ("c_tau collision-free start", f"{result['cost_initial']:.4g}"),
        ("c_tau final", f"{result['cost_final']:.4g}"),
        ("E' final / limit", f"{result['e_prime']:.4g} / {result['e_prime_limit']:.4g}"),
        (
            "min distance final / margin [m]",
            f"{_fmt(result['min_distance'])} / {result['safety_margin']}",
        ),
        ("min distance demonstrated [m]", _fmt(result.get("min_distance_demonstrated"))),
        ("collision-free (python-fcl)", str(result["collision_free"])),
        ("tracking error max [m]", f"{result['tracking_error_max']:.2e}"),
        *_quality_rows(result),
        ("iterations", f"{result['iterations']} ({result['stop_reason']})"),
        ("time [s]", f"{tm['total_s']:.2f}" + _compile_note(tm.get("compile_s", 0.0))),
    ]
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"{a:<{w}}  {b}" for a, b in rows)
