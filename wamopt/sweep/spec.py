"""Sweep files: schema, validation and the deterministic grid expansion.

A sweep file (TOML, see ``scenarios/sweeps/``) names what every point runs and the
parameters that vary::

    name = "tradeoff"                 # default output folder runs/sweeps/<name>
    kind = "scenario"                 # or "deformation"
    base = "../wam4_ball.toml"        # scenario kind: base scenario (relative to this file)
    repeats = 1                       # each point is run this many times (timing sweeps)
    max_workers = 1                   # cap on local processes (timing sweeps: 1)
    store_paths = true                # keep the paths / summed |joint velocity| in records
    figures = ["tradeoff"]            # report figures (see wamopt.sweep.figures.FIGURES)

    [fixed]                           # applied to every point
    "optimizer.max_iterations" = 100

    [grid]                            # Cartesian product, first key varies slowest
    "optimizer.e_prime_limit" = [0.001, 0.002, 0.004]

    [[points]]                        # optional explicit list, each combined with the grid
    "deformation.n_support" = 20

Scenario points take any scenario key (dotted, as ``wamopt run --set``), checked against
the scenario schema by applying them to the base scenario. Deformation points take the keys
of :data:`DEFORMATION_KEYS` (the helix spatial-comparison problem,
:func:`wamopt.problems.spatial_comparison_problem`).

Errors are :class:`SweepFileError` (an :class:`~wamopt.errors.InputError`) naming the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wamopt._validate import as_bool, as_choice, as_float, as_int, as_name, as_str
from wamopt.errors import InputError, SweepFileError, UnknownNameError
from wamopt.io import read_toml
from wamopt.scenario.config import toml_literal
from wamopt.sweep.figures import FIGURES

__all__ = [
    "DEFORMATION_KEYS",
    "KINDS",
    "Point",
    "SweepFileError",
    "SweepSpec",
    "load_sweep",
    "parse_sweep",
    "point_id",
]

KINDS = ("scenario", "deformation")

#: Keys of a deformation point and their defaults: the helix problem (``n`` samples [-],
#: ``angle_deg`` rotation of the far half [deg], ``noise`` standard deviation of seeded
#: Gaussian noise on the demonstrated samples [m]), the ``method`` and its options (passed to
#: :func:`wamopt.lte`, :func:`wamopt.arap` or :func:`wamopt.multires`; ``None`` = the
#: method's default), and ``inner``: timed calls per point (the point records their median).
DEFORMATION_KEYS: dict[str, Any] = {
    "method": "multires",
    "n": 500,
    "angle_deg": 60.0,
    "noise": 0.0,
    "inner": 5,
    "n_support": None,
    "downsample": None,
    "adaption": None,
    "iterations": None,
    "scaling": None,
    "omega": None,
    "weights": None,
}
_TOP = (
    "name",
    "description",
    "kind",
    "base",
    "repeats",
    "max_workers",
    "store_paths",
    "figures",
    "fixed",
    "grid",
    "points",
)


def _err(argument: str, expected: str, value: Any = None, detail: str | None = None):
    return SweepFileError(argument, expected, value, detail=detail)


def point_id(kind: str, params: dict[str, Any]) -> str:
    """Stable identifier of a point: the first 16 hex digits of the SHA-256 of its kind and
    parameters as canonical JSON (sorted keys), so the same point always gets the same
    record file name."""
    text = json.dumps({"kind": kind, "params": params}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class Point:
    """One task of a sweep.

    Attributes
    ----------
    index : int
        Position in the deterministic expansion order.
    kind : str
        ``"scenario"`` or ``"deformation"``.
    params : dict
        The point's parameters: the varying keys, the fixed keys and ``repeat`` (0-based).
    id : str
        :func:`point_id` of ``kind`` and ``params`` (the record's file stem).
    """

    index: int
    kind: str
    params: dict
    id: str = ""

    def __post_init__(self) -> None:
        as_choice(self.kind, "kind", KINDS)
        as_int(self.index, "index", lo=0, error=SweepFileError)
        object.__setattr__(self, "id", point_id(self.kind, self.params))


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: what to run (``kind``, ``base``), over which points.

    ``varying`` lists the keys that take more than one value (the report's table columns);
    ``points`` is the deterministic expansion (repeat outermost, then the list entries,
    then the grid with its first key varying slowest), so repeats of different points
    interleave in time.
    """

    name: str
    kind: str
    points: tuple[Point, ...]
    varying: tuple[str, ...]
    description: str = ""
    base: Path | None = None
    base_data: dict = field(default_factory=dict, compare=False, repr=False)
    repeats: int = 1
    store_paths: bool = False
    figures: tuple[str, ...] = ()
    max_workers: int | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        as_choice(self.kind, "kind", KINDS)
        if not self.points:
            raise _err("grid", "at least one point")
        if self.kind == "scenario" and self.base is None:
            raise _err("base", "a base scenario file for kind = 'scenario'", detail="missing")
        if len({p.id for p in self.points}) != len(self.points):
            raise _err("points", "distinct points", detail="two points have equal parameters")


def scenario_config(base_data: dict, params: dict[str, Any], base_dir: Path, name: str):
    """The :class:`~wamopt.scenario.ScenarioConfig` of a scenario point: the decoded base
    scenario ``base_data`` with ``params`` applied by
    :func:`~wamopt.scenario.apply_overrides` (``repeat`` ignored) and validated by
    :func:`~wamopt.scenario.parse_scenario` (``base_dir`` resolves its file names)."""
    from wamopt.scenario import apply_overrides, parse_scenario

    overrides = [f"{k}={toml_literal(v)}" for k, v in params.items() if k != "repeat"]
    data = apply_overrides(base_data, overrides)
    return parse_scenario(data, name=name, base_dir=base_dir)


def _method_fields(method: str) -> tuple[str, ...]:
    """The option names of deformation ``method``: the fields of its options class in
    :data:`wamopt.deformation.deformer.METHODS` (so a newly registered method needs no edit
    here)."""
    from wamopt.deformation.deformer import METHODS

    return tuple(f.name for f in dataclasses.fields(METHODS.get(method)[0]))


def deformation_options(params: dict[str, Any]) -> dict[str, Any]:
    """The options of a deformation point's ``method`` that ``params`` sets (not ``None``),
    as keyword arguments of :class:`~wamopt.deformation.Deformer`."""
    return {k: params[k] for k in _method_fields(params["method"]) if params.get(k) is not None}


def _check_deformation(params: dict[str, Any]) -> dict[str, Any]:
    """Fill defaults and validate one deformation point's parameters."""
    from wamopt.deformation.deformer import METHODS

    for key in params:
        if key != "repeat" and key not in DEFORMATION_KEYS:
            raise UnknownNameError(key, key, DEFORMATION_KEYS, kind="key")
    full = {**{k: v for k, v in DEFORMATION_KEYS.items() if v is not None}, **params}
    method = as_choice(full["method"], "method", METHODS)
    as_int(full["n"], "n", lo=10, hi=10_000_000, error=SweepFileError)
    as_int(full["inner"], "inner", lo=1, hi=10_000, error=SweepFileError)
    as_float(full["angle_deg"], "angle_deg", lo=-360, hi=360, unit="deg", error=SweepFileError)
    as_float(full["noise"], "noise", lo=0, hi=1, unit="m", error=SweepFileError)
    valid = _method_fields(method)
    for k, default in DEFORMATION_KEYS.items():  # a None default marks a method option
        if default is None and k not in valid and full.get(k) is not None:
            raise _err(
                k, f"no {k!r} for method {method!r} (its options: {', '.join(valid)})", full[k]
            )
    try:
        METHODS.get(method)[0](**deformation_options(full))
    except InputError as exc:
        raise _err(exc.argument, exc.expected, exc.value) from None
    return full


def _as_table(data: dict, key: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise _err(key, "a table", value)
    return value


def _figures(data: dict) -> tuple[str, ...]:
    figures = data.get("figures", [])
    if not isinstance(figures, list):
        raise _err("figures", "a list of figure names", figures)
    return tuple(as_choice(f, f"figures[{i}]", FIGURES) for i, f in enumerate(figures))


def _parameter_tables(data: dict) -> tuple[dict, dict, list[dict]]:
    """``[fixed]``, ``[grid]`` (every value a non-empty list) and ``[[points]]``."""
    fixed = _as_table(data, "fixed")
    grid = _as_table(data, "grid")
    for key, values in grid.items():
        if not isinstance(values, list):
            raise _err(f"grid.{key}", "a list of values", values)
        if not values:
            raise _err(f"grid.{key}", "a non-empty list of values", values, detail="empty grid")
    listed = data.get("points", [])
    if not isinstance(listed, list) or not all(isinstance(p, dict) for p in listed):
        raise _err("points", "an array of tables [[points]]", listed)
    if not grid and not listed and not fixed:
        raise _err("grid", "a [grid] table or [[points]] tables", detail="empty sweep")
    return fixed, grid, listed


def _base(data: dict, kind: str, base_dir: Path) -> tuple[Path | None, dict | None]:
    """The base scenario file (relative to ``base_dir``) and its decoded TOML; ``None``
    for deformation sweeps, which have none."""
    if kind != "scenario":
        if "base" in data:
            raise _err("base", "no base for kind = 'deformation' (the helix problem)", data["base"])
        return None, None
    if "base" not in data or not isinstance(data["base"], str):
        raise _err("base", "a base scenario file (string)", data.get("base"), "missing")
    base = Path(data["base"])
    base = base if base.is_absolute() else (base_dir / base)
    if not base.is_file():
        raise _err(
            "base",
            "an existing scenario file (a relative base is resolved from the sweep file's folder)",
            str(base),
            detail="not found",
        )
    return base, read_toml(base, what="base", error=SweepFileError)


def _expand(kind: str, fixed: dict, grid: dict, listed: list[dict], repeats: int) -> list[Point]:
    """The points in their deterministic order: repeat outermost, then the ``[[points]]``
    entries, then the grid with its first key varying slowest (deformation points
    checked and completed with their defaults)."""
    keys = list(grid)
    combos = [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*grid.values())]
    points: list[Point] = []
    for r in range(repeats):
        for entry in listed or [{}]:
            for combo in combos:
                params = {**fixed, **entry, **combo}
                if kind == "deformation":
                    params = _check_deformation(params)
                if repeats > 1:
                    params["repeat"] = r
                points.append(Point(len(points), kind, params))
    return points


def _check_scenario_points(points: list[Point], base: Path, base_data: dict) -> None:
    """Build every distinct point's scenario once (repeats share one), so that a bad key
    or value fails before anything runs."""
    checked: set[str] = set()
    for p in points:
        key = json.dumps({k: v for k, v in p.params.items() if k != "repeat"}, sort_keys=True)
        if key not in checked:
            checked.add(key)
            scenario_config(base_data, p.params, base.resolve().parent, base.stem)


def parse_sweep(data: dict, *, name: str, base_dir: Path | None = None) -> SweepSpec:
    """Validate a (TOML-decoded) sweep and expand its points; ``name`` is the default name,
    ``base_dir`` resolves ``base``. Every point is checked here (scenario points by building
    their scenario), so a bad key fails before anything runs."""
    base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    for key in data:
        if key not in _TOP:
            raise UnknownNameError(key, key, _TOP, kind="key")
    sweep_name = as_name(data.get("name", name), "name", error=SweepFileError)
    description = as_str(data.get("description", ""), "description", error=SweepFileError)
    kind = as_choice(data.get("kind", "scenario"), "kind", KINDS)
    repeats = as_int(data.get("repeats", 1), "repeats", lo=1, hi=1000, error=SweepFileError)
    max_workers = data.get("max_workers")
    if max_workers is not None:
        as_int(max_workers, "max_workers", lo=1, error=SweepFileError)
    store_paths = as_bool(data.get("store_paths", False), "store_paths", error=SweepFileError)
    figures = _figures(data)
    fixed, grid, listed = _parameter_tables(data)
    base, base_data = _base(data, kind, base_dir)
    points = _expand(kind, fixed, grid, listed, repeats)
    if base is not None and base_data is not None:
        _check_scenario_points(points, base, base_data)
    varying = tuple(
        k
        for k in dict.fromkeys(key for p in points for key in p.params)
        if k != "repeat" and len({json.dumps(p.params.get(k)) for p in points}) > 1
    )
    return SweepSpec(
        name=sweep_name,
        kind=kind,
        points=tuple(points),
        varying=varying,
        description=description,
        base=base.resolve() if base is not None else None,
        base_data=base_data or {},
        repeats=repeats,
        store_paths=store_paths,
        figures=figures,
        max_workers=max_workers,
    )


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file.

    Raises
    ------
    SweepFileError
        Missing file, TOML syntax error, unknown key, empty grid, bad value; scenario keys
        are checked by the scenario loader (its :class:`~wamopt.errors.InputError`).
    """
    p = Path(path)
    data = read_toml(p, what="sweep", error=SweepFileError)
    spec = parse_sweep(data, name=p.stem, base_dir=p.resolve().parent)
    object.__setattr__(spec, "source", p.resolve())
    return spec
