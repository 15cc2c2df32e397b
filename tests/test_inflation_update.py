"""The capped obstacle distance and its update around the cells that changed
(spinoza.mapping.inflation): exact values on a tiny grid, and the whole grid's floats after random
changes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.mapping import inflation


def row(*blocked_cols: int, n: int = 8) -> np.ndarray:
    out = np.zeros((1, n), dtype=bool)
    out[0, list(blocked_cols)] = True
    return out


def test_the_reach_caps_the_distance_and_keeps_the_rest() -> None:
    assert inflation.obstacle_distance(row(0), 1.0, 2.5).tolist() == [[0, 1, 2, 2.5, 2.5, 2.5, 2.5, 2.5]]
    assert inflation.obstacle_distance(row(), 1.0, 2.5).tolist() == [[2.5] * 8]  # nothing blocked
    assert inflation.obstacle_distance(row(), 1.0).tolist() == [[math.inf] * 8]


def test_an_update_recomputes_a_window_around_the_change() -> None:
    before = row(0)
    clearance = inflation.obstacle_distance(before, 1.0, 2.0)
    same, window = inflation.update_obstacle_distance(clearance, before, before.copy(), 1.0, 2.0)
    assert window is None and same is clearance  # nothing changed: nothing copied
    after = row(0, 7)
    updated, window = inflation.update_obstacle_distance(clearance, before, after, 1.0, 2.0)
    assert updated.tolist() == [[0, 1, 2, 2, 2, 2, 1, 0]]
    assert window == (slice(0, 1), slice(4, 8))  # col 7 grown by the reach (2 cells) and one more
    assert clearance.tolist() == [[0, 1, 2, 2, 2, 2, 2, 2]]  # the old array is not written
    removed, _ = inflation.update_obstacle_distance(updated, after, row(7), 1.0, 2.0)
    assert removed.tolist() == [[2, 2, 2, 2, 2, 2, 1, 0]]


@pytest.mark.parametrize("seed", range(6))
def test_updates_give_the_whole_grids_floats(seed: int) -> None:
    rng = np.random.default_rng(seed)
    blocked = rng.random((70, 90)) < 0.005
    clearance = inflation.obstacle_distance(blocked, 0.05, 0.3)
    for _ in range(12):  # a run of frames, each changing a few patches
        after = blocked.copy()
        for _ in range(int(rng.integers(0, 4))):
            r, c = int(rng.integers(70)), int(rng.integers(90))
            patch = after[r : r + 6, c : c + 6]
            patch[...] = rng.random(patch.shape) < 0.4
        clearance, _ = inflation.update_obstacle_distance(clearance, blocked, after, 0.05, 0.3)
        blocked = after
        assert np.array_equal(clearance, inflation.obstacle_distance(blocked, 0.05, 0.3))
    uncapped = inflation.obstacle_distance(blocked, 0.05)
    near = uncapped < 0.3
    assert near.any() and (~near).any()
    assert np.array_equal(clearance[near], uncapped[near])  # below the reach: the uncapped floats


def test_a_bad_reach() -> None:
    for reach in (0.0, -1.0, float("nan"), "2"):
        with pytest.raises(ValueError, match="reach must be a number of metres > 0"):
            inflation.obstacle_distance(row(0), 1.0, reach)  # type: ignore[arg-type]
