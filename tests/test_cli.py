"""Facts about the ``spinoza`` command line: outputs, exit codes and one-line errors."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spinoza import imageio
from spinoza.cli import EXIT_BAD_INPUT, EXIT_NOT_COMPLETED, EXIT_OK, MAX_DISPARITIES, main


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
        (["render", "--scenario", "lab", "--seed", "-1", "--out", "x"], "--seed"),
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
    raw_ratio = result["raw_rig_frame_ms"] / result["rig_frame_ms"]
    assert result["raw_over_ideal_rig_frame"] == pytest.approx(raw_ratio, rel=1e-2)


DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
TSUKUBA = DATA / "tsukuba"
ARENA = DATA / "movingai-dao-arena" / "arena.map"


@pytest.mark.skipif(not TSUKUBA.is_dir(), reason="../shared/data/tsukuba is absent")
def test_stereo_on_real_image_files_writes_the_disparity(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "d.pfm"
    argv = [
        "stereo", str(TSUKUBA / "scene1.row3.col3.ppm"),
        "--view", f"{TSUKUBA / 'scene1.row3.col4.ppm'}:-1,0",
        "--view", f"{TSUKUBA / 'scene1.row3.col2.ppm'}:1,0",
        "--out", str(out), "--json",
    ]  # fmt: skip
    assert main(argv) == EXIT_OK
    summary = json.loads(capsys.readouterr().out)
    assert summary["views"] == 2 and summary["width"] == 384
    disparity = imageio.read_pfm(out)
    assert disparity.shape == (288, 384)
    assert summary["density"] == pytest.approx(float(np.isfinite(disparity).mean()), abs=1e-3)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--view", "nofile.png"], "expected FILE:OX,OY"),
        (["--view", "missing.png:1,0"], "no such file"),
        (["--view", "{ref}:0,0"], "must not be 0,0"),
        (["--view", "{small}:1,0"], "differs from the reference"),
        (["--view", "{ref}:1,0", "--disparities", "1"], "--disparities"),
        (["--view", "{ref}:1,0", "--out", "d.jpg"], "--out"),
    ],
)
def test_stereo_bad_input_exits_1(
    extra: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref, small = tmp_path / "ref.png", tmp_path / "small.png"
    imageio.write_png(ref, np.zeros((20, 30), np.uint8))
    imageio.write_png(small, np.zeros((10, 30), np.uint8))
    args = [a.format(ref=ref, small=small) for a in extra]
    assert main(["stereo", str(ref), *args]) == EXIT_BAD_INPUT
    assert message in capsys.readouterr().err


@pytest.mark.skipif(not ARENA.is_file(), reason="../shared/data is absent")
def test_plan_on_a_moving_ai_map_gives_the_optimal_length(capsys: pytest.CaptureFixture[str]) -> None:
    # arena.map.scen, bucket 0: (44, 30) -> (43, 28), optimal length 2.41421356
    argv = ["plan", "--map", str(ARENA), "--cells", "--start", "44,30", "--goal", "43,28"]
    assert main([*argv, "--alpha-max", "1", "--radius", "0", "--json"]) == EXIT_OK
    result = json.loads(capsys.readouterr().out)
    assert result["cost"] == pytest.approx(2.41421356, abs=1e-6)
    assert result["path"][0] == [44, 30] and result["path"][-1] == [43, 28]


def test_plan_refuses_a_start_inside_an_obstacle_and_reports_no_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid_map = tmp_path / "walled.map"
    grid_map.write_text("type octile\nheight 3\nwidth 5\nmap\n..@..\n..@..\n..@..\n")
    base = ["plan", "--map", str(grid_map), "--cells", "--alpha-max", "1", "--radius", "0"]
    assert main([*base, "--start", "2,1", "--goal", "4,1"]) == EXIT_BAD_INPUT
    assert "inside an obstacle" in capsys.readouterr().err
    assert main([*base, "--start", "0,1", "--goal", "4,1", "--json"]) == EXIT_NOT_COMPLETED
    assert json.loads(capsys.readouterr().out) == {"cost": None, "length": None, "path": []}


def test_run_to_a_goal_prints_metrics_and_writes_the_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["run", "--scenario", "lab", "--goal", "2.2,2.0", "--json", "--quiet", "--out", str(tmp_path)]
    assert main(argv) == EXIT_OK
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"] == "reached" and summary["collisions"] == 0
    for key in (
        "explored_fraction",
        "map_accuracy",
        "stereo_bad_pixel_rate",
        "real_time_factor",
        "min_clearance",
    ):
        assert key in summary
    for name in ("map.pgm", "map.yaml", "map.png", "trajectory.csv", "ref.png", "disparity.pfm"):
        assert (tmp_path / name).is_file()
    rows = (tmp_path / "trajectory.csv").read_text().splitlines()
    assert rows[0].startswith("t,x,y,theta") and len(rows) > 10
    # the ideal odometry is the truth: evo finds no error; the TUM files hold a pose per step and reset
    assert summary["trajectory"]["odometry"]["ate_rms_m"] == 0.0
    # no localiser: the map was built at the odometry pose, so the corrected trajectory is the same
    assert summary["trajectory"]["corrected"] == summary["trajectory"]["odometry"]
    assert summary["localisation"] is None
    assert summary["trajectory"]["tool"].startswith("evo ")
    for name in ("true.tum", "odometry.tum", "corrected.tum"):
        # a header, then a pose at reset and at each frame (every 10th of the CSV's control steps)
        lines = (tmp_path / name).read_text().splitlines()
        assert lines[0].startswith("#") and lines[1].startswith("0.0000 ")
        assert len(lines) - 1 == summary["frames"]


def test_run_refuses_a_goal_outside_the_world_and_a_negative_seed(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--scenario", "lab", "--goal", "40,2", "--quiet"]) == EXIT_BAD_INPUT
    assert "outside the world" in capsys.readouterr().err
    assert main(["run", "--scenario", "lab", "--explore", "--seed", "-3", "--quiet"]) == EXIT_BAD_INPUT
    assert "--seed" in capsys.readouterr().err


def test_run_that_runs_out_of_time_exits_3(capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(["run", "--scenario", "lab", "--explore", "--max-sim-time", "2", "--json", "--quiet"])
        == EXIT_NOT_COMPLETED
    )
    assert json.loads(capsys.readouterr().out)["status"] == "moving"


@pytest.mark.parametrize(
    ("flags", "sensor", "views"),
    [
        ([], "stereo", "trinocular"),
        (["--sensor", "binocular"], "binocular", "binocular"),
        (["--views", "binocular"], "binocular", "binocular"),
        (["--sensor", "ideal"], "ideal", "truth-sensor"),
        (["--truth-sensor"], "ideal", "truth-sensor"),
        (["--truth-sensor", "--sensor", "ideal"], "ideal", "truth-sensor"),
    ],
)
def test_run_senses_with_the_sensor_named_or_its_alias(
    flags: list[str], sensor: str, views: str, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["run", "--scenario", "lab", "--explore", "--max-sim-time", "0.5", "--json", "--quiet", *flags]
    assert main(argv) == EXIT_NOT_COMPLETED
    summary = json.loads(capsys.readouterr().out)
    assert (summary["sensor"], summary["views"]) == (sensor, views)


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--truth-sensor", "--sensor", "stereo"], "--truth-sensor is --sensor ideal"),
        (["--views", "binocular", "--sensor", "stereo"], "--views binocular is --sensor binocular"),
        (["--views", "trinocular", "--sensor", "ideal"], "--views trinocular is --sensor stereo"),
    ],
)
def test_run_refuses_a_sensor_and_an_alias_that_disagree(
    flags: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["run", "--scenario", "lab", "--explore", "--quiet", *flags]) == EXIT_BAD_INPUT
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["serve", "--scenario", "nowhere"], "no such scenario"),
        (["serve", "--port", "70000"], "--port"),
        (["serve", "--speed", "0"], "--speed"),
        (["serve", "--speed", "nan"], "--speed"),
        (["serve", "--seed", "-1"], "--seed"),
        (["serve", "--viser-port", "70000"], "--viser-port"),
        (["serve", "--viser-port", "8000"], "--viser-port"),
    ],
)
def test_serve_refuses_bad_input_before_starting(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == EXIT_BAD_INPUT
    assert message in capsys.readouterr().err


# -- hostile input (issue 16, item 9) ---------------------------------------------------------------
def strict_json(text: str) -> object:
    """``json.loads`` that refuses ``NaN`` / ``Infinity``, as strict JSON parsers do."""

    def refuse(constant: str) -> object:
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def test_run_json_is_strict_json_with_null_for_a_clearance_never_measured(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "empty.json"  # nothing to be near: the clearance stays infinite
    empty.write_text('{"name": "empty", "size": [5.0, 5.0], "robot": {"start": [1.0, 1.0, 0.0]}}')
    argv = ["run", "--scenario", str(empty), "--goal", "1.3,1.0", "--json", "--quiet"]
    assert main(argv) == EXIT_OK
    summary = strict_json(capsys.readouterr().out)
    assert isinstance(summary, dict) and summary["min_clearance"] is None


def nested(depth: int) -> str:
    return '{"name": "deep", "size": [5, 5], "walls": ' + "[" * depth + "]" * depth + "}"


@pytest.mark.parametrize("depth", [100_000, 900])
def test_a_scenario_nested_very_deep_is_one_line_exit_1(
    depth: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    deep = tmp_path / "deep.json"
    deep.write_text(nested(depth))
    assert main(["render", "--scenario", str(deep), "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nested deeper than" in err


def test_a_device_or_a_fifo_as_scenario_is_refused_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "world"
    os.mkfifo(fifo)  # nobody writes to it: reading it would wait for ever
    for source in ("/dev/zero", str(fifo)):
        assert main(["render", "--scenario", source, "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
        err = capsys.readouterr().err.strip()
        assert err == f"spinoza render: {source}: not a regular file"


def test_a_huge_disparity_range_is_refused_naming_the_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref = tmp_path / "ref.png"
    imageio.write_png(ref, np.zeros((20, 30), np.uint8))
    assert main(["stereo", str(ref), "--view", f"{ref}:1,0", "--disparities", "100000"]) == EXIT_BAD_INPUT
    assert f"must be 2 .. {MAX_DISPARITIES}, got 100000" in capsys.readouterr().err
    assert main(["stereo", str(ref), "--view", f"{ref}:1,0", "--disparities", "40"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "beyond the 30x20 image; give at most 30" in err


def test_a_broken_image_gives_our_line_and_no_opencv_log(tmp_path: Path) -> None:
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"\x89PNG\r\n\x1a\n garbage")  # a PNG signature, then no IHDR chunk
    done = subprocess.run(
        [sys.executable, "-m", "spinoza.cli", "stereo", str(broken), "--view", f"{broken}:1,0"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == EXIT_BAD_INPUT
    assert done.stderr.strip() == f"spinoza stereo: {broken}: not a readable image"


def test_serve_on_a_port_in_use_is_one_line_exit_1(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["serve", "--port", str(port), "--no-viser"]) == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    assert captured.err.strip() == (
        f"spinoza serve: --port {port}: already in use on 127.0.0.1 (another spinoza serve?); "
        "stop it or choose another"
    )
    assert captured.out == ""  # nothing claims the service started


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--host", "0.0.0.0"], "--host 0.0.0.0 is not a loopback address"),
        (["--token", "short"], "at least 16 characters"),
        (["--allow-origin", "http://example.org/page"], "is not an origin"),
        (["--max-body", "0"], "body limit"),
    ],
)
def test_serve_refuses_an_unsafe_setting(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("SPINOZA_TOKEN", raising=False)
    assert main(["serve", "--no-viser", *argv]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
