"""Parameter sweeps: ``wamopt sweep SWEEP.toml``.

:mod:`.spec` (sweep file schema, validation, deterministic grid) → :mod:`.tasks` (what one
point runs; picklable top-level functions) → :mod:`.engine` (one atomic record per point,
resume, local process pool or Dask, progress bar) → :mod:`.report` (tables, figures,
``report.md`` and ``report.html``).
"""

from wamopt.errors import SchedulerLostError
from wamopt.sweep.engine import (
    SchedulerError,
    SweepOutcome,
    SweepStateError,
    load_records,
    load_sweep_document,
    run_sweep,
    scan_records,
)
from wamopt.sweep.report import write_report
from wamopt.sweep.spec import Point, SweepFileError, SweepSpec, load_sweep, parse_sweep, point_id
from wamopt.sweep.tasks import run_point

__all__ = [
    "Point",
    "SchedulerError",
    "SchedulerLostError",
    "SweepFileError",
    "SweepOutcome",
    "SweepSpec",
    "SweepStateError",
    "load_records",
    "load_sweep",
    "load_sweep_document",
    "parse_sweep",
    "point_id",
    "run_point",
    "run_sweep",
    "scan_records",
    "write_report",
]
