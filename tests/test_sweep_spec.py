"""Sweep files: deterministic grid expansion, stable point ids, clear errors for bad files."""

from __future__ import annotations

from pathlib import Path

import pytest

from wamopt.errors import InputError
from wamopt.sweep import SweepFileError, load_sweep, parse_sweep, point_id

ROOT = Path(__file__).resolve().parents[1]
BASE = str(ROOT / "scenarios" / "wam4_ball.toml")


def test_grid_expansion_is_deterministic_repeat_outermost_first_key_slowest():
    data = {
        "kind": "deformation",
        "repeats": 2,
        "fixed": {"inner": 1},
        "grid": {"method": ["lte", "arap"], "n": [50, 100, 200]},
    }
    spec = parse_sweep(data, name="g")
    got = [(p.params["repeat"], p.params["method"], p.params["n"]) for p in spec.points]
    want = [(r, m, n) for r in (0, 1) for m in ("lte", "arap") for n in (50, 100, 200)]
    assert got == want
    assert [p.index for p in spec.points] == list(range(12))
    assert spec.varying == ("method", "n")
    again = parse_sweep(data, name="g")
    assert [p.id for p in again.points] == [p.id for p in spec.points]
    assert len({p.id for p in spec.points}) == 12


def test_point_id_depends_on_parameters_not_on_key_order():
    a = point_id("deformation", {"n": 100, "method": "lte"})
    b = point_id("deformation", {"method": "lte", "n": 100})
    c = point_id("deformation", {"method": "lte", "n": 101})
    d = point_id("scenario", {"method": "lte", "n": 100})
    assert a == b and a != c and a != d
    assert len(a) == 16 and int(a, 16) >= 0


def test_list_points_combine_with_the_grid():
    data = {
        "kind": "deformation",
        "points": [{"method": "lte"}, {"method": "multires", "n_support": 12}],
        "grid": {"n": [60, 80]},
    }
    spec = parse_sweep(data, name="l")
    got = [(p.params["method"], p.params.get("n_support"), p.params["n"]) for p in spec.points]
    assert got == [("lte", None, 60), ("lte", None, 80), ("multires", 12, 60), ("multires", 12, 80)]


def test_scenario_sweep_file_resolves_its_base(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(f'kind = "scenario"\nbase = "{BASE}"\n[grid]\n"optimizer.step" = [0.01, 0.02]\n')
    spec = load_sweep(f)
    assert spec.name == "s" and spec.base == Path(BASE).resolve()
    assert [p.params for p in spec.points] == [
        {"optimizer.step": 0.01},
        {"optimizer.step": 0.02},
    ]


@pytest.mark.parametrize(
    ("text", "argument", "fragment"),
    [
        ('kind = "deformation"\n[grid]\nn = []\n', "grid.n", "empty grid"),
        ('kind = "deformation"\n[grid]\nmethd = ["lte"]\n', "methd", "one of"),
        ('kind = "deformation"\ncolour = 1\n[grid]\nn = [50]\n', "colour", "one of"),
        ('kind = "deformation"\n[grid]\nmethod = ["lte"]\nn_support = [9]\n', "n_support",
         "no 'n_support' for method 'lte'"),
        ('kind = "deformation"\n[grid]\nmethod = ["fancy"]\n', "method", "'multires'"),
        ('kind = "deformation"\n[grid]\nn = 5\n', "grid.n", "a list"),
        ('kind = "deformation"\n', "grid", "empty sweep"),
        ('kind = "robot"\n[grid]\nn = [50]\n', "kind", "'scenario'"),
        ('kind = "deformation"\nfigures = ["fig9"]\n[grid]\nn = [50]\n', "figures[0]", "timing"),
        ('kind = "scenario"\n[grid]\n"optimizer.step" = [0.1]\n', "base", "missing"),
        (f'kind = "scenario"\nbase = "{BASE}"\n[grid]\n"optimizer.e_prime_limt" = [0.1]\n',
         "optimizer.e_prime_limt", "did you mean 'optimizer.e_prime_limit'"),
        (f'kind = "scenario"\nbase = "{BASE}"\n[grid]\n"optimizer.step" = [-1.0]\n',
         "optimizer.step", "a number in"),
        ("kind = \n", None, "valid TOML"),
    ],
)  # fmt: skip
def test_bad_sweep_files_raise_input_errors_naming_the_key(tmp_path, text, argument, fragment):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(InputError) as info:
        load_sweep(f)
    if argument is not None:
        assert info.value.argument == argument
    assert fragment in str(info.value)


def test_missing_sweep_file_is_a_sweep_file_error(tmp_path):
    with pytest.raises(SweepFileError, match="not found"):
        load_sweep(tmp_path / "nope.toml")


def test_shipped_sweeps_validate():
    files = sorted((ROOT / "scenarios" / "sweeps").glob("*.toml"))
    assert files, "scenarios/sweeps/ ships the paper sweeps"
    for f in files:
        spec = load_sweep(f)
        assert spec.points and spec.figures, f.name
