"""Sweep reports: the parameter table, the result table and figures, as Markdown and HTML.

:func:`write_report` reads ``OUT/sweep.json`` and ``OUT/records/`` and writes
``OUT/report.md``, ``OUT/report.html`` and ``OUT/figures/<figure>.png`` (the pages refer to
the PNGs by relative path, so the folder can be moved or published as is).

The figures (the sweep file's ``figures``) are :data:`wamopt.sweep.figures.FIGURES`.
"""

from __future__ import annotations

import html
import json
import math
import os
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

from wamopt.io import write_text
from wamopt.sweep.figures import FIGURES, MEASURES, speedups
from wamopt.sweep.records import load_records, load_sweep_document

__all__ = ["RESULT_COLUMNS", "aggregate", "write_index", "write_report"]

#: Result columns shown in the result table, per point kind (when present).
RESULT_COLUMNS = {
    "deformation": (
        "time_median_s",
        "E1",
        "E2",
        "E3",
        "E4",
        "constraint_error_m",
        "n_support",
        "support_spacing_cv",
        "support_noise_m",
    ),
    "scenario": (
        "cost_demonstrated",
        "cost_initial",
        "cost_final",
        "e_prime",
        "e_prime_limit",
        "min_distance",
        "iterations",
        "stop_reason",
        "time_total_s",
    ),
}


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.4g}"
    return str(v)


def _key(params: dict[str, Any]) -> str:
    return json.dumps({k: v for k, v in params.items() if k != "repeat"}, sort_keys=True)


def aggregate(points: list[dict], records: dict[str, dict]) -> list[dict[str, Any]]:
    """Group successful records over repeats: one row per distinct parameter set, in point
    order, with ``params``, ``n`` (successful repeats) and ``result`` (each numeric field's
    median over the repeats; non-numeric and array fields from the first repeat)."""
    groups: dict[str, list[dict]] = defaultdict(list)
    order: dict[str, dict] = {}
    for p in points:
        k = _key(p["params"])
        order.setdefault(k, {k2: v for k2, v in p["params"].items() if k2 != "repeat"})
        rec = records.get(p["id"])
        if rec is not None and rec["status"] == "ok":
            groups[k].append(rec["result"])
    rows = []
    for k, params in order.items():
        results = groups.get(k, [])
        if not results:
            continue
        merged = dict(results[0])
        for field_name in results[0]:
            vals = [r.get(field_name) for r in results]
            if all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
                merged[field_name] = statistics.median(vals)
        rows.append({"params": params, "n": len(results), "result": merged})
    return rows


# --- tables and pages ---------------------------------------------------------------------


def _tables(
    doc: dict, records: dict[str, dict]
) -> tuple[list[str], list[list[str]], list[str], list[list[str]]]:
    varying = list(doc["varying"])
    keys = list(dict.fromkeys(k for p in doc["points"] for k in p["params"]))
    pcols = ["#", "id", *keys]
    prow = [
        [str(p["index"]), p["id"], *(_fmt(p["params"].get(k)) for k in keys)] for p in doc["points"]
    ]
    shown = [k for k in ([*varying, "repeat"] if doc["repeats"] > 1 else varying)]
    res_cols = [
        c
        for c in RESULT_COLUMNS[doc["kind"]]
        if any(c in (r.get("result") or {}) for r in records.values())
    ]
    rcols = ["#", *shown, "status", *res_cols, "seconds", "error"]
    rrow = []
    for p in doc["points"]:
        rec = records.get(p["id"])
        params = [_fmt(p["params"].get(k)) for k in shown]
        if rec is None:
            rrow.append([str(p["index"]), *params, "missing", *[""] * len(res_cols), "", ""])
            continue
        res = rec.get("result") or {}
        err = rec.get("error") or {}
        msg = f"{err.get('type')}: {err.get('message')}" if err else ""
        rrow.append(
            [
                str(p["index"]),
                *params,
                rec["status"],
                *(_fmt(res.get(c)) for c in res_cols),
                _fmt(rec.get("seconds")),
                msg[:160],
            ]
        )
    return pcols, prow, rcols, rrow


def _md_table(cols: list[str], rows: list[list[str]]) -> str:
    esc = [[c.replace("|", "\\|") for c in r] for r in rows]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(r) + " |" for r in esc]
    return "\n".join(lines)


def _html_table(cols: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


_CSS = (
    "body{font-family:sans-serif;margin:2em;max-width:1300px}"
    "table{border-collapse:collapse;font-size:13px;margin:1em 0}"
    "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
    "img{max-width:100%;border:1px solid #eee}"
)
#: Sets ``data-images`` on <body> to "N/M" (N of M images decoded) once the page has loaded.
_IMAGE_CHECK = (
    "<script>window.addEventListener('load',function(){var im=document.images,ok=0;"
    "for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;}"
    "document.body.setAttribute('data-images',ok+'/'+im.length);});</script>"
)


def _summary(doc: dict, records: dict[str, dict]) -> str:
    have = [records[p["id"]] for p in doc["points"] if p["id"] in records]
    failed = sum(r["status"] == "failed" for r in have)
    return (
        f"{len(doc['points'])} points, {len(have)} recorded, {failed} failed, "
        f"{len(doc['points']) - len(have)} missing"
    )


def _headline(doc: dict, rows: list[dict]) -> list[str]:
    """Numbers worth a sentence: speed-ups (timing), the E′–c_τ pairs (trade-off)."""
    lines = []
    if "timing" in doc["figures"]:
        for s in speedups(rows):
            lines.append(
                f"{s['label']}: "
                + ", ".join(f"n = {n}: {r:.2g}×" for n, r in zip(s["n"], s["ratio"], strict=True))
            )
    for fig, keys in (("spatial", ("method",)), ("scaling", ("scaling", "iterations"))):
        if fig in doc["figures"]:
            for r in rows:
                res = r["result"]
                label = ", ".join(f"{k} {r['params'].get(k)}" for k in keys if k in r["params"])
                lines.append(f"{label}: " + ", ".join(f"{m} = {res[m]:.3g}" for m in MEASURES))
    if "tradeoff" in doc["figures"]:
        for r in sorted(rows, key=lambda r: r["result"]["e_prime_limit"]):
            res = r["result"]
            lines.append(
                f"E' limit {res['e_prime_limit']:g}: E' = {res['e_prime']:.3g}, "
                f"c_τ {res['cost_initial']:.4g} → {res['cost_final']:.4g}"
            )
    return lines


def write_report(out: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` (and the figures) for the sweep in ``out``.

    Returns
    -------
    (Path, Path)
        The Markdown and HTML files.
    """
    out = Path(out)
    doc = load_sweep_document(out)
    records = load_records(out)
    rows = aggregate(doc["points"], records)
    names = list(doc["figures"]) or ["auto"]
    figures: list[tuple[str, str]] = []
    for name in names:
        if not rows:
            break
        title, fn = FIGURES[name]
        rel = f"figures/{name}.png"
        if name == "auto":
            fn(rows, out / rel, list(doc["varying"]))
        else:
            fn(rows, out / rel)
        figures.append((title, rel))
    pcols, prow, rcols, rrow = _tables(doc, records)
    summary = _summary(doc, records)
    head = _headline(doc, rows)
    title = f"Sweep {doc['name']}"
    md = [f"# {title}", ""]
    if doc.get("description"):
        md += [doc["description"], ""]
    md += [
        f"Kind: {doc['kind']}"
        + (f", base scenario `{Path(doc['base']).name}`" if doc.get("base") else "")
        + f". {summary}.",
        "",
    ]
    if head:
        md += [*(f"* {h}" for h in head), ""]
    for ftitle, rel in figures:
        md += [f"## {ftitle}", "", f"![{ftitle}]({rel})", ""]
    md += [
        "## Results",
        "",
        _md_table(rcols, rrow),
        "",
        "## Parameters",
        "",
        _md_table(pcols, prow),
        "",
    ]
    md_path = write_text(out / "report.md", "\n".join(md))
    body = [f"<h1>{html.escape(title)}</h1>"]
    if doc.get("description"):
        body.append(f"<p>{html.escape(doc['description'])}</p>")
    body.append(f"<p>Kind: {html.escape(doc['kind'])}. {html.escape(summary)}.</p>")
    if head:
        body.append("<ul>" + "".join(f"<li>{html.escape(h)}</li>" for h in head) + "</ul>")
    for ftitle, rel in figures:
        body.append(
            f'<h2>{html.escape(ftitle)}</h2><img src="{html.escape(rel)}" '
            f'alt="{html.escape(ftitle)}">'
        )
    body += [
        "<h2>Results</h2>",
        _html_table(rcols, rrow),
        "<h2>Parameters</h2>",
        _html_table(pcols, prow),
    ]
    page = (
        f'<!DOCTYPE html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f"<style>{_CSS}</style>{_IMAGE_CHECK}</head><body>{''.join(body)}</body></html>\n"
    )
    html_path = write_text(out / "report.html", page)
    return md_path, html_path


def write_index(out: str | os.PathLike, folders: list[str], command: str = "") -> Path:
    """Write ``out/README.md``: for each sweep folder (relative to ``out``) its description,
    headline numbers and figures, with a link to its full report. ``command`` is the command
    line that made it (shown at the top)."""
    out = Path(out)
    lines = ["# Sweep reports", ""]
    if command:
        lines += ["Generated by", "", "```bash", command, "```", ""]
    for rel in folders:
        doc = load_sweep_document(out / rel)
        records = load_records(out / rel)
        rows = aggregate(doc["points"], records)
        lines += [f"## {doc['name']}", ""]
        if doc.get("description"):
            lines += [doc["description"], ""]
        lines += [
            f"{_summary(doc, records)}. Full report: [{rel}/report.md]({rel}/report.md) "
            f"([html]({rel}/report.html)).",
            "",
        ]
        lines += [f"* {h}" for h in _headline(doc, rows)]
        lines += [""] if _headline(doc, rows) else []
        for name in doc["figures"] or ["auto"]:
            if (out / rel / "figures" / f"{name}.png").is_file():
                lines += [f"![{FIGURES[name][0]}]({rel}/figures/{name}.png)", ""]
    return write_text(out / "README.md", "\n".join(lines))
