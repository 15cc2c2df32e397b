"""Planner benchmarks (DESIGN 7): the wavefront, the many-source wave and the chamfer transform.

Tests never time things; :func:`benchmark` does, for ``spinoza bench plan``. Every figure is a median
in milliseconds, each beside a peer run in the same process on the same input:

* ``chamfer``: :func:`spinoza.navigation.planning.obstacle_distance` vs ``cv2.distanceTransform`` (``DIST_L2``
  with the 3x3 mask: the same two sweeps, with OpenCV's approximate weights 0.955 / 1.3693).
* ``wave``: :func:`spinoza.navigation.planning.wavefront` from one goal over the whole map vs
  ``scipy.sparse.csgraph.dijkstra`` on the same cost model (a CSR graph of every allowed step
  ``j -> i`` weighted ``multiplier[i] * step``, no corner cutting), graph build included; both
  fields must agree (``wave_max_abs_diff``).
* ``explore``: :func:`spinoza.navigation.planning.wavefront` from every unknown cell the robot could
  stand on vs ``skimage.graph.MCP_Geometric`` from the same sources on the same multipliers (its cost model
  averages the two cells' costs, so only the time is compared); None when scikit-image is absent.

The map is "believable": random axis-aligned rectangles (furniture and wall pieces of 2 to 40 cells)
until about 20 % of the cells are blocked, at 0.05 m with the default robot (radius 0.2 m,
alpha_max 8); for exploration the right 40 % of the map is unknown.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from spinoza.navigation import planning

BLOCKED_FRACTION = 0.20
RECT_SIDES = (2, 40)  # cells, inclusive lower, exclusive upper
UNKNOWN_FRACTION = 0.40  # of the columns, from the right
REPEATS = 5


def _median_ms(fn: Callable[[], object], repeats: int = REPEATS) -> float:
    from spinoza.bench import median_ms  # one timing rule for every benchmark

    return median_ms(fn, repeats)


def random_rectangles(size: int, rng: np.random.Generator, fraction: float = BLOCKED_FRACTION) -> np.ndarray:
    """bool[size, size] with random rectangles until ``fraction`` of the cells are blocked."""
    blocked = np.zeros((size, size), dtype=bool)
    target = fraction * size * size
    count = 0
    while count < target:
        h, w = (min(int(v), size - 1) for v in rng.integers(*RECT_SIDES, size=2))
        r, c = int(rng.integers(0, size - h)), int(rng.integers(0, size - w))
        piece = blocked[r : r + h, c : c + w]
        count += int(piece.size - np.count_nonzero(piece))
        piece[...] = True
    return blocked


def scipy_graph(mult: np.ndarray, resolution: float) -> Any:
    """The CSR graph of the planner's cost model: every allowed step ``j -> i``, weight ``mult[i] * step``.

    A step joins two passable cells; a diagonal one also needs both side cells passable.
    """
    from scipy.sparse import csr_matrix

    rows, cols = mult.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    passable = np.isfinite(mult)
    sources, targets, weights = [], [], []
    for dr, dc in planning.NEIGHBOURS:
        step = resolution * planning.SQRT2 if (dr and dc) else resolution
        # j = [r, c] -> i = [r + dr, c + dc], over the cells where both are inside the grid
        jr = slice(max(0, -dr), rows - max(0, dr))
        jc = slice(max(0, -dc), cols - max(0, dc))
        ir = slice(max(0, dr), rows - max(0, -dr))
        ic = slice(max(0, dc), cols - max(0, -dc))
        ok = passable[jr, jc] & passable[ir, ic]
        if dr and dc:  # the side cells [r + dr, c] and [r, c + dc]
            ok &= passable[ir, jc] & passable[jr, ic]
        sources.append(index[jr, jc][ok])
        targets.append(index[ir, ic][ok])
        weights.append(mult[ir, ic][ok] * step)
    return csr_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
        shape=(rows * cols, rows * cols),
    )


def scipy_wave(graph: Any, shape: tuple[int, int], goal: tuple[int, int]) -> np.ndarray:
    """float64[R, C]: ``scipy.sparse.csgraph.dijkstra`` from ``goal`` on :func:`scipy_graph`."""
    from scipy.sparse.csgraph import dijkstra

    d = dijkstra(graph, directed=True, indices=goal[0] * shape[1] + goal[1])
    return np.asarray(d).reshape(shape)


def benchmark(size: int = 1024, seed: int = 0) -> dict[str, float | None]:
    """Median ms of each planner stage and its peer at ``size`` x ``size``, with the ratios.

    Keys: ``chamfer_ms``, ``chamfer_cv2_mask3_ms``, ``chamfer_ratio_to_cv2``; ``wave_ms``,
    ``scipy_build_ms``, ``scipy_solve_ms``, ``wave_ratio_to_scipy`` (target <= 0.5),
    ``wave_max_abs_diff`` (m; ``inf`` if the two disagree on which cells are reached);
    ``explore_ms``, ``explore_skimage_ms`` and ``explore_ratio_to_skimage`` (None without
    scikit-image); and the map's ``size``, ``blocked_fraction``, ``passable_fraction``,
    ``explore_sources``.
    """
    import cv2

    rng = np.random.default_rng(seed)
    config = planning.PlannerConfig()
    res = config.resolution
    blocked = random_rectangles(size, rng)
    free = (~blocked).astype(np.uint8)
    chamfer = _median_ms(lambda: planning.obstacle_distance(blocked, res))
    chamfer_cv2 = _median_ms(lambda: cv2.distanceTransform(free, cv2.DIST_L2, 3))

    # one goal, the whole map: ours vs scipy (build + solve)
    o = planning.obstacle_distance(blocked, res)
    mult = planning.alpha(o, config)
    passable = np.isfinite(mult)
    goal_flat = int(np.argmax(np.where(passable, o, -1.0)))  # the cell of largest clearance
    goal = (goal_flat // size, goal_flat % size)
    wave = _median_ms(lambda: planning.wavefront(mult, [goal], res))
    build = _median_ms(lambda: scipy_graph(mult, res), 3)
    graph = scipy_graph(mult, res)
    solve = _median_ms(lambda: scipy_wave(graph, (size, size), goal), 3)
    ours = planning.wavefront(mult, [goal], res)
    theirs = scipy_wave(graph, (size, size), goal)
    reached = np.isfinite(ours)
    diff = (
        float(np.abs(ours[reached] - theirs[reached]).max())
        if (reached == np.isfinite(theirs)).all()
        else np.inf
    )

    # many sources: every unknown cell the robot could stand on
    unknown = np.zeros_like(blocked)
    unknown[:, int(size * (1 - UNKNOWN_FRACTION)) :] = True
    sources = unknown & ~blocked & passable
    explore = _median_ms(lambda: planning.wavefront(mult, sources, res), 3)
    explore_peer: float | None = None
    try:
        from skimage.graph import MCP_Geometric
    except ImportError:
        pass
    else:
        starts = np.argwhere(sources).tolist()
        explore_peer = _median_ms(lambda: MCP_Geometric(mult, fully_connected=True).find_costs(starts), 1)

    return {
        "size": float(size),
        "blocked_fraction": float(blocked.mean()),
        "passable_fraction": float(passable.mean()),
        "chamfer_ms": chamfer,
        "chamfer_cv2_mask3_ms": chamfer_cv2,
        "chamfer_ratio_to_cv2": chamfer / chamfer_cv2,
        "wave_ms": wave,
        "scipy_build_ms": build,
        "scipy_solve_ms": solve,
        "wave_ratio_to_scipy": wave / (build + solve),
        "wave_max_abs_diff": diff,
        "explore_sources": float(sources.sum()),
        "explore_ms": explore,
        "explore_skimage_ms": explore_peer,
        "explore_ratio_to_skimage": None if explore_peer is None else explore / explore_peer,
    }
