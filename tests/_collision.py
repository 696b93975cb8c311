"""Test helper: coal's signed distances of every (link geometry, obstacle) pair, no pruning."""

import numpy as np


def every_pair_distances(checker, Q, obstacles=None) -> np.ndarray:
    """``(n, m)``: the minimum over the checker's geometries of coal's signed distance [m]
    to each obstacle (indices ``obstacles``, default all) at every sample of ``Q (n, dof)``,
    the geometry placed by Pinocchio."""
    js = range(len(checker.obstacles)) if obstacles is None else obstacles
    out = np.full((len(Q), len(checker.obstacles)), np.inf)
    for i, q in enumerate(Q):
        for k, T in enumerate(checker._arm.homogeneous(q)):
            for j in js:
                d = checker._fcl.coal_pair(k, T[:3, :3], T[:3, 3], j)[0]
                out[i, j] = min(out[i, j], d)
    return out
