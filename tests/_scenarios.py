"""Test helpers: a small scenario (60 samples, 8 support points) that solves in a second, as
TOML text and as an optimisation problem.

``SMALL`` pins the paper's method (breaking-criterion descent, C1 join), whose behaviour the
CLI tests were written against; ``SMALL_WORLD`` is the scenario without an ``[optimizer]``
table, for tests that choose their own.
"""

import functools

import numpy as np

SMALL_WORLD = """
name = "small"
safety_margin = 0.02
[path]
samples = 60
[[obstacles]]
center = [0.65, 0.0, 0.45]
radius = 0.06
[deformation]
n_support = 8
"""

SMALL = (
    SMALL_WORLD.replace("n_support = 8\n", 'n_support = 8\njoin = "c1"\n')
    + """[optimizer]
method = "paper"
e_prime_limit = 0.05
max_iterations = 15
"""
)


def small_problem():
    """``SMALL_WORLD`` as a :class:`wamopt.optimize.Problem` (WAM4, fixed end points)."""
    from wamopt.optimize import Problem
    from wamopt.robot import RobotModel, Sphere
    from wamopt.scenario.config import PathConfig
    from wamopt.scenario.path import sinusoid

    t, P = sinusoid(PathConfig(samples=60))
    n = t.size
    return Problem(
        RobotModel.wam4(), t, P, [0, n - 1], P[[0, n - 1]], [Sphere((0.65, 0.0, 0.45), 0.06)],
        n_support=8,
    )  # fmt: skip


def rel(a: np.ndarray, b: np.ndarray) -> float:
    """Relative difference ``|a - b| / |b|``."""
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@functools.cache
def shipped_run(name: str) -> dict:
    """The result of ``wamopt run scenarios/<name>.toml`` (default options), computed once
    per test session for the test modules that check it."""
    from pathlib import Path

    from wamopt.scenario import load_scenario, run_scenario

    path = Path(__file__).resolve().parents[1] / "scenarios" / f"{name}.toml"
    return run_scenario(load_scenario(path)).result
