"""Path planning (DESIGN 3 "Planning", paper 5.1): obstacle distance, cost multiplier, wavefront, descent.

A functional core over plain numpy arrays in the DESIGN 2 grid layout (``[row, col]``, row 0 at the
world's minimum y). The grid stage hands in a bool ``blocked`` array (and a bool ``unknown`` array);
nothing here knows about the world, the renderer, stereo or the occupancy grid.

The pipeline, each step a public function so that it can be tested on its own:

1. :func:`obstacle_distance` ``o(i)``: the exact (1, sqrt 2) chamfer distance, in metres, from every
   cell to the nearest blocked cell.
2. :func:`alpha` ``alpha(o)``: the cost multiplier, ``inf`` (impassable) closer than the robot radius,
   ``alpha_max`` at the radius, falling linearly to 1 at the safe distance.
3. :func:`wavefront` ``d(i)``: Dijkstra from the goal cells (``d = 0``); a step from ``j`` into ``i``
   costs ``alpha(o(i)) * c(i, j)`` with ``c = resolution * (1 or sqrt 2)``, 8-connected, with no
   corner cutting.
4. :func:`descend`: the path from the start, always to the neighbour of minimum ``d``, until ``d = 0``
   (or, on request, back along the wave: see below).

:func:`plan` chains them for one goal; :func:`explore_field` is the paper's 5.2 many-source wave from
every unknown cell the robot could stand on, and :func:`nearest_source` gives that wave's descent
from the robot (its cost and its path, cell for cell) by a search that grows from the robot and stops
at the nearest source, so that exploring costs what lies around the robot, not the building.

Decisions written down here:

* Distances are computed in cell units (steps 1 and :data:`SQRT2`) and multiplied by the resolution
  once, so that whole-cell distances are exact floats (``o = 4 * 0.05`` is exactly ``0.2``).
* A blocked cell has ``o = 0`` and is impassable whatever the robot radius, also with radius 0.
* The step cost is ``multiplier[i] * step`` where ``step`` is ``resolution`` or
  ``resolution * SQRT2`` computed once (the same float for every step of a kind); a peer that builds
  its graph the same way gets bit-equal distances.
* "Passable" means a finite multiplier. A diagonal step between ``j`` and ``i`` needs both cells
  beside it (the two orthogonal neighbours shared by ``i`` and ``j``) passable.
* Goal cells that are impassable are not sources: they keep ``d = inf`` like every impassable cell
  (a goal closer to an obstacle than the robot radius cannot be reached).
* :func:`descend` follows the neighbour of minimum ``d`` (the paper's literal rule), ties
  broken by the fixed order :data:`NEIGHBOURS`; it treats cells of infinite ``d`` as impassable for
  the corner rule, which is the same rule as the wave's (a passable cell orthogonally next to a
  reached cell is reached). That rule ignores the step's length: where the wave arrives from two
  sides it can take a diagonal when two straight steps were cheaper, so the walked cost can exceed
  ``d(start)`` (on the Moving AI sets with multiplier 1: 24 of 1791 tasks, by at most 0.35 cells).
  Given the multiplier, :func:`descend` instead follows the wave back (least
  ``d(neighbour) + multiplier * step``), which walks exactly ``d(start)``: the steepest descent of
  DESIGN 3 measured per metre walked. :func:`plan` offers both as ``descent="exact"`` (the default:
  the robot and ``spinoza plan`` walk true shortest paths under the cost model) and
  ``descent="paper"``.
* :func:`plan` treats unknown cells as passable (DESIGN 3) and stops the wave as soon as the start is
  settled, unless asked for the full field.
"""

from __future__ import annotations

import functools
import itertools
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numba
import numpy as np

from spinoza.mapping.inflation import (
    IMPASSABLE,
    PlannerConfig,
    _check_grid,
    _check_resolution,
    _show,
    alpha,
    obstacle_distance,
)

__all__ = [
    "IMPASSABLE",
    "NEIGHBOURS",
    "NearestSource",
    "Plan",
    "PlannerConfig",
    "alpha",
    "descend",
    "explore_field",
    "nearest_source",
    "obstacle_distance",
    "path_cost",
    "path_length",
    "plan",
    "plan_on",
    "wavefront",
]

SQRT2 = math.sqrt(2.0)
TIE_TOLERANCE = 1e-9  # relative: sources and ways this near the least cost count as tied with it

# The eight neighbours (d_row, d_col) in the fixed order that breaks ties in descend: the four
# orthogonal ones first (counter-clockwise from +col), then the diagonals.
NEIGHBOURS: tuple[tuple[int, int], ...] = (
    (0, 1),
    (1, 0),
    (0, -1),
    (-1, 0),
    (1, 1),
    (1, -1),
    (-1, -1),
    (-1, 1),
)

Cell = tuple[int, int]
DescentRule = Literal["paper", "exact"]
DESCENT_RULES: tuple[str, ...] = ("paper", "exact")


@dataclass(frozen=True)
class Plan:
    """A planned path and the fields it came from.

    Attributes:
        cost: ``d(start)``, the least alpha-weighted cost from the start to the goal, in metres; the
            ``"exact"`` descent walks exactly this, the paper's may walk a little more
            (:func:`path_cost` of ``path`` with ``multiplier``).
        length: geometric length of ``path`` in metres (steps of 1 or sqrt 2 cells).
        path: cells ``(row, col)`` from the start to the goal, both included.
        wave: float64[R, C] the wave ``d`` (m, weighted). If the wave was stopped at the start,
            cells with ``d > cost`` hold tentative values (upper bounds) or ``inf``.
        clearance: float64[R, C] ``o``, metres to the nearest blocked cell.
        multiplier: float64[R, C] ``alpha(o)``, ``inf`` where impassable.
    """

    cost: float
    length: float
    path: list[Cell]
    wave: np.ndarray = field(compare=False, repr=False)
    clearance: np.ndarray = field(compare=False, repr=False)
    multiplier: np.ndarray = field(compare=False, repr=False)


# -- validation ------------------------------------------------------------------------------------


def _check_same_shape(shape: tuple[int, ...], other: np.ndarray, name: str, reference: str) -> None:
    if other.shape != shape:
        raise ValueError(f"{name} has shape {other.shape} but {reference} has shape {shape}")


def _check_cell(cell: Any, shape: tuple[int, ...], name: str) -> Cell:
    try:
        row, col = cell
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (row, col) pair of ints, not {cell!r}") from None
    if not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in (row, col)):
        raise ValueError(f"{name} must be a (row, col) pair of ints, not {cell!r}")
    row, col = int(row), int(col)
    if not (0 <= row < shape[0] and 0 <= col < shape[1]):
        raise ValueError(f"{name} {(row, col)} is outside the grid of {shape[0]} rows x {shape[1]} cols")
    return row, col


# -- wavefront -------------------------------------------------------------------------------------


@numba.njit(cache=True, inline="always")
def _sift_up(keys: np.ndarray, nodes: np.ndarray, pos: np.ndarray, i: int) -> None:  # pragma: no cover
    key = keys[i]
    node = nodes[i]
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        nodes[i] = nodes[parent]
        pos[nodes[i]] = i
        i = parent
    keys[i] = key
    nodes[i] = node
    pos[node] = i


@numba.njit(cache=True, inline="always")
def _sift_down(keys: np.ndarray, nodes: np.ndarray, pos: np.ndarray, n: int) -> None:  # pragma: no cover
    i = 0
    key = keys[0]
    node = nodes[0]
    while True:
        child = 2 * i + 1
        if child >= n:
            break
        if child + 1 < n and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= key:
            break
        keys[i] = keys[child]
        nodes[i] = nodes[child]
        pos[nodes[i]] = i
        i = child
    keys[i] = key
    nodes[i] = node
    pos[node] = i


@numba.njit(cache=True, nogil=True)
def _dijkstra(
    mult: np.ndarray, width: int, sources: np.ndarray, straight: float, diagonal: float, stop: int
) -> np.ndarray:  # pragma: no cover - compiled
    """Dijkstra with an indexed binary heap (decrease-key) on the padded, flattened grid.

    Args:
        mult: float64[(R + 2) * (C + 2)] padded multipliers, row-major, ``inf`` on the one-cell border
            (so no neighbour test needs a bounds check).
        width: C + 2.
        sources: int64[K] padded flat indices of passable source cells.
        straight, diagonal: step lengths in metres (``resolution`` and ``resolution * sqrt 2``).
        stop: padded flat index at which to stop once it is settled, or -1 for the full wave.

    Returns:
        float64[(R + 2) * (C + 2)] distances, ``inf`` where not reached.
    """
    n = mult.size
    d = np.full(n, np.inf)
    pos = np.full(n, -1, dtype=np.int32)  # heap position of a cell, -1 if not in the heap
    keys = np.empty(n)
    nodes = np.empty(n, dtype=np.int32)
    size = 0
    for k in range(sources.size):
        v = sources[k]
        if d[v] == 0.0:
            continue
        d[v] = 0.0
        keys[size] = 0.0
        nodes[size] = v
        pos[v] = size
        size += 1  # all keys equal: already a heap
    orth = (1, width, -1, -width)
    while size > 0:
        j = nodes[0]
        dj = keys[0]
        pos[j] = -1
        size -= 1
        if size > 0:
            keys[0] = keys[size]
            nodes[0] = nodes[size]
            _sift_down(keys, nodes, pos, size)
        if j == stop:
            break
        for t in range(4):
            i = j + orth[t]
            m = mult[i]
            if m == np.inf:
                continue
            nd = dj + m * straight
            if nd < d[i]:
                d[i] = nd
                p = pos[i]
                if p < 0:
                    p = size
                    size += 1
                keys[p] = nd
                nodes[p] = i
                _sift_up(keys, nodes, pos, p)
        for t in range(4):
            # diagonal (dr, dc) = orth[t] + orth[t + 1]: both orthogonal side cells must be passable
            a = orth[t]
            b = orth[(t + 1) & 3]
            if mult[j + a] == np.inf or mult[j + b] == np.inf:
                continue
            i = j + a + b
            m = mult[i]
            if m == np.inf:
                continue
            nd = dj + m * diagonal
            if nd < d[i]:
                d[i] = nd
                p = pos[i]
                if p < 0:
                    p = size
                    size += 1
                keys[p] = nd
                nodes[p] = i
                _sift_up(keys, nodes, pos, p)
    return d


def _padded(array: np.ndarray, fill: float) -> np.ndarray:
    rows, cols = array.shape
    out = np.full((rows + 2, cols + 2), fill)
    out[1:-1, 1:-1] = array
    return out


def wavefront(
    cost_multiplier: np.ndarray,
    goals: np.ndarray | Sequence[Cell],
    resolution: float,
    stop_at: Cell | None = None,
) -> np.ndarray:
    """The alpha-weighted wave ``d`` from the goal cells (Dijkstra, exact).

    ``d(goal) = 0``; a step from ``j`` into its 8-neighbour ``i`` costs ``multiplier[i] * step``
    with ``step = resolution`` (orthogonal) or ``resolution * sqrt 2`` (diagonal); a diagonal step
    needs both cells beside it passable (no corner cutting). Every goal cell starts at 0 at once (the
    many-source wave of exploration). Impassable cells (multiplier ``inf``), impassable goals among
    them, and cells that cannot be reached get ``inf``.

    Args:
        cost_multiplier: float64[R, C], each value > 0 or ``inf`` (from :func:`alpha`).
        goals: bool[R, C] mask of goal cells, or a sequence of ``(row, col)`` cells (an int[K, 2]
            array counts as one).
        resolution: m per cell (> 0).
        stop_at: if given, stop as soon as this cell is settled. ``d`` is then final (and equal to
            the full wave's) on every cell with ``d < d(stop_at)``, so :func:`descend` from
            ``stop_at`` gives the same path; cells with larger ``d`` (and some with equal ``d``)
            are left at tentative values (upper bounds) or ``inf``. A ``stop_at`` that is never
            reached runs the full wave.

    Returns:
        float64[R, C] ``d`` in weighted metres.
    """
    res = _check_resolution(resolution)
    mult = np.asarray(cost_multiplier)
    if mult.ndim != 2 or mult.size == 0:
        raise ValueError(f"cost_multiplier must be a non-empty 2-D grid [rows, cols], got shape {mult.shape}")
    if not np.issubdtype(mult.dtype, np.floating):
        raise ValueError(f"cost_multiplier must be a float array, got dtype {mult.dtype}")
    mult = mult.astype(np.float64, copy=False)
    if not (mult > 0).all():  # also catches NaN
        bad = np.argwhere(~(mult > 0))[0]
        raise ValueError(
            f"cost_multiplier must be > 0 or inf everywhere; cell {tuple(int(v) for v in bad)} "
            f"holds {_show(mult[tuple(bad)])}"
        )
    shape = mult.shape
    rows, cols = shape
    width = cols + 2
    if isinstance(goals, np.ndarray) and goals.dtype == np.bool_:
        mask = _check_grid(goals, "goals")
        _check_same_shape(shape, mask, "goals", "cost_multiplier")
        goal_rows, goal_cols = np.nonzero(mask)
    else:
        cells = [_check_cell(g, shape, f"goal {k}") for k, g in enumerate(goals)]
        goal_rows = np.array([c[0] for c in cells], dtype=np.int64)
        goal_cols = np.array([c[1] for c in cells], dtype=np.int64)
    passable = np.isfinite(mult[goal_rows, goal_cols])
    sources = ((goal_rows[passable] + 1) * width + goal_cols[passable] + 1).astype(np.int64)
    stop = -1
    if stop_at is not None:
        r, c = _check_cell(stop_at, shape, "stop_at")
        stop = (r + 1) * width + c + 1
    d = _dijkstra(_padded(mult, IMPASSABLE).ravel(), width, sources, res, res * SQRT2, stop)
    return d.reshape(rows + 2, width)[1:-1, 1:-1].copy()


@numba.njit(cache=True, nogil=True)
def _nearest_source(
    mult: np.ndarray,
    is_source: np.ndarray,
    start: int,
    straight: float,
    diagonal: float,
    d: np.ndarray,
    pos: np.ndarray,
) -> tuple[int, np.ndarray, int]:  # pragma: no cover - compiled
    """Dijkstra from ``start`` over the reversed steps, stopped once a source is settled.

    mult: float64[R, C]; is_source: bool[R, C]; start: flat index. A step from ``j`` to its
    neighbour ``i`` costs ``mult[j] * step``: the step of the wave from ``i`` into ``j``, walked
    backwards, so that the distance settled at a source is the wave's ``d(start)`` from that source.
    The corner rule is the wave's (both side cells passable).

    d (float64[R * C], all inf) and pos (int32[R * C], all -1) are the caller's scratch: only the
    cells the search touches are written, so its work follows the region searched, not the grid;
    the caller resets those.

    Once the first source is settled at ``D``, the search goes on settling every cell within
    ``D * (1 + TIE_TOLERANCE)``: the region that holds every shortest way from the nearest sources
    (those tied with it) to the start.

    Returns:
        (found, touched, n): the first source settled (flat index) or -1 when none can be reached
        (then every reachable cell is settled), and the flat indices of the ``n`` cells touched
        (``pos`` is -2 on those settled).
    """
    rows, cols = mult.shape
    flat_mult = mult.ravel()
    flat_source = is_source.ravel()
    keys = np.empty(64)
    nodes = np.empty(64, dtype=np.int32)
    touched = np.empty(64, dtype=np.int64)
    d[start] = 0.0
    keys[0] = 0.0
    nodes[0] = start
    pos[start] = 0
    touched[0] = start
    n_touched = 1
    size = 1
    found = -1
    settle_to = np.inf
    dr = (0, 1, 0, -1)
    dc = (1, 0, -1, 0)
    while size > 0:
        j = nodes[0]
        dj = keys[0]
        if dj > settle_to:
            break
        pos[j] = -2  # settled
        size -= 1
        if size > 0:
            keys[0] = keys[size]
            nodes[0] = nodes[size]
            _sift_down(keys, nodes, pos, size)
        if flat_source[j] and found < 0:
            found = j
            settle_to = dj + dj * TIE_TOLERANCE
        leave = flat_mult[j]
        jr, jc = j // cols, j % cols
        for t in range(8):
            if t < 4:
                ir, ic = jr + dr[t], jc + dc[t]
                step = straight
            else:
                a, b = t - 4, (t - 3) & 3
                ir, ic = jr + dr[a] + dr[b], jc + dc[a] + dc[b]
                step = diagonal
            if ir < 0 or ir >= rows or ic < 0 or ic >= cols:
                continue
            if t >= 4 and (
                flat_mult[(jr + dr[a]) * cols + jc + dc[a]] == np.inf
                or flat_mult[(jr + dr[b]) * cols + jc + dc[b]] == np.inf
            ):
                continue
            i = ir * cols + ic
            if flat_mult[i] == np.inf or pos[i] == -2:
                continue
            nd = dj + leave * step
            if nd < d[i]:
                if d[i] == np.inf:
                    if n_touched == touched.size:
                        touched = np.concatenate((touched, np.empty(touched.size, dtype=np.int64)))
                    touched[n_touched] = i
                    n_touched += 1
                d[i] = nd
                p = pos[i]
                if p < 0:
                    p = size
                    size += 1
                    if size > keys.size:  # the heap grows with the region searched, not the grid
                        keys = np.concatenate((keys, np.empty(keys.size)))
                        nodes = np.concatenate((nodes, np.empty(nodes.size, dtype=np.int32)))
                keys[p] = nd
                nodes[p] = i
                _sift_up(keys, nodes, pos, p)
    return found, touched, n_touched


_SEARCH_SCRATCH = threading.local()


def _search_scratch(size: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-thread (d, pos) for :func:`_nearest_source`, made once per grid size: d all inf and pos
    all -1 between searches (each search resets the cells it touched)."""
    scratch: tuple[np.ndarray, np.ndarray] | None = getattr(_SEARCH_SCRATCH, "arrays", None)
    if scratch is None or scratch[0].size != size:
        scratch = (np.full(size, np.inf), np.full(size, -1, dtype=np.int32))
        _SEARCH_SCRATCH.arrays = scratch
    return scratch


@dataclass(frozen=True)
class NearestSource:
    """The result of :func:`nearest_source`.

    Attributes:
        cost: the wave's ``d(start)`` from the nearest source (weighted m), ``inf`` if none is reached.
        path: cells from ``start`` to that source, both included (empty if none is reached); its
            :func:`path_cost` is ``cost``.
        shape: the grid's (rows, cols).
        cells, distances: the flat indices (int64[K]) of the cells the search reached and their
            weighted metres from ``start`` (float64[K]): final on the cells settled before the
            source (all of the reachable ones when no source is reached), upper bounds on the rest.
    """

    cost: float
    path: list[Cell]
    shape: tuple[int, int]
    cells: np.ndarray = field(compare=False, repr=False)
    distances: np.ndarray = field(compare=False, repr=False)

    @property
    def source(self) -> Cell | None:
        return self.path[-1] if self.path else None

    @functools.cached_property
    def reach(self) -> np.ndarray:
        """float64[R, C]: :attr:`distances` on the grid, ``inf`` where the search did not reach
        (made on first use: the search itself never touches the whole grid)."""
        out = np.full(self.shape[0] * self.shape[1], math.inf)
        out[self.cells] = self.distances
        return out.reshape(self.shape)


def nearest_source(
    cost_multiplier: np.ndarray, sources: np.ndarray, start: Cell, resolution: float
) -> NearestSource:
    """The nearest source of the many-source wave, searched from ``start`` and stopped there.

    The same answer as :func:`wavefront` from every source followed by the exact :func:`descend`
    from ``start`` (the multiplier's rule): the same path, cell for cell, ties included, and its
    cost. But the search grows from the start and stops once it has settled the nearest source
    (and what is tied with it, :data:`TIE_TOLERANCE`), and the descent's wave is computed over that
    region alone (:func:`_wave_descent`), so the work follows the distance to the nearest source,
    not the grid's size or the sources' number. ``cost`` is the search's sum, which runs in the
    opposite order to the wave's: equal to rounding (1e-12 relative), not bit for bit.

    Args:
        cost_multiplier: float64[R, C], each value > 0 or ``inf`` (the wave's step rule: a step into
            a cell costs its multiplier times the step's length).
        sources: bool[R, C]; sources with an infinite multiplier are none (as in :func:`wavefront`).
        start: ``(row, col)``.
        resolution: m per cell (> 0).
    """
    res = _check_resolution(resolution)
    mult = np.ascontiguousarray(cost_multiplier, dtype=np.float64)
    if mult.ndim != 2 or mult.size == 0:
        raise ValueError(f"cost_multiplier must be a non-empty 2-D grid [rows, cols], got shape {mult.shape}")
    mask = np.ascontiguousarray(_check_grid(sources, "sources"))
    _check_same_shape(mult.shape, mask, "sources", "cost_multiplier")
    r, c = _check_cell(start, mult.shape, "start")
    rows, cols = mult.shape
    if not np.isfinite(mult[r, c]):
        return NearestSource(math.inf, [], (rows, cols), np.zeros(0, dtype=np.int64), np.zeros(0))
    d, pos = _search_scratch(mult.size)
    found, touched, n = _nearest_source(mult, mask, r * cols + c, res, res * SQRT2, d, pos)
    cells = touched[:n].copy()
    distances = d[cells]
    settled = pos[cells] == -2
    d[cells] = np.inf  # the scratch as it was: inf and -1 everywhere
    pos[cells] = -1
    if found < 0:
        return NearestSource(math.inf, [], (rows, cols), cells, distances)
    path = _wave_descent(mult, mask, (r, c), cells[settled], res)
    return NearestSource(float(distances[cells == found][0]), path, (rows, cols), cells, distances)


DESCENT_SENTINEL = 1e300  # weighted m: a passable cell outside the searched region, never lower


def _wave_descent(
    mult: np.ndarray, sources: np.ndarray, start: Cell, region: np.ndarray, resolution: float
) -> list[Cell]:
    """The exact descent (:func:`descend` with the multiplier) from ``start`` on the many-source
    wave, computed within ``region`` (flat indices: every cell within the tie tolerance of the
    nearest source's distance from the start, as :func:`_nearest_source` settles them).

    Every shortest way from a nearest source to the start, and from a nearest source to any cell of
    such a way, lies in the region, so the wave from the region's sources over the region alone has
    the whole grid's floats on every cell the descent visits or weighs at its least key; elsewhere
    its values are upper bounds, which the descent never takes. Cells of the window outside the
    region that the robot could enter hold :data:`DESCENT_SENTINEL` rather than inf, so that the
    corner rule (a diagonal step needs both side cells passable) reads what the whole wave's would.
    The work is the region's bounding box, not the grid."""
    rows, cols = mult.shape
    region_rows, region_cols = np.divmod(region, cols)
    r0, r1 = max(int(region_rows.min()) - 1, 0), min(int(region_rows.max()) + 2, rows)
    c0, c1 = max(int(region_cols.min()) - 1, 0), min(int(region_cols.max()) + 2, cols)
    window = (slice(r0, r1), slice(c0, c1))
    inside = np.zeros((r1 - r0, c1 - c0), dtype=bool)
    inside[region_rows - r0, region_cols - c0] = True
    mult_window = mult[window]
    wave = wavefront(
        np.where(inside, mult_window, IMPASSABLE),
        sources[window] & inside,
        resolution,
        stop_at=(start[0] - r0, start[1] - c0),
    )
    wave = np.where(np.isfinite(wave), wave, np.where(np.isfinite(mult_window), DESCENT_SENTINEL, IMPASSABLE))
    path = descend(wave, (start[0] - r0, start[1] - c0), mult_window, resolution)
    assert path is not None  # the start is in the region and reaches a source within it
    return [(row + r0, col + c0) for row, col in path]


# -- descent ---------------------------------------------------------------------------------------


@numba.njit(cache=True, nogil=True)
def _descend(
    d: np.ndarray, mult: np.ndarray, width: int, start: int, offsets: np.ndarray, steps: np.ndarray
) -> np.ndarray:  # pragma: no cover - compiled
    """Padded flat indices from ``start`` to a cell with d == 0; empty if some cell has no lower neighbour.

    Args:
        d: float64[(R + 2) * (C + 2)] padded wave, ``inf`` on the border.
        mult: same layout; the key of neighbour ``t`` of cell ``j`` is ``d[nb] + mult[j] * steps[t]``
            (all zeros: the paper's rule, the key is ``d[nb]``).
        width: C + 2.
        start: padded flat index.
        offsets: int64[8, 3] per neighbour in tie order: flat offset, then the two side-cell offsets
            (0, 0 for orthogonal neighbours).
        steps: float64[8] step lengths in metres.
    """
    path = [start]
    j = start
    while d[j] != 0.0:
        best = -1
        best_key = np.inf
        scale = mult[j]
        for t in range(8):
            i = j + offsets[t, 0]
            di = d[i]
            if di >= d[j]:
                continue
            if offsets[t, 1] != 0 and (d[j + offsets[t, 1]] == np.inf or d[j + offsets[t, 2]] == np.inf):
                continue
            key = di + scale * steps[t]
            if key < best_key:
                best = i
                best_key = key
        if best < 0:
            return np.empty(0, dtype=np.int64)
        path.append(best)
        j = best
    return np.array(path, dtype=np.int64)


def descend(
    d: np.ndarray,
    start: Cell,
    cost_multiplier: np.ndarray | None = None,
    resolution: float | None = None,
) -> list[Cell] | None:
    """The steepest-descent path on a wave ``d`` from ``start`` to a cell with ``d == 0``.

    The paper's rule (the default): each step goes to the 8-neighbour of smallest ``d``. With
    ``cost_multiplier`` and ``resolution`` (those the wave was made with), each step goes instead to
    the neighbour minimising ``d(neighbour) + multiplier(current) * step``, i.e. back along the wave
    (Bellman's equation holds with equality there), so that ``path_cost(path) == d(start)`` and, with
    multiplier 1, the path length is ``d(start)``. The paper's rule can be a little longer where the
    wave arrives from two sides: it takes a diagonal to a lower cell when two straight steps would
    have been cheaper (on the Moving AI sets in 24 of 1791 tasks, by at most 0.35 cells).

    Either way only neighbours with ``d`` strictly below the current cell's count, ties go to the
    first in :data:`NEIGHBOURS` order, and no step passes diagonally by a cell of infinite ``d`` (the
    wave's corner rule: a passable cell orthogonally next to a reached cell is itself reached). On a
    field from :func:`wavefront` every step descends, since the cell the wave came from is lower, so
    the walk ends at a goal; a wave stopped at ``start`` gives the same path as the full wave.

    Args:
        d: float64[R, C] from :func:`wavefront` (no NaN).
        start: ``(row, col)``.
        cost_multiplier: optional float64[R, C], the wave's multiplier (selects the exact rule).
        resolution: m per cell; required with ``cost_multiplier``.

    Returns:
        The cells from ``start`` to the goal, both included (``[start]`` if ``d(start) == 0``);
        None if ``d(start)`` is ``inf``.

    Raises:
        ValueError: bad input, or a cell with no lower neighbour (``d`` is not a wave).
    """
    wave = np.asarray(d)
    if wave.ndim != 2 or wave.size == 0 or not np.issubdtype(wave.dtype, np.floating):
        raise ValueError(f"d must be a non-empty 2-D float grid, got shape {wave.shape} dtype {wave.dtype}")
    if np.isnan(wave).any():
        raise ValueError("d must not hold NaN")
    row, col = _check_cell(start, wave.shape, "start")
    if wave[row, col] == np.inf:
        return None
    width = wave.shape[1] + 2
    if cost_multiplier is None:
        if resolution is not None:
            raise ValueError("resolution is only used with cost_multiplier (the exact descent rule)")
        mult = np.zeros((wave.shape[0] + 2) * width)
        res = 1.0
    else:
        if resolution is None:
            raise ValueError("the exact descent rule needs the resolution the wave was made with")
        res = _check_resolution(resolution)
        m = np.asarray(cost_multiplier, dtype=np.float64)
        _check_same_shape(wave.shape, m, "cost_multiplier", "d")
        mult = _padded(m, IMPASSABLE).ravel()
    offsets = np.array(
        [(dr * width + dc, (dr * width) if dc else 0, dc if dr else 0) for dr, dc in NEIGHBOURS],
        dtype=np.int64,
    )
    steps = np.array([res * SQRT2 if (dr and dc) else res for dr, dc in NEIGHBOURS])
    flat = _descend(
        _padded(wave.astype(np.float64), IMPASSABLE).ravel(),
        mult,
        width,
        (row + 1) * width + col + 1,
        offsets,
        steps,
    )
    if flat.size == 0:
        raise ValueError(
            f"d is not a wave field: the descent from {(row, col)} reached a cell with no lower neighbour"
        )
    rows, cols = np.divmod(flat, width)
    return [(int(r) - 1, int(c) - 1) for r, c in zip(rows.tolist(), cols.tolist(), strict=True)]


def path_length(path: Sequence[Cell], resolution: float) -> float:
    """Geometric length in metres of a chain of 8-neighbour cells (steps 1 or sqrt 2 cells)."""
    res = _check_resolution(resolution)
    straight = diagonal = 0
    for (r0, c0), (r1, c1) in itertools.pairwise(path):
        dr, dc = abs(r1 - r0), abs(c1 - c0)
        if max(dr, dc) != 1:
            raise ValueError(f"path steps from {(r0, c0)} to {(r1, c1)}, which are not 8-neighbours")
        if dr and dc:
            diagonal += 1
        else:
            straight += 1
    return straight * res + diagonal * (res * SQRT2)


def path_cost(path: Sequence[Cell], cost_multiplier: np.ndarray, resolution: float) -> float:
    """The wave's cost of walking ``path``: sum over steps of ``multiplier(cell left) * step``.

    The wave steps from ``j`` into ``i`` at ``multiplier[i] * step``; walked the other way (the robot
    leaves ``i`` for ``j``) each step costs the multiplier of the cell it leaves. On a path from
    :func:`descend` this is ``d(start)`` exactly when every step goes to a cell the wave came from.
    """
    res = _check_resolution(resolution)
    mult = np.asarray(cost_multiplier, dtype=np.float64)
    total = 0.0
    for (r0, c0), (r1, c1) in itertools.pairwise(path):
        if max(abs(r1 - r0), abs(c1 - c0)) != 1:
            raise ValueError(f"path steps from {(r0, c0)} to {(r1, c1)}, which are not 8-neighbours")
        step = res * SQRT2 if (r1 != r0 and c1 != c0) else res
        total += float(mult[r0, c0]) * step
    return total


# -- planning and exploration ----------------------------------------------------------------------


def _inputs(
    blocked: np.ndarray, unknown: np.ndarray | None, config: PlannerConfig
) -> tuple[np.ndarray, np.ndarray | None]:
    if not isinstance(config, PlannerConfig):
        raise ValueError(f"config must be a PlannerConfig, not {type(config).__name__}")
    grid = _check_grid(blocked, "blocked")
    if unknown is None:
        return grid, None
    unk = _check_grid(unknown, "unknown")
    _check_same_shape(grid.shape, unk, "unknown", "blocked")
    if (grid & unk).any():
        cell = tuple(int(v) for v in np.argwhere(grid & unk)[0])
        raise ValueError(f"cell {cell} is both blocked and unknown; the classes must be disjoint")
    return grid, unk


def plan(
    blocked: np.ndarray,
    start: Cell,
    goal: Cell,
    config: PlannerConfig | None = None,
    unknown: np.ndarray | None = None,
    full_field: bool = False,
    descent: DescentRule = "exact",
) -> Plan | None:
    """Plan from ``start`` to ``goal`` on the alpha-weighted wave (paper 5.1).

    Args:
        blocked: bool[R, C], True on obstacle cells.
        start, goal: ``(row, col)`` cells inside the grid, not blocked.
        config: the cost model (default :class:`PlannerConfig`).
        unknown: optional bool[R, C], disjoint from ``blocked``; unknown cells are passable
            (DESIGN 3), so it only has to agree in shape.
        full_field: compute ``d`` everywhere (for display) instead of stopping at the start.
        descent: ``"paper"``, to the neighbour of least ``d``; or ``"exact"``, back along the wave, so
            that the path's cost is ``cost`` (see :func:`descend`).

    Returns:
        The plan, or None when the goal cannot be reached: walled off, or the start or the goal
        closer to an obstacle than the robot radius.
    """
    cfg = PlannerConfig() if config is None else config
    grid, _ = _inputs(blocked, unknown, cfg)
    s = _check_cell(start, grid.shape, "start")
    g = _check_cell(goal, grid.shape, "goal")
    for name, cell in (("start", s), ("goal", g)):
        if grid[cell]:
            raise ValueError(f"{name} {cell} is inside a blocked cell")
    o = obstacle_distance(grid, cfg.resolution)
    return plan_on(o, alpha(o, cfg), s, g, cfg.resolution, full_field, descent)


def plan_on(
    clearance: np.ndarray,
    multiplier: np.ndarray,
    start: Cell,
    goal: Cell,
    resolution: float,
    full_field: bool = False,
    descent: DescentRule = "exact",
) -> Plan | None:
    """:func:`plan` over a cost model already computed (the costmap's ``o`` and ``alpha(o)``,
    float64[R, C]): the wave from ``goal``, the descent from ``start``; None when no path exists."""
    s = _check_cell(start, multiplier.shape, "start")
    g = _check_cell(goal, multiplier.shape, "goal")
    if descent not in DESCENT_RULES:
        raise ValueError(f"descent must be one of {', '.join(DESCENT_RULES)}, not {descent!r}")
    d = wavefront(multiplier, [g], resolution, stop_at=None if full_field else s)
    path = descend(d, s, multiplier, resolution) if descent == "exact" else descend(d, s)
    if path is None:
        return None
    return Plan(
        cost=float(d[s]),
        length=path_length(path, resolution),
        path=path,
        wave=d,
        clearance=clearance,
        multiplier=multiplier,
    )


def explore_field(
    blocked: np.ndarray, unknown: np.ndarray, config: PlannerConfig | None = None
) -> np.ndarray:
    """The exploration wave (paper 5.2): ``d = 0`` at once on every unknown cell the robot could stand on.

    Sources are the unknown cells whose multiplier is finite (at least the robot radius from every
    blocked cell); unknown cells are passable, blocked ones define ``o``. :func:`descend` on the
    result leads to the nearest reachable unknown region.

    Args:
        blocked: bool[R, C]; unknown: bool[R, C], disjoint from ``blocked``.
        config: the cost model (default :class:`PlannerConfig`).

    Returns:
        float64[R, C] ``d`` in weighted metres; ``inf`` everywhere when no such cell exists, and on
        every cell from which none can be reached.
    """
    cfg = PlannerConfig() if config is None else config
    grid, unk = _inputs(blocked, unknown, cfg)
    assert unk is not None
    mult = alpha(obstacle_distance(grid, cfg.resolution), cfg)
    return wavefront(mult, unk & np.isfinite(mult), cfg.resolution)
