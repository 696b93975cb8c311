"""Parameter sweeps: ``wamopt sweep SWEEP.toml``.

:mod:`.spec` (sweep file schema, validation, deterministic grid) → :mod:`.tasks` (what one
point runs; picklable top-level functions) → :mod:`.engine` (one atomic record per point,
resume, local process pool or Dask, progress bar) → :mod:`.report` (tables and pages).
:mod:`.records` holds the record and sweep-document formats and the output folder's
preparation, :mod:`.figures` the paper's figures (:data:`~wamopt.sweep.figures.FIGURES`).
Imports run one way: spec → figures; report → records, figures; engine → records, spec,
tasks, report.
"""

from wamopt.errors import SchedulerError, SchedulerLostError, SweepFileError, SweepStateError
from wamopt.sweep.engine import SweepOutcome, run_sweep
from wamopt.sweep.records import load_records, load_sweep_document, scan_records
from wamopt.sweep.report import write_report
from wamopt.sweep.spec import Point, SweepSpec, load_sweep, parse_sweep, point_id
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
