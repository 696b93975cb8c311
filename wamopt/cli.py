"""The ``wamopt`` command line.

Errors end the command with one clear line on stderr, never a traceback. Exit status:

* 0 — success;
* 1 — the input was fine but the problem is not: an infeasible scenario, a failed solve,
  or a sweep whose Dask scheduler was lost or had no worker for ``--scheduler-timeout``
  seconds (``scheduler lost after N of M points; rerun with --resume``: the points not run
  have no record, so ``--resume`` runs them);
* 2 — bad input: a missing file, TOML syntax, an unknown key, a bad value, an unreachable
  Dask scheduler, a damaged ``sweep.json``, or an output path wamopt must not or cannot
  write (checked before any work starts, see :mod:`wamopt.outputs`);
* 130 — interrupted by Ctrl-C (SIGINT), 143 — terminated by SIGTERM: the command stops at
  once (a local sweep stops its pool workers), and no partial result is left behind (a
  sweep keeps the records of finished points);
* 141 — the reader of the output closed it (``wamopt run … | head``): the command stops
  silently, as a Unix tool does on SIGPIPE, with no partial result left behind.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence

from wamopt._lean_import import lean_scipy_import
from wamopt.errors import InputError, WamoptError

__all__ = ["console", "main"]


def _cmd_demo(args: argparse.Namespace) -> int:
    from wamopt.demo import format_summary, run_demo

    summary = run_demo(args.out, n=args.n, plot=not args.no_plot)
    print(format_summary(summary))
    print(f"results written to {args.out}/")
    return 0


@contextlib.contextmanager
def _without_cyclic_gc() -> Iterator[None]:
    """Run the block with Python's cyclic garbage collector off. Its passes over the objects
    the imports leave (numba, SciPy, Pinocchio) took 0.1 s of a warm run's 1.3 s CPU, whose
    solve leaves a few dozen cyclic objects; a first run's compiles, which make cyclic
    garbage by the ton, spent 4 s of 23 s in it (peak memory 0.6 GB instead of 0.4)."""
    enabled, frozen = gc.isenabled(), gc.get_freeze_count()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            if not frozen:  # (a caller's frozen objects stay frozen)
                # the objects made meanwhile join the oldest generation at once, not in a
                # pass over all of them at the next allocation (a tenth of a second)
                gc.freeze()
                gc.unfreeze()
            gc.enable()


def _cmd_run(args: argparse.Namespace) -> int:
    with _without_cyclic_gc():
        out = _run(args)
    if out is not None and args.view:
        from wamopt.viz.cli import show_result

        show_result(out, host=args.host)  # serves until Ctrl-C: with the collector on
    return 0


def _run(args: argparse.Namespace) -> str | None:
    """``wamopt run`` up to its result folder (returned; None after ``--options``)."""
    lean_scipy_import()  # before the imports below import SciPy
    from wamopt.jit import use_cli_cache_loading
    from wamopt.outputs import RUN, check_output_dir
    from wamopt.plotting import FigureProcess
    from wamopt.scenario import (
        describe,
        format_summary,
        load_scenario,
        prepare_figure,
        run_scenario,
        write_results,
    )

    use_cli_cache_loading()  # numba is imported now; no kernel is loaded yet
    if args.options:
        print(describe())
        return None
    if args.scenario is None:
        raise InputError("SCENARIO", "a scenario TOML file (or --options)", detail="missing")

    header_printed = False

    def progress(row: dict) -> None:
        nonlocal header_printed
        if not header_printed:  # before the first row, whatever its number
            header_printed = True
            print(f"{'iter':>5} {'cost':>12} {'c_tau':>12} {'E_prime':>11} {'min dist [m]':>13}")
        print(
            f"{row['iteration']:>5} {row['cost']:>12.5g} {row['c_tau']:>12.5g} "
            f"{row['e_prime']:>11.4g} {row['min_distance']:>13.4f}",
            flush=True,
        )

    # the plot's helper process, forked once the figure's modules are imported (and before
    # any thread starts), imports matplotlib while this one reads the scenario and solves
    with FigureProcess(helper=not args.no_plot) as figures:
        cfg = load_scenario(args.scenario, args.set or [])
        out = args.out or f"runs/{cfg.name}"
        check_output_dir(out, RUN)  # before the solve, not after it
        if args.view:
            from wamopt.viz.cli import check_host

            check_host(args.host)  # before the work, not after it
        elif args.host != "127.0.0.1":
            raise InputError("--host", "--view with it (the address the viewer listens on)")
        print(f"scenario {cfg.name}: {cfg.description}".rstrip(": "), flush=True)
        prepare_figure(figures, cfg)  # the figure's panels: built by the helpers during the solve
        # a first run compiles kernels: on a terminal say so, and never be silent for long
        run = run_scenario(
            cfg,
            progress=None if args.quiet else progress,
            compile_stream=sys.stderr if sys.stderr.isatty() else None,
            background_compile=True,
        )
        print()
        print(format_summary(run.result), flush=True)  # at once: the files take a moment
        write_results(run, out, plot=not args.no_plot, figures=figures)
    print(f"results written to {out}/")
    return out


def _cmd_sweep(args: argparse.Namespace) -> int:
    from pathlib import Path

    from wamopt.sweep import load_sweep, run_sweep
    from wamopt.sweep.records import check_out

    specs = [load_sweep(f) for f in args.sweep]  # validate every file before running any
    outs = []
    for spec in specs:
        if args.out is None:
            out = Path("runs/sweeps") / spec.name
        else:
            out = Path(args.out) / spec.name if len(specs) > 1 else Path(args.out)
        check_out(spec, out, args.resume or args.retry_failed)  # every folder before any run
        outs.append(out)
    for spec, out in zip(specs, outs, strict=True):
        res = run_sweep(
            spec,
            out,
            resume=args.resume or args.retry_failed,
            retry_failed=args.retry_failed,
            workers=args.workers,
            scheduler=args.scheduler,
            scheduler_timeout=args.scheduler_timeout,
            progress=not args.quiet,
        )
        print(
            f"sweep {spec.name}: {res.total} points, {res.ran} run, {res.skipped} already "
            f"recorded, {res.failed} failed; report: {out / 'report.html'}",
            flush=True,
        )
    if len(specs) > 1 and args.out is not None:
        from wamopt.sweep.report import write_index

        command = " ".join(["wamopt sweep", *args.sweep, "--out", args.out])
        index = write_index(args.out, [spec.name for spec in specs], command)
        print(f"index of the reports: {index}")
    return 0


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 10:
        raise argparse.ArgumentTypeError(f"expected an integer >= 10, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wamopt",
        description="Multiresolution Laplacian trajectory replanning for robot arms.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo", help="deform a helix with LTE, ARAP and the multiresolution method (paper Fig. 5)"
    )
    demo.add_argument("--out", default="runs/demo", help="output folder (default: %(default)s)")
    demo.add_argument("--n", type=_positive_int, default=500, help="samples (default: %(default)s)")
    demo.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    demo.set_defaults(func=_cmd_demo)
    run = sub.add_parser(
        "run",
        help="optimise a scenario: retarget a path around obstacles, minimise joint motion",
    )
    run.add_argument(
        "scenario", nargs="?", help="scenario TOML file (e.g. scenarios/wam4_ball.toml)"
    )
    run.add_argument(
        "--options", action="store_true", help="print every scenario option and its default"
    )
    run.add_argument("--out", default=None, help="output folder (default: runs/<name>)")
    run.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario option, e.g. --set optimizer.e_prime_limit=0.003 (repeatable)",
    )
    run.add_argument("--no-plot", action="store_true", help="skip the PNG plot")
    run.add_argument("--quiet", action="store_true", help="no per-iteration progress")
    run.add_argument(
        "--view", action="store_true", help="show the result in the meshcat viewer when it ends"
    )
    run.add_argument(
        "--host",
        default="127.0.0.1",
        metavar="ADDRESS",
        help="with --view: the address the viewer listens on (default: %(default)s, this "
        "machine only)",
    )
    run.set_defaults(func=_cmd_run)
    sweep = sub.add_parser(
        "sweep",
        help="run a parameter sweep (records per point, resume, process pool or Dask, report)",
    )
    sweep.add_argument(
        "sweep", nargs="+", help="sweep TOML file(s) (e.g. scenarios/sweeps/fig4_timing.toml)"
    )
    sweep.add_argument(
        "--out",
        default=None,
        help="output folder (default: runs/sweeps/<name>; with several files OUT/<name>)",
    )
    sweep.add_argument(
        "--resume", action="store_true", help="keep existing records, run only missing points"
    )
    sweep.add_argument(
        "--retry-failed",
        action="store_true",
        help="like --resume, and also run again the points whose record is a failure",
    )
    sweep.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on a Dask scheduler (tcp://HOST:PORT)"
    )
    sweep.add_argument(
        "--workers",
        type=_workers,
        default=None,
        help="local pool processes (default: one process per idle core, up to the sweep's "
        "max_workers: this one runs points too while the pool workers start)",
    )
    sweep.add_argument(
        "--scheduler-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the Dask scheduler to answer, and at most that long while it "
        "has no worker, then stop (exit 1; --resume runs the rest) (default: %(default)s)",
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(func=_cmd_sweep)
    from wamopt.viz.cli import add_view_parser  # lazy: loads neither meshcat nor Pinocchio

    add_view_parser(sub)
    return parser


class Terminated(BaseException):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so that every ``finally`` and every
    cleanup of partial output runs."""


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``wamopt`` command; returns its exit status (see the module docstring)."""
    from wamopt._blas import use_cli_thread_settings
    from wamopt.jit import use_cli_compile_settings

    use_cli_compile_settings()  # before any command imports numba
    use_cli_thread_settings()  # and numpy
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_terminated) if main_thread else None
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except BrokenPipeError:
        # the reader is gone: nothing more to say, and the exit's flush must not fail again
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print("wamopt: interrupted (SIGINT); no partial result was left", file=sys.stderr)
        return 130
    except Terminated:
        print("wamopt: terminated (SIGTERM); no partial result was left", file=sys.stderr)
        return 143
    except InputError as exc:
        print(f"wamopt: error: {exc}", file=sys.stderr)
        return 2
    except WamoptError as exc:
        # infeasible scenario or a failed solve: the input was fine, the problem is not
        print(f"wamopt: error: {exc}", file=sys.stderr)
        return 1
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


def console() -> None:
    """The ``wamopt`` script: :func:`main`, then exit. Once the command has ended, a late
    Ctrl-C or SIGTERM must not turn into a traceback during interpreter shutdown; and the
    shutdown itself is skipped: every command has closed its files, pools and connections
    when it returns, and tearing down numba, LLVM and matplotlib takes a third of a second."""
    code = main()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`wamopt ... | head`)
            code = code or 1
    os._exit(code)


if __name__ == "__main__":
    console()
