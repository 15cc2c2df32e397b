"""The planner as an exact octile solver (DESIGN 3): every Moving AI optimal length in ../shared/data.

With ``alpha_max = 1`` and radius 0 at 1 m per cell, ``d(start)`` must equal each scenario's optimal
length to 1e-6 (the files give 8 decimals). The exact descent walks that length; the paper's
least-``d`` descent reaches the goal and is never shorter.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from spinoza.navigation import planning
from spinoza.navigation.planning import PlannerConfig
from spinoza.sim.mapfiles import read_movingai_map

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
OCTILE = PlannerConfig(resolution=1.0, robot_radius=0.0, safe_distance=1.0, alpha_max=1.0)
TOLERANCE = 1e-6

# (map, scenario file, layout): "xy" is the original format (tab-separated, 9 fields, x = column and
# y = row from the top); "rc" the derived one ("start_row start_col goal_row goal_col length").
SETS = [
    ("movingai-dao-arena/arena.map", "movingai-dao-arena/arena.map.scen", "xy", 130),
    (
        "movingai-mapf-random-32-32-10/random-32-32-10.map",
        "movingai-mapf-random-32-32-10/random-32-32-10-random-1.scen",
        "xy",
        461,
    ),
    ("movingai-dao-derived/brc505d.map", "movingai-dao-derived/brc505d.map.scen", "rc", 400),
    ("movingai-dao-derived/hrt201d.map", "movingai-dao-derived/hrt201d.map.scen", "rc", 400),
    ("movingai-dao-derived/lak303d.map", "movingai-dao-derived/lak303d.map.scen", "rc", 400),
]


def tasks(scen: Path, layout: str, height: int) -> list[tuple[tuple[int, int], tuple[int, int], float]]:
    """(start, goal, optimal length) with cells in the DESIGN 2 layout (row 0 at the bottom)."""
    lines = scen.read_text(encoding="ascii").splitlines()
    assert lines[0].startswith("version")
    out = []
    for line in lines[1:]:
        if not line.strip():
            continue
        f = line.split()
        if layout == "xy":
            sx, sy, gx, gy = (int(v) for v in f[4:8])
            start, goal = (height - 1 - sy, sx), (height - 1 - gy, gx)
        else:
            sr, sc, gr, gc = (int(v) for v in f[0:4])
            start, goal = (height - 1 - sr, sc), (height - 1 - gr, gc)
        out.append((start, goal, float(f[-1])))
    return out


@pytest.mark.parametrize(
    ("map_name", "scen_name", "layout", "count"), SETS, ids=[s[0].split("/")[1] for s in SETS]
)
def test_every_optimal_length_is_reproduced(map_name: str, scen_name: str, layout: str, count: int) -> None:
    map_path, scen_path = DATA / map_name, DATA / scen_name
    for path in (map_path, scen_path):
        if not path.exists():
            pytest.skip(f"reference data {path} is absent (expected ../shared/data next to the repo)")
    grid = read_movingai_map(map_path, resolution=1.0)
    blocked = grid.occupied
    todo = tasks(scen_path, layout, blocked.shape[0])
    assert len(todo) == count
    worst = 0.0
    for start, goal, optimal in todo:
        exact = planning.plan(blocked, start, goal, OCTILE, descent="exact")
        assert exact is not None, (start, goal)
        worst = max(worst, abs(exact.cost - optimal))
        assert exact.cost == pytest.approx(optimal, abs=TOLERANCE), (start, goal)
        assert exact.length == pytest.approx(exact.cost, abs=1e-9)
        assert exact.path[0] == start and exact.path[-1] == goal
        paper = planning.descend(exact.wave, start)  # the paper's rule on the same (stopped) wave
        assert paper is not None and paper[-1] == goal
        assert planning.path_length(paper, 1.0) >= exact.cost - 1e-9
    assert worst < TOLERANCE
