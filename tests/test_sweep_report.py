"""Sweep reports: tables and figures in report.md / report.html, and the page in a real
(headless Chromium) browser with every image loaded."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest
from PIL import Image

from wamopt.sweep import parse_sweep, run_sweep, write_report
from wamopt.sweep.report import aggregate
from wamopt.viz import browser

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def timing_report(tmp_path_factory) -> Path:
    """A tiny Fig. 4 + Fig. 5 sweep (3 methods × 2 sizes × 2 repeats), run in process."""
    out = tmp_path_factory.mktemp("timing")
    spec = parse_sweep(
        {
            "name": "tiny_timing",
            "kind": "deformation",
            "repeats": 2,
            "store_paths": True,
            "figures": ["timing", "spatial"],
            "fixed": {"inner": 1},
            "grid": {"method": ["lte", "multires", "arap"], "n": [60, 120]},
        },
        name="t",
    )
    run_sweep(spec, out, workers=1, progress=False)
    return out


def test_report_files_have_tables_and_figures(timing_report):
    md = (timing_report / "report.md").read_text()
    page = (timing_report / "report.html").read_text()
    assert "12 points, 12 recorded, 0 failed, 0 missing" in md
    assert "## Results" in md and "## Parameters" in md
    assert md.count("| ok |") == 12
    assert "time arap / multires: n = 60:" in md  # the speed-up headline
    imgs = re.findall(r'<img src="([^"]+)"', page)
    assert imgs == ["figures/timing.png", "figures/spatial.png"]
    for rel in imgs:
        assert f"]({rel})" in md
        w, h = Image.open(timing_report / rel).size
        assert w > 300 and h > 200
    assert page.count("<tr>") == 2 + 12 + 12  # two header rows, results, parameters


def test_aggregate_takes_medians_over_repeats(timing_report):
    import json

    from wamopt.sweep import load_records

    doc = json.loads((timing_report / "sweep.json").read_text())
    records = load_records(timing_report)
    rows = aggregate(doc["points"], records)
    assert len(rows) == 6 and all(r["n"] == 2 for r in rows)
    row = rows[0]
    times = sorted(
        rec["result"]["time_median_s"]
        for rec in records.values()
        if rec["params"]["method"] == row["params"]["method"]
        and rec["params"]["n"] == row["params"]["n"]
    )
    assert row["result"]["time_median_s"] == pytest.approx(sum(times) / 2)


def test_report_lists_failed_and_missing_points(tmp_path):
    spec = parse_sweep(
        {"kind": "deformation", "fixed": {"inner": 1}, "grid": {"n": [40, 50]}}, name="m"
    )
    run_sweep(spec, tmp_path, workers=1, progress=False, report=False)
    (tmp_path / "records" / f"{spec.points[0].id}.json").unlink()
    md_path, _ = write_report(tmp_path)
    md = md_path.read_text()
    assert "2 points, 1 recorded, 0 failed, 1 missing" in md
    assert "| missing |" in md


CHROMIUM = browser.chromium_path()
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("CI"), reason="chromium is not installed"
)


def dump_dom(page: Path) -> str:
    """The DOM of ``page`` after load (headless Chromium, fresh profile, no network)."""
    profile = tempfile.mkdtemp(prefix="wamopt-report-")
    try:
        proc = subprocess.run(
            [
                CHROMIUM or "/usr/bin/chromium",  # in CI a missing browser fails here
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                f"--user-data-dir={profile}",
                "--virtual-time-budget=5000",
                "--dump-dom",
                page.resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    assert "<body" in proc.stdout, proc.stderr[-500:]
    return proc.stdout


@needs_chromium
def test_report_html_loads_every_image_in_headless_chromium(timing_report):
    # the page's script sets data-images="<decoded>/<total>" on <body> after load
    m = re.search(r'<body data-images="(\d+)/(\d+)"', dump_dom(timing_report / "report.html"))
    assert m is not None
    assert int(m.group(2)) == 2 and m.group(1) == m.group(2)


@needs_chromium
def test_image_check_reports_a_broken_image(timing_report, tmp_path):
    """The marker is not a constant: a page with a missing PNG reports fewer loaded images."""
    page = (timing_report / "report.html").read_text()
    broken = tmp_path / "report.html"
    broken.write_text(page.replace("figures/spatial.png", "figures/nope.png"))
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "timing.png").write_bytes(
        (timing_report / "figures" / "timing.png").read_bytes()
    )
    assert '<body data-images="1/2"' in dump_dom(broken)


def test_several_sweeps_get_one_index_with_their_figures(tmp_path, capsys):
    from wamopt.cli import main

    a = tmp_path / "a.toml"
    a.write_text(
        'name = "a"\nkind = "deformation"\nfigures = ["spatial"]\n[fixed]\ninner = 1\n'
        'n = 60\n[grid]\nmethod = ["lte", "multires"]\n'
    )
    b = tmp_path / "b.toml"
    b.write_text('name = "b"\nkind = "deformation"\n[fixed]\ninner = 1\n[grid]\nn = [40, 60]\n')
    out = tmp_path / "paper"
    assert main(["sweep", str(a), str(b), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    index = (out / "README.md").read_text()
    assert "## a" in index and "## b" in index
    links = re.findall(r"!\[[^]]*\]\(([^)]+)\)", index)
    assert links == ["a/figures/spatial.png", "b/figures/auto.png"]
    assert all((out / rel).is_file() for rel in links)
    assert "method multires: E1 = " in index
