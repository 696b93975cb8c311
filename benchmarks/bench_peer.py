"""A general-purpose joint-space trajectory optimiser on ``wam4_ball``, for comparison.

Run: ``pip install -e ".[peer]"`` (Drake, with SNOPT), then ``python3 benchmarks/bench_peer.py``
(from the repository root). Prints the table and writes the same text to
``results/bench_peer.txt`` (atomically).

The peer: Drake's ``KinematicTrajectoryOptimization`` over the WAM4's joints — a B-spline
with 30 control points, order 4, duration fixed to the scenario's 4 s; cost c_τ (Eq. 19) on
the scenario's 200 samples plus λ·E′ (Eq. 8 on the tool path's support points, the same
support samples as wamopt's); the tool at the demonstration's start and end positions;
joint limits on the control points; ``MinimumDistanceLowerBoundConstraint`` ≥ the safety
margin at all 200 samples (the URDF's collision cylinders against the ball; the arm's own
pairs filtered out); SNOPT, warm-started from wamopt's IK of the demonstration (least-squares
fit of the control points). Sweeping λ traces its trade-off of c_τ against E′.

Every figure of a peer solution is computed by wamopt's own code on the 200 sampled joint
vectors: c_τ and E′ as the optimiser sees them, the motion-quality figures
(:func:`~wamopt.optimize.motion_quality`) and the arm–ball distance by python-fcl, so the
rows compare with ``results/bench_optimize.txt`` directly. Times are SNOPT's wall time per
solve on this machine (single-threaded).
"""

from __future__ import annotations

import platform
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from wamopt.io import write_text
from wamopt.optimize import motion_quality
from wamopt.robot import joint_velocity_cost, velocity_operator
from wamopt.scenario import load_scenario, prepare

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "wam4_ball.toml"
LAMBDAS = (300.0, 1e3, 3e3, 1e4, 1e5)
N_CONTROL = 30
ORDER = 4

try:
    from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
    from pydrake.geometry import (
        CollisionFilterDeclaration,
        GeometrySet,
        ProximityProperties,
        Role,
    )
    from pydrake.geometry import Sphere as DrakeSphere
    from pydrake.math import RigidTransform
    from pydrake.multibody.inverse_kinematics import (
        MinimumDistanceLowerBoundConstraint,
        PositionConstraint,
    )
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.planning import KinematicTrajectoryOptimization
    from pydrake.solvers import SnoptSolver
    from pydrake.systems.framework import DiagramBuilder
except ImportError:  # pragma: no cover - the optional extra
    sys.exit('bench_peer.py needs Drake: pip install -e ".[peer]"')


def _basis_matrix(basis, s: np.ndarray) -> np.ndarray:
    """``B (len(s), N_CONTROL)``: the B-spline basis at the path parameters ``s`` ∈ [0, 1]."""
    return np.array(
        [[basis.EvaluateBasisFunctionI(k, float(si)) for k in range(N_CONTROL)] for si in s]
    )


class _Peer:
    """The plant (WAM4 + the scenario's balls) and the problem data shared by every λ."""

    def __init__(self) -> None:
        cfg = load_scenario(SCENARIO)
        self.problem = pb = prepare(cfg).problem
        self.robot = pb.robot
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        Parser(plant).AddModels(str(ROOT / "robots" / "wam4.urdf"))
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link"))
        for j, ob in enumerate(pb.obstacles):
            plant.RegisterCollisionGeometry(
                plant.world_body(), RigidTransform(np.asarray(ob.center, dtype=float)),
                DrakeSphere(float(ob.radius)), f"obstacle{j}", ProximityProperties(),
            )  # fmt: skip
        plant.Finalize()
        self.plant = plant
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = plant.GetMyContextFromRoot(self.context)
        # only arm–obstacle pairs: filter the arm's own pairs out
        inspector = scene_graph.model_inspector()
        arm = [
            g
            for g in inspector.GetAllGeometryIds(Role.kProximity)
            if inspector.GetFrameId(g) != inspector.world_frame_id()
        ]
        sg_context = scene_graph.GetMyMutableContextFromRoot(self.context)
        scene_graph.collision_filter_manager(sg_context).Apply(
            CollisionFilterDeclaration().ExcludeWithin(GeometrySet(arm))
        )
        self.tool = plant.GetFrameByName("tool")
        n = pb.times.size
        self.s = np.linspace(0.0, 1.0, n)
        D = velocity_operator(pb.times)  # sparse
        self.DtD = (D.T @ D).toarray()
        self.q_demo = pb.track(pb.P).q

    def solve(self, lam: float) -> dict:
        pb, plant = self.problem, self.plant
        trajopt = KinematicTrajectoryOptimization(
            plant.num_positions(), N_CONTROL, ORDER, pb.times[-1] - pb.times[0]
        )
        prog = trajopt.get_mutable_prog()
        B = _basis_matrix(trajopt.basis(), self.s)  # (n, N_CONTROL)
        Bs = B[pb.S]  # the support samples
        C = trajopt.control_points()  # (dof, N_CONTROL) decision variables
        dof = C.shape[0]
        # c_τ (Eq. 19) on the samples: Σ_j c_jᵀ (Bᵀ DᵀD B) c_j, exact as a quadratic cost
        M = B.T @ self.DtD @ B
        for j in range(dof):
            prog.AddQuadraticCost(2.0 * M, np.zeros(N_CONTROL), C[j, :])

        def e_prime_cost(x):  # x: the control points, joint-major
            ad = x.dtype == object
            xv = ExtractValue(x).ravel() if ad else np.asarray(x, dtype=float)
            Cv = xv.reshape(dof, N_CONTROL)
            Qs = Bs @ Cv.T  # (m, dof)
            Y = np.empty((Qs.shape[0], 3))
            Jp = np.empty((Qs.shape[0], 3, dof))
            for i, q in enumerate(Qs):
                p, J, _ = self.robot.kinematics(q)
                Y[i], Jp[i] = p, J[:3]
            e, gE = pb.e_prime_and_gradient(Y)
            if not ad:
                return lam * e
            # ∂E′/∂C[j, k] = Σ_i gE_i · J_i[:, j] · Bs[i, k]
            gq = np.einsum("ic,icj->ij", gE, Jp)  # (m, dof)
            g = (gq.T @ Bs).ravel()  # (dof * N_CONTROL,)
            return AutoDiffXd(lam * e, lam * (g @ ExtractGradient(x)))

        prog.AddCost(e_prime_cost, C.ravel())
        trajopt.AddDurationConstraint(pb.times[-1] - pb.times[0], pb.times[-1] - pb.times[0])
        trajopt.AddPositionBounds(self.robot.lower, self.robot.upper)
        for s, p in ((0.0, pb.P[0]), (1.0, pb.P[-1])):
            con = PositionConstraint(
                plant, plant.world_frame(), p, p, self.tool, np.zeros(3), self.plant_context
            )
            trajopt.AddPathPositionConstraint(con, s)
        dist = MinimumDistanceLowerBoundConstraint(plant, pb.margin, self.plant_context, None, 0.05)
        for s in self.s:
            trajopt.AddPathPositionConstraint(dist, float(s))
        # warm start: the control points that fit the IK of the demonstration
        C0 = np.linalg.lstsq(B, self.q_demo, rcond=None)[0].T  # (dof, N_CONTROL)
        prog.SetInitialGuess(C, C0)
        prog.SetInitialGuess(trajopt.duration(), pb.times[-1] - pb.times[0])
        solver = SnoptSolver()
        t0 = time.perf_counter()
        result = solver.Solve(prog)
        wall = time.perf_counter() - t0
        Cv = result.GetSolution(C)
        Q = B @ Cv.T
        X = self.robot.fk_positions(Q)
        row = {
            "lambda": lam,
            "e_prime": pb.e_prime(X[pb.S]),
            "c_tau": joint_velocity_cost(Q, pb.times),
            "min_distance": float(pb.arm_distances(Q).min()),
            "time_s": wall,
            "status": result.get_solution_result().name,
        }
        row.update(motion_quality(Q, X, pb.P, pb.times))
        return row


def main() -> str:
    peer = _Peer()
    pb = peer.problem
    q_demo = peer.q_demo
    demo = motion_quality(q_demo, pb.P, pb.P, pb.times)
    c_demo = joint_velocity_cost(q_demo, pb.times)
    lines = [
        "A general-purpose peer on wam4_ball: Drake KinematicTrajectoryOptimization + SNOPT",
        f"python {platform.python_version()}, drake {metadata.version('drake')}, "
        f"{platform.machine()}, {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}",
        f"B-spline, {N_CONTROL} control points, order {ORDER}, {pb.times[-1]:g} s; "
        f"cost c_tau (Eq. 19, {pb.times.size} samples) + lambda E' (Eq. 8, {pb.S.size} support "
        "samples); tool at start/end; joint limits; arm-ball distance >= "
        f"{pb.margin:g} m at every sample; warm start: IK of the demonstration",
        f"demonstration (colliding): c_tau {c_demo:.2f}, jerk {demo['jerk_integral']:.1f}, "
        f"ripple {demo['ripple_index']:.2f}",
        "",
        f"  {'lambda':>7} {'E_prime':>9} {'c_tau':>7} {'jerk':>6} {'peak_acc':>8} {'ripple':>6} "
        f"{'turn_deg':>8} {'max_dev':>7} {'min_dist':>8} {'time_s':>6}  status",
    ]
    for lam in LAMBDAS:
        r = peer.solve(lam)
        lines.append(
            f"  {lam:7.0e} {r['e_prime']:9.3e} {r['c_tau']:7.3f} {r['jerk_integral']:6.0f} "
            f"{r['peak_joint_acceleration']:8.3f} {r['ripple_index']:6.2f} "
            f"{r['max_turning_deg']:8.2f} {r['max_deviation']:7.4f} {r['min_distance']:8.4f} "
            f"{r['time_s']:6.1f}  {r['status']}"
        )
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    write_text(ROOT / "results" / "bench_peer.txt", text)
    return text


if __name__ == "__main__":
    print(main())
