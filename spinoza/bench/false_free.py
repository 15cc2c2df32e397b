"""Explorations with the truth beside the map: the metrics of a run, and where its false free cells came from.

On the simulation's side (it reads the truth every frame), as the other benchmarks. Usage::

    python -m spinoza.bench.false_free lab --seed 1 [--truth-sensor] [--grid update=paper] [--attribute]
        [--near-offset 0.25]
    python -m spinoza.bench.false_free lab,office --seeds 1-5 [--workers 2] [--grid ...]

A world's exploration time is chaotic (a cell seen a frame later sends the robot elsewhere): compare
rules over several seeds. With ``--seeds`` every world runs with each seed, on ``--workers``
processes, and after the runs one line per world sums them (``"world"``: runs, simulated seconds,
mean explored and accuracy, the false free cells of each run, collisions).

Prints each run's summary (``metrics.Monitor``) as one JSON line, with ``false_free_depth``: how deep
the false free cells lie inside the obstacles (:func:`false_free_depth`). With ``--attribute`` it
also diffs the grid per frame against the truth raster: every frame that steps down a truly blocked
cell is traced back to the planar-map columns whose rays clear that cell, and each such ray is given
one cause:

* ``grazing``: the ray's centre line truly passes the cell (the cell is only partly covered by the
  obstacle); the ideal sensor does the same;
* ``beyond_max_range``: the column's nearest valid pixel lies beyond the mapping range, though an
  obstacle is nearer (the ray only clears);
* ``disparity_top_pair`` / ``disparity_both``: the column's chosen pixel truly lies before the cell's far
  side, so its disparity is too small; ``top_pair`` when binocular stereo on the same images would not
  have cleared the cell (the top pair's vertical matches made the error), ``both`` otherwise;
* ``missed_<reason>``: the chosen pixel is right (it truly lies beyond the cell), the column's pixels
  that truly see the nearer obstacle were rejected, by the named rule (``floor``, ``low_confidence``,
  ``vertical``, ``high``, ``border``; ``valid`` when they were valid but the planar map's support rule
  passed them over); ``missed_unseen`` when no pixel of the column sees it.

A final false free cell is attributed to the frame that last brought it to ``clear`` (the share of
each cause splits a cell evenly between that frame's clearing rays).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor

import cv2
import numpy as np

from spinoza import metrics
from spinoza.agent import AgentConfig, Mode
from spinoza.mapping import grid
from spinoza.mapping.grid import GridConfig
from spinoza.perception import stereo
from spinoza.perception.frames import stereo_views
from spinoza.sim.scenario import load_scenario
from spinoza.simulation import Simulation, SimulationConfig

TIME_LIMIT = 900.0  # s simulated, as the loop tests
EDGE_COLUMNS = 4  # the columns at each side that StereoConfig.edge_columns fills by clipping the window


def _cells_cleared_by(
    cells: np.ndarray, res: float, x0: float, y0: float, headings: np.ndarray, t_clear: np.ndarray
) -> np.ndarray:
    """bool[len(cells), N]: whether ray i (from (x0, y0), world heading, clearing up to t_clear[i])
    leaves cell (row, col) before t_clear (the grid's clearing rule), by the slab test."""
    dx, dy = np.cos(headings)[None, :], np.sin(headings)[None, :]
    x_lo, y_lo = cells[:, 1:2] * res, cells[:, 0:1] * res
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.stack([(x_lo - x0) / dx, (x_lo + res - x0) / dx])
        ty = np.stack([(y_lo - y0) / dy, (y_lo + res - y0) / dy])
    t_in = np.maximum(tx.min(0), ty.min(0))
    t_out = np.minimum(tx.max(0), ty.max(0))
    return (t_in < t_out) & (t_out > 0) & (t_out <= t_clear[None, :] + 1e-9)


def _exit(cell: tuple[int, int], res: float, x0: float, y0: float, heading: float) -> float:
    hit = _cells_cleared_by(np.array([cell]), res, x0, y0, np.array([heading]), np.array([np.inf]))
    assert hit[0, 0]
    dx, dy = math.cos(heading), math.sin(heading)
    outs = []
    for lo, o, d in ((cell[1] * res, x0, dx), (cell[0] * res, y0, dy)):
        if d != 0:
            outs.append(max((lo - o) / d, (lo + res - o) / d))
    return min(outs)


def _grid_config(settings: list[str]) -> GridConfig:
    """The agent's default GridConfig with ``name=value`` settings (ints, floats, bools or words)."""
    fields: dict[str, object] = {}
    for setting in settings:
        name, _, text = setting.partition("=")
        value: object = text
        if text in ("true", "false"):
            value = text == "true"
        else:
            for kind in (int, float):
                try:
                    value = kind(text)
                    break
                except ValueError:
                    pass
        fields[name] = value
    return dataclasses.replace(AgentConfig().grid, **fields)  # type: ignore[arg-type]


DEPTH_BINS = (0.05, 0.10)  # m: a false free cell this deep in an obstacle is an edge cell, at most


def false_free_depth(classes: np.ndarray, truth: np.ndarray, res: float) -> dict[str, int]:
    """How deep the false free cells lie inside the obstacles: counts of cells whose centre is at
    most 0.05 m, 0.05-0.10 m and more than 0.10 m from the nearest truly free cell's centre."""
    depth = cv2.distanceTransform(truth.astype(np.uint8), cv2.DIST_L2, 5) * res
    d = depth[(classes == grid.CLEAR) & truth]
    lo, hi = DEPTH_BINS
    return {
        f"<={lo}": int((d <= lo + 1e-9).sum()),
        f"{lo}-{hi}": int(((d > lo + 1e-9) & (d <= hi + 1e-9)).sum()),
        f">{hi}": int((d > hi + 1e-9).sum()),
    }


def run(
    world: str,
    seed: int | None,
    truth_sensor: bool,
    grid_config: GridConfig,
    attribute: bool,
    near_offset: float = AgentConfig.near_offset,
    min_unknown_region: int = AgentConfig.min_unknown_region,
) -> dict[str, object]:
    agent_config = AgentConfig(
        grid=grid_config, near_offset=near_offset, min_unknown_region=min_unknown_region
    )
    sim_config = SimulationConfig(carried="ideal") if truth_sensor else SimulationConfig()
    sim = Simulation.with_agent(sim_config, agent_config)
    sim.reset(load_scenario(world), seed)
    agent = sim.agent
    assert agent is not None and sim.world is not None
    res = agent.grid.resolution
    truth = sim.world.raster(res)
    cfg = agent.stages.grid
    # cell -> [(frame, before, after, {column: cause})]
    events: dict[tuple[int, int], list[tuple[int, int, int, dict[int, str]]]] = defaultdict(list)
    binocular_cfg = agent.config.stereo
    agent.start_exploring()
    monitor = metrics.Monitor()
    monitor.observe(sim)
    previous = sim.on_world(agent.grid.values, grid.INITIAL_VALUE)
    frames = agent.frames
    while agent.mode == Mode.EXPLORE and sim.world.time < TIME_LIMIT:
        sim.step()
        monitor.observe(sim)
        if agent.frames == frames:
            continue
        frames = agent.frames
        now = sim.on_world(agent.grid.values, grid.INITIAL_VALUE)
        if attribute:
            down = np.argwhere((now < previous) & truth)
            if down.size:
                causes = _attribute(sim, down, res, cfg.max_range, binocular_cfg)
                for k, cell in enumerate(map(tuple, down)):
                    events[cell].append((frames, int(previous[cell]), int(now[cell]), causes[k]))
        previous = now.copy()
    summary = monitor.summary(sim)
    classes = sim.agent_classes()
    summary["false_free_depth"] = false_free_depth(classes, truth, res)
    summary["near_offset"] = near_offset
    summary["min_unknown_region"] = min_unknown_region
    fields = (
        "update", "guard", "miss_step", "clear_margin", "floor_bound", "guarded_cells", "floor_clears",
        "floor_step",
    )  # fmt: skip
    summary["grid"] = {k: getattr(cfg, k) for k in fields}
    if attribute:
        summary["attribution"] = _report(classes, truth, events, cfg.clear_threshold)
    return summary


def _attribute(
    sim: Simulation, down: np.ndarray, res: float, max_range: float, stereo_cfg: stereo.StereoConfig
) -> list[dict[int, str]]:
    agent, ft, world = sim.agent, sim.truth, sim.world
    assert agent is not None and agent.last is not None and world is not None
    p = agent.last.planar
    pose = agent.last.T_map_robot
    ok = p.valid
    headings = pose.theta + np.where(ok, p.bearing, 0.0)
    t_clear = np.where(ok, np.where(p.range_near <= max_range, p.range_near, max_range), -1.0)
    hits = _cells_cleared_by(down, res, pose.x, pose.y, headings, t_clear)
    g = agent.perceiver.rig.geometry
    binocular: stereo.PlanarMap | None = None
    out: list[dict[int, str]] = []
    for k, cell in enumerate(map(tuple, down)):
        causes: dict[int, str] = {}
        for col in np.flatnonzero(hits[k]):
            h = float(headings[col])
            t_exit = _exit(cell, res, pose.x, pose.y, h)
            true_hit = float(world.ray_distances((pose.x, pose.y), np.array([h]), 20.0)[0])
            if true_hit >= t_exit - 1e-9:
                causes[int(col)] = "grazing"
                continue
            if ft is None or agent.last.stereo is None:
                causes[int(col)] = "scan"
                continue
            depth = ft.depth["ref"][:, col].astype(float)
            xn = (col - g.cx) / g.fx
            pixel_range = np.hypot(depth + g.camera_position[0], -xn * depth + g.camera_position[1])
            row = int(p.row[col])
            far = p.range_near[col] > max_range
            if not far and pixel_range[row] < t_exit:
                if binocular is None:
                    offsets = agent.perceiver.rig.view_offsets
                    reference, views = stereo_views(agent.last.images, "binocular", offsets)
                    binocular = stereo.planar_map(stereo.match(reference, views, stereo_cfg, g), g)
                b_clear = binocular.valid[col] and min(binocular.range_near[col], max_range) >= t_exit
                causes[int(col)] = "disparity_both" if b_clear else "disparity_top_pair"
                continue
            seen = metrics.obstacle_pixels(ft.depth["ref"], g)[:, col] & (pixel_range < t_exit)
            edge = "edge_" if min(col, p.valid.shape[0] - 1 - col) < EDGE_COLUMNS else ""
            prefix = ("beyond_max_range_" if far else "missed_") + edge
            if not seen.any():
                causes[int(col)] = prefix + "unseen"
                continue
            reasons = Counter(stereo.Reason(int(r)).name.lower() for r in agent.last.stereo.reason[seen, col])
            causes[int(col)] = prefix + reasons.most_common(1)[0][0]
        out.append(causes)
    return out


def _report(
    classes: np.ndarray,
    truth: np.ndarray,
    events: dict[tuple[int, int], list[tuple[int, int, int, dict[int, str]]]],
    clear_threshold: int,
) -> dict[str, object]:
    false_free = [tuple(c) for c in np.argwhere((classes == grid.CLEAR) & truth)]
    share: defaultdict[str, float] = defaultdict(float)
    from_unknown = 0
    cells: list[tuple[tuple[int, int], int, int, dict[int, str]]] = []
    for cell in false_free:
        history = events.get(cell, [])
        last = [e for e in history if e[1] > clear_threshold >= e[2]]
        if not last:
            share["unexplained"] += 1
            continue
        frame, before, _after, causes = last[-1]
        from_unknown += before == grid.INITIAL_VALUE
        if not causes:
            share["footprint_or_unmatched"] += 1
        for cause in causes.values():
            share[cause] += 1 / len(causes)
        cells.append((cell, frame, before, causes))
    n = len(false_free)
    ranked = sorted(share.items(), key=lambda item: -item[1])
    return {
        "false_free": n,
        "cleared_from_unknown_in_one_frame": from_unknown,
        "share": {k: round(v / n, 3) for k, v in ranked} if n else {},
        "cells": {k: round(v, 1) for k, v in ranked},
        "examples": [
            {"cell": [int(cell[0]), int(cell[1])], "frame": frame, "before": before, "columns": causes}
            for cell, frame, before, causes in cells[:5]
        ],
    }


KEEP = (
    "scenario", "seed", "views", "grid", "near_offset", "min_unknown_region", "mode", "explored_fraction",
    "map_accuracy", "false_free_cells", "false_free_depth", "false_obstacle_cells", "collisions", "sim_time",
    "wall_time", "attribution",
)  # fmt: skip


def _seeds(text: str) -> list[int]:
    """``"1-5"`` or ``"1,3,7"`` (or both, comma-separated) as a list of seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        first, dash, last = part.partition("-")
        try:
            seeds.extend(range(int(first), int(last) + 1) if dash else [int(first)])
        except ValueError:
            raise argparse.ArgumentTypeError(f"seeds must look like 1-5 or 1,3,7, not {text!r}") from None
    if not seeds:
        raise argparse.ArgumentTypeError(f"no seeds in {text!r}")
    return seeds


def _one(job: tuple[str, int | None, bool, GridConfig, bool, float, int]) -> dict[str, object]:
    summary = run(*job)
    return {k: summary[k] for k in KEEP if k in summary}


def _number(value: object) -> float:
    if not isinstance(value, int | float):
        raise TypeError(f"not a number: {value!r}")
    return float(value)


def world_totals(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    """One line per world over its runs: runs, summed simulated seconds, mean explored fraction and
    map accuracy, each run's false free cells (in the rows' order) and the summed collisions."""
    out = []
    for world in dict.fromkeys(str(r["scenario"]) for r in rows):
        mine = [r for r in rows if r["scenario"] == world]
        n = len(mine)

        def total(key: str, runs: list[dict[str, object]] = mine) -> float:
            return sum(_number(r[key]) for r in runs)

        out.append({
            "world": world,
            "runs": n,
            "sim_time": round(total("sim_time"), 1),
            "explored_fraction": round(total("explored_fraction") / n, 4),
            "map_accuracy": round(total("map_accuracy") / n, 4),
            "false_free_cells": [r["false_free_cells"] for r in mine],
            "collisions": int(total("collisions")),
        })  # fmt: skip
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("world", help="a world, or several comma-separated (with --seeds)")
    seed_group = parser.add_mutually_exclusive_group()
    seed_group.add_argument("--seed", type=int, default=None)
    seed_group.add_argument("--seeds", type=_seeds, default=None, help="1-5 or 1,3,7: every world with each")
    parser.add_argument("--workers", type=int, default=1, help="processes for --seeds")
    parser.add_argument("--truth-sensor", action="store_true")
    parser.add_argument("--grid", nargs="*", default=[], help="GridConfig fields, name=value")
    parser.add_argument("--attribute", action="store_true")
    parser.add_argument("--near-offset", type=float, default=AgentConfig.near_offset, help="px (planar map)")
    parser.add_argument(
        "--min-unknown-region",
        type=int,
        default=AgentConfig.min_unknown_region,
        help="cells: smaller regions of standable unknown cells are no exploration target",
    )
    args = parser.parse_args()
    if args.workers < 1:
        parser.error(f"--workers must be at least 1, not {args.workers}")
    config = _grid_config(args.grid)
    worlds = args.world.split(",")
    if args.seeds is None and len(worlds) > 1:
        parser.error("several worlds need --seeds")
    seeds = [args.seed] if args.seeds is None else args.seeds
    jobs = [
        (w, s, args.truth_sensor, config, args.attribute, args.near_offset, args.min_unknown_region)
        for w in worlds
        for s in seeds
    ]
    if args.seeds is None:  # one run: its line alone
        print(json.dumps(_one(jobs[0]), default=str))
        return
    with ProcessPoolExecutor(args.workers) as pool:
        rows = []
        for row in pool.map(_one, jobs):
            print(json.dumps(row, default=str), flush=True)
            rows.append(row)
    for line in world_totals(rows):
        print(json.dumps(line))


if __name__ == "__main__":
    main()
