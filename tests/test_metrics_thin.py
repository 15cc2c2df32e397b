"""The thin-obstacle metric (:func:`spinoza.metrics.thin_obstacles`) on a tiny hand-made world and a
hand-made map: which solids are thin, and which of them the map holds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza import metrics
from spinoza.mapping import grid
from spinoza.sim.scenario import parse_scenario
from spinoza.sim.world import World

RES = 0.1  # m per cell: the 2 x 2 m world is 20 x 20 cells


def tiny_world(obstacles: list[dict[str, object]]) -> World:
    data = {
        "name": "tiny",
        "size": [2.0, 2.0],
        "grid_resolution": RES,
        "robot": {"start": [1.0, 1.7, 0.0], "radius": 0.1},
        "obstacles": obstacles,
    }
    return World(parse_scenario(data, "tiny"))


def cell(x: float, y: float) -> tuple[int, int]:
    return math.floor(y / RES), math.floor(x / RES)


def test_thin_solids_are_counted_and_held_when_a_cell_within_one_of_their_footprint_is_blocked() -> None:
    world = tiny_world(
        [
            {"type": "circle", "center": [0.55, 0.55], "radius": 0.03},  # thin: held by a neighbour cell
            {"type": "circle", "center": [1.55, 0.55], "radius": 0.04},  # thin: blocked cell 2 away
            {"type": "box", "center": [1.0, 1.0], "size": [0.05, 0.4], "angle": 0.3},  # thin: held inside
            {"type": "box", "center": [0.45, 1.45], "size": [0.3, 0.3]},  # 0.3 m: not thin
            {"type": "circle", "center": [1.55, 1.25], "radius": 0.06},  # 0.12 m across: not thin
        ]
    )
    solids = world.snapshot().static_solids
    widths = sorted(round(metrics.solid_width(s), 6) for s in solids if s.kind == "obstacle")
    assert widths == [0.05, 0.06, 0.08, 0.12, 0.3]
    classes = np.full((20, 20), grid.CLEAR, dtype=np.int8)
    r, c = cell(0.55, 0.55)
    classes[r + 1, c + 1] = grid.BLOCKED  # diagonal neighbour of the first pole's only cell
    r, c = cell(1.55, 0.55)
    classes[r, c + 2] = grid.BLOCKED  # two cells off the second pole: too far
    classes[cell(1.0, 1.0)] = grid.BLOCKED  # the thin box's centre
    classes[cell(0.45, 1.45)] = grid.BLOCKED  # the wide box: not counted either way
    thin = metrics.thin_obstacles(classes, solids, world.size, RES)
    assert (thin.count, thin.blocked) == (3, 2)
    assert thin.as_dict() == {
        "thin_obstacles": 3,
        "thin_obstacles_blocked": pytest.approx(0.6667),
        "thin_obstacles_blocked_count": 2,
    }
    classes[:] = grid.UNKNOWN  # an unknown map holds none
    assert metrics.thin_obstacles(classes, solids, world.size, RES).blocked == 0


def test_a_world_without_thin_solids_has_no_share() -> None:
    world = tiny_world([{"type": "box", "center": [0.5, 0.5], "size": [0.3, 0.2]}])
    classes = np.full((20, 20), grid.BLOCKED, dtype=np.int8)
    thin = metrics.thin_obstacles(classes, world.snapshot().static_solids, world.size, RES)
    assert thin.as_dict() == {
        "thin_obstacles": 0,
        "thin_obstacles_blocked": None,
        "thin_obstacles_blocked_count": None,
    }


def test_faces_are_scored_by_kind_on_the_cells_that_touch_reachable_space() -> None:
    world = tiny_world(
        [
            {"type": "box", "center": [0.5, 0.5], "size": [0.4, 0.4], "texture": "blank"},  # rows, cols 3-6
            {"type": "table", "center": [1.4, 0.5], "size": [0.6, 0.4]},  # rows 3-6, cols 11-16
            {"type": "box", "center": [0.5, 1.5], "size": [0.2, 0.2]},  # rows, cols 14-15 and 4-5
        ]
    )
    solids = world.snapshot().static_solids
    kinds = sorted(metrics.face_kind(s) for s in solids)
    assert kinds == ["blank", "table_top", *["textured"] * 5]  # the table's four legs stand on the floor
    cover = metrics.rasterize(list(solids), world.size, RES)
    assert int(cover.sum()) == 16 + 24 + 4
    reachable = ~cover  # every free cell: the faces are each footprint's outer ring
    classes = np.full((20, 20), grid.CLEAR, dtype=np.int8)
    classes[3:7, 2] = grid.BLOCKED  # left of the blank box: holds its 4 cells of column 3
    classes[4, 13] = grid.BLOCKED  # inside the table: holds row 3's columns 12-14 of its ring
    faces = metrics.faces_blocked(classes, solids, world.size, RES, reachable)
    assert faces == {"table_top": pytest.approx(3 / 16, abs=1e-4), "blank": pytest.approx(4 / 12, abs=1e-4),
                     "textured": 0.0}  # fmt: skip
    # a face that touches no reachable cell is no face: the table alone reachable from its right side
    reachable[:, :17] = False
    faces = metrics.faces_blocked(classes, solids, world.size, RES, reachable)
    assert faces == {"table_top": 0.0, "blank": None, "textured": None}
