"""Correlative scan matching of a planar map against the surfaces mapped so far (issue 13; Olson
2009, "Real-time correlative scan matching").

A functional core: a frame's readings (points in the robot frame), a likelihood field of the
surfaces mapped so far and a predicted pose with its spread in; the most probable pose, its
covariance and its score out. It keeps no state (:mod:`spinoza.mapping.localisation` does).

* **The likelihood field** (:func:`likelihood_field`): the surface points of a
  :class:`~spinoza.mapping.surfaces.SurfaceMap` within a square window about the predicted position,
  each splatted as ``exp(-d^2 / (2 sigma^2))`` on a lattice of ``field_resolution`` (the maximum where
  splats overlap). The points are the mean positions of the readings that fell in each blocked cell,
  not the cells' centres: a wall drawn by cell centres is a 5 cm plateau, on which a heading error of
  a degree moves nothing. The window's size is fixed, so a match costs the same in a lab and in a
  building.
* **Readings that take part**: with a prior, those that fall, at the prediction, within a splat's
  reach of a surface or in a cell the surface map has seen (:func:`unseen_readings`): a reading of a
  surface not yet mapped says nothing of the pose.
* **Coarse search**: every heading within ``angular_window`` of the prediction, in steps that move
  the farthest reading by at most half a coarse step, and every translation within
  ``linear_window`` in steps of ``coarse_step`` (whole field cells: one lookup of ``log(L +
  floor)`` per reading, at its range, and candidate). A candidate's log-probability is
  ``temper * sum_i log(L_i + floor)`` plus the odometry prior
  ``-(|dt|^2 / sigma_t^2 + dtheta^2 / sigma_theta^2) / 2``.
  ``temper = min(1, effective_readings / N)``: neighbouring readings' errors are not independent
  (one surface, one disparity bias), and treating 128 of them as independent lets a few readings
  that land on a mapped cell outvote the odometry.
* **Covariance** (Olson's eqs. 7-8): the moments of the posterior over the coarse lattice: a
  corridor, which pins the pose across but not along it, gives an elongated ellipse.
* **Fine search**: about the best coarse candidate, half a coarse step either side, translations in
  ``fine_step`` and headings in ``fine_angular_step``, the field interpolated bilinearly.

The match is used (:attr:`Match.status` ``"matched"``) when at least ``min_readings`` readings took
part, the window held at least ``min_surface`` surface points and the mean likelihood at the match
(:attr:`Match.score`, 0..1) is at least ``min_score``, and, searched without a prior, when no
candidate elsewhere explains the readings nearly as well (``"ambiguous"`` otherwise: a lone wall
fits anywhere along it); else the prediction stands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final, Literal

import numba
import numpy as np

from spinoza.geometry import Pose2
from spinoza.validation import require_count, require_non_negative, require_positive

MatchStatus = Literal["matched", "few_readings", "no_map", "poor", "ambiguous", "gave_up"]
# "gave_up" is the localiser's: a poor match after which it gave its search up
MATCH_STATUSES: Final = ("matched", "few_readings", "no_map", "poor", "ambiguous", "gave_up")
# disparity offsets (in disparity_sigma) at which a reading is sampled along its ray: its range is
# uncertain by its disparity's error, 4 cm at 2 m per 0.08 px and 1 cm at 1 m
SAMPLE_OFFSETS: Final = (2.0, 1.0, 0.0, -1.0, -2.0)


@dataclass(frozen=True)
class MatchConfig:
    """Parameters of the scan matcher (module docstring); lengths in m, angles in rad.

    Attributes:
        linear_window: searched at most either side of the predicted position, along x and along y.
        angular_window: searched at most either side of the predicted heading.
        lost_linear_window, lost_angular_window: the same without a prior (a kidnap's size).
        max_range: readings farther than this take no part.
        sigma: the likelihood field's spread about each surface point.
        field_resolution: the likelihood field's lattice.
        coarse_step: the coarse search's translation step (a whole number of field cells).
        fine_step: the fine search's translation step.
        fine_angular_step: the fine search's heading step.
        floor: a reading's likelihood never counts below this (a walker, a surface not yet mapped).
        effective_readings: the readings a frame's evidence counts as at most (``temper``).
        min_readings: readings a match needs.
        min_surface: surface points the window needs.
        min_score: the mean likelihood a match needs.
        recover_linear, recover_angular, recover_margin: a match without a prior is used only
            when every candidate farther than these (m, rad) from it explains the readings worse by
            more than ``recover_margin`` (log-likelihood): it must be one pose, not a wall's length
            of them.
    """

    linear_window: float = 0.25
    angular_window: float = math.radians(10.0)
    lost_linear_window: float = 0.5
    lost_angular_window: float = math.radians(20.0)
    window_sigmas: float = 3.0
    max_range: float = 5.0
    disparity_sigma: float = 0.08
    sigma: float = 0.03
    field_resolution: float = 0.025
    coarse_step: float = 0.05
    fine_step: float = 0.0125
    fine_angular_step: float = math.radians(0.15)
    floor: float = 0.05
    effective_readings: float = 15.0
    min_readings: int = 20
    min_surface: int = 20
    min_score: float = 0.35
    recover_linear: float = 0.1
    recover_angular: float = math.radians(3.0)
    recover_margin: float = 3.0

    def __post_init__(self) -> None:
        positive = (
            "linear_window",
            "angular_window",
            "lost_linear_window",
            "lost_angular_window",
            "window_sigmas",
            "max_range",
            "disparity_sigma",
            "sigma",
            "field_resolution",
            "coarse_step",
            "fine_step",
            "fine_angular_step",
            "effective_readings",
            "recover_linear",
            "recover_angular",
            "recover_margin",
            "floor",  # a log is taken of it
        )
        require_positive({f"MatchConfig.{name}": getattr(self, name) for name in positive})
        require_count(
            {"MatchConfig.min_readings": self.min_readings, "MatchConfig.min_surface": self.min_surface}
        )
        for name in ("floor", "min_score"):
            if not getattr(self, name) <= 1.0:
                raise ValueError(f"MatchConfig.{name} must be in [0, 1], not {getattr(self, name)!r}")
        require_non_negative({"MatchConfig.min_score": self.min_score})
        cells = self.coarse_step / self.field_resolution
        if abs(cells - round(cells)) > 1e-9:
            raise ValueError(
                f"MatchConfig.coarse_step ({self.coarse_step}) must be a whole number of field cells "
                f"({self.field_resolution})"
            )


@dataclass(frozen=True)
class LikelihoodField:
    """``values`` float32[R, C]: the likelihood of a reading at each lattice point (lattice point
    ``(r, c)`` at ``origin + ((c + 0.5) resolution, (r + 0.5) resolution)``, m, map frame);
    ``surface`` the number of surface points splatted; ``unknown`` bool[R', C'] the surface map's
    cells never seen over the window (cell ``(r, c)`` covering ``unknown_origin + [c, c + 1) x
    [r, r + 1) * unknown_resolution``), or None when not given (then all were seen)."""

    values: np.ndarray
    origin: tuple[float, float]
    resolution: float
    surface: int
    unknown: np.ndarray | None = None
    unknown_origin: tuple[float, float] = (0.0, 0.0)
    unknown_resolution: float = 1.0

    def coordinates(self, x: float, y: float) -> tuple[float, float]:
        """Lattice coordinates ``(u, v)`` of a map point: lattice point ``(r, c)`` at ``u = c, v = r``."""
        return (x - self.origin[0]) / self.resolution - 0.5, (y - self.origin[1]) / self.resolution - 0.5

    def unseen(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """bool[N]: whether each map point (m) lies in a cell the surface map never saw (beyond the
        unknown window: never seen) and beyond every splat."""
        seen_nothing = np.zeros(len(x), dtype=bool)
        if self.unknown is not None:
            seen_nothing[:] = True
            rows = np.floor((y - self.unknown_origin[1]) / self.unknown_resolution).astype(np.int64)
            cols = np.floor((x - self.unknown_origin[0]) / self.unknown_resolution).astype(np.int64)
            shape = self.unknown.shape
            inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
            seen_nothing[inside] = self.unknown[rows[inside], cols[inside]]
        u, v = self.coordinates(0.0, 0.0)
        cols = np.floor(u + x / self.resolution + 0.5).astype(np.int64)
        rows = np.floor(v + y / self.resolution + 0.5).astype(np.int64)
        shape = self.values.shape
        inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
        splatted = np.zeros(len(x), dtype=bool)
        splatted[inside] = self.values[rows[inside], cols[inside]] > 0
        unseen: np.ndarray = seen_nothing & ~splatted
        return unseen


@dataclass(frozen=True)
class Match:
    """A scan match.

    ``T_map_robot`` the matched pose (the prediction unless the status is ``"matched"``);
    ``covariance`` float64[3, 3] of (x m, y m, theta rad) about the coarse search's mean (Olson's;
    NaN when no search ran); ``score`` the mean likelihood of the readings at the match (0..1);
    ``readings`` how many readings took part; ``status`` whether it is used (module docstring).
    """

    T_map_robot: Pose2
    covariance: np.ndarray
    score: float
    readings: int
    status: MatchStatus


@dataclass(frozen=True)
class Readings:
    """A frame's readings as the matcher samples them (robot frame, m).

    Reading ``i`` owns the samples ``starts[i] : starts[i + 1]`` of ``x, y`` (float64[S]): points
    along its ray at the disparities :data:`SAMPLE_OFFSETS` times ``disparity_sigma`` px from the
    reading's (those within ``max_range``), each with ``weight`` (float64[S], 0..1) the Gaussian
    of its offset. A reading's likelihood is the largest weight times
    field value over its samples: the surface is most likely at the measured range, less so as far as
    the disparity's error reaches, where a farther reading's error is larger in metres.
    """

    x: np.ndarray
    y: np.ndarray
    weight: np.ndarray
    starts: np.ndarray

    @property
    def count(self) -> int:
        return len(self.starts) - 1

    def subset(self, keep: np.ndarray) -> Readings:
        """The readings ``keep`` (bool[N]) selects."""
        counts = np.diff(self.starts)[keep]
        owner = np.repeat(keep, np.diff(self.starts))
        starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        return Readings(self.x[owner], self.y[owner], self.weight[owner], starts)

    def centres(self) -> Readings:
        """Each reading's own sample only (weight 1)."""
        centre = self.weight == 1.0
        return Readings(
            self.x[centre], self.y[centre], self.weight[centre], np.arange(self.count + 1, dtype=np.int64)
        )

    @property
    def reach(self) -> float:
        """m: the farthest sample (0 with none)."""
        return float(np.hypot(self.x, self.y).max()) if len(self.x) else 0.0


def readings(
    bearing: np.ndarray, range_: np.ndarray, range_near: np.ndarray, valid: np.ndarray, config: MatchConfig
) -> Readings:
    """The samples of a planar map's readings (float64[N] each: bearing rad, robot frame; range and
    the near edge of the range interval, m, at disparity d and d + 0.5; bool[N] those to use) whose
    range is within ``config.max_range`` (:class:`Readings`; inverse range is linear in the
    disparity, so no focal length is needed)."""
    ok = valid & np.isfinite(bearing) & np.isfinite(range_) & (range_ > 0) & (range_ <= config.max_range)
    ok &= np.isfinite(range_near) & (range_near > 0) & (range_near <= range_)
    b, r, near = bearing[ok], range_[ok], range_near[ok]
    # 1/range is linear in the disparity: one pixel is 2 (1/near - 1/range)
    per_pixel = 2.0 * (1.0 / near - 1.0 / r)
    offsets = np.array(SAMPLE_OFFSETS) * config.disparity_sigma  # px, nearer first
    inverse = 1.0 / r[:, None] + offsets[None, :] * per_pixel[:, None]
    along = np.where(inverse > 0, 1.0 / np.maximum(inverse, 1e-12), np.inf)
    keep = along <= config.max_range
    counts = keep.sum(axis=1)
    starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    owner = np.repeat(np.arange(len(b)), counts)
    along = along[keep]
    weight = np.broadcast_to(np.exp(-0.5 * np.array(SAMPLE_OFFSETS) ** 2), keep.shape)[keep]
    return Readings(along * np.cos(b[owner]), along * np.sin(b[owner]), weight, starts)


@numba.njit(cache=True, nogil=True)
def _splat(u: np.ndarray, v: np.ndarray, res: float, rows: int, cols: int, sigma: float) -> np.ndarray:
    """float32[rows, cols]: the most likely splat at each lattice point of the points ``u, v``
    (lattice coordinates), each ``exp(-d^2 / (2 sigma^2))`` out to 3 sigma (m; ``res`` m per
    lattice step)."""
    out = np.zeros((rows, cols), np.float32)
    reach = math.ceil(3.0 * sigma / res)
    scale = res * res / (2.0 * sigma * sigma)
    for i in range(u.size):
        cu = math.floor(u[i] + 0.5)
        cv = math.floor(v[i] + 0.5)
        for r in range(max(cv - reach, 0), min(cv + reach + 1, rows)):
            for c in range(max(cu - reach, 0), min(cu + reach + 1, cols)):
                value = math.exp(-((c - u[i]) ** 2 + (r - v[i]) ** 2) * scale)
                if value > out[r, c]:
                    out[r, c] = value
    return out


def window_reach(config: MatchConfig, lost: bool) -> float:
    """m: the half-side of the field a match needs: the readings' reach, the search window (the lost
    one when ``lost``) and a splat's."""
    window = config.lost_linear_window if lost else config.linear_window
    return config.max_range + window + 3.0 * config.sigma


def likelihood_field(
    points: np.ndarray,
    centre: tuple[float, float],
    reach: float,
    config: MatchConfig,
    unknown: tuple[np.ndarray, tuple[float, float], float] | None = None,
) -> LikelihoodField:
    """The likelihood field over the square of half-side ``reach`` (m) about ``centre`` (m, map
    frame) of the surface points ``points`` (float64[P, 2], m, map frame). ``unknown``: the surface
    map's cells never seen about ``centre`` (bool[R', C']), the world position of its first cell's
    corner and its cell size (m), as :meth:`SurfaceMap.unknown_near` gives them."""
    res = config.field_resolution
    half = math.ceil(reach / res)
    size = 2 * half + 1
    # the lattice's centre point lies on the lattice point nearest `centre`
    cu = math.floor(centre[0] / res)
    cv = math.floor(centre[1] / res)
    origin = ((cu - half) * res, (cv - half) * res)
    margin = reach + 3 * config.sigma
    inside = (
        (np.abs(points[:, 0] - centre[0]) <= margin) & (np.abs(points[:, 1] - centre[1]) <= margin)
        if len(points)
        else np.zeros(0, dtype=bool)
    )
    near = points[inside]
    u = near[:, 0] / res - (origin[0] / res + 0.5)
    v = near[:, 1] / res - (origin[1] / res + 0.5)
    values = _splat(np.ascontiguousarray(u), np.ascontiguousarray(v), res, size, size, config.sigma)
    cells, corner, cell = (None, (0.0, 0.0), 1.0) if unknown is None else unknown
    return LikelihoodField(
        np.ascontiguousarray(values, dtype=np.float32), origin, res, len(near), cells, corner, cell
    )


@numba.njit(cache=True, nogil=True)
def _bilinear(field: np.ndarray, u: float, v: float) -> float:
    """The field at lattice coordinates (u, v), bilinear; 0 outside."""
    rows, cols = field.shape
    j0 = math.floor(u)
    i0 = math.floor(v)
    tu = u - j0
    tv = v - i0
    total = 0.0
    for di in range(2):
        i = i0 + di
        if i < 0 or i >= rows:
            continue
        wv = tv if di else 1.0 - tv
        for dj in range(2):
            j = j0 + dj
            if 0 <= j < cols:
                total += wv * (tu if dj else 1.0 - tu) * field[i, j]
    return total


@numba.njit(cache=True, nogil=True)
def _lattice(
    field: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    weight: np.ndarray,
    starts: np.ndarray,
    thetas: np.ndarray,
    u0: float,
    v0: float,
    shifts: np.ndarray,
    floor: float,
) -> np.ndarray:
    """Log-likelihoods float64[T, S, S] ([heading, dy, dx]) of the readings (samples ``x, y``,
    robot frame, lattice units; reading ``i`` the samples ``starts[i]:starts[i + 1]``) with the robot
    at lattice coordinates ``(u0 + shifts[dx], v0 + shifts[dy])`` and heading ``thetas`` (rad):
    ``sum_i log(L_i + floor)``, ``L_i`` the largest weight times field value (bilinear) over reading
    i's samples."""
    n = shifts.size
    out = np.zeros((thetas.size, n, n))
    best = np.zeros((n, n))
    for k in range(thetas.size):
        c = math.cos(thetas[k])
        s = math.sin(thetas[k])
        for i in range(starts.size - 1):
            best[:, :] = 0.0
            for j in range(starts[i], starts[i + 1]):
                u = u0 + c * x[j] - s * y[j]
                v = v0 + s * x[j] + c * y[j]
                for a in range(n):
                    for b in range(n):
                        value = weight[j] * _bilinear(field, u + shifts[b], v + shifts[a])
                        if value > best[a, b]:
                            best[a, b] = value
            for a in range(n):
                for b in range(n):
                    out[k, a, b] += math.log(best[a, b] + floor)
    return out


@numba.njit(cache=True, nogil=True)
def _coarse(
    log_field: np.ndarray,
    log_floor: float,
    x: np.ndarray,
    y: np.ndarray,
    thetas: np.ndarray,
    u0: float,
    v0: float,
    half: int,
    step: int,
) -> np.ndarray:
    """The coarse lattice's log-likelihoods float64[T, 2 half + 1, 2 half + 1] ([heading, dy, dx])
    of one point per reading (``x, y``, robot frame, lattice units) with the robot at the lattice
    point ``(u0, v0)`` moved by whole ``step`` lattice points, ``-half..half`` on each axis:
    ``log_field`` (``log(L + floor)``, float32[R, C]) summed at each point's nearest lattice point,
    ``log_floor`` outside."""
    rows, cols = log_field.shape
    n = 2 * half + 1
    out = np.zeros((thetas.size, n, n))
    for k in range(thetas.size):
        c = math.cos(thetas[k])
        s = math.sin(thetas[k])
        for i in range(x.size):
            col0 = math.floor(u0 + c * x[i] - s * y[i] + 0.5) - half * step
            row0 = math.floor(v0 + s * x[i] + c * y[i] + 0.5) - half * step
            for a in range(n):
                row = row0 + a * step
                if row < 0 or row >= rows:
                    for b in range(n):
                        out[k, a, b] += log_floor
                    continue
                for b in range(n):
                    col = col0 + b * step
                    if 0 <= col < cols:
                        out[k, a, b] += log_field[row, col]
                    else:
                        out[k, a, b] += log_floor
    return out


def unseen_readings(field: LikelihoodField, samples: Readings, pose: Pose2) -> np.ndarray:
    """bool[N]: the readings whose every sample falls, at ``pose``, where the surface map has seen
    nothing (:meth:`LikelihoodField.unseen`). A reading of a surface not yet mapped says nothing of
    the pose, and scoring it would pull the frame towards the mapped part of the view (its new part
    slides along a wall onto the old part's surfaces)."""
    if samples.count == 0:
        return np.zeros(0, dtype=bool)
    points = pose.apply(np.column_stack([samples.x, samples.y]))
    unseen = field.unseen(points[:, 0], points[:, 1])
    # a reading is unseen when all its samples are: the smallest over each reading's samples
    result: np.ndarray = np.minimum.reduceat(unseen, samples.starts[:-1]).astype(bool)
    return result


def mean_likelihood(field: LikelihoodField, samples: Readings, pose: Pose2) -> float:
    """The readings' mean likelihood (0..1, bilinear) at ``pose`` (``T_map_robot``)."""
    return float(np.mean(_each(field, samples, pose))) if samples.count else 0.0


def _each(field: LikelihoodField, samples: Readings, pose: Pose2) -> np.ndarray:
    u0, v0 = field.coordinates(pose.x, pose.y)
    res = field.resolution
    return _per_reading(
        field.values, samples.x / res, samples.y / res, samples.weight, samples.starts, pose.theta, u0, v0
    )


@numba.njit(cache=True, nogil=True)
def _per_reading(
    field: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    weight: np.ndarray,
    starts: np.ndarray,
    theta: float,
    u0: float,
    v0: float,
) -> np.ndarray:
    """float64[N]: each reading's likelihood (as in :func:`_lattice`, bilinear) at one pose."""
    c = math.cos(theta)
    s = math.sin(theta)
    out = np.zeros(starts.size - 1)
    for i in range(starts.size - 1):
        for j in range(starts[i], starts[i + 1]):
            value = weight[j] * _bilinear(field, u0 + c * x[j] - s * y[j], v0 + s * x[j] + c * y[j])
            if value > out[i]:
                out[i] = value
    return out


def _prior(dx: np.ndarray, dy: np.ndarray, dtheta: np.ndarray, sigma: tuple[float, float]) -> np.ndarray:
    """The odometry prior's log-density on a [T, S, S] lattice (axes: heading, dy, dx); ``sigma``
    (m, rad) its spread (inf: flat)."""
    linear = (dx[None, None, :] ** 2 + dy[None, :, None] ** 2) / sigma[0] ** 2
    angular = dtheta[:, None, None] ** 2 / sigma[1] ** 2
    result: np.ndarray = -0.5 * (linear + angular)
    return result


def _moments(log_p: np.ndarray, dx: np.ndarray, dy: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """Olson's covariance float64[3, 3] of (x, y, theta): the central second moments of
    ``exp(log_p)`` over the lattice (axes: heading, dy, dx), from its 2-D marginals."""
    w = np.exp(log_p - log_p.max())
    w /= w.sum()
    w_yx, w_tx, w_ty = w.sum(axis=0), w.sum(axis=1), w.sum(axis=2)
    px, py, pt = w_yx.sum(axis=0), w_yx.sum(axis=1), w_tx.sum(axis=1)
    mx, my, mt = px @ dx, py @ dy, pt @ dtheta
    cx, cy, ct = dx - mx, dy - my, dtheta - mt
    xy = cy @ w_yx @ cx
    xt = ct @ w_tx @ cx
    yt = ct @ w_ty @ cy
    return np.array(
        [
            [px @ cx**2, xy, xt],
            [xy, py @ cy**2, yt],
            [xt, yt, pt @ ct**2],
        ]
    )


def _ambiguous(
    log_l: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    dtheta: np.ndarray,
    best: tuple[int, int, int],
    config: MatchConfig,
) -> bool:
    """Whether a coarse candidate apart from ``best`` (farther than ``recover_linear`` or
    ``recover_angular``) explains the readings within ``recover_margin`` of it: without a prior,
    nothing then picks one of them (a lone wall fits anywhere along it; a corridor, along it)."""
    kb, ab, bb = best
    far = (np.hypot(dx[None, None, :] - dx[bb], dy[None, :, None] - dy[ab]) > config.recover_linear) | (
        np.abs(dtheta[:, None, None] - dtheta[kb]) > config.recover_angular
    )
    return bool(far.any() and log_l[far].max() >= log_l[kb, ab, bb] - config.recover_margin)


def match(
    field: LikelihoodField,
    samples: Readings,
    predicted: Pose2,
    prior: tuple[float, float] | None,
    config: MatchConfig,
) -> Match:
    """Match the readings against ``field`` (built about ``predicted``: :func:`likelihood_field`),
    searching about ``predicted`` (``T_map_robot``) with the odometry prior's spread ``prior`` (m,
    rad; module docstring). The search spans ``config.window_sigmas`` spreads of the prior either
    side, within the config's windows; ``prior`` None: the lost windows, without a prior."""
    nan = np.full((3, 3), np.nan)
    if prior is not None:
        samples = samples.subset(~unseen_readings(field, samples, predicted))
    n = samples.count
    if n < config.min_readings:
        return Match(predicted, nan, 0.0, n, "few_readings")
    if field.surface < config.min_surface:
        return Match(predicted, nan, 0.0, n, "no_map")
    res = field.resolution
    u0, v0 = field.coordinates(predicted.x, predicted.y)
    x = samples.x / res
    y = samples.y / res
    temper = min(1.0, config.effective_readings / n)
    step = round(config.coarse_step / res)
    angular_step = max(0.5 * step / max(samples.reach / res, 1.0), config.fine_angular_step)
    if prior is None:
        linear_window, angular_window = config.lost_linear_window, config.lost_angular_window
        spread = (math.inf, math.inf)
    else:
        linear_window = min(config.window_sigmas * prior[0], config.linear_window)
        angular_window = min(config.window_sigmas * prior[1], config.angular_window)
        spread = prior

    # coarse: whole coarse steps from the lattice point nearest the prediction, so that each
    # sample's lookup is one lattice point; headings that move the farthest sample half a step
    k = math.ceil(angular_window / angular_step)
    dtheta = np.arange(-k, k + 1) * angular_step
    half = math.ceil(linear_window / config.coarse_step)
    base_u, base_v = float(math.floor(u0 + 0.5)), float(math.floor(v0 + 0.5))
    whole = np.arange(-half, half + 1, dtype=np.float64) * step
    dx = (whole + base_u - u0) * res
    dy = (whole + base_v - v0) * res
    # the coarse lattice scores each reading at its range only: it finds the basin, the fine one
    # weighs the range's uncertainty
    centres = samples.centres()
    log_l = _coarse(
        np.log(field.values + np.float32(config.floor)),
        math.log(config.floor),
        np.ascontiguousarray(centres.x / res),
        np.ascontiguousarray(centres.y / res),
        predicted.theta + dtheta,
        base_u,
        base_v,
        half,
        step,
    )
    log_p = temper * log_l + _prior(dx, dy, dtheta, spread)
    covariance = _moments(log_p, dx, dy, dtheta)
    kb, ab, bb = np.unravel_index(int(np.argmax(log_p)), log_p.shape)

    # fine: half a coarse step either side of the best coarse candidate (the coarse lattice's
    # nearest-point lookups put the optimum within it), bilinear
    steps = math.ceil(config.coarse_step / 2.0 / config.fine_step)
    shifts = np.arange(-steps, steps + 1) * (config.fine_step / res)
    ka = math.ceil(angular_step / 2.0 / config.fine_angular_step)
    fine_dtheta = dtheta[kb] + np.arange(-ka, ka + 1) * config.fine_angular_step
    fine_l = _lattice(
        field.values,
        x,
        y,
        samples.weight,
        samples.starts,
        predicted.theta + fine_dtheta,
        u0 + dx[bb] / res,
        v0 + dy[ab] / res,
        shifts,
        config.floor,
    )
    fine_dx = dx[bb] + shifts * res
    fine_dy = dy[ab] + shifts * res
    fine_p = temper * fine_l + _prior(fine_dx, fine_dy, fine_dtheta, spread)
    kf, af, bf = np.unravel_index(int(np.argmax(fine_p)), fine_p.shape)
    best = Pose2(
        predicted.x + float(fine_dx[bf]),
        predicted.y + float(fine_dy[af]),
        predicted.theta + float(fine_dtheta[kf]),
    )
    score = mean_likelihood(field, samples, best)
    status: MatchStatus = "matched" if score >= config.min_score else "poor"
    if (
        status == "matched"
        and prior is None
        and _ambiguous(log_l, dx, dy, dtheta, (int(kb), int(ab), int(bb)), config)
    ):
        status = "ambiguous"
    return Match(best if status == "matched" else predicted, covariance, score, n, status)
