"""The exception hierarchy of wamopt.

Every error the package raises derives from :class:`WamoptError`. Errors caused by bad
input also derive from :class:`ValueError`, so ``except ValueError`` keeps working for
callers that do not know wamopt. Each error carries the data that explains it
(``argument``, ``index``, ``value``, ``expected``) as attributes, not only in its message.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any

__all__ = [
    "BrowserError",
    "ConstraintConflictError",
    "FrameNotFoundError",
    "InfeasibleError",
    "InputError",
    "JointLimitError",
    "MeshcatServerError",
    "NonFiniteError",
    "OutputError",
    "ResultFormatError",
    "RobotError",
    "SchedulerError",
    "SchedulerLostError",
    "ShapeError",
    "SolverError",
    "SweepFileError",
    "SweepStateError",
    "UnknownNameError",
    "UnreachableError",
    "UrdfError",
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
    """A variant (or a key) was chosen by a name that is not registered; ``choices`` lists
    the valid names, and the message suggests the closest one ("did you mean ...?").

    Parameters
    ----------
    argument : str
        The argument or key the name was given in.
    value : str
        The name given.
    choices : iterable of str
        The valid names.
    kind : str, optional
        For an unknown *key* (``"key"``, ``"option"``): ``argument`` is then the key itself,
        the message says "unknown <kind>" instead of repeating the value, and the hint is
        ``prefix`` + the closest valid key.
    prefix : str
        Prepended to the suggested name (a dotted key's section, ``"optimizer."``).
    """

    def __init__(
        self,
        argument: str,
        value: Any,
        choices: Iterable[str],
        *,
        kind: str | None = None,
        prefix: str = "",
    ) -> None:
        self.choices = tuple(sorted(choices))
        close = (
            difflib.get_close_matches(value, self.choices, n=1, cutoff=0.5)
            if isinstance(value, str)
            else []
        )
        hint = f"did you mean {prefix + close[0]!r}?" if close else ""
        detail = "; ".join(t for t in (f"unknown {kind}" if kind else "", hint) if t) or None
        super().__init__(
            argument,
            "one of " + ", ".join(repr(c) for c in self.choices),
            None if kind else value,
            detail=detail,
        )
        self.value = value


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


# --- Output folders ----------------------------------------------------------------------


class OutputError(InputError):
    """An output path wamopt must not (or cannot) write: it would replace files wamopt did
    not write, or the place is not writable. ``argument`` names the option (``--out``)."""


# --- Sweeps -------------------------------------------------------------------------------


class SweepFileError(InputError):
    """A sweep file is missing, not TOML, or has an unknown key or a bad value."""


class SchedulerError(InputError):
    """The Dask scheduler given by ``--scheduler`` cannot be reached."""


class SweepStateError(InputError):
    """The output folder holds records of a sweep, but ``resume`` was not asked for (or it
    holds another sweep)."""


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


# --- Viewer ---------------------------------------------------------------------------------


class ResultFormatError(InputError):
    """A result directory or ``result.json`` is missing, unreadable or malformed.

    ``argument`` is ``"<file>: <key>"`` (or just the path for a missing file/directory).
    """


class MeshcatServerError(WamoptError):
    """The meshcat server could not be started or reached."""


class BrowserError(WamoptError):
    """No Chromium was found, or it produced no screenshot."""
