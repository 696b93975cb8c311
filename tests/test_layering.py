"""The package's layering: which module may import which, and no import circles.

Layers, lowest first (a module may import its own unit and every lower layer; units that
share a layer are independent and import nothing of each other):

0. foundation — ``wamopt.errors``, ``registry``, ``_validate``, ``io``, ``outputs`` (the
   output-safety rule), ``so3``, ``jit``, ``_blas``, ``_lean_import``, ``plotting``:
   helpers every layer uses. They import only each other.
1. core — ``wamopt.deformation`` (the paper's lower level, §3) | ``wamopt.robot`` (arms,
   IK, cost, collision). Neither imports the other: the deformation core runs without
   any robot library, the robot layer without the deformation code.
2. facade — ``wamopt`` (the package's lazy top-level exports) and ``wamopt.problems``
   (benchmark problems for the deformation core).
3. ``wamopt.optimize`` — the upper level (§4.2): composes deformation and robot.
4. ``wamopt.scenario`` — scenario files and the runner.
5. applications — ``wamopt.sweep`` | ``wamopt.viz`` | ``wamopt.demo``.
6. entry points — ``wamopt.cli`` and ``wamopt.viz.__main__`` (the ``wamopt`` command).

The checker counts every ``import`` statement of a module, at module level or inside a
function, at module granularity (``from pkg import name`` is an import of ``pkg.name`` if
that is a module, else of ``pkg``; merely being inside a package does not count as
importing its ``__init__``). Imports inside ``if TYPE_CHECKING:`` never run, so they are
exempt from the layer order: a type hint may name a type of any layer. They still count
for circles: runtime and type-only imports together must form no circle, so a type-only
import never points back along a runtime chain (a later refactor that made it real would
otherwise create a circle).
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Layers, lowest first; each a tuple of units; each unit a tuple of module prefixes.
LAYERS: tuple[tuple[tuple[str, ...], ...], ...] = (
    (
        (
            "wamopt.errors",
            "wamopt.registry",
            "wamopt._validate",
            "wamopt.io",
            "wamopt.outputs",
            "wamopt.so3",
            "wamopt.jit",
            "wamopt._blas",
            "wamopt._lean_import",
            "wamopt.plotting",
        ),
    ),
    (("wamopt.deformation",), ("wamopt.robot",)),
    (("wamopt", "wamopt.problems"),),
    (("wamopt.optimize",),),
    (("wamopt.scenario",),),
    (("wamopt.sweep",), ("wamopt.viz",), ("wamopt.demo",)),
    (("wamopt.cli", "wamopt.viz.__main__"),),
)

#: Third-party libraries and the only units that may import them.
LIBRARIES = {
    "meshcat": ("wamopt.viz",),
    "pinocchio": ("wamopt.robot", "wamopt.optimize", "wamopt.viz"),
    "fcl": ("wamopt.robot", "wamopt.optimize", "wamopt.viz"),
    "example_robot_data": ("wamopt.robot",),
}


@dataclass(frozen=True)
class Import:
    """One import statement: ``source`` imports ``target`` (both module names) on ``line``;
    ``type_only`` if it sits under ``if TYPE_CHECKING:``; ``top_level`` if at module level."""

    source: str
    target: str
    line: int
    type_only: bool
    top_level: bool


def _modules(root: Path, package: str) -> dict[str, Path]:
    """Every module of ``package`` (a folder under ``root``) by dotted name."""
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _statements(tree: ast.Module):
    """``(node, type_only, top_level)`` for every Import/ImportFrom node of ``tree``."""

    def visit(node: ast.AST, type_only: bool, top_level: bool):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import | ast.ImportFrom):
                yield child, type_only, top_level
            elif isinstance(child, ast.If) and _is_type_checking(child.test):
                for stmt in child.body:
                    yield from visit(ast.Module(body=[stmt], type_ignores=[]), True, top_level)
                for stmt in child.orelse:
                    yield from visit(ast.Module(body=[stmt], type_ignores=[]), type_only, top_level)
            else:
                inner = top_level and not isinstance(
                    child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef | ast.Lambda
                )
                yield from visit(child, type_only, inner)

    yield from visit(tree, False, True)


def imports(root: Path, package: str = "wamopt") -> tuple[list[Import], list[tuple[str, str]]]:
    """The imports between modules of ``package`` and the ``(module, library)`` pairs of
    third-party imports."""
    modules = _modules(root, package)
    internal: list[Import] = []
    external: list[tuple[str, str]] = []
    for name, path in modules.items():
        is_pkg = path.name == "__init__.py"
        for node, type_only, top in _statements(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif node.level:  # relative: from the module's package, up level - 1
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                mod = ".".join([*base, node.module] if node.module else base)
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod
                           for a in node.names]  # fmt: skip
            else:
                mod = node.module or ""
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod
                           for a in node.names]  # fmt: skip
            for target in dict.fromkeys(targets):
                if target.split(".")[0] != package:
                    external.append((name, target.split(".")[0]))
                    continue
                while target not in modules and "." in target:  # `import pkg.mod.attr`
                    target = target.rpartition(".")[0]
                if target != name:
                    internal.append(Import(name, target, node.lineno, type_only, top))
    return internal, external


def _place(module: str, layers=LAYERS) -> tuple[int, int]:
    """``(layer, unit)`` of ``module``: the unit with the longest matching prefix."""
    best, where = -1, None
    for i, layer in enumerate(layers):
        for j, unit in enumerate(layer):
            for prefix in unit:
                if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                    best, where = len(prefix), (i, j)
    if where is None:
        raise AssertionError(f"{module} belongs to no layer: add it to LAYERS")
    return where


def layer_violations(edges: list[Import], layers=LAYERS) -> list[str]:
    """Runtime imports that point to a higher layer or to another unit of the same layer."""
    out = []
    for e in edges:
        if e.type_only:
            continue
        (ls, us), (lt, ut) = _place(e.source, layers), _place(e.target, layers)
        if lt > ls or (lt == ls and ut != us):
            what = "a higher layer" if lt > ls else "another unit of its layer"
            out.append(f"{e.source}:{e.line} imports {e.target} ({what})")
    return out


def circles(edges: list[Import]) -> list[list[str]]:
    """The import circles of the graph of ``edges`` (runtime and type-only): one circle
    per strongly connected component of more than one module (Tarjan)."""
    graph: dict[str, set[str]] = {}
    for e in edges:
        graph.setdefault(e.source, set()).add(e.target)
        graph.setdefault(e.target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def strongconnect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    return found


# --- the package ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def graph() -> tuple[list[Import], list[tuple[str, str]]]:
    return imports(ROOT)


def test_every_module_has_a_layer(graph):
    for name in _modules(ROOT, "wamopt"):
        _place(name)  # raises for a module no layer declares


def test_no_import_points_up_or_sideways(graph):
    edges, _ = graph
    assert any(not e.top_level for e in edges)  # imports inside functions are seen
    assert layer_violations(edges) == []


def test_no_import_circles(graph):
    edges, _ = graph
    assert circles(edges) == []


def test_third_party_libraries_stay_in_their_layers(graph):
    _, external = graph
    seen = set()
    for module, lib in external:
        if lib in LIBRARIES:
            seen.add(lib)
            allowed = LIBRARIES[lib]
            assert any(module == a or module.startswith(a + ".") for a in allowed), (module, lib)
    assert {"meshcat", "pinocchio", "fcl"} <= seen  # the check sees the real imports


def test_only_the_command_line_reaches_the_viewer(graph):
    """Only ``wamopt.cli`` reaches wamopt.viz from outside, and only ``wamopt.viz.cli`` from
    inside a function (to register ``wamopt view``)."""
    edges, _ = graph
    reaching = [e for e in edges if e.target.startswith("wamopt.viz")]
    outside = [e for e in reaching if not e.source.startswith("wamopt.viz")]
    assert outside, "wamopt.cli registers `wamopt view`"
    for e in outside:
        assert e.source == "wamopt.cli", e
        assert e.target == "wamopt.viz.cli" and not e.top_level, e


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_using_the_core_loads_no_robot_library():
    code = (
        "import sys, numpy as np, wamopt\n"
        "P = np.c_[np.linspace(0, 1, 50), np.zeros(50), np.zeros(50)]\n"
        "wamopt.multires(P, [0, 49], P[[0, 49]] + 0.1)\n"
        "bad = [m for m in ('pinocchio', 'fcl', 'meshcat', 'wamopt.robot') if m in sys.modules]\n"
        "print(bad)\n"
        "assert wamopt.RobotModel.__name__ == 'RobotModel'\n"
    )
    assert _run(code) == "[]"


def test_import_wamopt_loads_no_heavy_library():
    """``import wamopt`` (and listing its exports) loads neither numba nor scipy nor a robot
    or viewer library: the exports load on first use."""
    code = (
        "import sys, wamopt\n"
        "names = sorted(wamopt.__all__)\n"
        "heavy = ('numba', 'scipy', 'pinocchio', 'fcl', 'meshcat', 'matplotlib')\n"
        "print([m for m in sys.modules if m.split('.')[0] in heavy])\n"
    )
    assert _run(code) == "[]"


def test_the_view_command_loads_no_viewer_library():
    code = (
        "import sys, wamopt, wamopt.cli, wamopt.robot\n"
        "import wamopt.scenario\n"
        "wamopt.cli.build_parser()\n"
        "import wamopt.viz.cli\n"
        "heavy = ('meshcat', 'wamopt.viz.viewer', 'wamopt.viz.scene', 'wamopt.viz.robot')\n"
        "print([m for m in sys.modules if m.startswith(heavy)])\n"
    )
    assert _run(code) == "[]"


# --- the checker itself, on planted trees ---------------------------------------------------


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        f = tmp_path / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(textwrap.dedent(text))
    return tmp_path


PLANTED_LAYERS = ((("pkg.low",),), (("pkg.high", "pkg"),))


def test_checker_reports_a_circle_through_a_function_level_import(tmp_path):
    root = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/low/__init__.py": "",
            "pkg/low/a.py": "from pkg.low import b\n",
            "pkg/low/b.py": "def f():\n    from pkg.low.a import x\n",
        },
    )
    edges, _ = imports(root, "pkg")
    assert circles(edges) == [["pkg.low.a", "pkg.low.b"]]


def test_checker_reports_an_upward_import_and_exempts_type_only_ones(tmp_path):
    root = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/low.py": """\
                from typing import TYPE_CHECKING
                if TYPE_CHECKING:
                    from pkg.high import Thing
                def f():
                    import pkg.high
            """,
            "pkg/high.py": "from . import low\n",
        },
    )
    edges, _ = imports(root, "pkg")
    assert layer_violations(edges, PLANTED_LAYERS) == [
        "pkg.low:5 imports pkg.high (a higher layer)"
    ]
    # low -> high (runtime and type-only) with high -> low: one circle
    assert circles(edges) == [["pkg.high", "pkg.low"]]
    # the type-only import alone breaks no layer and closes the circle only with high -> low
    (tmp_path / "pkg/low.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.high import Thing\n"
    )
    edges, _ = imports(root, "pkg")
    assert layer_violations(edges, PLANTED_LAYERS) == []
    assert circles(edges) == [["pkg.high", "pkg.low"]]
    (tmp_path / "pkg/high.py").write_text("x = 1\n")
    edges, _ = imports(root, "pkg")
    assert circles(edges) == []


def test_checker_reports_imports_between_units_of_one_layer(tmp_path):
    root = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "from pkg.b import y\n",
            "pkg/b.py": "y = 1\n",
        },
    )
    layers = ((("pkg.a",), ("pkg.b",)), (("pkg",),))
    edges, _ = imports(root, "pkg")
    assert layer_violations(edges, layers) == ["pkg.a:1 imports pkg.b (another unit of its layer)"]


def test_the_top_level_exports_every_stage_name_and_every_error():
    import wamopt
    import wamopt.deformation
    import wamopt.errors

    assert set(wamopt.deformation.__all__) <= set(wamopt.__all__)
    assert set(wamopt.errors.__all__) <= set(wamopt.__all__)
    assert "InfeasibleError" in wamopt.__all__
    for name in wamopt.__all__:
        assert getattr(wamopt, name) is not None, name
    assert wamopt.lte is wamopt.deformation.lte and callable(wamopt.lte)
