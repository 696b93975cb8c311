"""Fig. 1's point as a sweep quantity: on a noisy demonstration the low-pass choice of §3.3
keeps the support points closer to the underlying smooth curve than every q-th sample."""

from __future__ import annotations

import pytest

from wamopt.sweep import SweepFileError, parse_sweep
from wamopt.sweep.tasks import run_point


def _support_noise(downsample: str) -> float:
    record = run_point(
        "deformation",
        {
            "method": "multires",
            "n": 1000,
            "noise": 0.02,
            "inner": 1,
            "n_support": 32,
            "downsample": downsample,
            "angle_deg": 60.0,
        },
    )
    assert record["status"] == "ok", record["error"]
    return record["result"]["support_noise_m"]


def test_low_pass_support_points_pick_up_less_noise():
    every, sma, fft = (_support_noise(m) for m in ("every", "sma", "fft"))
    assert sma < 0.85 * every
    assert fft < 0.85 * every


@pytest.mark.parametrize("noise", [-0.1, 2.0, "x", True])
def test_noise_is_range_checked(noise):
    data = {"name": "s", "kind": "deformation", "fixed": {"noise": noise}, "grid": {"n": [100]}}
    with pytest.raises(SweepFileError, match="noise"):
        parse_sweep(data, name="s")
