"""Every 3-D panel wamopt draws has true proportions (a ball is round, not an ellipse),
readable ticks and axis labels with units; the run figure shows what a roboticist checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _scenarios import SMALL

from wamopt.plotting import equal_aspect_3d, sphere_box


def _check_3d(ax) -> None:
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    box = np.asarray(ax.get_box_aspect())
    assert np.allclose(box / box.max(), spans / spans.max(), rtol=1e-9)  # equal scale
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        lo, hi = sorted(axis.get_view_interval())
        shown = [v for v in axis.get_major_locator()() if lo - 1e-12 <= v <= hi + 1e-12]
        assert 2 <= len(shown) <= 5  # no run of colliding labels on a narrow span
        assert axis.get_label_text().endswith("[m]")


def test_equal_aspect_draws_a_ball_round():
    from matplotlib.figure import Figure

    ax = Figure().add_subplot(projection="3d")
    path = np.c_[np.linspace(0.5, 0.52, 50), np.linspace(-0.35, 0.35, 50), np.full(50, 0.45)]
    equal_aspect_3d(ax, np.vstack([path, sphere_box((0.6, 0.0, 0.45), 0.053)]))
    _check_3d(ax)
    # the ball's extent along x and z takes the same fraction of the box along each
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    box = np.asarray(ax.get_box_aspect())
    per_metre = box / spans
    assert per_metre[0] == pytest.approx(per_metre[2]) == pytest.approx(per_metre[1])


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The small scenario's configuration and run."""
    from wamopt.scenario import load_scenario, run_scenario

    f = tmp_path_factory.mktemp("small") / "s.toml"
    f.write_text(SMALL)
    cfg = load_scenario(f)
    return cfg, run_scenario(cfg)


def test_run_figure_panels(tmp_path: Path, small):
    from wamopt.scenario.runner import optimization_figure

    fig = optimization_figure(small[1])
    ax3d, summed, vel, acc = fig.axes
    _check_3d(ax3d)
    assert summed.get_ylabel().endswith("[rad/s]") and vel.get_ylabel().endswith("[rad/s]")
    assert acc.get_ylabel().endswith("[rad/s²]")
    assert len(vel.lines) == len(acc.lines) == 2 * 4  # optimised and demonstrated per joint
    fig.savefig(tmp_path / "a.png")
    assert (tmp_path / "a.png").stat().st_size > 10_000


def _figure_drawn_in(process: str, parent: int):
    """Two panels, drawn only in the ``process`` ("helper" or "parent"); elsewhere raises."""
    import os

    from matplotlib.figure import Figure

    if (os.getpid() == parent) != (process == "parent"):
        raise RuntimeError("drawn in the wrong process")
    fig = Figure(figsize=(4, 2))
    for k in (1, 2):
        ax = fig.add_subplot(1, 2, k, projection="3d" if k == 1 else None)
        ax.plot([0, 1], [1, 0], lw=3)
        ax.set_title(f"panel {k}")
    return fig


def test_the_run_frame_prepared_from_the_scenario_is_the_results(small):
    """:func:`prepare_figure` builds the frame from the scenario, before the run: the same
    picture as the figure built from the result alone."""
    from wamopt.plotting import FigureProcess, figure_png
    from wamopt.scenario import prepare_figure
    from wamopt.scenario.runner import optimization_figure

    cfg, run = small
    figures = FigureProcess.here()
    prepare_figure(figures, cfg)
    figures.submit(optimization_figure, run)
    assert figures.png() == figure_png(optimization_figure, run)


def _frame_built_in(process: str, parent: int):
    """The data-independent part of :func:`_filled`, built only in ``process``."""
    import os

    from matplotlib.figure import Figure

    if (os.getpid() == parent) != (process == "parent"):
        raise RuntimeError("built in the wrong process")
    fig = Figure(figsize=(4, 2))
    for k in (1, 2):
        ax = fig.add_subplot(1, 2, k, projection="3d" if k == 1 else None)
        ax.set_title(f"panel {k}")
    return fig


def _filled(process: str, parent: int, fig=None):
    """:func:`_frame_built_in`'s figure (built here if not given) with its data, added only
    in ``process``."""
    import os

    if (os.getpid() == parent) != (process == "parent"):
        raise RuntimeError("drawn in the wrong process")
    if fig is None:
        fig = _frame_built_in(process, parent)
    for ax in fig.axes:
        ax.plot([0, 1], [1, 0], lw=3)
    return fig


def _pixels(png: bytes) -> np.ndarray:
    import io

    from matplotlib.image import imread

    return imread(io.BytesIO(png), format="png")


def test_figure_process_draws_in_its_helpers():
    """The helpers draw one half of the panels each: the picture drawn here, to rounding."""
    import os

    from wamopt.plotting import FigureProcess, figure_png

    expected = _pixels(figure_png(_figure_drawn_in, "parent", os.getpid()))
    with FigureProcess() as figures:
        figures.submit(_figure_drawn_in, "helper", os.getpid())
        got = _pixels(figures.png())  # not drawn here: that raises
    assert got.shape == expected.shape
    assert np.abs(got - expected).max() <= 2 / 255


def test_figure_process_draws_here_when_its_helper_fails():
    import os

    from wamopt.plotting import FigureProcess, figure_png

    expected = figure_png(_figure_drawn_in, "parent", os.getpid())
    with FigureProcess() as figures:
        figures.submit(_figure_drawn_in, "parent", os.getpid())  # raises in the helper
        assert figures.png() == expected


def test_figure_process_ends_its_helper():
    import os

    from wamopt.plotting import FigureProcess

    figures = FigureProcess()
    pid = figures._pid
    assert pid > 0
    figures.close()  # nothing submitted
    with pytest.raises(ChildProcessError):  # reaped: no zombie left
        os.waitpid(pid, os.WNOHANG)


def test_figure_process_draws_here_when_its_helpers_are_reaped_elsewhere():
    """With SIGCHLD ignored the kernel reaps the helpers: their status is unknown, so the
    figure is drawn here (the same picture), and nothing raises."""
    import signal

    from wamopt.plotting import FigureProcess, figure_png

    anywhere = ("helper", -1)  # no process has pid -1: drawn wherever asked
    expected = figure_png(_figure_drawn_in, *anywhere)
    previous = signal.signal(signal.SIGCHLD, signal.SIG_IGN)
    try:
        with FigureProcess() as figures:
            figures.submit(_figure_drawn_in, *anywhere)
            assert figures.png() == expected  # drawn here: the same bytes
    finally:
        signal.signal(signal.SIGCHLD, previous)


def test_figure_process_builds_a_prepared_frame_in_its_helpers():
    """The frame is built in the helpers (before the job), the data added there: the picture
    drawn here in one piece, to rounding."""
    import os

    from wamopt.plotting import FigureProcess, figure_png

    expected = _pixels(figure_png(_filled, "parent", os.getpid()))
    with FigureProcess() as figures:
        figures.prepare(_frame_built_in, "helper", os.getpid())
        figures.submit(_filled, "helper", os.getpid())
        got = _pixels(figures.png())  # neither built nor drawn here: that raises
    assert got.shape == expected.shape
    assert np.abs(got - expected).max() <= 2 / 255


def _frame_with(payload: bytes, process: str, parent: int):
    """:func:`_frame_built_in`, its arguments made large by ``payload``."""
    return _frame_built_in(process, parent)


def test_figure_process_prepare_never_waits_for_the_helpers():
    """A frame larger than the pipe takes while the helper cannot read (here: stopped) is
    sent in part; the rest goes with the job, and the picture is the same."""
    import os
    import signal

    from wamopt.plotting import FigureProcess, figure_png

    def waited(*_):
        raise TimeoutError("prepare waited for the helper")

    expected = _pixels(figure_png(_filled, "parent", os.getpid()))
    previous = signal.signal(signal.SIGALRM, waited)
    with FigureProcess() as figures:
        os.kill(figures._pid, signal.SIGSTOP)
        try:
            signal.alarm(30)  # a failure, not a hung test, if prepare waited
            figures.prepare(_frame_with, bytes(4 << 20), "helper", os.getpid())
            signal.alarm(0)
        finally:
            signal.signal(signal.SIGALRM, previous)
            os.kill(figures._pid, signal.SIGCONT)
        figures.submit(_filled, "helper", os.getpid())
        got = _pixels(figures.png())
    assert np.abs(got - expected).max() <= 2 / 255


def test_figure_process_draws_here_when_its_frame_fails_in_the_helpers():
    import os

    from wamopt.plotting import FigureProcess, figure_png

    expected = figure_png(_filled, "parent", os.getpid())
    with FigureProcess() as figures:
        figures.prepare(_frame_built_in, "parent", os.getpid())  # raises in the helpers
        figures.submit(_filled, "parent", os.getpid())
        assert figures.png() == expected


def test_figure_process_here_uses_the_prepared_frame():
    import os

    from wamopt.plotting import FigureProcess, figure_png

    figures = FigureProcess.here()
    figures.prepare(_frame_built_in, "parent", os.getpid())
    figures.submit(_filled, "parent", os.getpid())
    assert figures.png() == figure_png(_filled, "parent", os.getpid())


def test_helper_halves_are_laid_over_exactly():
    """The second half's pixels (straight alpha) over the first: the rounded blend of every
    pixel, as the whole band was blended before only the edges were."""
    from wamopt.plotting import _over

    rng = np.random.default_rng(0)
    for _ in range(20):
        h, w = rng.integers(1, 30, 2)
        top = rng.integers(0, 256, (h, w, 4), dtype=np.uint8)
        top[..., 3] = rng.choice([0, 0, 255, 255, 1, 128, 254], size=(h, w))
        top[: h // 3, :, 3] = 0  # rows the band leaves out
        bottom = rng.integers(0, 256, (h, w, 4), dtype=np.uint8)
        bottom[..., 3] = 255
        a = top[..., 3:].astype(np.int64)
        blend = (top[..., :3] * a + bottom[..., :3] * (255 - a) + 127) // 255
        got = _over(top, bottom)
        assert np.array_equal(got[..., :3], blend) and np.array_equal(got[..., 3], bottom[..., 3])
