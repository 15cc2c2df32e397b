"""Benchmarks (DESIGN 7): per-stage milliseconds and ratios against a peer in the same process.

Tests never time things; this module does, for ``spinoza bench``. Each target returns plain JSON data.

* ``plan``: the planner's stages at 1024x1024 beside scipy's Dijkstra and scikit-image's
  ``MCP_Geometric`` (see :mod:`spinoza.bench.plan`), and the grid's 128-column update.
* ``loop``: exploring ``lab``, ``office``, ``willow`` and ``campus`` headless (:data:`LOOP_WORLDS`):
  wall ms per stereo frame (median, 95th percentile), the real-time factor, and the map's cells
  against the world's bounding box.
* ``localise``: the localiser's milliseconds per stereo frame exploring ``lab`` with the realistic
  odometry, beside the rest of the agent's frame in the same run, and the grid's size.
* ``serve``: a bounded load check of ``spinoza serve`` on loopback (50 clients polling the state at
  10 Hz for 20 s): p99 latency and the simulation's real-time factor.
* ``stereo``: our matcher (trinocular and binocular, with validation) against ``cv2.StereoBM``
  (blockSize 5, one pair) on the same rendered frame, at 128x120 with 20 disparities and at 640x480
  with 64. Like with like: both sides on one thread, then both on the machine's threads (our SAD
  row blocks and OpenCV's pool alike); StereoBM needs a multiple of 16 disparities, so against our
  20 it runs its two nearest settings, 16 and 32, and each ratio's key names both sides' disparities
  and threads. The matcher's compile time is apart from the timings: its first call in a fresh
  process with an empty numba cache and with this machine's. Then accuracy: density and
  bad-pixel rate (|d - d_true| > 1 among valid pixels) on rendered frames of the lab-scale shipped
  worlds against the renderer's truth, binocular and trinocular, and on Middlebury Tsukuba.

* ``render``: one rig frame (three 128x120 images with true depth) on the default world ``lab`` from
  several poses along its free space; the median time, its share of the paper's 500 ms frame period,
  and the ratio to the peer renderer that supersamples every pixel (what adaptive supersampling saves).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from spinoza import calibrate, metrics
from spinoza.conventions import VIEW_OFFSETS
from spinoza.perception import calibration, stereo
from spinoza.perception.frames import stereo_views
from spinoza.sim.render import Renderer, RigConfig, RigFrame, make_rig
from spinoza.sim.scenario import Scenario, load_scenario, shipped_scenarios
from spinoza.sim.world import World
from spinoza.simulation import rig_geometry

FRAME_PERIOD_MS = 500.0  # the paper's 2 Hz stereo rate


def median_ms(fn: Callable[[], object], repeats: int) -> float:
    """The median wall time of ``repeats`` calls, in ms, after one warm-up call."""
    fn()  # warm-up: numba compilation and caches
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000.0)
    return statistics.median(times)


def bench_render(frames: int = 30) -> dict[str, Any]:
    scenario = load_scenario("lab")
    world = World(scenario)
    rig = make_rig(RigConfig.from_spec(scenario.rig))
    adaptive, reference = Renderer(rig), Renderer(rig, supersample_all=True)
    snapshots = []
    for _ in range(8):  # drive a little so the frames differ
        world.step(0.4, 0.5, 0.25)
        snapshots.append(world.snapshot())
    rng = np.random.default_rng(0)
    state = {"i": 0}

    def frame(renderer: Renderer) -> Callable[[], object]:
        def run() -> object:
            state["i"] += 1
            return renderer.render(snapshots[state["i"] % len(snapshots)], rng)

        return run

    ours = median_ms(frame(adaptive), frames)
    peer = median_ms(frame(reference), max(frames // 3, 3))
    # the raw rig as the loop runs it with the shipped calibration: raw images, then the warp tables
    calib = calibrate.load_rig(calibration.DEFAULT_RIG_FILE, scenario.rig)
    tables = calibration.warp_tables(calib)
    raw_renderer = calibrate.raw_renderer(rig.config, tables)

    def raw_frame() -> object:
        state["i"] += 1
        raw = raw_renderer.render(snapshots[state["i"] % len(snapshots)], rng)
        return calibrate.rectify_frame(raw, tables, calib)

    raw_ms = median_ms(raw_frame, frames)
    w, h = rig.config.image_size
    rw, rh = rig.config.raw_size
    return {
        "scenario": scenario.name,
        "images": f"3 x {w}x{h}, supersample {rig.config.supersample}",
        "rig_frame_ms": round(ours, 3),
        "share_of_frame_period": round(ours / FRAME_PERIOD_MS, 5),
        "peer": "the same renderer supersampling every pixel",
        "peer_ms": round(peer, 3),
        "ratio_to_peer": round(ours / peer, 3),
        "raw_rig_frame": f"3 x {rw}x{rh} raw (the pixels the warp tables read), rectified to 3 x {w}x{h}",
        "raw_rig_frame_ms": round(raw_ms, 3),
        "raw_over_ideal_rig_frame": round(raw_ms / ours, 3),
    }


SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"  # ../shared/data
TSUKUBA = SHARED_DATA / "tsukuba"
ACCURACY_POSES = 4  # rendered frames per world for the accuracy report


def stereobm_disparities(disparities: int) -> list[int]:
    """StereoBM's settings nearest ``disparities``: it needs a multiple of 16, so the one below (at
    least 16) and the one above, or just ``disparities`` when it is one."""
    below, above = max(16, 16 * (disparities // 16)), 16 * math.ceil(disparities / 16)
    return sorted({below, above})


@contextlib.contextmanager
def threads_for_both(threads: int) -> Iterator[None]:
    """Our matcher (its SAD row blocks and OpenCV's LoG) and OpenCV's StereoBM on ``threads``
    threads each, restored on exit: a ratio compares like with like."""
    sad, cv = stereo.SAD_THREADS, cv2.getNumThreads()
    stereo.SAD_THREADS = threads
    cv2.setNumThreads(threads)
    try:
        yield
    finally:
        stereo.SAD_THREADS = sad
        cv2.setNumThreads(cv)


def _stereo_speed(
    frame: RigFrame, geometry: stereo.RigGeometry, disparities: int, repeats: int
) -> dict[str, Any]:
    """Our matcher against StereoBM on one frame, at 1 thread and at the machine's threads, ours
    over our disparity range and StereoBM over its nearest settings; every ratio's key names both
    sides' disparities and threads."""
    config = stereo.StereoConfig(disparities=disparities)
    ref, tri = stereo_views(frame.images, "trinocular", VIEW_OFFSETS)
    _, bino = stereo_views(frame.images, "binocular", VIEW_OFFSETS)
    left, right = frame.images["left"], frame.images["ref"]
    peers = {d: cv2.StereoBM_create(numDisparities=d, blockSize=5) for d in stereobm_disparities(disparities)}  # type: ignore[attr-defined]
    ms: dict[str, float] = {}
    ratios: dict[str, float] = {}
    for threads in sorted({1, stereo.SAD_THREADS}):
        unit = "thread" if threads == 1 else "threads"
        with threads_for_both(threads):
            ours = {
                "trinocular": median_ms(lambda: stereo.match(ref, tri, config, geometry), repeats),
                "binocular": median_ms(lambda: stereo.match(ref, bino, config, geometry), repeats),
            }
            theirs = {
                d: median_ms(functools.partial(bm.compute, left, right), repeats) for d, bm in peers.items()
            }
        for views, t in ours.items():
            ms[f"{views}_{disparities}_disparities_{threads}_{unit}"] = round(t, 3)
        for d, t in theirs.items():
            ms[f"stereobm_{d}_disparities_{threads}_{unit}"] = round(t, 3)
            for views, t_ours in ours.items():
                key = f"{views}_{disparities}_disparities_over_stereobm_{d}_disparities_{threads}_{unit}"
                ratios[key] = round(t_ours / t, 3)
    h, w = ref.shape
    return {
        "size": f"{w}x{h}x{disparities}",
        "peer": f"cv2.StereoBM (OpenCV {cv2.__version__}, blockSize 5, one pair: left and reference)",
        "ours": "spinoza.perception.stereo.match (LoG, 5x5 SAD, validation; trinocular: two pairs)",
        "ms": ms,
        "ratios": ratios,
    }


COMPILE_PROBE = """
import time
import numpy as np
t0 = time.perf_counter()
from spinoza.perception import stereo
t1 = time.perf_counter()
rng = np.random.default_rng(0)
ref = rng.integers(0, 255, (120, 128), dtype=np.uint8)
views = [
    stereo.View(np.roll(ref, -3, axis=1), (-1.0, 0.0)),
    stereo.View(np.roll(ref, 3, axis=0), (0.0, -1.0)),
]
stereo.match(ref, views, stereo.StereoConfig())
t2 = time.perf_counter()
stereo.match(ref, views, stereo.StereoConfig())
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def stereo_compile_seconds() -> dict[str, float]:
    """The matcher's first call in a fresh process with an empty numba cache (compiling every
    kernel) and with the cache this machine already holds (loading them), apart from the timings."""
    out: dict[str, float] = {}
    root = str(Path(__file__).resolve().parents[2])
    with tempfile.TemporaryDirectory(prefix="spinoza-numba-") as empty_cache:
        for name, cache in (("cold_cache", empty_cache), ("warm_cache", None)):
            env = dict(os.environ, PYTHONPATH=root)
            if cache is not None:
                env["NUMBA_CACHE_DIR"] = cache
            done = subprocess.run(
                [sys.executable, "-c", COMPILE_PROBE],
                env=env,
                capture_output=True,
                text=True,
                check=True,
                timeout=600,
            )
            _, first, second = (float(v) for v in done.stdout.split())
            out[f"first_call_{name}_s"] = round(first, 3)
            out[f"second_call_{name}_ms"] = round(1000 * second, 3)
    return out


def _render(scenario_name: str, config: RigConfig) -> tuple[RigFrame, stereo.RigGeometry]:
    scenario = load_scenario(scenario_name)
    rig = make_rig(config)
    geometry = rig_geometry(rig)
    frame = Renderer(rig).render(World(scenario).snapshot(), np.random.default_rng(scenario.seed))
    return frame, geometry


ACCURACY_VARIANTS: dict[str, tuple[str, stereo.StereoConfig]] = {
    "binocular": ("binocular", stereo.StereoConfig()),
    "trinocular": ("trinocular", stereo.StereoConfig()),
    # the optional switches, each reported on its own (DESIGN 3: off by default)
    "trinocular_subpixel": ("trinocular", stereo.StereoConfig(subpixel=True)),
    "trinocular_uniqueness_0.1": ("trinocular", stereo.StereoConfig(uniqueness_ratio=0.1)),
}


def world_accuracy(name: str, poses: int = ACCURACY_POSES, seed: int = 0) -> dict[str, Any]:
    """Accuracy of each :data:`ACCURACY_VARIANTS` over ``poses`` rendered frames of one shipped world,
    on the pixels that see obstacles (between the floor and 1.8 m)."""
    scenario = load_scenario(name)
    world = World(scenario)
    rig = make_rig(RigConfig.from_spec(scenario.rig))
    geometry = rig_geometry(rig)
    renderer = Renderer(rig)
    rng = np.random.default_rng(seed)
    totals: dict[str, metrics.StereoAccuracy] = {}
    for pose in metrics.free_poses(world, poses, rng):
        snapshot = dataclasses.replace(world.snapshot(), T_world_robot=pose)
        frame = renderer.render(snapshot, rng)
        mask = metrics.obstacle_pixels(frame.depth["ref"], geometry)
        for variant, (views, config) in ACCURACY_VARIANTS.items():
            ref, others = stereo_views(frame.images, views, VIEW_OFFSETS)  # type: ignore[arg-type]
            result = stereo.match(ref, others, config, geometry)
            accuracy = metrics.stereo_accuracy(result.disparity, frame.disparity, mask)
            totals[variant] = totals[variant] + accuracy if variant in totals else accuracy
    return {variant: acc.as_dict() for variant, acc in totals.items()}


def tsukuba_accuracy() -> dict[str, Any] | None:
    """Tsukuba (reference col3; col4 at (-1, 0), col2 at (1, 0)); None when the data is absent."""
    if not TSUKUBA.is_dir():
        return None
    from spinoza import imageio

    ref = imageio.read_grey(TSUKUBA / "scene1.row3.col3.ppm")
    col4 = imageio.read_grey(TSUKUBA / "scene1.row3.col4.ppm")
    col2 = imageio.read_grey(TSUKUBA / "scene1.row3.col2.ppm")
    truth_raw = imageio.read_grey(TSUKUBA / "truedisp.row3.col3.pgm").astype(np.float32)
    truth = np.where(truth_raw > 0, truth_raw / 16.0, np.nan)
    out = {}
    for name, views in (
        ("binocular", [stereo.View(col4, (-1.0, 0.0))]),
        ("trinocular", [stereo.View(col4, (-1.0, 0.0)), stereo.View(col2, (1.0, 0.0))]),
    ):
        result = stereo.match(ref, views, stereo.StereoConfig())
        out[name] = metrics.stereo_accuracy(result.disparity, truth).as_dict()
    return out


def bench_stereo(frames: int = 30) -> dict[str, Any]:
    small = _render("lab", RigConfig())
    large = _render("lab", RigConfig(image_size=(640, 480)))
    # lab-scale worlds only: a building-scale world's random free poses (metrics.free_poses) fall
    # mostly on floor the robot never reaches, campus's ground between its buildings, willow's grey
    # outside its building
    worlds = {
        name: world_accuracy(name)
        for name in shipped_scenarios()
        if name != "calibration" and not load_scenario(name).building_scale
    }
    return {
        "speed_128x120x20": _stereo_speed(*small, 20, frames),
        "speed_640x480x64": _stereo_speed(*large, 64, max(frames // 3, 3)),
        "compile": stereo_compile_seconds(),
        "accuracy_rendered": worlds,
        "accuracy_tsukuba": tsukuba_accuracy(),
    }


def bench_plan(frames: int = 30) -> dict[str, Any]:
    """The planner at 1024x1024 against scipy and scikit-image (see spinoza.bench.plan), and the
    occupancy grid's 128-column ray update on the lab's grid."""
    from spinoza.bench import plan as bench_plan
    from spinoza.geometry import Pose2
    from spinoza.mapping import grid

    results: dict[str, Any] = {
        k: (round(v, 4) if isinstance(v, float) else v) for k, v in bench_plan.benchmark().items()
    }
    config = grid.GridConfig()
    empty = grid.OccupancyGrid.empty((12.0, 10.0), config)
    rng = np.random.default_rng(0)
    bearing = np.linspace(0.7, -0.7, 128)
    ranges = rng.uniform(0.5, 3.0, 128)
    pose = Pose2(6.0, 5.0, 0.3)
    results["grid_update_128_columns_ms"] = round(
        median_ms(
            lambda: grid.update(empty, pose, bearing, ranges, ranges + 0.1, np.ones(128, bool), config), 200
        ),
        4,
    )
    return results


LOOP_WORLDS: tuple[tuple[str, float], ...] = (
    ("lab", 1200.0),
    ("office", 1200.0),
    ("willow", 120.0),
    ("campus", 120.0),
)
"""The worlds ``bench loop`` explores and the simulated seconds it gives each at most: the two
lab-scale ones to the end, the building-scale ``willow`` (54 x 58.7 m) and ``campus`` (100 x 100 m)
for their first two minutes."""


def loop_frames(scenario: Scenario, max_sim_time: float) -> dict[str, Any]:
    """Explore ``scenario`` headless for at most ``max_sim_time`` simulated seconds, timing every
    stereo frame: the wall time from one frame's observation to the next (its render, stereo, map,
    costmap and re-plan, and the control periods between), with the grid's size."""
    from spinoza.agent import Mode
    from spinoza.simulation import Simulation

    sim = Simulation.with_agent()
    sim.reset(scenario)
    agent = sim.agent
    assert agent is not None and sim.world is not None
    agent.start_exploring()
    frame_ms: list[float] = []
    frames = agent.frames
    t_last = time.perf_counter()
    while agent.mode == Mode.EXPLORE and sim.world.time < max_sim_time:
        sim.step()
        if agent.frames != frames:
            now = time.perf_counter()
            frame_ms.append((now - t_last) * 1000.0)
            t_last, frames = now, agent.frames
    ms = np.array(frame_ms[1:])  # the first frame loads the renderer's scene and numba's caches
    rows, cols = agent.classes().shape
    width, height = scenario.size
    res = agent.costmap.resolution
    return {
        "status": str(agent.status),
        "sim_time_s": round(sim.world.time, 1),
        "wall_time_s": round(sim.wall_time, 2),
        "frames": agent.frames,
        "grid_cells": f"{rows} x {cols} ({rows * cols} cells at {res:g} m)",
        # the map grows with what is seen: against the world's bounding box at the same cells
        "world_cells": f"{math.ceil(height / res)} x {math.ceil(width / res)}",
        "frame_ms_median": round(float(np.median(ms)), 2) if ms.size else None,
        "frame_ms_p95": round(float(np.percentile(ms, 95)), 2) if ms.size else None,
        "real_time_factor": round(sim.world.time / sim.wall_time, 1),
    }


def bench_loop(frames: int = 30) -> dict[str, Any]:
    """The closed loop exploring headless in :data:`LOOP_WORLDS`, one process: wall ms per stereo
    frame (median and 95th percentile) and the real-time factor of each, and each building-scale
    world's median over lab's (a frame's cost should not grow with the building)."""
    out: dict[str, Any] = {}
    for name, max_sim_time in LOOP_WORLDS:
        out[name] = loop_frames(load_scenario(name), max_sim_time)
    lab = out["lab"]["frame_ms_median"]
    for name in ("willow", "campus"):
        median = out[name]["frame_ms_median"]
        if lab and median:
            out[f"{name}_over_lab_median_frame"] = round(median / lab, 2)
    return out


LOCALISE_FRAMES = 120  # frames timed at least (a minute of exploring)


def bench_localise(frames: int = 30) -> dict[str, Any]:
    """The localiser's cost per stereo frame exploring ``lab`` with the realistic odometry: its
    correction (the surface map's likelihood field and the scan match) and its surface map's update,
    beside the rest of the agent's frame (stereo, the grid, the costmap, the re-plan) in the same
    run, with the grid's size."""
    from spinoza.agent import AgentConfig, Mode
    from spinoza.mapping.localisation import LocalisationConfig
    from spinoza.sim.scenario import REALISTIC_ODOMETRY
    from spinoza.simulation import Simulation

    base = load_scenario("lab")
    scenario = base.model_copy(
        update={"robot": base.robot.model_copy(update={"odometry": REALISTIC_ODOMETRY})}
    )
    sim = Simulation.with_agent(None, AgentConfig(localisation=LocalisationConfig()))
    sim.reset(scenario)
    agent = sim.agent
    assert agent is not None and agent.localiser is not None and sim.world is not None
    localiser = agent.localiser
    spent = {"correct": 0.0, "surfaces": 0.0}
    correct, map_surfaces = localiser.correct, localiser.map_surfaces

    def timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def run(*args: Any) -> Any:
            t0 = time.perf_counter()
            out = fn(*args)
            spent[name] += time.perf_counter() - t0
            return out

        return run

    localiser.correct = timed("correct", correct)  # type: ignore[method-assign]
    localiser.map_surfaces = timed("surfaces", map_surfaces)  # type: ignore[method-assign]
    agent.start_exploring()
    sim.step()  # the first frames compile and fill caches: not timed
    per_frame: list[tuple[float, float]] = []  # (localiser ms, whole frame ms)
    wanted = max(frames, LOCALISE_FRAMES)
    while agent.mode == Mode.EXPLORE and len(per_frame) < wanted:
        before, spent_before = agent.frames, sum(spent.values())
        t0 = time.perf_counter()
        sim.step()
        took = time.perf_counter() - t0
        if agent.frames != before:
            per_frame.append(((sum(spent.values()) - spent_before) * 1000.0, took * 1000.0))
    local = np.array([p[0] for p in per_frame])
    whole = np.array([p[1] for p in per_frame])
    report = localiser.report()
    return {
        "scenario": "lab (realistic odometry)",
        "grid_cells": list(agent.grid.shape),
        "frames_timed": len(per_frame),
        "localise_ms_mean": round(float(local.mean()), 2),
        "localise_ms_p95": round(float(np.percentile(local, 95)), 2),
        "localise_ms_max": round(float(local.max()), 2),
        "frame_ms_mean_without_localise": round(float((whole - local).mean()), 2),
        "localise_share_of_frame": round(float(local.sum() / whole.sum()), 3),
        "matched_frames": report.matched_frames,
        "frames": report.frames,
    }


LOAD_CLIENTS = 50
LOAD_RATE_HZ = 10.0
LOAD_SECONDS = 20.0


def bench_serve(frames: int = 30) -> dict[str, Any]:
    """A bounded load check on loopback: ``spinoza serve`` in a child process at speed 1, and
    LOAD_CLIENTS clients polling ``/api/state`` at LOAD_RATE_HZ for LOAD_SECONDS, their phases spread
    evenly over one period; the latency percentiles and the simulation's achieved real-time factor
    (simulated over wall seconds). Measured here: clients started in lockstep, all asking at the same
    instant every period, see p50 about 13 ms and p99 about 130 ms (the 50th request of a burst waits
    for the 49 before it, in the server and in the load generator alike)."""
    import asyncio
    import socket
    import subprocess
    import sys

    import httpx

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    base = f"http://127.0.0.1:{port}"
    # the whole service, viser view included (on any free port)
    argv = ["serve", "--port", str(port), "--speed", "1", "--viser-port", "0"]
    child = subprocess.Popen(
        [sys.executable, "-m", "spinoza.cli", *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 600  # a cold numba cache compiles first
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{base}/api/state", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.5)
        httpx.post(f"{base}/api/explore", timeout=10)
        latencies: list[float] = []
        errors = 0
        request = f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode()

        async def get_state(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> bytes:
            """One keep-alive GET; the body (the server always sends Content-Length)."""
            writer.write(request)
            head = await reader.readuntil(b"\r\n\r\n")
            status = int(head.split(b" ", 2)[1])
            length = next(
                int(line.split(b":", 1)[1])
                for line in head.split(b"\r\n")
                if line.lower().startswith(b"content-length:")
            )
            body = await reader.readexactly(length)
            return body if status == 200 else b""

        async def client(stop: float, phase: float) -> None:
            # a bare keep-alive connection per client: a full HTTP client library would cost the
            # 2-core machine more CPU than the server it measures
            nonlocal errors
            await asyncio.sleep(phase)
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            try:
                while time.monotonic() < stop:
                    t0 = time.monotonic()
                    try:
                        if not await get_state(reader, writer):
                            errors += 1
                    except (OSError, asyncio.IncompleteReadError, ValueError, StopIteration):
                        errors += 1
                        writer.close()
                        reader, writer = await asyncio.open_connection("127.0.0.1", port)
                    latencies.append((time.monotonic() - t0) * 1000.0)
                    await asyncio.sleep(max(0.0, 1.0 / LOAD_RATE_HZ - (time.monotonic() - t0)))
            finally:
                writer.close()

        async def sim_time() -> float:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
            try:
                return float(json.loads(await get_state(reader, writer))["time"])
            finally:
                writer.close()

        async def load() -> tuple[float, float]:
            sim0, wall0 = await sim_time(), time.monotonic()
            stop = time.monotonic() + LOAD_SECONDS
            # independent clients poll at independent phases: spread their starts over one period
            # (started in lockstep, all 50 would ask at the same instant every 100 ms)
            period = 1.0 / LOAD_RATE_HZ
            await asyncio.gather(*(client(stop, i * period / LOAD_CLIENTS) for i in range(LOAD_CLIENTS)))
            sim1, wall1 = await sim_time(), time.monotonic()
            return sim1 - sim0, wall1 - wall0

        sim, wall = asyncio.run(load())
    finally:
        child.terminate()
        child.wait(timeout=30)
    ordered = sorted(latencies)
    return {
        "clients": LOAD_CLIENTS,
        "rate_hz": LOAD_RATE_HZ,
        "seconds": LOAD_SECONDS,
        "requests": len(ordered),
        "errors": errors,
        "p50_ms": round(ordered[len(ordered) // 2], 2) if ordered else None,
        "p99_ms": round(ordered[int(0.99 * (len(ordered) - 1))], 2) if ordered else None,
        "real_time_factor": round(sim / wall, 3) if wall > 0 else None,
        "targets": "p99 < 100 ms, real-time factor >= 0.95 at speed 1",
    }


def bench_goals(frames: int = 0) -> dict[str, Any]:
    """The fixed goal sets of every static world (:mod:`spinoza.bench.goals`)."""
    from spinoza.bench import goals

    return goals.bench_goals(frames)


TARGETS: dict[str, Callable[..., dict[str, Any]]] = {
    "render": bench_render,
    "stereo": bench_stereo,
    "plan": bench_plan,
    "loop": bench_loop,
    "localise": bench_localise,
    "goals": bench_goals,
    "serve": bench_serve,
}


def run(target: str, frames: int = 30, progress: bool = True) -> dict[str, Any]:
    """Run one target or ``all``; returns {target: results}. ``progress``: a bar on stderr naming the
    benchmark under way."""
    names = list(TARGETS) if target == "all" else [target]
    results: dict[str, Any] = {}
    # mininterval 0: a handful of updates, each seconds apart, every one shown
    bar_options = {"unit": "benchmark", "file": sys.stderr, "leave": False, "mininterval": 0}
    with tqdm(names, disable=not progress, **bar_options) as bar:
        for name in bar:
            bar.set_description(f"bench {name}")
            results[name] = TARGETS[name](frames=frames)
    return results


def format_results(results: dict[str, Any]) -> str:
    lines: list[str] = []

    def walk(prefix: str, values: dict[str, Any], depth: int) -> None:
        for key, value in values.items():
            if isinstance(value, dict):
                lines.append(f"{'  ' * depth}{key}:")
                walk(prefix, value, depth + 1)
            else:
                lines.append(f"{'  ' * depth}{key:34s} {value}")

    for name, values in results.items():
        lines.append(f"[{name}]")
        walk(name, values, 1)
    return "\n".join(lines)
