"""Running a sweep: one record per point, resume, a local process pool or Dask, progress.

The output folder's layout and the record formats are :mod:`wamopt.sweep.records`. A
record is written atomically (temporary file + ``os.replace``) by the coordinating process
as soon as its point finishes. A sweep killed at any moment, even by SIGKILL, holds only
complete records; ``resume=True`` runs exactly the points without one (damaged record
files are set aside first, see :func:`wamopt.sweep.records.prepare_out`). The pool's
workers exit when the sweep's process dies, however it dies. On Dask, a lost scheduler or
one without workers stops the sweep (:class:`~wamopt.errors.SchedulerLostError`) and
leaves the points not run unrecorded.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wamopt.errors import InputError, SchedulerError, SchedulerLostError, WamoptError
from wamopt.io import write_json
from wamopt.sweep.records import make_record, prepare_out
from wamopt.sweep.report import write_report
from wamopt.sweep.spec import Point, SweepSpec
from wamopt.sweep.tasks import run_point

__all__ = ["SweepOutcome", "connect", "run_sweep"]


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did: points in the sweep, run now, skipped (had a record),
    failed (of those run now and before, per the records), and the output folder."""

    total: int
    ran: int
    skipped: int
    failed: int
    out: Path

    def __post_init__(self) -> None:
        if not 0 <= self.ran + self.skipped <= self.total:
            raise InputError("ran + skipped", f"a count in [0, {self.total}]", self.ran)


def _context(spec: SweepSpec) -> dict[str, Any]:
    ctx: dict[str, Any] = {"store_paths": spec.store_paths}
    if spec.kind == "scenario":
        assert spec.base is not None
        ctx.update(
            base_data=spec.base_data, base_dir=str(spec.base.parent), base_name=spec.base.stem
        )
    return ctx


def _watch_parent(parent: int) -> None:
    """Pool worker initializer: exit when the sweep process ``parent`` dies (even by
    SIGKILL, which runs no cleanup in it), instead of living on as an orphan."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    if sys.platform.startswith("linux"):
        import ctypes

        # <linux/prctl.h>: the kernel signals us when the thread that spawned us ends; that is
        # the sweep's thread, which submit() spawns the workers from (spawn context)
        pr_set_pdeathsig = 1
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0) == 0:
            if os.getppid() != parent:  # it died before prctl took effect
                os._exit(1)
            return

    def watch() -> None:  # elsewhere (or if prctl failed): poll
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="wamopt-parent-watch", daemon=True).start()


def _sigterm_raises() -> Callable[[], None]:
    """Make SIGTERM raise ``SystemExit(143)`` in the main thread (so ``finally`` blocks shut
    the pool down) unless a handler is installed already; return the undo function."""
    import signal
    import threading

    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
    ):
        return lambda: None

    def handler(signum: int, frame: Any) -> None:
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
    return lambda: signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _warm_up() -> None:
    """Pool worker task: import what a point needs, once, before it is given points."""
    import wamopt.scenario.runner
    import wamopt.sweep.tasks  # noqa: F401


def default_workers(n_points: int, max_workers: int | None = None) -> int:
    """The default number of local processes for ``n_points`` points: this process, plus
    one pool worker per core that is idle now (cores minus this process minus the 1-minute
    load average, rounded), at most ``max_workers`` and ``n_points`` in all. A worker on a
    busy core only takes CPU from this process, which runs points meanwhile: on a loaded
    machine a sweep runs in process, as fast as ``--workers 1``."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average: assume idle cores
        load = 0.0
    idle = max(0, int(cores - 1 - load + 0.5))
    return max(1, min(1 + idle, max_workers or cores, n_points))


def _local(
    todo: list[Point], ctx: dict[str, Any], workers: int, *, share: bool
) -> Iterator[tuple[Point, dict]]:
    """Run points on ``workers`` local processes (spawned: no forked numba/BLAS threads).

    With ``share``, this process is one of them: it runs points itself beside
    ``workers - 1`` pool workers. A pool worker pays seconds of imports and kernel-cache
    loading before its first point, so it is given points (two at a time, so that it never
    waits for this process) only once it has warmed up; meanwhile this process goes on. A
    small sweep is then never slower than one in process, and a long one uses every core.
    Without ``share`` the pool has ``workers`` workers and this process only coordinates.
    The workers exit when this process dies; SIGTERM and SIGINT stop them at once."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, wait

    queue = deque(todo)
    n_pool = workers - 1 if share else workers
    if n_pool == 0:  # in process: no start-up cost, easier debugging
        while queue:
            p = queue.popleft()
            yield p, run_point(p.kind, p.params, ctx)
        return
    undo = _sigterm_raises()
    pool = ProcessPoolExecutor(
        max_workers=n_pool,
        mp_context=mp.get_context("spawn"),
        initializer=_watch_parent,
        initargs=(os.getpid(),),
    )
    warming = {pool.submit(_warm_up) for _ in range(n_pool)}
    ready = 0  # pool workers that have warmed up
    running: dict[Any, Point] = {}
    finished = False
    try:
        while queue or running:
            for fut in [f for f in warming if f.done()]:
                warming.discard(fut)
                fut.result()  # a worker that cannot even import: the pool is broken
                ready += 1
            while queue and len(running) < 2 * ready:
                p = queue.popleft()
                running[pool.submit(run_point, p.kind, p.params, ctx)] = p
            for fut in [f for f in running if f.done()]:
                yield running.pop(fut), fut.result()
            if queue and share:  # this process takes the next point itself
                p = queue.popleft()
                yield p, run_point(p.kind, p.params, ctx)
            elif running or warming:
                done, _ = wait({*running, *warming}, return_when=FIRST_COMPLETED)
                for fut in done & running.keys():
                    yield running.pop(fut), fut.result()
        finished = True
    finally:
        # interrupted or abandoned: no one takes the running points' results; and a worker
        # still warming up when the points ran out is not waited for
        if not finished or warming:
            for proc in list((pool._processes or {}).values()):  # public API: Python 3.14
                proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        undo()


def connect(address: str, timeout: float = 10.0):
    """A :class:`distributed.Client` of the Dask scheduler at ``address``.

    Raises
    ------
    SchedulerError
        No scheduler answers there within ``timeout`` seconds (or the address is invalid).
    """
    from distributed import Client

    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise SchedulerError(
            "--scheduler",
            "the address of a running Dask scheduler (tcp://HOST:PORT)",
            address,
            detail=f"cannot connect: {type(exc).__name__}: {exc}",
        ) from None


class _ClusterGone(Exception):
    """Raised by :func:`_dask` when the cluster, not a point, stopped the sweep; ``reason``
    and ``detail`` as in :class:`~wamopt.errors.SchedulerLostError`."""

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        self.detail = detail
        super().__init__(reason, detail)


#: Seconds between checks that the cluster still has workers while no point finishes.
_POLL_S = 1.0


def _dask_body(fut) -> dict[str, Any]:
    """The record body of the finished Dask future ``fut``: its result, or a failure if the
    task itself raised (it could not run on the worker, or killed workers repeatedly)."""
    if fut.status != "error":
        return fut.result()
    exc = fut.exception()
    return {
        "status": "failed",
        "result": None,
        "error": {
            "type": type(exc).__name__,
            "message": str(exc),
            "reason": "dask",
            "traceback": None,
        },
        "seconds": None,
        "host": None,
        "pid": None,
    }


def _dask(
    todo: list[Point], ctx: dict[str, Any], client, timeout: float
) -> Iterator[tuple[Point, dict]]:
    """Run points on a Dask distributed cluster through ``client``.

    Raises
    ------
    _ClusterGone
        The scheduler or the connection to it is lost (its futures are cancelled), or the
        cluster has had no worker for ``timeout`` seconds.
    """
    from concurrent.futures import CancelledError

    from distributed import wait

    futures = {
        client.submit(run_point, p.kind, p.params, ctx, key=f"wamopt-{p.id}", pure=False): p
        for p in todo
    }
    pending = set(futures)
    lost = False
    idle_since = None  # since when the cluster has had no worker
    try:
        while pending:
            try:
                done, pending = wait(pending, timeout=_POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished: is anyone working?
                if client.nthreads():
                    idle_since = None
                    continue
                idle_since = idle_since or time.monotonic()
                if time.monotonic() - idle_since >= timeout:
                    raise _ClusterGone(
                        "no_workers",
                        f"no Dask worker on {client.scheduler.address} for {timeout:g} s",
                    ) from None
                continue
            for fut in done:
                if fut.cancelled():  # only the client's lost connection cancels them
                    raise _ClusterGone("scheduler_lost")
                yield futures[fut], _dask_body(fut)
    except (CancelledError, OSError) as exc:  # OSError: CommClosedError, no answer in time
        lost = True
        raise _ClusterGone("scheduler_lost") from exc
    except _ClusterGone as exc:
        lost = exc.reason == "scheduler_lost"
        raise
    finally:
        if not lost:  # a lost scheduler cannot be told; a gone one forgets them anyway
            client.cancel(list(futures))


class _QuietDask:
    """While active, distributed's and tornado's loggers print nothing: a lost scheduler
    otherwise fills stderr with tracebacks of reconnection attempts; the sweep reports the
    loss itself (:class:`~wamopt.errors.SchedulerLostError`)."""

    _PREFIXES = ("distributed", "tornado")

    def __enter__(self) -> _QuietDask:
        import logging

        import distributed  # noqa: F401 - its import configures the loggers: first

        names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in self._PREFIXES]
        self._levels = {}
        for name in {*names, *self._PREFIXES}:
            logger = logging.getLogger(name)
            self._levels[name] = logger.level
            logger.setLevel(logging.CRITICAL + 1)
        return self

    def __exit__(self, *exc: object) -> None:
        import logging

        for name, level in self._levels.items():
            logging.getLogger(name).setLevel(level)


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike,
    *,
    resume: bool = False,
    retry_failed: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    report: bool = True,
    scheduler_timeout: float = 10.0,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> SweepOutcome:
    """Run every point of ``spec`` without a record in ``out`` and write its record.

    Parameters
    ----------
    spec : SweepSpec
    out : path
        Output folder (created).
    resume : bool
        Keep existing records and run only the missing points. Without it, a folder that
        already holds records is an error (:class:`SweepStateError`).
    retry_failed : bool
        With ``resume``: also run again the points whose record is a failure (after fixing
        what made them fail); their records are replaced atomically.
    workers : int or None
        Local process pool size; 1 = in process. ``None``: one process per idle core
        (:func:`default_workers`), at most the sweep's ``max_workers``, this process one of
        them: it runs points while the pool workers start, so that a small sweep is never
        slower than in process.
    scheduler : str or None
        Address of a Dask scheduler (``tcp://127.0.0.1:8786``): run the points there.
    progress : bool
        A tqdm bar on stderr (points done, failures, ETA).
    report : bool
        Write ``report.md``/``report.html`` when the sweep ends.
    scheduler_timeout : float
        Seconds to wait for the scheduler connection, and the longest time the scheduler
        may have no worker while points wait (then :class:`SchedulerLostError`).
    on_record : callable, optional
        Called with each record after it is written.

    Raises
    ------
    SchedulerError
        The scheduler cannot be reached.
    SweepStateError
        Records exist and ``resume`` is false.
    SchedulerLostError
        The scheduler or the connection to it was lost, or it had no worker for
        ``scheduler_timeout`` seconds; the points not run have no record (``resume`` runs
        them).
    """
    out = Path(out)
    if workers is not None and workers < 1:
        raise InputError("--workers", "an integer >= 1", workers)
    if retry_failed and not resume:
        raise InputError("--retry-failed", "together with --resume", retry_failed)
    if not 0 < scheduler_timeout < float("inf"):  # NaN fails too
        raise InputError("--scheduler-timeout", "a number of seconds > 0", scheduler_timeout)
    args = (resume, retry_failed, workers, progress, report, on_record, scheduler_timeout)
    if scheduler is None:
        return _run(spec, out, None, *args)
    with _QuietDask():
        client = connect(scheduler, scheduler_timeout)
        try:
            return _run(spec, out, client, *args)
        finally:
            with contextlib.suppress(Exception):  # a lost scheduler: nothing left to close
                client.close()


def _run(
    spec: SweepSpec,
    out: Path,
    client: Any,
    resume: bool,
    retry_failed: bool,
    workers: int | None,
    progress: bool,
    report: bool,
    on_record: Callable[[dict[str, Any]], None] | None,
    scheduler_timeout: float,
) -> SweepOutcome:
    """The body of :func:`run_sweep` once the scheduler (if any) is connected."""
    records = prepare_out(spec, out, resume)
    if retry_failed:
        records = {k: r for k, r in records.items() if r.get("status") != "failed"}
    todo = [p for p in spec.points if p.id not in records]
    failed_before = sum(1 for p in spec.points if records.get(p.id, {}).get("status") == "failed")
    ctx = _context(spec)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=len(spec.points),
            initial=len(spec.points) - len(todo),
            desc=spec.name,
            unit="pt",
            file=sys.stderr,
            dynamic_ncols=True,
        )
        bar.set_postfix(failed=failed_before)
    failed = failed_before
    ran = 0
    if todo:
        if client is not None:
            stream = _dask(todo, ctx, client, scheduler_timeout)
        else:
            # asked for: that many pool workers; by default this process and one worker per
            # further idle core, up to the sweep's max_workers (see _local)
            n_workers = workers or default_workers(len(todo), spec.max_workers)
            stream = _local(todo, ctx, min(n_workers, len(todo)), share=workers is None)
        try:
            for point, body in stream:
                rec = make_record(spec, point, body)
                write_json(out / "records" / f"{point.id}.json", rec)
                ran += 1
                failed += rec["status"] == "failed"
                if bar is not None:
                    bar.set_postfix(failed=failed)
                    bar.update(1)
                if on_record is not None:
                    on_record(rec)
        except _ClusterGone as exc:  # not the points' fault: they stay unrecorded
            done = len(spec.points) - len(todo) + ran
            raise SchedulerLostError(done, len(spec.points), exc.reason, exc.detail) from None
        except WamoptError:
            raise
        except Exception as exc:  # a crashed pool: records so far are kept
            raise WamoptError(
                f"the sweep stopped: {type(exc).__name__}: {exc}; finished points are "
                f"recorded in {out / 'records'}, rerun with --resume"
            ) from exc
        finally:
            stream.close()  # at once, not when garbage collected: stops the pool's workers
            if bar is not None:
                bar.close()
    elif bar is not None:
        bar.close()
    if report:
        write_report(out)
    return SweepOutcome(len(spec.points), ran, len(spec.points) - len(todo), failed, out)
