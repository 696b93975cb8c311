"""`wamopt run ... --view` hands the finished result to the viewer (wired in wamopt.cli)."""

from __future__ import annotations

from _viewer_run import run_and_view


def test_run_with_view_serves_the_result_until_sigterm(tmp_path):
    out = tmp_path / "r"
    url, err = run_and_view(out)
    assert url is not None and url.startswith("http://127.0.0.1:"), err
    assert (out / "result.json").is_file()
    assert "Traceback" not in err
