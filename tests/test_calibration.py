"""Facts about the raw cameras, their calibration and rectification (issue: calibration, paper 3.1).

One calibration of the ``calibration`` world is made per session and shared by the tests; the truth it
is compared with is the rendered rig (:func:`spinoza.sim.render.make_raw_rig`), which the calibration
itself never reads.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from spinoza import calibrate, imageio, metrics
from spinoza.agent import AgentConfig
from spinoza.calibrate import CalibrationError, CalibrationPose, CalibrationRun
from spinoza.cli import main
from spinoza.conventions import VIEW_OFFSETS
from spinoza.perception import calibration, stereo
from spinoza.perception.calibration import RigFileError
from spinoza.perception.frames import stereo_views
from spinoza.sim.render import Renderer, Rig, RigConfig, make_raw_rig, make_rig
from spinoza.sim.scenario import Scenario, load_scenario
from spinoza.sim.world import World
from spinoza.simulation import Simulation, SimulationConfig, rig_geometry

LOOP_STEREO = AgentConfig().stereo


def _raw(scenario: Scenario) -> Scenario:
    return scenario.model_copy(update={"rig": scenario.rig.model_copy(update={"model": "raw"})})


@pytest.fixture(scope="session")
def scenario() -> Scenario:
    return load_scenario("calibration")


@pytest.fixture(scope="session")
def truth(scenario: Scenario) -> Rig:
    return make_raw_rig(RigConfig.from_spec(scenario.rig))


@pytest.fixture(scope="session")
def run(scenario: Scenario) -> CalibrationRun:
    return calibrate.calibrate(scenario)


def test_raw_cameras_are_320x240_distorted_and_misaligned_within_the_limits(truth: Rig) -> None:
    ideal = make_rig(truth.config)
    for cam, ref in zip(truth.cameras, ideal.cameras, strict=True):
        assert (cam.width, cam.height) == (320, 240)
        assert cam.dist[0] < -0.2  # strong barrel distortion
        angle = np.linalg.norm(cv2.Rodrigues(ref.R_robot_camera.T @ cam.R_robot_camera)[0])
        assert 0 < math.degrees(float(angle)) <= 1.0
        assert 0 < np.linalg.norm(np.subtract(cam.position, ref.position)) <= 0.002
        assert 0 < abs(cam.cx - 159.5) <= 4 and abs(cam.cy - 119.5) <= 4
    assert make_raw_rig(truth.config).camera("left").position == truth.camera("left").position  # seeded


def test_the_detected_corners_sit_where_the_true_lens_projects_the_target(
    run: CalibrationRun, truth: Rig
) -> None:
    """The renderer's raw images are geometrically exact to a tenth of a pixel: the calibration's
    bars are not spent on rendering error."""
    target = run.target
    world = target.object_points.astype(float) @ target.R_world_target.T + target.t_world_target
    errors = []
    for i, frame in enumerate(run.frames):
        pose = frame.T_world_robot
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        d = world[:, :2] - [pose.x, pose.y]
        robot = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], world[:, 2]])
        for name in ("ref", "left", "top"):
            found = run.corners[name][i]
            errors.append(found - truth.camera(name).project(robot))
    rms = float(np.sqrt(np.mean(np.sum(np.concatenate(errors) ** 2, axis=1))))
    assert rms <= 0.15


def test_intrinsics_are_recovered_within_the_bars(run: CalibrationRun, truth: Rig) -> None:
    for cam in run.calibration.cameras:
        true = truth.camera(cam.name)
        assert abs(cam.K[0, 0] / true.fx - 1) <= 0.005
        assert abs(cam.K[1, 1] / true.fy - 1) <= 0.005
        assert math.hypot(cam.K[0, 2] - true.cx, cam.K[1, 2] - true.cy) <= 1.0
        assert cam.rms <= 0.3
        assert abs(cam.dist[0] - true.dist[0]) <= 0.02
    assert run.calibration.rms <= 0.3


def test_the_centre_of_rotation_is_recovered_within_5_mm(run: CalibrationRun, scenario: Scenario) -> None:
    x, y, _ = scenario.robot.start
    cx, cy = run.calibration.centre_of_rotation
    assert math.hypot(cx - x, cy - y) <= 0.005


def test_extrinsics_are_recovered_to_a_few_mm_and_a_fraction_of_a_degree(
    run: CalibrationRun, truth: Rig
) -> None:
    for cam in run.calibration.cameras:
        true = truth.camera(cam.name)
        assert np.linalg.norm(np.subtract(cam.position, true.position)) <= 0.008
        angle = np.linalg.norm(cv2.Rodrigues(cam.R_robot_camera.T @ true.R_robot_camera)[0])
        assert math.degrees(float(angle)) <= 0.5


def test_after_rectification_the_target_has_no_cross_disparity(run: CalibrationRun) -> None:
    residual = calibrate.rectified_residuals(run)
    assert residual["left_vertical"] <= 0.3
    assert residual["top_horizontal"] <= 0.3
    # and the unrectified raw corners do have it: rectification is doing the work
    dy = np.concatenate(
        [lft[:, 1] - ref[:, 1] for lft, ref in zip(run.corners["left"], run.corners["ref"], strict=True)]
    )
    assert float(np.sqrt(np.mean(dy**2))) > 1.0


def test_the_shipped_rig_file_is_what_calibration_gives_today(run: CalibrationRun) -> None:
    shipped = calibrate.load_rig(calibration.DEFAULT_RIG_FILE)
    fresh = run.calibration
    assert shipped.rig_seed == fresh.rig_seed == RigConfig().rig_seed
    for a, b in zip(shipped.cameras, fresh.cameras, strict=True):
        np.testing.assert_allclose(a.K, b.K, rtol=1e-4, atol=1e-3)
        np.testing.assert_allclose(a.dist, b.dist, atol=1e-4)
        np.testing.assert_allclose(a.position, b.position, atol=1e-4)
    np.testing.assert_allclose(shipped.R_robot_rect, fresh.R_robot_rect, atol=1e-5)
    np.testing.assert_allclose(shipped.top_offset, fresh.top_offset, atol=1e-4)


def test_a_rig_file_round_trips(run: CalibrationRun, tmp_path: Path) -> None:
    path = tmp_path / "rig.json"
    calibration.save_rig(path, run.calibration)
    back = calibrate.load_rig(path)
    for a, b in zip(back.cameras, run.calibration.cameras, strict=True):
        np.testing.assert_array_equal(a.K, b.K)
        assert a.dist == b.dist and a.position == b.position
    np.testing.assert_array_equal(back.R_robot_rect, run.calibration.R_robot_rect)


def _broken(tmp_path: Path, change: object) -> Path:
    data = json.loads(calibration.DEFAULT_RIG_FILE.read_text())
    change(data)  # type: ignore[operator]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["cameras"].pop("top"), "cameras: missing top"),
        (lambda d: d.pop("K_rect"), "K_rect: Field required"),
        (lambda d: d["cameras"]["left"]["K"][0].__setitem__(0, -5.0), "cameras.left.K is not an intrinsic"),
        (
            lambda d: d["cameras"]["ref"]["R_robot_camera"][0].__setitem__(0, 2.0),
            "R_robot_camera is not a rot",
        ),
        (lambda d: d["cameras"]["top"]["position"].__setitem__(0, 0.03), "R_robot_rect does not align"),
        (lambda d: d["cameras"]["top"]["position"].__setitem__(2, 0.8), "top.position: 0.00"),
        (lambda d: d["cameras"]["ref"]["dist"].pop(), "cameras.ref.dist"),
        (lambda d: d.__setitem__("format", "other"), "format"),
    ],
)
def test_a_bad_rig_file_is_refused_naming_the_field(tmp_path: Path, change: object, message: str) -> None:
    with pytest.raises(RigFileError, match=message.replace(".", r"\.").replace("(", r"\(")):
        calibrate.load_rig(_broken(tmp_path, change))


def test_a_rig_file_of_another_rig_is_refused(tmp_path: Path) -> None:
    path = _broken(tmp_path, lambda d: d.__setitem__("rig_seed", 99))
    with pytest.raises(RigFileError, match=r"rig_seed 99.*rig_seed 1: run spinoza calibrate"):
        calibrate.load_rig(path, load_scenario("lab").rig)


def test_a_target_out_of_view_is_a_clear_error(scenario: Scenario) -> None:
    poses = (CalibrationPose(0.0, 0.0), CalibrationPose(0.0, math.radians(70)))
    with pytest.raises(
        CalibrationError, match=r"view 2 \(forward \+0.00 m, yaw \+70.0 deg\): the target is out of view"
    ):
        calibrate.calibrate(scenario, poses)


def test_a_world_without_a_target_cannot_be_calibrated() -> None:
    with pytest.raises(CalibrationError, match="ideal rig"):
        calibrate.calibrate(load_scenario("lab"))
    with pytest.raises(CalibrationError, match="no checkerboard target"):
        calibrate.calibrate(_raw(load_scenario("lab")))


# -- stereo on rectified raw images -----------------------------------------------------------------


@pytest.fixture(scope="module")
def lab_accuracy(run: CalibrationRun) -> dict[str, metrics.StereoAccuracy]:
    """Bad pixels on the same 8 lab poses: the ideal rig; the raw rig through the recovered warp
    tables; the raw rig area-subsampled to 128x120 without them (truth: the rectified camera's)."""
    scenario = load_scenario("lab")
    world = World(scenario)
    config = RigConfig.from_spec(scenario.rig)
    ideal, raw = Renderer(make_rig(config)), Renderer(make_raw_rig(config))
    ideal_geometry = rig_geometry(ideal.rig)
    calib = run.calibration
    tables = calibration.warp_tables(calib)
    geometry = calibration.stereo_geometry(calib)
    totals: dict[str, metrics.StereoAccuracy] = {}

    def add(key: str, disparity: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> None:
        accuracy = metrics.stereo_accuracy(disparity, truth, mask)
        totals[key] = totals[key] + accuracy if key in totals else accuracy

    for seed, pose in enumerate(metrics.free_poses(world, 8, np.random.default_rng(11))):
        snapshot = dataclasses.replace(world.snapshot(), T_world_robot=pose)
        frame = ideal.render(snapshot, np.random.default_rng(seed))
        ref, views = stereo_views(frame.images, "trinocular", VIEW_OFFSETS)
        result = stereo.match(ref, views, LOOP_STEREO, ideal_geometry)
        add(
            "ideal",
            result.disparity,
            frame.disparity,
            metrics.obstacle_pixels(frame.depth["ref"], ideal_geometry),
        )
        raw_frame = raw.render(snapshot, np.random.default_rng(seed))
        rectified = calibrate.rectify_frame(raw_frame, tables, calib)
        mask = metrics.obstacle_pixels(rectified.depth["ref"], geometry)
        ref, views = stereo_views(rectified.images, "trinocular", calib.view_offsets)
        add("rectified", stereo.match(ref, views, LOOP_STEREO, geometry).disparity, rectified.disparity, mask)
        plain = {
            k: cv2.resize(v, (128, 120), interpolation=cv2.INTER_AREA) for k, v in raw_frame.images.items()
        }
        ref, views = stereo_views(plain, "trinocular", VIEW_OFFSETS)
        add(
            "tables off", stereo.match(ref, views, LOOP_STEREO, geometry).disparity, rectified.disparity, mask
        )
    return totals


def test_rectified_raw_stereo_is_as_good_as_the_ideal_rig(
    lab_accuracy: dict[str, metrics.StereoAccuracy],
) -> None:
    ideal, rectified = lab_accuracy["ideal"], lab_accuracy["rectified"]
    assert rectified.pixels > 20000 and ideal.valid > 10000
    assert rectified.bad_pixel_rate <= 1.25 * ideal.bad_pixel_rate
    assert rectified.density >= 0.9 * ideal.density


def test_without_the_warp_tables_stereo_is_much_worse(
    lab_accuracy: dict[str, metrics.StereoAccuracy],
) -> None:
    ideal, off = lab_accuracy["ideal"], lab_accuracy["tables off"]
    assert off.bad_pixel_rate >= 5 * ideal.bad_pixel_rate
    assert off.density <= 0.5 * ideal.density


def test_the_rectified_truth_matches_the_ideal_cameras_truth_to_calibration_accuracy(
    run: CalibrationRun,
) -> None:
    """The depth warped through the tables agrees with an ideal camera rendered at the rectified pose
    (up to the few-mm, fraction-of-a-degree calibration error)."""
    scenario = load_scenario("lab")
    world = World(scenario)
    calib = run.calibration
    raw = Renderer(make_raw_rig(RigConfig.from_spec(scenario.rig))).render(world.snapshot())
    rectified = calibrate.rectify_frame(raw, calibration.warp_tables(calib), calib)
    ideal = Renderer(make_rig(RigConfig.from_spec(scenario.rig))).render(world.snapshot())
    both = np.isfinite(rectified.disparity) & np.isfinite(ideal.disparity)
    assert both.mean() > 0.9
    assert float(np.median(np.abs(rectified.disparity[both] - ideal.disparity[both]))) < 0.25


# -- the loop and the command line ----------------------------------------------------------------------


def test_the_robot_sees_raw_images_through_its_rig_file() -> None:
    sim = Simulation.with_agent()
    observation = sim.reset(_raw(load_scenario("lab")))
    agent = sim.agent
    assert agent is not None and agent.spec is not None and agent.last is not None
    assert observation.images is not None and observation.images["ref"].shape == (240, 320)
    assert agent.last.images["ref"].shape == (120, 128)  # what the stereo stage saw: rectified
    shipped = calibrate.load_rig(calibration.DEFAULT_RIG_FILE)
    assert agent.spec.rig.geometry == calibration.stereo_geometry(shipped)
    assert dict(agent.spec.rig.view_offsets) == shipped.view_offsets


def test_an_ideal_rig_needs_no_rig_file(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(calibration, "DEFAULT_RIG_FILE", Path("/nonexistent.json"))
    sim = Simulation.with_agent()
    observation = sim.reset(load_scenario("lab"))  # the default rig is ideal
    assert sim.calibration is None and sim.spec.rig.calibration is None
    assert observation.images is not None and observation.images["ref"].shape == (120, 128)


def test_a_rig_file_implies_raw_cameras() -> None:
    sim = Simulation.with_agent(SimulationConfig(rig_file=str(calibration.DEFAULT_RIG_FILE)))
    observation = sim.reset(load_scenario("lab"))
    assert sim.spec.rig.calibration is not None
    assert observation.images is not None and observation.images["ref"].shape == (240, 320)


def test_calibrate_writes_a_rig_file_and_reports_beside_the_truth(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "rig.json"
    assert main(["calibrate", "--scenario", "calibration", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "reprojection RMS" in text and "centre of rotation" in text and "(true " in text
    calibrate.load_rig(out, load_scenario("lab").rig)
    assert (
        main(
            [
                "run",
                "--scenario",
                "lab",
                "--explore",
                "--rig",
                str(out),
                "--max-sim-time",
                "3",
                "--json",
                "--quiet",
            ]
        )
        == 3
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] >= 6 and summary["stereo_density"] > 0.3


@pytest.mark.parametrize(
    "argv",
    [
        ["calibrate", "--scenario", "lab", "--out", "x.json"],
        ["calibrate", "--out", "rig.txt"],
        ["run", "--scenario", "lab", "--explore", "--rig", "/nonexistent/rig.json"],
        ["render", "--scenario", "lab", "--out", "/tmp/x", "--rig", "/nonexistent/rig.json"],
        ["serve", "--rig", "/nonexistent/rig.json"],
    ],
)
def test_bad_calibration_input_exits_1_with_a_one_line_reason(
    argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"spinoza {argv[0]}: ") and "\n" not in err


def test_render_with_a_rig_writes_raw_and_rectified_images(tmp_path: Path) -> None:
    out = tmp_path / "frame"
    rig = str(calibration.DEFAULT_RIG_FILE)
    assert main(["render", "--scenario", "lab", "--out", str(out), "--rig", rig]) == 0
    assert imageio.read_grey(out / "raw_ref.png").shape == (240, 320)
    assert imageio.read_grey(out / "ref.png").shape == (120, 128)
