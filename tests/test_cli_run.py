"""``wamopt run``: exit codes, messages, outputs, atomic result folder."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _scenarios import SMALL

from wamopt.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    f = tmp_path / name
    f.write_text(text)
    return f


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("run")
    f = _write(tmp, SMALL)
    out = tmp / "out"
    rc = main(["run", str(f), "--out", str(out), "--set", "optimizer.max_iterations=12"])
    return rc, out


def test_success_writes_every_result(small_run, capsys):
    rc, out = small_run
    assert rc == 0
    r = json.loads((out / "result.json").read_text())
    for key in (
        "scenario", "urdf", "ee_frame", "times", "path_initial", "path_optimized", "q_initial",
        "q_optimized", "support_indices", "waypoint_indices", "obstacles", "safety_margin",
        "cost_initial", "cost_final", "e_prime", "e_prime_limit", "min_distance",
        "collision_free", "tracking_error_max", "iterations", "timing",
    ):  # fmt: skip
        assert key in r, key
    n = len(r["times"])
    assert n == 60
    assert np.shape(r["path_optimized"]) == (n, 3) and np.shape(r["q_optimized"]) == (n, 4)
    assert r["scenario"] == "small" and r["ee_frame"] == "tool"
    assert r["collision_free"] is True and r["min_distance"] > r["safety_margin"]
    assert r["e_prime"] <= r["e_prime_limit"]
    assert r["cost_final"] < r["cost_initial"]
    assert r["iterations"] <= 12  # the --set override took effect
    assert r["waypoint_indices"] == [0, n - 1]
    assert r["obstacles"] == [{"center": [0.65, 0.0, 0.45], "radius": 0.06}]
    assert "total_s" in r["timing"] and "optimisation_s" in r["timing"]
    for f in ("path_initial.csv", "path_optimized.csv", "q_initial.csv", "q_optimized.csv",
              "optimization.png"):  # fmt: skip
        assert (out / f).stat().st_size > 0
    P = np.loadtxt(out / "path_optimized.csv", delimiter=",", skiprows=1)
    assert np.allclose(P[:, 1:], r["path_optimized"])
    assert not list(out.parent.glob(".out.*"))  # no temporary folders left


def test_the_garbage_collector_is_back_on_after_a_run(tmp_path):
    """``wamopt run`` turns Python's cyclic collector off while it runs, not for its caller."""
    import gc

    f = _write(tmp_path, SMALL)
    args = ["run", str(f), "--out", str(tmp_path / "o"), "--no-plot", "--quiet"]
    assert gc.isenabled()
    assert main([*args, "--set", "optimizer.max_iterations=2"]) == 0
    assert gc.isenabled() and gc.get_freeze_count() == 0
    gc.disable()  # a caller's own choice stays
    try:
        assert main([*args, "--set", "optimizer.max_iterations=2"]) == 0
        assert not gc.isenabled()
    finally:
        gc.enable()


def _without_and_with_lean_import(code: str) -> tuple[list, list]:
    """What ``code`` prints (JSON) in a fresh interpreter, without and with an argument
    (``code`` calls the lean SciPy import when it has one)."""
    run = [sys.executable, "-c", code]
    return tuple(
        json.loads(subprocess.run([*run, *extra], capture_output=True, text=True).stdout)
        for extra in ([], ["lean"])
    )


def test_a_run_imports_scipy_without_its_docstring_notes_and_unused_numpy_modules():
    """``wamopt run`` imports SciPy without the array-API notes SciPy appends to docstrings
    and without the numpy submodules its array-API layer would import (in a fresh
    interpreter): the docstrings otherwise begin as SciPy's (unparsed: laid out as
    written), the functions are the same, so is SciPy's table of their array-API support
    for every module imported (the lean import loads fewer: the next test), and those
    numpy submodules import when used, in numpy's namespace and in SciPy's copy."""
    code = (
        "import json, sys; from wamopt._lean_import import lean_scipy_import as lean; "
        "lean() if len(sys.argv) > 1 else None; import numpy as np, scipy.optimize as o; "
        "from scipy._lib._array_api import xp_capabilities_table as t; d = o.rosen.__doc__; "
        "unused = [m in sys.modules for m in ('numpy.f2py', 'numpy.testing', 'numpy.ma')]; "
        "from scipy._lib.array_api_compat import numpy as xnp; "
        "name = lambda f: getattr(f, '__module__', 'numpy') + '.' + f.__name__; "
        "table = {name(f): repr(sorted(c.items())) for f, c in t.items()}; "
        "print(json.dumps([unused, 'Array API Standard Support' in d, d.split()[:40], "
        "o.rosen([1.0, 1.0]), xnp.ma.MaskedArray is np.ma.MaskedArray, "
        "callable(np.f2py.run_main), callable(np.testing.assert_equal), table, "
        "sorted(sys.modules)]))"
    )
    plain, lean = _without_and_with_lean_import(code)
    assert plain[:2] == [[True, True, True], True]
    assert lean[:2] == [[False, False, False], False]
    assert plain[2:7] == lean[2:7] and lean[4:7] == [True, True, True]
    (plain_table, _), (lean_table, lean_modules) = plain[7:], lean[7:]
    assert lean_table and all(plain_table.get(k) == v for k, v in lean_table.items())
    for name in set(plain_table) - set(lean_table):  # only from modules not imported
        assert name.rsplit(".", 1)[0] not in lean_modules, name


def test_a_run_imports_scipy_optimize_without_linprog_and_shgo_until_they_are_called():
    """With the lean import (a fresh interpreter) ``scipy.optimize`` imports without the
    modules of ``linprog`` and ``shgo`` (nor ``scipy.fft`` and ``scipy.spatial``, which
    only they bring); their first calls import them and answer as without it, and the real
    functions then take the stand-ins' places."""
    code = (
        "import json, sys; from wamopt._lean_import import lean_scipy_import as lean; "
        "lean() if len(sys.argv) > 1 else None; import scipy.optimize as o; "
        "mods = ('scipy.optimize._linprog', 'scipy.optimize._shgo', 'scipy.fft', "
        "'scipy.spatial'); before = [m in sys.modules for m in mods]; "
        "lp = o.linprog([1.0, 2.0], A_ub=[[-1.0, -1.0]], b_ub=[-1.0]); "
        "sh = o.shgo(lambda x: (x[0] - 0.3) ** 2, [(0.0, 1.0)]); "
        "print(json.dumps([before, lp.x.tolist(), lp.fun, sh.x.tolist(), "
        "o.linprog.__module__, o.shgo.__module__, [m in sys.modules for m in mods[:2]]]))"
    )
    plain, lean = _without_and_with_lean_import(code)
    assert plain[0] == [True, True, True, True] and lean[0] == [False, False, False, False]
    assert lean[1:] == plain[1:]
    assert lean[4:] == ["scipy.optimize._linprog", "scipy.optimize._shgo", [True, True]]


def test_progress_and_summary_are_printed(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    rc = main(["run", str(f), "--out", str(tmp_path / "o"), "--no-plot",
               "--set", "optimizer.max_iterations=2"])  # fmt: skip
    out = capsys.readouterr().out
    assert rc == 0
    assert "iter" in out and "E_prime" in out and "min dist" in out
    assert "c_tau final" in out and "collision-free (python-fcl)" in out


def test_deterministic(tmp_path):
    f = _write(tmp_path, SMALL)
    docs = []
    for k in range(2):
        assert main(["run", str(f), "--out", str(tmp_path / f"o{k}"), "--no-plot", "--quiet",
                     "--set", "optimizer.max_iterations=5"]) == 0  # fmt: skip
        r = json.loads((tmp_path / f"o{k}" / "result.json").read_text())
        docs.append((r["path_optimized"], r["cost_final"], r["iterations"]))
    assert docs[0] == docs[1]


@pytest.mark.parametrize(
    ("text", "overrides", "needle"),
    [
        (SMALL + "\n[optimiser]\nstep = 1\n", [], "did you mean 'optimizer'"),
        (SMALL, ["optimizer.stepp=0.1"], "did you mean 'optimizer.step'"),
        (SMALL, ["safety_margin=-1"], "safety_margin"),
        (SMALL.replace("samples = 60", "samples = = 60"), [], "line 5"),
        (
            SMALL.replace(
                'name = "small"', 'name = "small"\n[robot]\nurdf = "nope.urdf"\nee_frame = "tool"'
            ),
            [],
            "urdf",
        ),
    ],
)
def test_bad_input_exits_2_with_one_message(tmp_path, capsys, text, overrides, needle):
    f = _write(tmp_path, text)
    out = tmp_path / "out"
    args = ["run", str(f), "--out", str(out)]
    for o in overrides:
        args += ["--set", o]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("wamopt: error:") and needle in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_missing_file_exits_2(tmp_path, capsys):
    assert main(["run", str(tmp_path / "none.toml")]) == 2
    assert "not found" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (
            "[[obstacles]]\ncenter = [0.55, -0.35, 0.45]\nradius = 0.05\n",
            "covers the fixed waypoint",
        ),
        ("[[waypoints.via]]\ntime = 2.0\nposition = [2.0, 0.0, 0.5]\n", "unreachable"),
        ("[[obstacles]]\ncenter = [0.0, 0.0, 0.5]\nradius = 0.12\n", "obstacle"),
    ],
)
def test_infeasible_exits_1_without_result_folder(tmp_path, capsys, extra, needle):
    text = SMALL.replace("[deformation]", extra + "[deformation]")
    f = _write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--set", "optimizer.init_rounds=3"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("wamopt: error:") and needle in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_e_prime_limit_below_the_start_exits_1(tmp_path, capsys):
    f = _write(tmp_path, SMALL)
    assert main(["run", str(f), "--out", str(tmp_path / "o"),
                 "--set", "optimizer.e_prime_limit=1e-9"]) == 1  # fmt: skip
    assert "raise the limit" in capsys.readouterr().err


def test_a_failed_run_keeps_an_existing_result_folder(tmp_path, small_run):
    f = _write(tmp_path, SMALL)
    out = tmp_path / "keep"
    assert main(["run", str(f), "--out", str(out), "--no-plot", "--quiet",
                 "--set", "optimizer.max_iterations=1"]) == 0  # fmt: skip
    before = (out / "result.json").read_text()
    assert main(["run", str(f), "--out", str(out), "--set", "optimizer.e_prime_limit=1e-9"]) == 1
    assert (out / "result.json").read_text() == before


def test_console_script_no_traceback(tmp_path):
    f = _write(tmp_path, "[path]\nsamples = 'many'\n")
    p = subprocess.run(
        [sys.executable, "-m", "wamopt.cli", "run", str(f)], capture_output=True, text=True
    )
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "path.samples" in p.stderr


def test_options_lists_the_schema(capsys):
    assert main(["run", "--options"]) == 0
    out = capsys.readouterr().out
    assert "[optimizer]" in out and "e_prime_limit = 0.01" in out


def test_no_scenario_exits_2(capsys):
    assert main(["run"]) == 2
    assert "SCENARIO" in capsys.readouterr().err


def test_no_obstacles_gives_strict_json(tmp_path):
    text = SMALL.split("[[obstacles]]")[0] + "[deformation]\nn_support = 8\n"
    f = _write(tmp_path, text)
    out = tmp_path / "o"
    assert main(["run", str(f), "--out", str(out), "--no-plot",
                 "--set", "optimizer.max_iterations=3"]) == 0  # fmt: skip
    r = json.loads((out / "result.json").read_text(), parse_constant=_reject)
    assert r["min_distance"] is None and r["collision_free"] is True
    assert r["obstacles"] == [] and r["initialisation_rounds"] == 0


def _reject(name):
    raise ValueError(f"non-standard JSON constant {name}")


def test_summary_names_the_demonstrations_distance_not_a_guess(tmp_path, capsys):
    """The summary prints the demonstrated motion's python-fcl distance, not "(colliding)":
    negative where the demonstration hits the ball, "no obstacles" where there is none."""
    f = _write(tmp_path, SMALL)
    assert main(["run", str(f), "--out", str(tmp_path / "a"), "--no-plot", "--quiet"]) == 0
    out = capsys.readouterr().out
    r = json.loads((tmp_path / "a" / "result.json").read_text())
    assert r["min_distance_demonstrated"] < 0  # SMALL's demonstration hits the ball
    shown = re.search(r"min distance demonstrated \[m\] +(\S+)", out)
    assert shown and float(shown[1]) == round(r["min_distance_demonstrated"], 4)
    assert "colliding" not in out
    free = _write(tmp_path, SMALL.split("[[obstacles]]")[0], name="free.toml")
    assert main(["run", str(free), "--out", str(tmp_path / "b"), "--no-plot", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"min distance demonstrated \[m\] +no obstacles", out)
    assert "colliding" not in out


def test_closed_output_pipe_stops_silently_with_141(tmp_path):
    """``wamopt run … | head -1``: the reader is gone after the first line; the command ends
    with SIGPIPE's status and without a traceback, leaving a whole result or none."""
    f = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "wamopt.cli", "run", str(f), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.readline()  # the scenario line, then the reader goes away
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(120) == 141
    assert err == ""
    assert not out.exists() or (out / "result.json").is_file()
