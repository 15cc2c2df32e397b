"""Facts about the ``spinoza`` command line: outputs, exit codes and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from spinoza import imageio
from spinoza.cli import EXIT_BAD_INPUT, EXIT_OK, main


def test_render_writes_images_depth_and_disparity(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["render", "--scenario", "lab", "--pose", "2.0,2.5,0.3", "--out", str(tmp_path)]) == EXIT_OK
    for name in ("ref", "left", "top"):
        image = imageio.read_grey(tmp_path / f"{name}.png")
        assert image.shape == (120, 128)
        assert imageio.read_pfm(tmp_path / f"depth_{name}.pfm").shape == (120, 128)
    disparity = imageio.read_pfm(tmp_path / "disparity_true.pfm")
    depth = imageio.read_pfm(tmp_path / "depth_ref.pfm")
    finite = np.isfinite(depth)
    np.testing.assert_allclose(
        disparity[finite] * depth[finite], disparity[finite][0] * depth[finite][0], rtol=1e-5
    )
    assert str(tmp_path) in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["render", "--scenario", "nowhere", "--out", "x"], "no such scenario"),
        (["render", "--scenario", "lab", "--pose", "1,2", "--out", "x"], "--pose: expected 3"),
        (["render", "--scenario", "lab", "--pose", "1,2,nan", "--out", "x"], "finite"),
        (["render", "--scenario", "lab", "--pose", "50,2,0", "--out", "x"], "outside the world"),
        (["render", "--scenario", "lab", "--pose", "3.2,0.6,0", "--out", "x"], "overlaps obstacles"),
        (["render", "--scenario", "lab", "--resolution", "-1", "--out", "x"], "--resolution"),
    ],
)
def test_bad_input_exits_1_with_a_one_line_reason(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [a if a != "x" else str(tmp_path / "out") for a in argv]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert message in err
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_bench_render_reports_ms_share_and_ratio(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "render", "--frames", "3", "--json"]) == EXIT_OK
    result = json.loads(capsys.readouterr().out)["render"]
    assert result["share_of_frame_period"] == pytest.approx(result["rig_frame_ms"] / 500.0, rel=1e-2)
    assert result["ratio_to_peer"] == pytest.approx(result["rig_frame_ms"] / result["peer_ms"], rel=1e-2)
