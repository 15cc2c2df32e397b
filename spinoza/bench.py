"""Benchmarks (DESIGN 7): per-stage milliseconds and ratios against a peer in the same process.

Tests never time things; this module does, for ``spinoza bench``. Each target returns plain JSON data.

* ``render``: one rig frame (three 128x120 images with true depth) on the default world ``lab`` from
  several poses along its free space; the median time, its share of the paper's 500 ms frame period,
  and the ratio to the peer renderer that supersamples every pixel (what adaptive supersampling saves).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from spinoza.render import Renderer, RigConfig, make_rig
from spinoza.scenario import load_scenario
from spinoza.world import World

FRAME_PERIOD_MS = 500.0  # the paper's 2 Hz stereo rate


def _median_ms(fn: Callable[[], object], repeats: int) -> float:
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

    ours = _median_ms(frame(adaptive), frames)
    peer = _median_ms(frame(reference), max(frames // 3, 3))
    w, h = rig.config.image_size
    return {
        "scenario": scenario.name,
        "images": f"3 x {w}x{h}, supersample {rig.config.supersample}",
        "rig_frame_ms": round(ours, 3),
        "share_of_frame_period": round(ours / FRAME_PERIOD_MS, 5),
        "peer": "the same renderer supersampling every pixel",
        "peer_ms": round(peer, 3),
        "ratio_to_peer": round(ours / peer, 3),
    }


TARGETS: dict[str, Callable[..., dict[str, Any]]] = {"render": bench_render}


def run(target: str, frames: int = 30) -> dict[str, Any]:
    """Run one target or ``all``; returns {target: results}."""
    names = list(TARGETS) if target == "all" else [target]
    return {name: TARGETS[name](frames=frames) for name in names}


def format_results(results: dict[str, Any]) -> str:
    lines = []
    for name, values in results.items():
        lines.append(f"[{name}]")
        lines.extend(f"  {key:24s} {value}" for key, value in values.items())
    return "\n".join(lines)
