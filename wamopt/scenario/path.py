"""The demonstrated end-effector path of a scenario: a sinusoid or a CSV of timed points."""

from __future__ import annotations

import numpy as np

from wamopt.errors import InputError
from wamopt.scenario.config import PathConfig, ScenarioConfig

__all__ = ["demonstrated_path", "sinusoid"]


def sinusoid(cfg: PathConfig) -> tuple[np.ndarray, np.ndarray]:
    """A straight line from ``start`` to ``end`` with a sinusoidal offset along ``direction``
    (its component orthogonal to the line):
    ``x(s) = start + s (end − start) + amplitude sin(2π periods s + phase) u``, ``s ∈ [0, 1]``.

    Returns ``times (n,)`` [s], uniform over ``[0, duration]``, and ``P (n, 3)`` [m].
    """
    a, b = np.array(cfg.start), np.array(cfg.end)
    line = (b - a) / np.linalg.norm(b - a)
    u = np.array(cfg.direction, dtype=float)
    u = u - (u @ line) * line
    norm = np.linalg.norm(u)
    if norm < 1e-9:
        raise InputError("path.direction", "a direction not parallel to end - start", cfg.direction)
    u /= norm
    s = np.linspace(0.0, 1.0, cfg.samples)
    wave = cfg.amplitude * np.sin(2 * np.pi * cfg.periods * s + cfg.phase)
    P = a + s[:, None] * (b - a) + wave[:, None] * u
    return s * cfg.duration, np.ascontiguousarray(P)


def _from_csv(scenario: ScenarioConfig) -> tuple[np.ndarray, np.ndarray]:
    cfg = scenario.path
    f = scenario.resolve(cfg.csv)
    if not f.is_file():
        raise InputError("path.csv", "an existing CSV file", str(f), detail="not found")
    try:
        data = np.loadtxt(f, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise InputError("path.csv", "numeric columns t,x,y,z after a header", str(f),
                         detail=str(exc)) from None  # fmt: skip
    if data.shape[1] != 4 or data.shape[0] < 2 or not np.isfinite(data).all():
        raise InputError("path.csv", "finite columns t,x,y,z and >= 2 rows", f"shape {data.shape}")
    t, P = data[:, 0], data[:, 1:]
    if np.any(np.diff(t) <= 0):
        raise InputError("path.csv", "strictly increasing times in the first column", str(f))
    # resample uniformly in time: the cost (Eq. 19) and the Laplacian assume even steps
    times = np.linspace(t[0], t[-1], cfg.samples)
    X = np.column_stack([np.interp(times, t, P[:, k]) for k in range(3)])
    return times - t[0], X


def demonstrated_path(scenario: ScenarioConfig) -> tuple[np.ndarray, np.ndarray]:
    """``times (n,)`` [s] and the demonstrated path ``P (n, 3)`` [m] in the world frame."""
    if scenario.path.kind == "csv":
        return _from_csv(scenario)
    return sinusoid(scenario.path)
