"""The ``"compiled"`` backend of :class:`~wamopt.robot.collision.checker.CollisionChecker`:
every (sample, geometry, obstacle) pair of a trajectory in compiled kernels, for geometry on
the end-effector chain against obstacles of any shape.

After the bounding-capsule pruning (:meth:`ArmGeometry.candidate_pairs`), the pairs of a
primitive link geometry and a ball take the exact closed forms
(:func:`~wamopt.robot.collision.closed_form.sphere_signed_distance`, also in penetration);
every other pair (boxes, capsules, cylinders, meshes; mesh links) takes compiled GJK
(:mod:`~wamopt.robot.collision.gjk`), which answers separated pairs to ~1e-12 m. The pairs
GJK hands back — contact, penetration — take coal's EPA, as in the ``"fcl"`` backend
(:meth:`FclBackend.coal_pairs`). Joint gradients come from GJK's nearest points
(:func:`~wamopt.robot.collision.closed_form.witness_gradient_kernel`): exact wherever the
nearest points are unique, since a rigid motion changes the distance of two separated
convex bodies by the normal velocity of the nearest point.

Signed distance: ``> 0`` separation [m], ``< 0`` penetration depth [m].
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from wamopt.robot.collision.closed_form import ball_pairs_kernel, witness_gradient_kernel
from wamopt.robot.collision.fcl_backend import FclBackend
from wamopt.robot.collision.geometry import BOUND_SLACK, ArmGeometry, ObstacleArrays
from wamopt.robot.collision.gjk import nearest_kernel


class CompiledBackend:
    """Closed-form and GJK signed distances and gradients (module docstring) of the
    geometry ``arm`` (on the chain) against the obstacles ``ob``; ``fcl`` gives the
    python-fcl/coal backend for the pairs in contact (built on first use)."""

    def __init__(self, arm: ArmGeometry, ob: ObstacleArrays, fcl: Callable[[], FclBackend]):
        self.arm, self.ob, self._fcl = arm, ob, fcl
        # primitive geometry (not meshes) takes the closed forms against balls; GJK the rest
        self._closed = bool((arm.g_kind >= 0).all())
        m = ob.centers.shape[0]
        self._gjk_obstacles = np.flatnonzero(~ob.spheres if self._closed else np.ones(m, bool))

    def _nearest(
        self, Rw: np.ndarray, pw: np.ndarray, need: np.ndarray, low: np.ndarray,
        obstacles: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """:func:`nearest_kernel` for ``obstacles``: ``out``, ``back (n, G, m)``, ``closest
        (n, m)``, ``pa``, ``pb (n, m, 3)``."""
        arm, ob = self.arm, self.ob
        n, G, m = need.shape
        out = np.full((n, G, m), np.inf)
        back = np.zeros((n, G, m), dtype=np.bool_)
        closest = np.full((n, m), -1, dtype=np.int64)
        pa, pb = np.zeros((n, m, 3)), np.zeros((n, m, 3))
        nearest_kernel(
            Rw, pw, need, low, arm.link_of, len(arm.link_names), obstacles, arm.gjk_kind,
            arm.g_par, arm.vs, arm.V, ob.gjk_kind, ob.gjk_par, ob.vs, ob.V, ob.R, ob.centers,
            BOUND_SLACK, out, back, closest, pa, pb,
        )  # fmt: skip
        return out, back, closest, pa, pb

    def distances(self, Rw: np.ndarray, pw: np.ndarray) -> np.ndarray:
        """``(n, G, m)``: signed distances [m] of the geometries at poses ``Rw (n, G, 3, 3)``,
        ``pw (n, G, 3)``; ``inf`` for the pairs provably farther than the closest geometry."""
        arm, ob = self.arm, self.ob
        n, G, m = pw.shape[0], pw.shape[1], ob.centers.shape[0]
        if not n * G * m:
            return np.full((n, G, m), np.inf)
        need, low = arm.bounds(Rw, pw, ob)
        per_geom, back = self._nearest(Rw, pw, need, low, self._gjk_obstacles)[:2]
        if self._closed and ob.spheres.any():  # the balls: closed forms
            I, K, J = np.nonzero(need & ob.spheres[None, None, :])
            d = np.empty(I.shape[0])
            ball_pairs_kernel(Rw, pw, I, K, J, arm.g_kind, arm.g_par, ob.centers, ob.radii, d)
            per_geom[I, K, J] = d
        if back.any():  # contact: coal's EPA
            I, K, J = np.nonzero(back)
            per_geom[I, K, J] = self._fcl().coal_pairs(Rw, pw, I, K, J)
        return per_geom

    def gradients(
        self, Q: np.ndarray, pairs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distances and joint gradients of sample–obstacle ``pairs (P, 2)`` along ``Q (n,
        dof)``, from the nearest points of the closest geometry: ``distance (P,)`` [m],
        ``gradient (P, dof)`` [m/rad] and ``exact (P,)``, False where a candidate geometry of
        the pair was handed back (contact: the caller takes another method)."""
        arm = self.arm
        P = pairs.shape[0]
        dist = np.full(P, np.nan)
        grad = np.zeros((P, arm.robot.dof))
        exact = np.zeros(P, dtype=np.bool_)
        if P == 0:
            return dist, grad, exact
        samples, s = np.unique(pairs[:, 0], return_inverse=True)
        j = pairs[:, 1]
        Rw, pw = arm.poses(Q[samples])
        need, low = arm.bounds(Rw, pw, self.ob)
        wanted = np.zeros_like(need)
        wanted[s, :, j] = need[s, :, j]  # only the pairs asked for
        out, back, closest, pa, pb = self._nearest(Rw, pw, wanted, low, np.unique(j))
        k = closest[s, j]
        ok = (k >= 0) & ~back[s, :, j].any(axis=1)
        t = np.flatnonzero(ok)
        if t.size:
            by_sample = t[np.argsort(pairs[t, 0], kind="stable")]  # the kernel's order
            sb, jb, kb = s[by_sample], j[by_sample], k[by_sample]
            u = pa[sb, jb] - pb[sb, jb]
            u /= np.linalg.norm(u, axis=1)[:, None]  # moving the link along it grows d
            g = np.zeros((by_sample.size, arm.robot.dof))
            witness_gradient_kernel(
                Q, *arm.robot.chain.args, arm.g_chain, pairs[by_sample, 0], kb,
                np.ascontiguousarray(pa[sb, jb]), u, g,
            )  # fmt: skip
            dist[by_sample] = out[sb, kb, jb]
            grad[by_sample] = g
            exact[by_sample] = True
        return dist, grad, exact
