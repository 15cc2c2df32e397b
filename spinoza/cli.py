"""The spinoza command line: render, stereo, run, sweep, report, plan, serve, bench and calibrate.

Exit codes: 0 success, 1 bad input (a one-line reason on stderr), 3 task not completed.
``--json`` output is strict JSON (RFC 8259): a number that is not finite (a clearance never measured,
an infinite cost) is printed as ``null``.
Subcommands: ``calibrate`` (the rig's calibration from the target, to a rig file), ``render`` (what
the robot's cameras see, with the truth beside it), ``stereo`` (our
stereo and validation on anyone's image files), ``run`` (the closed loop, headless, with metrics),
``sweep`` (many runs as Ray tasks into one Parquet table: :mod:`spinoza.sweep`), ``report`` (one
offline HTML page of a sweep and a run: :mod:`spinoza.report`), ``plan`` (the safe wavefront on a
map), ``serve`` (the live service from ``server/``) and ``bench`` (timings as ratios against a peer
in the same process).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from spinoza import bench, calibrate, imageio, report
from spinoza.agent import AgentConfig
from spinoza.calibrate import CalibrationError
from spinoza.conventions import CAMERA_NAMES
from spinoza.experiment import DEFAULT_MAX_SIM_TIME, Episode, GoalError, RunSpec
from spinoza.mapping import grid
from spinoza.mapping.localisation import LocalisationConfig
from spinoza.navigation import planning
from spinoza.perception import calibration, stereo
from spinoza.perception.calibration import RigFileError
from spinoza.sim import mapfiles
from spinoza.sim.render import Renderer, RigConfig, make_raw_rig, make_rig
from spinoza.sim.scenario import Scenario, ScenarioError, load_scenario, parse_scenario
from spinoza.sim.world import World
from spinoza.simulation import SENSORS

EXIT_OK, EXIT_BAD_INPUT, EXIT_NOT_COMPLETED = 0, 1, 3
MAX_DISPARITIES = 256  # `stereo --disparities`: the cost volume grows with it (StereoBM's practical top too)


class CliError(ValueError):
    """Bad command-line input; the message is printed as the one-line reason."""


def _floats(text: str, count: int, what: str) -> tuple[float, ...]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise CliError(f"{what}: expected {count} comma-separated numbers, got {text!r}") from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise CliError(f"{what}: expected {count} finite comma-separated numbers, got {text!r}")
    return values


def _strict(value: Any) -> Any:
    """``value`` with every non-finite float as None, for strict JSON."""
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _print_json(value: Any, indent: int | None = None) -> None:
    """Print ``value`` as strict JSON (non-finite numbers as null; see the module docstring)."""
    print(json.dumps(_strict(value), indent=indent, allow_nan=False))


def _load(args: argparse.Namespace) -> Scenario:
    seed = getattr(args, "seed", None)
    if seed is not None and seed < 0:
        raise CliError(f"--seed: must be a non-negative integer, got {seed}")
    resolution = getattr(args, "resolution", None)
    if resolution is not None and not (math.isfinite(resolution) and resolution > 0):
        raise CliError(f"--resolution: must be a positive number of metres, got {resolution}")
    return load_scenario(args.scenario, resolution=resolution)


def _with_pose(scenario: Scenario, pose: tuple[float, ...]) -> Scenario:
    """The scenario with the robot placed at ``pose``, validated like a scenario file's start."""
    data = scenario.model_dump(mode="json")
    data["robot"]["start"] = list(pose)
    try:
        return parse_scenario(data, "--pose")
    except ScenarioError as error:
        raise CliError(str(error).splitlines()[0]) from None


def _calibration(scenario: Scenario, rig: str | None) -> calibration.RigCalibration | None:
    """The rig file that calibrates the scenario's raw rig (None for an ideal rig); ``--rig`` implies
    raw cameras."""
    if scenario.rig.model != "raw" and rig is None:
        return None
    return calibrate.load_rig(calibration.DEFAULT_RIG_FILE if rig is None else rig, scenario.rig)


def _fmt_pair(values: list[float], digits: int = 3) -> str:
    return f"{values[0]:.{digits}f} (true {values[1]:.{digits}f})"


def cmd_calibrate(args: argparse.Namespace) -> int:
    scenario = _load(args)
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise CliError(f"--out: the rig file must end in .json, got {out.name!r}")
    poses = calibrate.DEFAULT_POSES
    if scenario.rig.model != "raw":
        raise CliError(f"--scenario: {scenario.name!r} has an ideal rig (rig.model 'ideal')")
    calibrate.find_target(scenario)  # no target: refused before the progress bar starts
    with tqdm(total=2 * len(poses), unit="step", file=sys.stderr, disable=args.quiet, leave=False) as bar:
        run = calibrate.calibrate(scenario, poses, progress=lambda _: bar.update(1))
    try:
        calibration.save_rig(out, run.calibration)
    except OSError as error:
        raise CliError(f"--out: cannot write {out}: {error.strerror}") from None
    report = calibrate.truth_report(run, scenario)
    if args.json:
        _print_json(report)
        return EXIT_OK
    print(f"calibrated {scenario.name} from {report['views']} views x 3 cameras; wrote {out}")
    print(f"reprojection RMS {report['rms_px']:.3f} px")
    for name, cam in report["cameras"].items():
        print(
            f"  {name}: fx {_fmt_pair(cam['fx'])}, fy {_fmt_pair(cam['fy'])} "
            f"(focal error {cam['focal_error_pct']:.3f} %), cx {_fmt_pair(cam['cx'])}, "
            f"cy {_fmt_pair(cam['cy'])} (error {cam['principal_error_px']:.3f} px), "
            f"rms {cam['rms_px']:.3f} px"
        )
        print(
            f"        k1 {_fmt_pair([cam['dist'][0][0], cam['dist'][1][0]], 4)}, "
            f"k2 {_fmt_pair([cam['dist'][0][1], cam['dist'][1][1]], 4)}; "
            f"position (mm) {cam['position_mm'][0]} (true {cam['position_mm'][1]}), "
            f"rotation error {cam['rotation_error_deg']:.3f} deg"
        )
    (cx, cy), (tx, ty) = report["centre_of_rotation"]
    print(
        f"centre of rotation ({cx:.4f}, {cy:.4f}) m (true ({tx:.4f}, {ty:.4f})): "
        f"error {report['centre_of_rotation_error_mm']:.2f} mm"
    )
    residual = report["rectified_residual_px"]
    print(
        f"rectified, on the target: left pair vertical disparity {residual['left_vertical']:.3f} px RMS, "
        f"top pair horizontal disparity {residual['top_horizontal']:.3f} px RMS; top view offset "
        f"{report['top_offset']}, optical axis yaw {report['optical_yaw_deg']:.2f} deg, "
        f"pitch {report['optical_pitch_deg']:.2f} deg"
    )
    return EXIT_OK


def cmd_render(args: argparse.Namespace) -> int:
    scenario = _load(args)
    if args.pose is not None:
        scenario = _with_pose(scenario, _floats(args.pose, 3, "--pose"))
    seed = scenario.seed if args.seed is None else args.seed
    world = World(scenario)
    calib = _calibration(scenario, args.rig)
    config = RigConfig.from_spec(scenario.rig)
    renderer = Renderer(make_rig(config) if calib is None else make_raw_rig(config))
    frame = renderer.render(world.snapshot(), np.random.default_rng(seed))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CliError(f"--out: cannot create {out}: {error.strerror}") from None
    written: list[Path] = []
    if calib is not None:
        for name in CAMERA_NAMES:
            imageio.write_png(out / f"raw_{name}.png", frame.images[name])
            written.append(out / f"raw_{name}.png")
        # what the stereo stage sees, with the truth in the rectified reference camera
        frame = calibrate.rectify_frame(frame, calibration.warp_tables(calib), calib)
    for name in CAMERA_NAMES:
        imageio.write_png(out / f"{name}.png", frame.images[name])
        imageio.write_pfm(out / f"depth_{name}.pfm", frame.depth[name])
        written += [out / f"{name}.png", out / f"depth_{name}.pfm"]
    imageio.write_png(out / "depth_ref.png", imageio.depth_to_grey(frame.depth["ref"]))
    imageio.write_pfm(out / "disparity_true.pfm", frame.disparity)
    imageio.write_png(out / "disparity_true.png", imageio.disparity_to_png16(frame.disparity))
    written += [out / "depth_ref.png", out / "disparity_true.pfm", out / "disparity_true.png"]
    pose = frame.T_world_robot
    print(
        f"rendered {scenario.name} from pose ({pose.x:.2f}, {pose.y:.2f}, {pose.theta:.2f}) into {out}/: "
        + ", ".join(p.name for p in written)
    )
    return EXIT_OK


def _view(text: str) -> tuple[Path, tuple[float, float]]:
    path, sep, offset = text.rpartition(":")
    if not sep or not path:
        raise CliError(f"--view: expected FILE:OX,OY, got {text!r}")
    ox, oy = _floats(offset, 2, f"--view {text}")
    if ox == 0 and oy == 0:
        raise CliError(f"--view {text}: the offset per unit disparity must not be 0,0")
    return Path(path), (ox, oy)


def _max_disparities(view: stereo.View, width: int, height: int) -> int:
    """The most disparities whose largest shift of ``view`` stays inside a width x height image."""
    ox, oy = abs(view.offset[0]), abs(view.offset[1])
    by_x = math.ceil(width / ox) if ox else MAX_DISPARITIES
    by_y = math.ceil(height / oy) if oy else MAX_DISPARITIES
    return max(2, min(MAX_DISPARITIES, by_x, by_y))


def cmd_stereo(args: argparse.Namespace) -> int:
    if not args.view:
        raise CliError("--view: give at least one FILE:OX,OY")
    if not 2 <= args.disparities <= MAX_DISPARITIES:
        raise CliError(f"--disparities: must be 2 .. {MAX_DISPARITIES}, got {args.disparities}")
    out = Path(args.out) if args.out else None
    if out is not None and out.suffix.lower() not in (".pfm", ".png"):
        raise CliError(f"--out: must end in .pfm or .png, got {out.name!r}")
    reference = imageio.read_grey(Path(args.ref))
    views = []
    for text in args.view:
        path, offset = _view(text)
        image = imageio.read_grey(path)
        if image.shape != reference.shape:
            got, want = f"{image.shape[1]}x{image.shape[0]}", f"{reference.shape[1]}x{reference.shape[0]}"
            raise CliError(f"--view {path}: size {got} differs from the reference's {want}")
        views.append(stereo.View(image, offset))
    height, width = reference.shape
    top = args.disparities - 1
    for text, view in zip(args.view, views, strict=True):
        dx, dy = top * abs(view.offset[0]), top * abs(view.offset[1])
        if dx >= width or dy >= height:  # no pixel could match at the largest disparities
            raise CliError(
                f"--disparities: {args.disparities} shift --view {text} by up to ({dx:g}, {dy:g}) px, "
                f"beyond the {width}x{height} image; give at most {_max_disparities(view, width, height)}"
            )
    config = stereo.StereoConfig(disparities=args.disparities)
    stereo.match(reference, views, config)  # the first call compiles; time the second
    t0 = time.perf_counter()
    result = stereo.match(reference, views, config)
    elapsed = (time.perf_counter() - t0) * 1000.0
    if out is not None:
        if out.suffix.lower() == ".pfm":
            imageio.write_pfm(out, result.disparity)
        else:
            imageio.write_png(out, imageio.disparity_to_png16(result.disparity))
    reasons = {reason.name.lower(): int(np.sum(result.reason == reason)) for reason in stereo.Reason}
    summary = {
        "width": int(reference.shape[1]),
        "height": int(reference.shape[0]),
        "views": len(views),
        "disparities": args.disparities,
        "density": round(result.density, 4),
        "ms": round(elapsed, 3),
        "reasons": reasons,
        "out": str(out) if out else None,
    }
    if args.json:
        _print_json(summary)
    else:
        print(
            f"{summary['width']}x{summary['height']}, {len(views)} view(s), {args.disparities} disparities: "
            f"density {summary['density']:.3f} in {elapsed:.2f} ms" + (f"; wrote {out}" if out else "")
        )
    return EXIT_OK


def _write_run_outputs(out: Path, episode: Episode) -> list[str]:
    """Write a run's files into ``out`` (README, "The command line"); the names written. Beside the
    map, the trajectories and the last frame's images: what ``spinoza report --run`` draws the
    paper's Figures 3-12 from (:func:`spinoza.report.write_figure_data`)."""
    sim, monitor, agent = episode.sim, episode.monitor, episode.agent
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CliError(f"--out: cannot create {out}: {error.strerror}") from None
    known = grid.known_extent(agent.grid, agent.stages.grid)  # the map grows: export what is known
    pgm, yaml_path = grid.to_ros(known, out / "map", "trinary", agent.stages.grid)
    imageio.write_png(out / "map.png", grid.to_png(known))
    with open(out / "trajectory.csv", "w", encoding="utf-8") as f:
        f.write("t,x,y,theta,odom_x,odom_y,odom_theta,map_x,map_y,map_theta\n")
        f.writelines(",".join(f"{v:.4f}" for v in row) + "\n" for row in episode.trajectory)
    true, odometry, corrected = monitor.trajectories()
    true.write_tum(out / "true.tum")
    odometry.write_tum(out / "odometry.tum")
    corrected.write_tum(out / "corrected.tum")
    written = [
        pgm.name,
        yaml_path.name,
        "map.png",
        "trajectory.csv",
        "true.tum",
        "odometry.tum",
        "corrected.tum",
    ]
    last = agent.last
    if last is not None:
        images = last.images if last.images else (sim.truth.frame.images if sim.truth is not None else {})
        for name, image in images.items():
            imageio.write_png(out / f"{name}.png", image)
            written.append(f"{name}.png")
        if last.stereo is not None:
            disparity = last.stereo.disparity
            geometry = sim.spec.rig.geometry
            imageio.write_pfm(out / "disparity.pfm", disparity)
            imageio.write_png(
                out / "depth.png", imageio.depth_to_grey(geometry.fx * geometry.baseline / disparity)
            )
            written += ["disparity.pfm", "depth.png"]
    written += report.write_figure_data(out, episode)
    return written


def _sensor(args: argparse.Namespace) -> str:
    """The ``--sensor`` name, from the flag or its aliases ``--truth-sensor`` (ideal) and ``--views``
    (the stereo views)."""
    sensor = args.sensor
    if args.truth_sensor:
        if sensor not in (None, "ideal"):
            raise CliError(f"--truth-sensor is --sensor ideal: it cannot go with --sensor {sensor}")
        sensor = "ideal"
    if args.views is not None:
        implied = "stereo" if args.views == "trinocular" else "binocular"
        if sensor not in (None, implied):
            raise CliError(f"--views {args.views} is --sensor {implied}: it cannot go with --sensor {sensor}")
        sensor = implied
    return "stereo" if sensor is None else str(sensor)


def cmd_run(args: argparse.Namespace) -> int:
    scenario = _load(args)
    if args.max_sim_time is not None and not (math.isfinite(args.max_sim_time) and args.max_sim_time > 0):
        raise CliError(f"--max-sim-time: must be a positive number of seconds, got {args.max_sim_time}")
    goal = _floats(args.goal, 2, "--goal") if args.goal is not None else None
    _calibration(scenario, args.rig)  # a bad rig file is refused before anything runs
    spec = RunSpec(
        scenario=args.scenario,
        seed=args.seed,
        sensor=_sensor(args),
        task="explore" if goal is None else "goal",
        goal=None if goal is None else (goal[0], goal[1]),
        max_sim_time=DEFAULT_MAX_SIM_TIME if args.max_sim_time is None else args.max_sim_time,
        localise=args.localise,
        rig=args.rig,
        resolution=args.resolution,
    )
    try:
        episode = Episode(spec, scenario, keep_snapshots=bool(args.out))
    except GoalError as error:
        raise CliError(f"--goal: {error}") from None
    world, agent = episode.world, episode.agent
    # the bar counts simulated seconds against the time limit; a task done before it ends the bar at 100 %
    with tqdm(total=round(spec.max_sim_time), unit="sim s", file=sys.stderr, disable=args.quiet) as bar:
        shown = 0
        while episode.running:
            episode.step()
            if int(world.time) > shown:
                bar.update(int(world.time) - shown)
                shown = int(world.time)
                bar.set_postfix(status=str(agent.status), collisions=world.collisions, refresh=False)
        if episode.done:
            bar.total = bar.n = max(math.ceil(world.time), 1)
            bar.set_postfix(status=str(agent.status), collisions=world.collisions, refresh=False)
            bar.refresh()
    summary = episode.result()
    if args.out:
        summary["written"] = _write_run_outputs(Path(args.out), episode)
    if args.json:
        _print_json(summary)
    else:
        print(
            f"{scenario.name}: {summary['status']} after {summary['sim_time']} s simulated "
            f"({summary['wall_time']} s wall), explored {summary['explored_fraction']}, "
            f"map accuracy {summary['map_accuracy']}, false free cells {summary['false_free_cells']}, "
            f"collisions {summary['collisions']}"
        )
    done = summary["status"] in ("reached", "explored")
    return EXIT_OK if done else EXIT_NOT_COMPLETED


def _plan_map(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray, float, tuple[float, float], bool]:
    """(blocked, unknown, resolution, origin, rows_from_top) of the --map argument."""
    path = Path(args.map)
    suffix = path.suffix.lower()
    if suffix == ".map":
        omap = mapfiles.read_movingai_map(path, resolution=args.resolution or mapfiles.MOVINGAI_RESOLUTION)
        resolution = 1.0 if args.cells and args.resolution is None else omap.resolution
        return omap.occupied, omap.unknown, resolution, (0.0, 0.0), True
    if suffix in (".yaml", ".yml", ".pgm"):
        omap = mapfiles.read_ros_map(path, resolution=args.resolution)
        return omap.occupied, omap.unknown, omap.resolution, omap.origin, False
    scenario = load_scenario(args.map, resolution=args.resolution)
    world = World(scenario)
    blocked = world.raster(scenario.grid_resolution)
    return blocked, np.zeros_like(blocked), scenario.grid_resolution, (0.0, 0.0), False


def cmd_plan(args: argparse.Namespace) -> int:
    for name in ("alpha_max", "safe_distance", "radius"):
        value = getattr(args, name)
        if not math.isfinite(value):
            raise CliError(f"--{name.replace('_', '-')}: must be finite, got {value}")
    blocked, unknown, resolution, origin, from_top = _plan_map(args)
    rows, cols = blocked.shape
    try:
        config = planning.PlannerConfig(
            resolution=resolution,
            robot_radius=args.radius,
            safe_distance=args.safe_distance,
            alpha_max=args.alpha_max,
        )
    except ValueError as error:
        raise CliError(str(error)) from None

    def to_cell(text: str, what: str) -> tuple[int, int]:
        a, b = _floats(text, 2, what)
        if args.cells:
            if a != int(a) or b != int(b):
                raise CliError(f"{what}: --cells takes whole cell coordinates, got {text!r}")
            col, row_top = int(a), int(b)
            row = rows - 1 - row_top if from_top else row_top
        else:
            col, row = math.floor((a - origin[0]) / resolution), math.floor((b - origin[1]) / resolution)
        if not (0 <= row < rows and 0 <= col < cols):
            raise CliError(f"{what}: {text} is outside the map ({cols} x {rows} cells)")
        if blocked[row, col]:
            raise CliError(f"{what}: {text} is inside an obstacle")
        return row, col

    start, goal = to_cell(args.start, "--start"), to_cell(args.goal, "--goal")
    result = planning.plan(blocked, start, goal, config, unknown=unknown & ~blocked)

    def show(cell: tuple[int, int]) -> list[float]:
        row, col = cell
        if args.cells:
            return [col, rows - 1 - row if from_top else row]
        return [
            round(origin[0] + (col + 0.5) * resolution, 6),
            round(origin[1] + (row + 0.5) * resolution, 6),
        ]

    payload = {
        "cost": None if result is None else result.cost,
        "length": None if result is None else result.length,
        "path": [] if result is None else [show(c) for c in result.path],
    }
    if args.json:
        _print_json(payload)
    elif result is None:
        print("no path: the goal cannot be reached from the start")
    else:
        print(f"cost {result.cost:.6f}, length {result.length:.6f}, {len(result.path)} cells")
    return EXIT_OK if result is not None else EXIT_NOT_COMPLETED


def cmd_serve(args: argparse.Namespace) -> int:
    if not 1 <= args.port <= 65535:
        raise CliError(f"--port: must be 1..65535, got {args.port}")
    if not (math.isfinite(args.speed) and 0 < args.speed <= 50):
        raise CliError(f"--speed: must be in (0, 50], got {args.speed}")
    if not args.no_viser and not 0 <= args.viser_port <= 65535:
        raise CliError(f"--viser-port: must be 0..65535 (0: any free port), got {args.viser_port}")
    if not args.no_viser and args.viser_port == args.port:
        raise CliError(f"--viser-port: {args.viser_port} is already the --port of the REST API")
    # the service lives in server/; the library never imports it
    from server.app import ServeError, bind, require_token_off_loopback, serve
    from server.security import TOKEN_ENV, Policy, PolicyError

    token = args.token if args.token is not None else os.environ.get(TOKEN_ENV) or None
    try:
        policy = Policy.create(allow_origins=args.allow_origin, token=token, max_body=args.max_body)
        require_token_off_loopback(args.host, policy)
    except PolicyError as error:
        raise CliError(f"--allow-origin/--token/--max-body: {error}") from None
    except ServeError as error:
        raise CliError(str(error)) from None
    _calibration(_load(args), args.rig)  # a bad scenario, seed or rig file is refused before anything starts
    try:
        sock = bind(args.host, args.port)  # a taken port is refused here, in one line
    except ServeError as error:
        raise CliError(str(error)) from None
    viser_port = None if args.no_viser else args.viser_port
    try:
        serve(  # it says when it starts and, once the simulation runs, where it listens
            args.scenario,
            host=args.host,
            port=args.port,
            speed=args.speed,
            seed=args.seed,
            rig=args.rig,
            viser_port=viser_port,
            policy=policy,
            sock=sock,
            config=AgentConfig(localisation=LocalisationConfig()) if args.localise else None,
            sensor=args.sensor,
        )
    except ServeError as error:
        raise CliError(str(error)) from None
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    if args.frames < 1:
        raise CliError(f"--frames: must be at least 1, got {args.frames}")
    results = bench.run(args.target, frames=args.frames)
    if args.json:
        _print_json(results, indent=2)
    else:
        print(bench.format_results(results))
    return EXIT_OK


def cmd_sweep(args: argparse.Namespace) -> int:
    from spinoza import sweep

    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers: must be at least 1, got {args.workers}")
    if args.serial and args.address is not None:
        raise CliError("--serial runs without Ray: it cannot go with --address")
    bar: tqdm[Any] | None = None

    def progress(done: int, total: int, failed: int) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, unit="run", file=sys.stderr, disable=args.quiet or total == 0)
        bar.n = done
        bar.set_postfix(failed=failed, refresh=False)
        bar.refresh()

    try:
        file = sweep.read_spec_file(Path(args.spec)) if args.spec is not None else {}
        spec = sweep.resolve(
            sweep.SweepInput(
                file=file,
                file_name=f"SPEC {args.spec}" if args.spec is not None else "SPEC",
                scenarios=args.scenarios,
                seeds=args.seeds,
                sensors=args.sensors,
                sets=args.set,
                max_sim_time=args.max_sim_time,
                task=args.task,
                goal=args.goal,
            )
        )
        try:
            result = sweep.run_sweep(
                spec,
                Path(args.out),
                workers=args.workers,
                address=args.address,
                serial=args.serial,
                retry_failed=args.retry_failed,
                progress=progress,
                log=None if args.quiet else sweep.print_line,
            )
        finally:
            if bar is not None:
                bar.close()
    except sweep.SweepError as error:
        raise CliError(str(error)) from None
    except ConnectionError as error:
        raise CliError(f"--address: cannot reach the Ray cluster {args.address}: {error}") from None
    errors = sum(row.get("error") is not None for row in result.rows)
    if args.json:
        _print_json({**result.as_dict(), "errors": errors})
    else:
        print(sweep.describe(result))
    return EXIT_OK if errors == 0 else EXIT_NOT_COMPLETED


def cmd_report(args: argparse.Namespace) -> int:
    from spinoza import report as reports

    out = Path(args.out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise CliError(f"--out: the report must end in .html, got {out.name!r}")
    if args.dir is None and args.run is None:
        raise CliError("DIR: give a sweep's directory, or a run's with --run")
    try:
        page = reports.build_report(
            None if args.dir is None else Path(args.dir), None if args.run is None else Path(args.run)
        )
    except reports.ReportError as error:
        raise CliError(str(error)) from None
    try:
        out.write_text(page, encoding="utf-8")
    except OSError as error:
        raise CliError(f"--out: cannot write {out}: {error.strerror}") from None
    print(f"wrote {out}: {page.count('<img ')} figures, {len(page) / 1e6:.1f} MB")
    return EXIT_OK


SENSOR_HELP = (
    "what the robot senses with: stereo (trinocular, the default), binocular (the left pair), "
    "laser (a planar scanner, 180 degrees, 8 m, 0.30 m high), sonar (a ring of 16 transducers, "
    "25-degree beams), or ideal (REFERENCE ONLY: the true nearest surface along each camera column); "
    "the laser's and the sonar's parameters are in the scenario's sensors section"
)
LOCALISE_HELP = "correct the odometry by matching each frame against the surfaces mapped so far"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="spinoza", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    rig_help = "a rig file from spinoza calibrate (default: the shipped calibration of the default rig)"
    calibrate = sub.add_parser("calibrate", help="calibrate the rig from the target; write a rig file")
    calibrate.add_argument("--scenario", default="calibration", help="a world with a checkerboard target")
    calibrate.add_argument("--out", required=True, help="the rig file to write (.json)")
    calibrate.add_argument("--json", action="store_true", help="print the report as one JSON object")
    calibrate.add_argument("--quiet", action="store_true", help="no progress bar")
    calibrate.set_defaults(func=cmd_calibrate)

    render = sub.add_parser("render", help="render what the three cameras see, with true depth and disparity")
    render.add_argument("--scenario", required=True, help="a shipped name, a .json file, or a map file")
    render.add_argument("--pose", help="X,Y,THETA in metres and radians (default: the scenario's start)")
    render.add_argument("--resolution", type=float, help="metres per pixel or cell of a map file")
    render.add_argument("--seed", type=int, help="camera-noise seed (default: the scenario's)")
    render.add_argument("--out", required=True, help="directory for the PNG and PFM files")
    render.add_argument("--rig", help=rig_help)
    render.set_defaults(func=cmd_render)

    stereo_parser = sub.add_parser("stereo", help="the stereo and validation stages on image files")
    stereo_parser.add_argument("ref", help="the reference image (colour is converted to grey)")
    stereo_parser.add_argument(
        "--view",
        action="append",
        default=[],
        help="FILE:OX,OY, a view and its pixel offset per unit disparity",
    )
    stereo_parser.add_argument("--disparities", type=int, default=20, help="disparities 0..N-1 (default 20)")
    stereo_parser.add_argument("--out", help="write the disparity: .pfm (NaN invalid) or .png (16-bit, x16)")
    stereo_parser.add_argument(
        "--json", action="store_true", help="print density, timing and reasons as JSON"
    )
    stereo_parser.set_defaults(func=cmd_stereo)

    run = sub.add_parser("run", help="run the closed loop headless and print the metrics")
    run.add_argument("--scenario", required=True, help="a shipped name, a .json file, or a map file")
    task = run.add_mutually_exclusive_group(required=True)
    task.add_argument("--explore", action="store_true", help="explore until nothing reachable is unknown")
    task.add_argument("--goal", help="X,Y in metres: go there")
    run.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    run.add_argument(
        "--max-sim-time", type=float, help=f"simulated seconds (default {DEFAULT_MAX_SIM_TIME:g})"
    )
    run.add_argument("--sensor", choices=SENSORS, help=SENSOR_HELP)
    run.add_argument(
        "--views", choices=["trinocular", "binocular"], help="stereo views; binocular is --sensor binocular"
    )
    run.add_argument(
        "--localise",
        action="store_true",
        help=LOCALISE_HELP,
    )
    run.add_argument(
        "--truth-sensor", action="store_true", help="REFERENCE ONLY: --sensor ideal, an ideal range sensor"
    )
    run.add_argument("--resolution", type=float, help="metres per pixel or cell of a map file")
    run.add_argument("--json", action="store_true", help="print the final metrics as one JSON object")
    run.add_argument(
        "--out",
        help="directory for the map (PGM+YAML, PNG), trajectory (CSV; true and odometry TUM) and last images",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--rig", help=rig_help)
    run.set_defaults(func=cmd_run)

    plan = sub.add_parser("plan", help="plan a path on a map file or scenario with the safe wavefront")
    plan.add_argument("--map", required=True, help="a ROS .yaml/.pgm, a Moving AI .map, or a scenario")
    plan.add_argument("--start", required=True, help="X,Y (metres, or cells with --cells)")
    plan.add_argument("--goal", required=True, help="X,Y (metres, or cells with --cells)")
    plan.add_argument(
        "--cells", action="store_true", help="Moving AI cell coordinates: x = column, y = row from top"
    )
    plan.add_argument("--alpha-max", type=float, default=8.0)
    plan.add_argument("--safe-distance", type=float, default=0.60)
    plan.add_argument("--radius", type=float, default=0.20)
    plan.add_argument("--resolution", type=float, help="metres per cell (map files without a scale)")
    plan.add_argument("--json", action="store_true", help='print {"cost", "length", "path"}')
    plan.set_defaults(func=cmd_plan)

    serve_parser = sub.add_parser("serve", help="run the live service (REST API, dashboard, viser)")
    serve_parser.add_argument(
        "--scenario", default="lab", help="a shipped name or a scenario file (default lab)"
    )
    serve_parser.add_argument("--host", default="127.0.0.1")
    serve_parser.add_argument("--port", type=int, default=8000)
    serve_parser.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second")
    serve_parser.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    serve_parser.add_argument("--rig", help=rig_help)
    serve_parser.add_argument("--sensor", choices=SENSORS, default="stereo", help=SENSOR_HELP)
    serve_parser.add_argument("--viser-port", type=int, default=8080, help="the viser 3-D view's port")
    serve_parser.add_argument("--no-viser", action="store_true", help="run without the viser view")
    serve_parser.add_argument(
        "--localise",
        action="store_true",
        help=LOCALISE_HELP,
    )
    serve_parser.add_argument(
        "--allow-origin",
        action="append",
        default=[],
        metavar="ORIGIN",
        help="also accept writes and WebSockets from pages of this origin (http://host:port); repeatable",
    )
    serve_parser.add_argument(
        "--token",
        help="require this bearer token on every request (default: $SPINOZA_TOKEN); needed off loopback",
    )
    serve_parser.add_argument(
        "--max-body", type=int, default=1 << 20, help="largest request body in bytes (default 1 MiB)"
    )
    serve_parser.set_defaults(func=cmd_serve)

    sweep_parser = sub.add_parser(
        "sweep", help="many headless runs as Ray tasks (local by default), one Parquet row per run, resumable"
    )
    sweep_parser.add_argument(
        "spec", nargs="?", help="a YAML or JSON sweep spec (scenarios, seeds, sensors, set, max_sim_time...)"
    )
    sweep_parser.add_argument("--scenarios", help="A,B,...: shipped names or scenario files")
    sweep_parser.add_argument("--seeds", help="N (1..N), a range A-B or a list A,B,... (default 1)")
    sweep_parser.add_argument("--sensors", help=f"A,B,... of {', '.join(SENSORS)} (default stereo)")
    sweep_parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="PARAM=V1,V2",
        help="an agent parameter's values (dotted: grid.update=paper,guarded); repeatable",
    )
    sweep_parser.add_argument(
        "--max-sim-time", type=float, help=f"simulated seconds per run (default {DEFAULT_MAX_SIM_TIME:g})"
    )
    sweep_parser.add_argument("--task", choices=["explore", "goal"], help="explore (default) or go to --goal")
    sweep_parser.add_argument("--goal", help="X,Y in metres: every run goes there")
    sweep_parser.add_argument("--out", required=True, help="directory of the table (results.parquet)")
    sweep_parser.add_argument(
        "--workers", type=int, help="runs at once (default: the Ray cluster's CPUs, locally the cores)"
    )
    sweep_parser.add_argument("--address", help="a Ray cluster's address (default: a local Ray)")
    sweep_parser.add_argument("--serial", action="store_true", help="run one after another here, without Ray")
    sweep_parser.add_argument("--retry-failed", action="store_true", help="run the failed rows again")
    sweep_parser.add_argument("--json", action="store_true", help="print how the sweep went as JSON")
    sweep_parser.add_argument("--quiet", action="store_true", help="no progress bar")
    sweep_parser.set_defaults(func=cmd_sweep)

    report_parser = sub.add_parser(
        "report", help="one offline HTML page: a sweep's comparison, a run's figures"
    )
    report_parser.add_argument("dir", nargs="?", help="a sweep's directory (spinoza sweep --out)")
    report_parser.add_argument("--run", help="a run's directory (spinoza run --out): the paper's figures")
    report_parser.add_argument("--out", required=True, help="the page to write (.html)")
    report_parser.set_defaults(func=cmd_report)

    bench_parser = sub.add_parser("bench", help="benchmarks, as ratios against a peer in the same process")
    bench_parser.add_argument("target", nargs="?", default="all", choices=[*bench.TARGETS, "all"])
    bench_parser.add_argument("--frames", type=int, default=30, help="frames to time (median reported)")
    bench_parser.add_argument("--json", action="store_true", help="print the results as JSON")
    bench_parser.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # OpenCV logs its own "[ERROR]" lines (a broken PNG) before our one-line reason; the reason says it
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        return int(args.func(args))
    except (CliError, ScenarioError, imageio.ImageFileError, RigFileError, CalibrationError) as error:
        print(f"spinoza {args.command}: {error}".splitlines()[0], file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
