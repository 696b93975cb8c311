"""Scenario files: schema, loading, validation and ``--set`` overrides.

A scenario is a TOML file (see ``scenarios/*.toml``). Its tables map one-to-one to the
frozen dataclasses below; every option has a default (documented in the ``doc`` of its
field, printed by :func:`describe`), unknown keys are errors naming the key and the closest
valid one, and values are type- and range-checked on construction. Errors are
:class:`~wamopt.errors.InputError` whose ``argument`` is the dotted key (``optimizer.step``).

Units: lengths [m], times [s], angles [rad].
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wamopt._validate import (
    as_bool,
    as_choice,
    as_float,
    as_int,
    as_name,
    as_number_list,
    as_str,
)
from wamopt.errors import InputError, UnknownNameError
from wamopt.io import read_toml
from wamopt.registry import Registry
from wamopt.scenario.obstacles import ObstacleConfig, describe_obstacles, parse_obstacles

if TYPE_CHECKING:
    from wamopt.deformation import MultiresOptions
    from wamopt.robot import IKOptions

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = [
    "DeformationConfig",
    "IKConfig",
    "ObstacleConfig",
    "OptimizerConfig",
    "PathConfig",
    "RobotConfig",
    "ScenarioConfig",
    "ViaPoint",
    "WaypointsConfig",
    "apply_overrides",
    "describe",
    "load_scenario",
    "parse_scenario",
]


#: Largest magnitude of a world coordinate [m] in a scenario: far beyond any arm's reach, and
#: small enough that squared distances stay finite and meaningful.
MAX_COORDINATE = 1e3


def _opt(
    default: Any,
    kind: str,
    doc: str,
    lo: float | None = None,
    hi: float | None = None,
    choices: str | tuple[str, ...] | None = None,
):
    """A schema field: ``kind`` in {"float", "int", "bool", "str", "vec3", "floats",
    "choice"}; ``lo``/``hi`` bound numbers (inclusive), list lengths for "floats"; ``hi``
    bounds the magnitude of each component for "vec3". A "choice" takes its names from
    ``choices``: a registry's name in :func:`_registries` (so a newly registered variant is
    accepted without an edit here) or a fixed tuple."""
    meta = {"kind": kind, "doc": doc, "lo": lo, "hi": hi, "choices": choices}
    return field(default=default, metadata=meta)


@functools.cache
def _registries() -> dict[str, Registry]:
    """The registries behind the scenario's choice keys. Imported on first validation, not
    with this module: the optimiser's registry loads the robot libraries."""
    from wamopt.deformation.downsample import DOWNSAMPLERS
    from wamopt.deformation.laplacian import WEIGHTS
    from wamopt.deformation.multires import ADAPTIONS, JOINS, SCALINGS
    from wamopt.optimize.descent import DIRECTIONS
    from wamopt.optimize.methods import METHODS

    return {
        "weights": WEIGHTS,
        "downsample": DOWNSAMPLERS,
        "adaption": ADAPTIONS,
        "scaling": SCALINGS,
        "join": JOINS,
        "direction": DIRECTIONS,
        "method": METHODS,
    }


def choices(meta: Mapping[str, Any]) -> tuple[str, ...]:
    """The names a "choice" field (its metadata ``meta``) accepts, in registration order."""
    source = meta["choices"]
    return tuple(_registries()[source] if isinstance(source, str) else source)


def _check_value(name: str, value: Any, meta: Mapping[str, Any]) -> Any:
    kind, lo, hi = meta["kind"], meta["lo"], meta["hi"]
    if kind == "float":
        return as_float(value, name, lo=lo, hi=hi)
    if kind == "int":
        return as_int(value, name, lo=lo, hi=hi)
    if kind == "bool":
        return as_bool(value, name)
    if kind == "str":
        return as_str(value, name)
    if kind == "choice":
        return as_choice(value, name, choices(meta))
    if kind == "vec3":
        return as_number_list(value, name, length=3, bound=hi)
    if kind == "floats":
        return as_number_list(value, name, min_length=lo, max_length=hi)
    raise AssertionError(kind)  # pragma: no cover


class _Section:
    """Generic validation of a schema dataclass from its fields' metadata."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if "kind" not in f.metadata:
                continue
            value = getattr(self, f.name)
            if value is None:
                continue
            object.__setattr__(self, f.name, _check_value(f.name, value, f.metadata))
        self._validate()

    def _validate(self) -> None:
        """Cross-field checks of a section (override)."""

    def _options(self, cls: type, prefix: str) -> Any:
        """The options object ``cls`` built from this section's fields of the same names
        (a field left unset, ``None``, takes the option's default); its errors name the
        scenario key, ``prefix`` + the field."""
        given = {f.name for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        kwargs = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(cls)
            if f.name in given and getattr(self, f.name) is not None
        }
        try:
            return cls(**kwargs)
        except InputError as exc:
            raise exc.with_argument(prefix + exc.argument) from None


@dataclass(frozen=True)
class RobotConfig(_Section):
    """``[robot]``: the arm and where it stands."""

    urdf: str = _opt(
        "wam4",
        "str",
        '"wam4" (robots/wam4.urdf), "example-robot-data:NAME" (panda, ur3, ur5, ur10), or a '
        "URDF path relative to the scenario file",
    )
    ee_frame: str = _opt("", "str", 'end-effector frame; "" = the robot\'s default frame')
    base_position: tuple = _opt(
        (0.0, 0.0, 0.0), "vec3", "robot base position in the world [m]", hi=MAX_COORDINATE
    )
    base_rpy: tuple = _opt((0.0, 0.0, 0.0), "vec3", "robot base roll-pitch-yaw [rad]")
    q0: tuple = _opt((), "floats", "start configuration [rad]; [] = the robot's home pose")


@dataclass(frozen=True)
class PathConfig(_Section):
    """``[path]``: the demonstrated end-effector path (world frame)."""

    kind: str = _opt(
        "sinusoid", "choice", '"sinusoid" (parameters) or "csv"', choices=("sinusoid", "csv")
    )
    samples: int = _opt(200, "int", "number of path samples n", lo=10, hi=100000)
    duration: float = _opt(
        4.0, "float", "sinusoid: duration of the motion [s] (csv: from its times)", lo=1e-3
    )
    start: tuple = _opt((0.55, -0.35, 0.45), "vec3", "sinusoid: start point [m]", hi=MAX_COORDINATE)
    end: tuple = _opt((0.55, 0.35, 0.45), "vec3", "sinusoid: end point [m]", hi=MAX_COORDINATE)
    amplitude: float = _opt(0.1, "float", "sinusoid: amplitude [m]", lo=0.0, hi=10.0)
    periods: float = _opt(1.0, "float", "sinusoid: number of periods", lo=0.0, hi=1000.0)
    phase: float = _opt(0.0, "float", "sinusoid: phase [rad]", lo=-100.0, hi=100.0)
    direction: tuple = _opt(
        (0.0, 0.0, 1.0), "vec3", "sinusoid: oscillation direction (made orthogonal to end-start)"
    )
    csv: str = _opt(
        "",
        "str",
        "csv: file with columns t,x,y,z (header row), relative to the scenario file; "
        "resampled uniformly in time to `samples` samples",
    )

    def _validate(self) -> None:
        if self.kind == "csv" and not self.csv:
            raise InputError("csv", 'a CSV file name when kind = "csv"', self.csv)
        if self.kind == "sinusoid":
            span = math.dist(self.start, self.end)
            if span <= 1e-9:
                raise InputError("end", "a point different from start", list(self.end))


@dataclass(frozen=True)
class ViaPoint(_Section):
    """``[[waypoints.via]]``: a fixed intermediate waypoint."""

    time: float = _opt(0.0, "float", "time of the via point [s] (nearest sample)", lo=0.0)
    position: tuple | None = _opt(
        None,
        "vec3",
        "where the end effector must be [m]; default: the demonstrated point",
        hi=MAX_COORDINATE,
    )


@dataclass(frozen=True)
class WaypointsConfig(_Section):
    """``[waypoints]``: samples the optimiser must not move."""

    start: bool = _opt(True, "bool", "keep the first sample fixed")
    end: bool = _opt(True, "bool", "keep the last sample fixed")
    via: tuple = field(default=(), metadata={"doc": "[[waypoints.via]] tables"})


@dataclass(frozen=True)
class DeformationConfig(_Section):
    """``[deformation]``: the lower level (multiresolution deformation, §3.3–3.5)."""

    n_support: int = _opt(20, "int", "support points m (free variables: m minus waypoints)", lo=3)
    omega: float = _opt(math.inf, "float", "constraint weight (inf = hard)", lo=1e-3)
    weights: str = _opt("uniform", "choice", "fine Laplacian weights", choices="weights")
    downsample: str = _opt("sma", "choice", "downsampling method (§3.3)", choices="downsample")
    adaption: str = _opt("arap", "choice", "adaption variant (§3.4)", choices="adaption")
    iterations: int | None = _opt(
        None,
        "int",
        "adaption iterations; unset = the adaption's default (tangent/arun: while the "
        "coarse E2 falls)",
        lo=1,
    )
    scaling: str | None = _opt(
        None,
        "choice",
        "scaling variant (Fig. 3); unset = the adaption's measured best (none for arap, "
        "reconstruction for tangent and arun)",
        choices="scaling",
    )
    join: str = _opt(
        "c2",
        "choice",
        'segment join at the support points: "c1" the paper\'s C1 reconstruction (§3.5, '
        'Eqs. 14-18), "c2" one LTE solve with continuous curvature (smooth joint motion)',
        choices="join",
    )

    def to_options(self) -> MultiresOptions:
        """The section as :class:`wamopt.deformation.MultiresOptions` (same field names;
        ``n_support`` is the number of support points the optimiser's plan starts from)."""
        from wamopt.deformation import MultiresOptions

        return self._options(MultiresOptions, "deformation.")


@dataclass(frozen=True)
class IKConfig(_Section):
    """``[ik]``: damped IK path tracking (see :class:`wamopt.robot.IKOptions`)."""

    tolerance: float = _opt(1e-9, "float", "position tolerance per sample [m]", lo=1e-14, hi=1e-2)
    max_iterations: int = _opt(100, "int", "iterations per sample", lo=1, hi=100000)
    damping: float = _opt(1e-2, "float", "damping length [m]", lo=1e-9, hi=1.0)
    max_step: float = _opt(0.5, "float", "largest joint step per iteration [rad]", lo=1e-4)
    restarts: int = _opt(32, "int", "random restarts for the first sample", lo=0, hi=10000)
    seed: int = _opt(0, "int", "seed of the restarts", lo=0)

    def to_options(self) -> IKOptions:
        """The section as :class:`wamopt.robot.IKOptions` (same field names)."""
        from wamopt.robot import IKOptions

        return self._options(IKOptions, "ik.")


@dataclass(frozen=True)
class OptimizerConfig(_Section):
    """``[optimizer]``: the upper level (optimisation of the free support points)."""

    method: str = _opt(
        "constrained",
        "choice",
        '"paper": repulsion start and the breaking-criterion descent (§4.2); "constrained": '
        "min c_tau s.t. E' <= e_prime_limit and the safety margin at every sample (SLSQP), "
        "from the collision-free path of near-minimal E'",
        choices="method",
    )
    e_prime_limit: float = _opt(
        0.01, "float", "deviation limit E' (Eq. 8 on the support points) [m^2]", lo=0.0
    )
    max_iterations: int = _opt(
        200,
        "int",
        "iteration cap (paper: descent iterations; constrained: SLSQP iterations per run)",
        lo=0,
        hi=100000,
    )
    direction: str = _opt(
        "gradient",
        "choice",
        'paper method\'s search direction: "gradient" steepest descent with Barzilai-Borwein '
        'steps, "lbfgs" the gradient preconditioned by L-BFGS',
        choices="direction",
    )
    memory: int = _opt(8, "int", "L-BFGS curvature pairs kept", lo=1, hi=1000)
    step: float = _opt(
        0.01, "float", "initial step: largest support-point move of the first trial [m]", lo=1e-9
    )
    max_move: float = _opt(
        0.05, "float", "cap on the largest support-point move of a first trial [m]", lo=1e-9
    )
    growth: float = _opt(1.5, "float", "step growth after an accepted step", lo=1.0, hi=10.0)
    shrink: float = _opt(0.5, "float", "step shrink factor on rejection", lo=0.01, hi=0.99)
    armijo: float = _opt(1e-4, "float", "sufficient-decrease constant", lo=0.0, hi=0.5)
    tolerance: float = _opt(
        1e-6,
        "float",
        "stop when the relative cost decrease over the last `window` iterations is below this",
        lo=0.0,
    )
    window: int = _opt(10, "int", "iterations the tolerance test looks back", lo=1, hi=100000)
    min_step: float = _opt(1e-7, "float", "stop when the step is below this [m]", lo=0.0)
    penalty_weight: float = _opt(
        1e3, "float", "weight of the tool and arm clearance penalties [rad^2/s^2/m^2]", lo=0.0
    )
    clearance: float = _opt(
        0.08,
        "float",
        "end-effector clearance from a ball's surface (beyond the safety margin) below "
        "which the penalty acts [m]",
        lo=0.0,
        hi=10.0,
    )
    arm_clearance: float = _opt(
        0.0,
        "float",
        "arm-ball distance beyond the safety margin below which the arm penalty acts [m]; "
        "0 = off (the line search alone keeps the margin; the penalty's python-fcl "
        "nearest-point queries cost time)",
        lo=0.0,
        hi=10.0,
    )
    init_clearance: float = _opt(
        0.06,
        "float",
        "tool clearance beyond the margin of the first repulsion round (about the radius of "
        "the arm's last link) [m]",
        lo=0.0,
        hi=10.0,
    )
    max_deviation: float | None = _opt(
        None,
        "float",
        "constrained: tube around the demonstration, |x_i - p_i| <= this [m]; unset = none",
        lo=0.0,
    )
    slsqp_tolerance: float = _opt(
        1e-8, "float", "constrained: SLSQP's ftol (objective scaled to 1 at the start)", lo=0.0
    )
    constraint_activation: float = _opt(
        0.02,
        "float",
        "constrained: samples closer than this beyond the margin get a distance constraint [m]",
        lo=0.0,
        hi=10.0,
    )
    active_set_rounds: int = _opt(
        4,
        "int",
        "constrained: SLSQP re-runs after samples outside the distance constraints came near "
        "the margin",
        lo=1,
        hi=100,
    )
    start_weight: float = _opt(
        1e-3,
        "float",
        "constrained: weight of the support-point displacement next to E' in the start",
        lo=0.0,
    )
    start_tolerance: float = _opt(
        1e-5,
        "float",
        "constrained: SLSQP's ftol for the start (objective in units of 1e-4 m^2)",
        lo=0.0,
    )
    start_candidates: int = _opt(
        3,
        "int",
        "constrained: 1 = one SLSQP run from the start; n > 1 = n - 1 screened runs, the "
        "best kept, from the start plus c_tau's Newton step shortened to "
        "E' = min(e_prime_limit, E' of the full step) / 2^k, k = 0, 1, ... (from the start "
        "itself too if none got below its c_tau)",
        lo=1,
        hi=20,
    )
    screen_iterations: int = _opt(
        20,
        "int",
        "constrained: SLSQP iterations per start candidate before the most promising one is "
        "finished (20, measured on wam4_ball's frontier: the same basins as 40 at every "
        "limit; 10 misses the one in front of the ball at 3e-4 and 1e-3)",
        lo=1,
        hi=100000,
    )
    max_joint_acceleration: float | None = _opt(
        None,
        "float",
        "constrained: limit on |joint acceleration| at every sample and joint [rad/s^2]; "
        "unset = acceleration_factor times the demonstration's peak",
        lo=1e-9,
    )
    acceleration_factor: float | None = _opt(
        1.5,
        "float",
        "constrained: without max_joint_acceleration, the limit on |joint acceleration| as "
        "this times the demonstrated motion's peak (caps a via point's corner; measured cost "
        "0-2 % of c_tau); 0 = no limit",
        lo=0.0,
    )
    continuation_ratio: float = _opt(
        4.0,
        "float",
        "constrained: below the free optimum's E', the limits e_prime_limit * r^k solved in "
        "turn, each from the previous solution (continuation)",
        lo=1.000001,
        hi=1e6,
    )
    init_rounds: int = _opt(
        12, "int", "rounds of the collision-free initialisation (clearance grows)", lo=1, hi=1000
    )


_SECTIONS: dict[str, type] = {
    "robot": RobotConfig,
    "path": PathConfig,
    "waypoints": WaypointsConfig,
    "deformation": DeformationConfig,
    "ik": IKConfig,
    "optimizer": OptimizerConfig,
}
_TOP = ("name", "description", "safety_margin", "obstacles", *_SECTIONS)


@dataclass(frozen=True)
class ScenarioConfig:
    """A validated scenario. ``base_dir`` resolves relative file names (URDF, CSV)."""

    name: str
    description: str = ""
    safety_margin: float = 0.02
    robot: RobotConfig = field(default_factory=RobotConfig)
    path: PathConfig = field(default_factory=PathConfig)
    waypoints: WaypointsConfig = field(default_factory=WaypointsConfig)
    obstacles: tuple[ObstacleConfig, ...] = ()
    deformation: DeformationConfig = field(default_factory=DeformationConfig)
    ik: IKConfig = field(default_factory=IKConfig)
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    base_dir: Path = field(default_factory=Path.cwd)
    raw: dict = field(default_factory=dict, compare=False, repr=False)

    def resolve(self, name: str) -> Path:
        """A file name of the scenario, relative to ``base_dir`` unless absolute."""
        p = Path(name)
        return p if p.is_absolute() else self.base_dir / p


#: Keys renamed to the ``tolerance`` / ``max_iterations`` spelling every options object uses.
_RENAMED = {"ik.tol": "ik.tolerance", "ik.max_iter": "ik.max_iterations"}


def _unknown(key: str, valid: list[str], prefix: str) -> InputError:
    new = _RENAMED.get(prefix + key)
    if new is not None:
        return InputError(prefix + key, f"{new!r} (the key was renamed)")
    return UnknownNameError(prefix + key, key, valid, kind="key", prefix=prefix)


def _rename(exc: InputError, prefix: str) -> InputError:
    return exc.with_argument(prefix + exc.argument)


def _build(cls: type, table: Any, prefix: str, skip: tuple[str, ...] = ()) -> Any:
    if not isinstance(table, dict):
        raise InputError(prefix.rstrip("."), "a table", table)
    valid = [f.name for f in dataclasses.fields(cls)]
    for key in table:
        if key not in valid:
            raise _unknown(key, valid, prefix)
    kwargs = {k: v for k, v in table.items() if k not in skip}
    try:
        return cls(**kwargs)
    except InputError as exc:
        raise _rename(exc, prefix) from None


def parse_scenario(data: dict, *, name: str, base_dir: Path | None = None) -> ScenarioConfig:
    """Validate a scenario given as a (TOML-decoded) dict; ``name`` is the default name."""
    for key in data:
        if key not in _TOP:
            raise _unknown(key, list(_TOP), "")
    sections = {}
    for key, cls in _SECTIONS.items():
        skip = ("via",) if key == "waypoints" else ()
        sections[key] = _build(cls, data.get(key, {}), key + ".", skip)
    wp = data.get("waypoints", {})
    via_raw = wp.get("via", []) if isinstance(wp, dict) else []
    if not isinstance(via_raw, list):
        raise InputError("waypoints.via", "an array of tables [[waypoints.via]]", via_raw)
    via = tuple(_build(ViaPoint, v, f"waypoints.via[{i}].") for i, v in enumerate(via_raw))
    sections["waypoints"] = dataclasses.replace(sections["waypoints"], via=via)
    obstacles = parse_obstacles(data.get("obstacles", []), base_dir, MAX_COORDINATE)
    scen_name = data.get("name", name)
    as_name(scen_name, "name")
    description = as_str(data.get("description", ""), "description")
    margin = as_float(data.get("safety_margin", 0.02), "safety_margin", lo=0.0, hi=10.0)
    m = sections["deformation"].n_support
    if m > sections["path"].samples:
        raise InputError(
            "deformation.n_support", f"at most path.samples = {sections['path'].samples}", m
        )
    return ScenarioConfig(
        name=scen_name,
        description=description,
        safety_margin=margin,
        obstacles=obstacles,
        base_dir=Path(base_dir) if base_dir is not None else Path.cwd(),
        raw=data,
        **sections,
    )


def _parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (``0.02``, ``[1, 2, 3]``, ``true``, ``"s"``), else a
    bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``KEY=VALUE`` overrides (dotted keys, ``obstacles.0.radius`` for list items) to
    a copy of the decoded scenario ``data``. Validation happens in :func:`parse_scenario`."""
    import copy

    out = copy.deepcopy(data)
    for item in overrides:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError("--set", "KEY=VALUE", item)
        parts = key.split(".")
        node: Any = out
        for depth, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise InputError("--set", f"a list index < {len(node)}", key)
                node = node[int(part)]
            else:
                nxt = node.get(part)
                if nxt is None:
                    if depth == 0 and part not in _SECTIONS:
                        raise _unknown(part, list(_SECTIONS), "")
                    nxt = node[part] = {}
                node = nxt
        last = parts[-1]
        if isinstance(node, list):
            if not last.isdigit() or int(last) >= len(node):
                raise InputError("--set", f"a list index < {len(node)}", key)
            node[int(last)] = _parse_value(value)
        else:
            node[last] = _parse_value(value.strip())
    return out


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> ScenarioConfig:
    """Read, override (``--set``) and validate a scenario file.

    Raises
    ------
    InputError
        Missing file, TOML syntax error (with line and column), unknown key, bad value.
    """
    p = Path(path)
    data = read_toml(p, what="scenario")
    if overrides:
        data = apply_overrides(data, overrides)
    return parse_scenario(data, name=p.stem, base_dir=p.resolve().parent)


def toml_literal(value: Any) -> str:
    """``value`` as a TOML literal (for ``--set`` overrides and the ``--options`` listing)."""
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    return json.dumps(value)


def describe() -> str:
    """Every scenario option with its default and meaning, as a commented TOML file (the
    schema's documentation; ``wamopt run --options`` prints it)."""
    lines = [
        '# name = "<file stem>"   scenario name (default result folder runs/<name>)',
        '# description = ""',
        "safety_margin = 0.02  # arm-obstacle clearance required at every sample [m]",
    ]
    for key, cls in (*_SECTIONS.items(), ("obstacles", None), ("via", ViaPoint)):
        if cls is None:
            lines += ["", *describe_obstacles()]
            continue
        head = {"via": "[[waypoints.via]]"}.get(key, f"[{key}]")
        lines += ["", head]
        for f in dataclasses.fields(cls):
            if "kind" not in f.metadata:
                continue
            if f.default is None:
                value = f"# {f.name} = ..."
            else:
                value = f"{f.name} = {toml_literal(f.default)}"
            doc = f.metadata["doc"]
            if f.metadata["kind"] == "choice":  # every choice key lists what it accepts
                doc += "; one of " + ", ".join(f'"{c}"' for c in choices(f.metadata))
            lines.append(f"{value:<34} # {doc}")
    return "\n".join(lines)
