"""Sweep records and the sweep document: their formats, reading, checking, and the
preparation of an output folder.

Output folder layout::

    OUT/sweep.json              the expanded sweep (points, ids, parameters), SWEEP_FORMAT
    OUT/records/<id>.json       one record per finished point (ok or failed), RECORD_FORMAT
    OUT/report.md, report.html  written by :mod:`wamopt.sweep.report`
    OUT/figures/*.png

A record's name is its point's stable id (:func:`wamopt.sweep.spec.point_id`). What is not
a complete record counts as missing: a file ``records/*.json`` that is not a regular file,
not UTF-8 JSON or lacks a record's fields is renamed to ``NAME.bad-<UTC time>`` by
:func:`prepare_out` (with one line on stderr), so its point runs again. A damaged
``sweep.json`` stops a resume with an :class:`~wamopt.errors.InputError` before anything
in the folder changes.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import stat
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wamopt.errors import InputError, SweepStateError
from wamopt.io import write_json
from wamopt.outputs import SWEEP, check_output_dir

if TYPE_CHECKING:
    from wamopt.sweep.spec import Point, SweepSpec

__all__ = [
    "RECORD_FORMAT",
    "SWEEP_FORMAT",
    "check_out",
    "load_records",
    "load_sweep_document",
    "make_record",
    "prepare_out",
    "scan_records",
    "sweep_document",
]

#: Layout version of a record file.
RECORD_FORMAT = "wamopt-sweep-record/1"
#: Layout version of ``sweep.json``.
SWEEP_FORMAT = "wamopt-sweep/1"


def make_record(spec: SweepSpec, point: Point, body: dict[str, Any]) -> dict[str, Any]:
    return {
        "format": RECORD_FORMAT,
        "sweep": spec.name,
        "id": point.id,
        "index": point.index,
        "kind": point.kind,
        "params": point.params,
        **body,
        "finished_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


def sweep_document(spec: SweepSpec) -> dict[str, Any]:
    return {
        "format": SWEEP_FORMAT,
        "name": spec.name,
        "description": spec.description,
        "kind": spec.kind,
        "source": str(spec.source) if spec.source else None,
        "base": str(spec.base) if spec.base else None,
        "repeats": spec.repeats,
        "store_paths": spec.store_paths,
        "max_workers": spec.max_workers,
        "figures": list(spec.figures),
        "varying": list(spec.varying),
        "points": [{"index": p.index, "id": p.id, "params": p.params} for p in spec.points],
    }


def _read_json(path: Path) -> Any:
    """The JSON value in the regular file ``path``.

    Raises
    ------
    ValueError
        Why it cannot be read: not a regular file, unreadable, not UTF-8 or invalid JSON.
    """
    try:
        # lstat, not open, decides: opening a FIFO blocks, a symlink may point anywhere
        if not stat.S_ISREG(os.lstat(path).st_mode):
            raise ValueError("not a regular file")
        # O_NONBLOCK | O_NOFOLLOW: a file swapped for a FIFO or a link since lstat cannot hang
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise ValueError("not a regular file")
            data = fh.read()
    except OSError as exc:
        raise ValueError(f"cannot read it: {exc.strerror or exc}") from None
    try:
        return json.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ValueError("not UTF-8 text") from None
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"invalid JSON: {exc}") from None


def _check_record(rec: Any, name: str) -> dict[str, Any]:
    """``rec`` if it is a complete record named ``name`` (a point id), else ValueError."""
    if not isinstance(rec, dict) or rec.get("format") != RECORD_FORMAT:
        raise ValueError(f"not a {RECORD_FORMAT!r} record")
    if rec.get("id") != name:
        raise ValueError(f"its id is {rec.get('id')!r}, its name {name!r}")
    if rec.get("status") not in ("ok", "failed"):
        raise ValueError(f"status {rec.get('status')!r} is neither 'ok' nor 'failed'")
    if not isinstance(rec.get("params"), dict) or not isinstance(rec.get("index"), int):
        raise ValueError("params or index missing")
    if rec["status"] == "ok" and not isinstance(rec.get("result"), dict):
        raise ValueError("an 'ok' record without a result")
    return rec


def scan_records(out: str | os.PathLike) -> tuple[dict[str, dict[str, Any]], dict[Path, str]]:
    """The records in ``out/records`` by point id, and the damaged files named like a record
    (``*.json``) with why each cannot be used (any file that is not a complete record:
    not a regular file, not UTF-8, invalid JSON, fields missing or wrong)."""
    records: dict[str, dict[str, Any]] = {}
    damaged: dict[Path, str] = {}
    folder = Path(out) / "records"
    if not folder.is_dir():
        return records, damaged
    for f in sorted(folder.glob("*.json")):
        try:
            records[f.stem] = _check_record(_read_json(f), f.stem)
        except ValueError as exc:
            damaged[f] = str(exc)
    return records, damaged


def load_records(out: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """The records in ``out/records`` by point id (damaged files skipped, see
    :func:`scan_records`)."""
    return scan_records(out)[0]


def load_sweep_document(out: str | os.PathLike) -> dict[str, Any]:
    """The sweep document ``out/sweep.json`` written by :func:`run_sweep`.

    Raises
    ------
    InputError
        It is missing, not a regular file, damaged (truncated, not JSON) or not a sweep
        document; the message names the file and the expected form.
    """
    path = Path(out) / "sweep.json"
    expected = f"a sweep document written by wamopt sweep (a JSON object, format {SWEEP_FORMAT!r})"
    if not os.path.lexists(path):
        raise InputError(str(path), expected, detail="not found")
    try:
        doc = _read_json(path)
    except ValueError as exc:
        raise InputError(str(path), expected, detail=str(exc)) from None
    if not isinstance(doc, dict) or doc.get("format") != SWEEP_FORMAT:
        kind = f"format {doc.get('format')!r}" if isinstance(doc, dict) else type(doc).__name__
        raise InputError(str(path), expected, detail=f"it holds {kind}")
    if not isinstance(doc.get("points"), list):
        raise InputError(str(path), expected, detail="its 'points' list is missing")
    return doc


def _set_aside(path: Path, why: str) -> Path:
    """Rename the damaged record ``path`` to ``NAME.bad-<UTC time>`` (no longer ``*.json``,
    so never read as a record again; kept for inspection) and say so in one line on
    stderr."""
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    aside = path.with_name(f"{path.name}.bad-{stamp}")
    n = 1
    while os.path.lexists(aside):  # os.rename would replace it silently
        aside = path.with_name(f"{path.name}.bad-{stamp}-{n}")
        n += 1
    os.rename(path, aside)
    print(
        f"wamopt: warning: damaged record {path} ({why}) renamed to {aside.name}; "
        "its point runs again",
        file=sys.stderr,
        flush=True,
    )
    return aside


def check_out(
    spec: SweepSpec, out: str | os.PathLike, resume: bool
) -> tuple[dict[str, dict[str, Any]], dict[Path, str]]:
    """Check, changing nothing, that ``spec`` may run into ``out``: the output-safety rule
    of :mod:`wamopt.outputs` (new, empty or a sweep folder), no records without ``resume``,
    and with ``resume`` a readable ``sweep.json`` of the same sweep. Returns the valid
    records by id and the damaged record files with the reason."""
    out = Path(out)
    records, damaged = scan_records(out)
    if records and not resume:
        raise SweepStateError(
            "--out",
            "an empty or new folder, or --resume",
            str(out),
            detail=f"it holds {len(records)} records of a sweep",
        )
    if resume and os.path.lexists(out / "sweep.json"):
        old = load_sweep_document(out)  # a damaged sweep.json is named here
        if old.get("name") != spec.name or old.get("kind") != spec.kind:
            raise SweepStateError(
                "--out",
                f"the folder of sweep {spec.name!r}",
                str(out),
                detail=f"it holds sweep {old.get('name')!r}",
            )
    check_output_dir(out, SWEEP)
    return records, damaged


def prepare_out(spec: SweepSpec, out: Path, resume: bool) -> dict[str, dict[str, Any]]:
    """:func:`check_out`, then set damaged records aside, remove stale temporary files (of
    writes a kill interrupted) and write ``sweep.json``; returns the existing records."""
    records, damaged = check_out(spec, out, resume)
    for path, why in damaged.items():
        _set_aside(path, why)
    records_dir = out / "records"
    records_dir.mkdir(parents=True, exist_ok=True)
    for tmp in records_dir.glob(".*.tmp"):
        tmp.unlink(missing_ok=True)
    write_json(out / "sweep.json", sweep_document(spec))
    return records
