"""The exception hierarchy of wamopt.

Every error the package raises derives from :class:`WamoptError`. Errors caused by bad
input also derive from :class:`ValueError`, so ``except ValueError`` keeps working for
callers that do not know wamopt. Each error carries the data that explains it
(``argument``, ``index``, ``value``, ``expected``) as attributes, not only in its message.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = [
    "ConstraintConflictError",
    "InputError",
    "NonFiniteError",
    "RobotError",
    "ShapeError",
    "SolverError",
    "UnknownNameError",
    "WamoptError",
]


class WamoptError(Exception):
    """Root of every error raised by wamopt."""


class InputError(WamoptError, ValueError):
    """An argument, file or key has a value the function cannot use.

    Attributes
    ----------
    argument : str
        Name of the offending argument (or file/key).
    expected : str
        What would have been accepted.
    value : object
        The offending value (or a short summary of it), ``None`` if not meaningful.
    index : int or None
        Position of the offending element, where there is one.
    """

    def __init__(
        self,
        argument: str,
        expected: str,
        value: Any = None,
        *,
        index: int | None = None,
        detail: str | None = None,
    ) -> None:
        self.argument = argument
        self.expected = expected
        self.value = value
        self.index = index
        where = f"{argument}[{index}]" if index is not None else argument
        msg = f"{where}: expected {expected}"
        if value is not None:
            msg += f", got {_short(value)}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)

    def with_argument(self, argument: str) -> InputError:
        """The same error (class, data, message) naming ``argument`` instead — for a caller
        that knows the user's name of the value, e.g. a scenario key for a function argument."""
        old = f"{self.argument}[{self.index}]" if self.index is not None else self.argument
        new = f"{argument}[{self.index}]" if self.index is not None else argument
        out = type(self).__new__(type(self))
        out.__dict__.update(self.__dict__)
        out.argument = argument
        text = str(self)
        out.args = (new + text[len(old) :] if text.startswith(old) else f"{new}: {text}",)
        return out


class ShapeError(InputError):
    """An array argument has the wrong number of dimensions or the wrong size."""


class NonFiniteError(InputError):
    """An array argument contains NaN or infinity."""


class ConstraintConflictError(InputError):
    """The same constrained index is given twice with different positions."""


class UnknownNameError(InputError):
    """A variant was chosen by a name that is not registered; ``choices`` lists valid names."""

    def __init__(self, argument: str, value: str, choices: Iterable[str]) -> None:
        self.choices = tuple(sorted(choices))
        super().__init__(argument, "one of " + ", ".join(repr(c) for c in self.choices), value)


class SolverError(WamoptError, ArithmeticError):
    """A numerical solve failed (for instance a singular system)."""


class RobotError(WamoptError):
    """Base class for errors of the robot layer (URDF loading, IK, collision)."""


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# --- Robot layer (URDF loading, IK, collision) -------------------------------------------


class UrdfError(RobotError, InputError):
    """A URDF file is missing, cannot be parsed, or describes a model wamopt cannot use."""


class FrameNotFoundError(RobotError, UnknownNameError):
    """An end-effector (or other) frame name is not in the model; ``choices`` lists the frames."""


class JointLimitError(RobotError, InputError):
    """A joint configuration given as input lies outside the model's joint limits."""


class UnreachableError(RobotError):
    """Path tracking could not meet a sample to tolerance.

    Attributes
    ----------
    index : int
        Index of the first failed sample.
    residual : float
        Its remaining end-effector position error [m].
    failures : tuple
        All failures of the tracking run, as ``(index, residual)`` pairs.
    """

    def __init__(self, index: int, residual: float, failures: Iterable[tuple[int, float]] = ()):
        self.index = int(index)
        self.residual = float(residual)
        self.failures = tuple(failures)
        more = f" ({len(self.failures)} failed samples in total)" if len(self.failures) > 1 else ""
        super().__init__(
            f"path sample {self.index} is unreachable: residual {self.residual:.3e} m{more}"
        )


__all__ += ["FrameNotFoundError", "JointLimitError", "UnreachableError", "UrdfError"]


# --- Scenario runner and optimiser ----------------------------------------------------------


class InfeasibleError(WamoptError):
    """A scenario cannot be solved as posed: an unreachable waypoint, an obstacle covering a
    fixed waypoint, no collision-free path found, or the optimiser failed. ``reason`` is a
    short machine-readable tag (``"unreachable_waypoint"``, ``"waypoint_in_obstacle"``,
    ``"no_collision_free_path"``, ``"untrackable_path"``, ``"e_prime_limit"``,
    ``"final_check"``)."""

    def __init__(self, reason: str, message: str) -> None:
        self.reason = reason
        super().__init__(message)


__all__ += ["InfeasibleError"]


# --- Sweeps -------------------------------------------------------------------------------


class SchedulerLostError(WamoptError):
    """A sweep on a Dask cluster stopped because the cluster did, not because of a point:
    the scheduler or the connection to it was lost (``reason = "scheduler_lost"``), or it
    had no worker for the timeout (``reason = "no_workers"``). The points not yet run have
    no record, so ``--resume`` runs them.

    Attributes
    ----------
    completed : int
        Points of the sweep with a record when it stopped.
    total : int
        Points in the sweep.
    reason : str
        ``"scheduler_lost"`` or ``"no_workers"``.
    """

    def __init__(self, completed: int, total: int, reason: str, detail: str = "") -> None:
        self.completed = int(completed)
        self.total = int(total)
        self.reason = reason
        what = "scheduler lost" if reason == "scheduler_lost" else detail or "no Dask worker"
        super().__init__(
            f"{what} after {self.completed} of {self.total} points; rerun with --resume"
        )


__all__ += ["SchedulerLostError"]
