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

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from wamopt.robot.collision.closed_form import ball_pairs_kernel, witness_gradient_kernel
from wamopt.robot.collision.fcl_backend import FclBackend
from wamopt.robot.collision.geometry import BOUND_SLACK, ArmGeometry, ObstacleArrays
from wamopt.robot.collision.gjk import nearest_kernel

#: Trajectories whose results :class:`CompiledBackend` keeps.
_CACHED = 4


@dataclass(frozen=True)
class _Nearest:
    """One trajectory's results: ``per_geom (n, G, m)`` [m] (:meth:`CompiledBackend.
    distances`), ``handed_back (n, m)`` (a candidate in contact), ``closest (n, m)`` and its
    nearest points ``pa``, ``pb (n, m, 3)`` (:func:`nearest_kernel`)."""

    per_geom: np.ndarray
    handed_back: np.ndarray
    closest: np.ndarray
    pa: np.ndarray
    pb: np.ndarray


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
        self._cache: OrderedDict[bytes, _Nearest] = OrderedDict()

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

    def _solve(self, Q: np.ndarray, *, cached: bool) -> _Nearest:
        """Everything the trajectory ``Q (n, dof)`` needs; kept for the last few ``Q``, and
        with ``cached`` taken from there if at hand (the upper level asks for the gradients
        where it asked for the distances)."""
        key = Q.tobytes()
        hit = self._cache.get(key) if cached else None
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        arm, ob = self.arm, self.ob
        Rw, pw = arm.poses(Q)
        need, low = arm.bounds(Rw, pw, ob)
        per_geom, back, closest, pa, pb = self._nearest(Rw, pw, need, low, self._gjk_obstacles)
        handed_back = back.any(axis=1)  # (n, m)
        if self._closed and ob.spheres.any():  # the balls: closed forms
            I, K, J = np.nonzero(need & ob.spheres[None, None, :])
            d = np.empty(I.shape[0])
            ball_pairs_kernel(Rw, pw, I, K, J, arm.g_kind, arm.g_par, ob.centers, ob.radii, d)
            per_geom[I, K, J] = d
        if back.any():  # contact: coal's EPA
            I, K, J = np.nonzero(back)
            per_geom[I, K, J] = self._fcl().coal_pairs(Rw, pw, I, K, J)
        out = self._cache[key] = _Nearest(per_geom, handed_back, closest, pa, pb)
        self._cache.move_to_end(key)
        if len(self._cache) > _CACHED:
            self._cache.popitem(last=False)
        return out

    def distances(self, Q: np.ndarray) -> np.ndarray:
        """``(n, G, m)``: signed distances [m] of the geometries along ``Q (n, dof)``;
        ``inf`` for the pairs provably farther than the closest geometry."""
        n, G, m = Q.shape[0], len(self.arm.geoms), self.ob.centers.shape[0]
        if not n * G * m:
            return np.full((n, G, m), np.inf)
        return self._solve(Q, cached=False).per_geom.copy()

    def gradients(
        self, Q: np.ndarray, pairs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distances and joint gradients of sample–obstacle ``pairs (P, 2)`` along ``Q (n,
        dof)`` (obstacles GJK answers), from the nearest points of the closest geometry:
        ``distance (P,)`` [m], ``gradient (P, dof)`` [m/rad] and ``exact (P,)``, False where
        a candidate geometry of the pair was handed back (contact: the caller takes another
        method)."""
        arm = self.arm
        P = pairs.shape[0]
        dist = np.full(P, np.nan)
        grad = np.zeros((P, arm.robot.dof))
        exact = np.zeros(P, dtype=np.bool_)
        if P == 0:
            return dist, grad, exact
        r = self._solve(Q, cached=True)
        i, j = pairs[:, 0], pairs[:, 1]
        k = r.closest[i, j]
        t = np.flatnonzero((k >= 0) & ~r.handed_back[i, j])
        if t.size:
            t = t[np.argsort(i[t], kind="stable")]  # the kernel's order: by sample
            it, jt, kt = i[t], j[t], k[t]
            u = r.pa[it, jt] - r.pb[it, jt]
            u /= np.linalg.norm(u, axis=1)[:, None]  # moving the link along it grows d
            g = np.zeros((t.size, arm.robot.dof))
            witness_gradient_kernel(
                Q, *arm.robot.chain.args, arm.g_chain, it, kt,
                np.ascontiguousarray(r.pa[it, jt]), u, g,
            )  # fmt: skip
            dist[t] = r.per_geom[it, kt, jt]
            grad[t] = g
            exact[t] = True
        return dist, grad, exact
