"""How much c_τ the arm's redundancy could still give : a bound.

Run: ``python3 benchmarks/bench_redundancy.py`` (from the repository root). Prints the
numbers and writes them to ``results/bench_redundancy.txt``.

For the tool path ``X (n, 3)`` the constrained method returns (``deformation.scaling =
"reconstruction"``), the lower level tracks ``X`` by the minimal-step IK (each sample
``argmin ‖q_i − q_{i−1}‖`` on ``fk(q) = x_i``), which never uses the null space on
purpose. The bound: the joint trajectory of least c_τ (Eq. 19) that tracks the same ``X``
exactly, ``min_Q Σ‖D Q‖²  s.t.  fk(q_i) = x_i, l ≤ q_i ≤ u`` over all ``n · dof`` joint
values (scipy's trust-constr, exact Jacobians and Hessians of the constraints from the
compiled chain kernels). No arm–ball distance constraint: the gain can only be smaller
with one, so this is an upper bound on what any null-space shaping of this path gains.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds, NonlinearConstraint, minimize

from wamopt.io import write_text
from wamopt.optimize import (
    ConstrainedOptions,
    constrained_solve,
    minimal_deviation_start,
)
from wamopt.robot import _kernels as K
from wamopt.robot import velocity_operator
from wamopt.scenario import load_scenario, prepare

ROOT = Path(__file__).resolve().parents[1]
CASES = (("wam4_ball", 1e-4), ("wam4_ball", 2e-3), ("panda_ball", 0.04))


def null_space_bound(problem, X: np.ndarray, Q0: np.ndarray) -> tuple[float, float, int]:
    """``(c_τ, constraint violation [m], iterations)`` of the least-c_τ tracking of ``X``
    from ``Q0 (n, dof)`` (module docstring)."""
    n, dof = Q0.shape
    D = velocity_operator(problem.times)
    H_obj = sp.kron(2.0 * (D.T @ D), sp.eye(dof)).tocsr()  # vec(Q) sample-major
    args = problem.robot.chain.args

    def kin(v):
        Q = np.ascontiguousarray(v.reshape(n, dof))
        P, J, H = np.empty((n, 3)), np.empty((n, 6, dof)), np.empty((n, 3, dof, dof))
        K.batch_kinematics(Q, *args, P, J, H)
        return P, J, H

    rows = np.repeat(np.arange(3 * n), dof)
    cols = np.tile(np.arange(dof), 3 * n) + np.repeat(np.arange(n) * dof, 3 * dof)
    res = minimize(
        lambda v: float(np.sum((D @ v.reshape(n, dof)) ** 2)),
        Q0.ravel(),
        jac=lambda v: (2.0 * (D.T @ (D @ v.reshape(n, dof)))).ravel(),
        hess=lambda v: H_obj,
        method="trust-constr",
        constraints=[NonlinearConstraint(
            lambda v: (kin(v)[0] - X).ravel(), 0.0, 0.0,
            jac=lambda v: sp.csr_matrix((kin(v)[1][:, :3, :].ravel(), (rows, cols)),
                                        shape=(3 * n, n * dof)),
            hess=lambda v, lam: sp.block_diag(
                list(np.einsum("nk,nkab->nab", lam.reshape(n, 3), kin(v)[2])), format="csr"),
        )],
        bounds=Bounds(np.tile(problem.robot.lower, n), np.tile(problem.robot.upper, n)),
        options={"maxiter": 3000, "gtol": 1e-10, "xtol": 1e-12},
    )  # fmt: skip
    Q = res.x.reshape(n, dof)
    viol = float(np.abs(kin(res.x)[0] - X).max())
    return float(np.sum((D @ Q) ** 2)), viol, int(res.nit)


def main() -> str:
    lines = [
        "Redundancy bound: least-c_tau joint trajectory for the constrained method's tool path "
        "vs the minimal-step IK (no distance constraint: an upper bound on the gain)",
    ]
    for name, eps in CASES:
        cfg = load_scenario(
            ROOT / "scenarios" / f"{name}.toml",
            ['deformation.scaling="reconstruction"', f"optimizer.e_prime_limit={eps!r}"],
        )
        problem = prepare(cfg).problem
        start = minimal_deviation_start(problem)
        ev = constrained_solve(problem, start, ConstrainedOptions(e_prime_limit=eps)).evaluation
        t0 = time.perf_counter()
        c, viol, its = null_space_bound(problem, ev.X, ev.tracking.q)
        dt = time.perf_counter() - t0
        lines.append(
            f"  {name} ({problem.robot.dof} joints), limit {eps:g}: minimal-step IK c_tau "
            f"{ev.c_tau:.4f}, null-space optimum {c:.4f} ({100 * (c - ev.c_tau) / ev.c_tau:+.2f} "
            f"%; path error {viol:.1e} m, {its} iterations, {dt:.1f} s)"
        )
    text = "\n".join(lines) + "\n"
    write_text(ROOT / "results" / "bench_redundancy.txt", text)
    return text


if __name__ == "__main__":
    print(main(), end="")
