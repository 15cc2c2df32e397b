"""The false free bench's plumbing (spinoza.bench.false_free): seed lists and the per-world totals.
The runs themselves are the loop's, tested elsewhere."""

from __future__ import annotations

import argparse

import pytest

from spinoza.bench import false_free


def test_seeds_take_ranges_and_lists() -> None:
    assert false_free._seeds("1-5") == [1, 2, 3, 4, 5]
    assert false_free._seeds("1,3,7") == [1, 3, 7]
    assert false_free._seeds("2-3,9") == [2, 3, 9]


@pytest.mark.parametrize("text", ["x", "1-", "", "1,,2"])
def test_bad_seeds_are_refused_quoting_them(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="seeds"):
        false_free._seeds(text)


def test_world_totals_sum_time_and_average_the_fractions_per_world() -> None:
    def row(
        world: str, seed: int, time: float, explored: float, accuracy: float, ff: int
    ) -> dict[str, object]:
        return {
            "scenario": world, "seed": seed, "sim_time": time, "explored_fraction": explored,
            "map_accuracy": accuracy, "false_free_cells": ff, "collisions": int(seed == 2),
        }  # fmt: skip

    rows = [
        row("lab", 1, 200.0, 0.96, 0.99, 3),
        row("maze", 1, 100.0, 0.98, 0.97, 0),
        row("lab", 2, 250.5, 0.94, 0.97, 7),
    ]
    assert false_free.world_totals(rows) == [
        {"world": "lab", "runs": 2, "sim_time": 450.5, "explored_fraction": 0.95, "map_accuracy": 0.98,
         "false_free_cells": [3, 7], "collisions": 1},
        {"world": "maze", "runs": 1, "sim_time": 100.0, "explored_fraction": 0.98, "map_accuracy": 0.97,
         "false_free_cells": [0], "collisions": 0},
    ]  # fmt: skip
