"""Trinocular (or any multi-baseline) stereo, validation and the planar map (DESIGN 3, paper 3.2 and 3.3).

A functional core over plain arrays: it knows nothing of the world, the renderer or pymunk.

* :func:`laplacian_of_gaussian` prefilters every image (the paper's LoG).
* :func:`match` loops over the disparities ``d = 0 .. N-1`` and sums, over every view, the SAD of a
  ``window`` x ``window`` window between the reference LoG at (x, y) and the view's LoG at
  ``(x + ox d, y + oy d)`` (multi-baseline, Okutomi and Kanade); the disparity of minimum SAD wins.
  In the ``window // 2`` columns at the left and right edges the window is clipped to the image
  (``StereoConfig.edge_columns``). It then validates each pixel and records the
  first rule that rejected it (:class:`Reason`), in this order: the border, the confidence
  ``c = 1 - S_min / S_blank``, the optional uniqueness test, the vertical consistency of the
  winners, the floor and the height limit (these two need a :class:`RigGeometry`).
* :func:`planar_map` keeps the nearest valid point of every image column (the largest disparity) with
  its bearing, horizontal range and range interval in the robot frame.

Conventions (as ``spinoza.sim.render``): images ``[H, W]``, row 0 at the top, pixel centres at integer
coordinates; camera frame x right, y down, z forward; robot frame x forward, y left, z up, origin on the
floor under the centre of rotation. A view is given by its pixel offset per unit disparity ``(ox, oy)``:
``ref(x, y) ~ view(x + ox d, y + oy d)``; Spinoza's left camera is ``(1, 0)`` and its top camera
``(0, 1)``; Tsukuba's ``col4`` is ``(-1, 0)`` against ``col3``. Disparity is in pixels, ``float32``,
NaN where invalid.

Speed (DESIGN 7): one fused numba kernel, rows outermost, that never holds a cost volume. Each block
of BLOCK_ROWS rows keeps, per view and disparity, the running sums over the window's rows of the
absolute LoG differences (``colsum[v, d, x]``: one row enters and one leaves per step); a row's costs
are box sums along x of those column sums, and the minimum is tracked per pixel as they are made.
Memory: views x N x W floats per block. Blocks have a fixed size and are independent, so the result
does not depend on how many threads share them. Measured on this 2-core machine against
cv2.StereoBM (blockSize 5, numDisparities 16 k) on the same rendered ``lab`` frame, medians of
interleaved runs, whole :func:`match` (LoG, SAD, rules) against StereoBM's ``compute``:
128x120, 20 disparities: trinocular 0.41-0.46 ms against StereoBM's 0.39-0.41 ms (x1.05-1.14), binocular
0.29-0.32 ms; 640x480, 64 disparities: trinocular 13.2-15.3 ms against 13.8-14.1 ms (x0.95-1.11); three
runs of ``spinoza bench stereo`` on a quiet machine. Against the previous version in the same process,
interleaved (on a loaded machine): 0.89x the time at 128x120x20 (0.90x with ``edge_columns``, which
cost about 0.03 ms more), the kernel alone single-threaded 0.98-1.02x at 640x480x64. Where a 128x120x20
trinocular call goes (10th percentiles of 2000 calls, earlier, on a quieter machine): SAD kernel ~290 us
before the one-pass S_blank and the scalar edge sums (now ~0.88x that), three LoGs ~80 us (cv2's blur
18.5 us and the Laplacian 6 us each; a numba call's dispatch is ~1 us, not the cost; the blur is
compute, not per-call overhead: one call over the three images stacked takes as long), rules ~28 us,
Python around them ~10 us.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
import threading
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from enum import IntEnum

import cv2
import numba
import numpy as np

# Reason codes as plain ints for the numba kernels (Reason below is the public name of each).
REASON_VALID, REASON_BORDER, REASON_LOW_CONFIDENCE, REASON_VERTICAL = 0, 1, 2, 3
REASON_FLOOR, REASON_HIGH, REASON_UNIQUENESS = 4, 5, 6


class Reason(IntEnum):
    """Why a pixel is invalid (the first rule that rejected it), as stored in ``StereoResult.reason``."""

    VALID = REASON_VALID
    # the reference window leaves the image (rows; columns too without edge_columns), or every
    # view's window does at some disparity
    BORDER = REASON_BORDER
    LOW_CONFIDENCE = REASON_LOW_CONFIDENCE  # c = 1 - S_min / S_blank under the threshold (paper 3.3)
    VERTICAL = REASON_VERTICAL  # the winner differs from the pixel above or below (paper 3.3)
    FLOOR = REASON_FLOOR  # the 3-D point lies on or below the floor (paper 3.3)
    HIGH = REASON_HIGH  # the 3-D point lies above max_height: no obstacle for a 2-D map
    UNIQUENESS = REASON_UNIQUENESS  # (optional) a second minimum away from the winner is nearly as good


# Chosen on Tsukuba by measurement (see StereoConfig for the figures).
DEFAULT_LOG_SIGMA = 1.1  # px
DEFAULT_CONFIDENCE_THRESHOLD = 0.5

# The planar map's nearest surface: valid disparities within this many px below a column's largest
# supported one, and how many pixels must support it (see planar_map).
NEAREST_SURFACE_SPREAD = 0.5
PLANAR_MIN_SUPPORT = 3

# Below this S_blank (LoG units summed over the window and views) the reference window holds no
# texture at float32 precision: the confidence is 0 rather than the ratio of two rounding errors.
MIN_BLANK_SAD = 1e-3
# An offset x disparity this close to an integer takes the exact integer path (no interpolation).
INTEGER_SNAP = 1e-6
# planar_map's min_support counts the pixels of a column within this many px of a disparity.
PLANAR_SUPPORT_TOLERANCE = 0.5
# px: a reading's near edge is at disparity d + this, the paper's integer interval; a sub-pixel
# disparity is finer than that, and the near edge is where the ray stops clearing (README, "False free
# cells": 0.25 thins the band marked in front of a surface)
PLANAR_NEAR_OFFSET = 0.5
# The Gaussian of the LoG is truncated at this many sigmas (cv2.GaussianBlur's own choice for float
# images when given no kernel size is 4).
LOG_TRUNCATE = 4.0
# Rows per worker block of the kernel (fixed, so results do not depend on the thread count); each block
# also reads window - 1 rows of its neighbours.
BLOCK_ROWS = 30


@dataclass(frozen=True)
class StereoConfig:
    """Parameters of :func:`match`; defaults are the paper's where it gives one, else measured.

    * ``disparities`` (N, paper: 20): disparities 0 .. N-1 px are searched. At least 2.
    * ``window`` (paper: 5): the SAD window's side, px; odd and >= 3.
    * ``log_sigma`` (px, the paper gives none): the Gaussian's sigma of the LoG prefilter. Chosen on
      Tsukuba (scene1 row3, 384x288, reference col3, disparities 20, the paper's rules, no geometry),
      as density over the ground-truth pixels / bad-pixel rate (|d - d_true| > 1) among the valid
      ones, binocular (col4) and trinocular (col4 + col2), threshold 0.5: sigma 0.8 gives
      0.590 / 4.9 % and 0.605 / 3.5 %; 1.0: 0.664 / 4.6 % and 0.682 / 3.5 %; **1.1: 0.683 / 4.67 %
      and 0.702 / 3.58 %**; 1.2: 0.696 / 4.9 % and 0.717 / 3.7 %; 1.5: 0.721 / 5.4 % and
      0.743 / 4.2 %; 2.0 blurs the depth edges (bad 6.6 % and 5.1 %). 1.1 leaves the most room to
      the bars (density >= 0.65; bad <= 5 % binocular, <= 4 % trinocular) on both sides.
    * ``confidence_threshold`` (the paper gives none): pixels with ``c = 1 - S_min / S_blank`` below it
      are LOW_CONFIDENCE. Measured with sigma 1.1 (same figures): 0.3 gives 0.733 / 5.7 % and
      0.764 / 4.2 %; 0.4: 0.714 / 5.2 % and 0.739 / 3.9 %; 0.45: 0.700 / 4.9 % and 0.722 / 3.7 %;
      **0.5: 0.683 / 4.7 % and 0.702 / 3.6 %**; 0.55: 0.659 / 4.4 %; 0.6: 0.629 / 4.2 %;
      0.7: 0.535 / 3.7 %. 0.5 is the middle of the range that meets the bars.
    * ``vertical_tolerance`` (px, paper: 0, "the same depth value"): the largest difference between a
      pixel's winning disparity and those of the pixels above and below it that is still consistent.
    * ``vertical_consistency`` (paper: on), ``floor_rejection`` (paper: on; needs a geometry).
    * ``floor_margin`` (m): points at or below floor + margin are FLOOR.
    * ``floor_slack`` (px, ours): the floor test places each point at disparity ``d - floor_slack``, the
      far end of its uncertainty; below the horizon that is the lowest the point can be, so floor
      texture whose disparity comes out too large (which lifts it up to ``h slack / d`` above the
      floor) is still rejected. 0 tests the point at ``d`` itself. Measured on twelve rendered
      ``lab`` frames with the loop's settings (sub-pixel on): planar-map columns that read the floor
      2 at 0.75 px, 0 at 1.0 px, while the density on obstacles falls from 0.71 to 0.69 (bad pixels
      0.45 % either way); 1.0 is the default. The price is an obstacle's lowest 0.1-0.3 m.
    * ``max_height`` (m): points above it (at their disparity ``d``) are HIGH: no obstacle for a 2-D
      map (the paper's lab has no ceiling in view, our rendered worlds do). None disables the rule.
    * ``subpixel`` (off): refine the winner by a parabola through the SAD at d-1, d, d+1.
    * ``uniqueness_ratio`` (off): when set, a pixel whose best SAD outside ``winner +- 1`` is not above
      ``S_min * (1 + ratio)`` is UNIQUENESS.
    * ``edge_columns`` (ours, off): the window is clipped to the image in the ``window // 2`` columns at
      its left and right edges (SAD and S_blank over the same clipped window), which are otherwise
      BORDER: those columns of the planar map then carry readings too. Measured on twelve rendered
      ``lab`` frames (the loop's settings): of the columns that see an obstacle within 4 m, 31 of the 79
      unbracketed ones were these four edge columns; with the option the planar map brackets the true
      nearest obstacle in 0.957 of all such columns (0.932 without), and the lab bad-pixel rate on
      obstacles stays 0.46 % (density 0.68 -> 0.70). The edge readings are as good as their neighbours'
      (30 ``office`` poses: bad pixels 0.1-1.0 % in columns 0, 1, 126, 127, the planar map brackets the
      truth there in 0.93-0.96 of columns; in ``people``'s loop 1.0-2.1 % against 2.1 % elsewhere).
      Off here (the paper's matcher has no such columns); the robot's loop turns it on
      (``AgentConfig.stereo``). It was off in the loop while the planner kept only the robot's radius
      from obstacles: paths then passed readings inside the safety stop's wider corridor, and
      ``office`` stood still for ever; ``AgentConfig.clearance_margin`` closed that gap.
    """

    disparities: int = 20
    window: int = 5
    log_sigma: float = DEFAULT_LOG_SIGMA
    confidence_threshold: float = DEFAULT_CONFIDENCE_THRESHOLD
    vertical_tolerance: int = 0
    vertical_consistency: bool = True
    floor_rejection: bool = True
    floor_margin: float = 0.05
    floor_slack: float = 1.0
    max_height: float | None = 1.8
    subpixel: bool = False
    uniqueness_ratio: float | None = None
    edge_columns: bool = False

    def __post_init__(self) -> None:
        if self.disparities < 2:
            raise ValueError(f"disparities must be at least 2, got {self.disparities}")
        if self.window < 3 or self.window % 2 == 0:
            raise ValueError(f"window must be odd and at least 3, got {self.window}")
        if not (self.log_sigma > 0 and math.isfinite(self.log_sigma)):
            raise ValueError(f"log_sigma must be a positive number of pixels, got {self.log_sigma}")
        if math.isnan(self.confidence_threshold):
            raise ValueError("confidence_threshold must be a number (-inf turns the rule off), got nan")
        if self.vertical_tolerance < 0:
            raise ValueError(f"vertical_tolerance must be >= 0, got {self.vertical_tolerance}")
        if self.floor_slack < 0:
            raise ValueError(f"floor_slack must be >= 0 px, got {self.floor_slack}")
        if self.uniqueness_ratio is not None and not self.uniqueness_ratio >= 0:
            raise ValueError(f"uniqueness_ratio must be >= 0 or None, got {self.uniqueness_ratio}")


@dataclass(frozen=True)
class View:
    """A non-reference image: ``image`` uint8 or float [H, W] (the reference's shape) and its pixel
    offset per unit disparity ``(ox, oy)``: ``ref(x, y) ~ image(x + ox d, y + oy d)``."""

    image: np.ndarray
    offset: tuple[float, float]


@dataclass(frozen=True)
class RigGeometry:
    """Where the reference camera is, for the floor and height rules and the planar map.

    ``fx, fy, cx, cy`` (px) the reference camera's intrinsics; ``baseline`` (m) the ``b`` of
    ``d = fx b / Z`` for a unit offset; ``camera_height`` (m) of the optical centre above the floor;
    ``tilt`` (rad, positive looks down, about the camera's x axis); ``camera_position`` (x, y) (m) of
    the optical centre in the robot frame (Spinoza's reference camera: ``(forward_offset, -b / 2)``).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    baseline: float
    camera_height: float
    tilt: float = 0.0
    camera_position: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "baseline"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"RigGeometry.{name} must be positive and finite, got {value}")


@dataclass(frozen=True)
class StereoResult:
    """The output of :func:`match`, all [H, W] like the reference image.

    * ``disparity`` float32 (px): the validated disparity (fractional with ``subpixel``), NaN where
      invalid.
    * ``winner`` float32 (px): the disparity of minimum SAD before validation (an integer value), NaN
      where the reference window leaves the image.
    * ``confidence`` float32: ``1 - S_min / S_blank`` (0 where the window has no texture), NaN where the
      reference window leaves the image.
    * ``reason`` uint8: the :class:`Reason` code of each pixel.
    * ``timings``: wall milliseconds of the stages ``log``, ``sad`` and ``validate``.
    """

    disparity: np.ndarray
    winner: np.ndarray
    confidence: np.ndarray
    reason: np.ndarray
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def density(self) -> float:
        """The fraction of all pixels that are valid."""
        return float(np.mean(self.reason == Reason.VALID))


@dataclass(frozen=True)
class PlanarMap:
    """The nearest valid point of every image column (paper 3.3, Figure 6), all [W].

    * ``disparity`` float32 (px): the largest valid disparity in the column, NaN when none.
    * ``row`` int64: the image row of that pixel (the topmost one on ties), -1 when none.
    * ``bearing`` float64 (rad): of the point seen from the robot's centre, robot frame,
      counter-clockwise from forward; NaN when none.
    * ``range`` float64 (m): horizontal distance from the robot's centre at disparity d; ``range_near``
      at d + 0.5 and ``range_far`` at d - 0.5 (``inf`` when d - 0.5 <= 0): the interval the quantised
      disparity allows. NaN when none.
    * ``valid`` bool: the column has a valid pixel.
    * ``support_height`` float64 (m): the height of upright surface that holds the chosen disparity:
      the valid pixels of the column within :data:`PLANAR_SUPPORT_TOLERANCE` of it, times the
      height a pixel spans at the reading's range; 0 when none, ``inf`` for a range sensor (its ray
      is its own evidence). An upright body (a walker) holds its column's disparity over most of
      its height; a mismatch that survives validation holds it over a few pixels.
    * ``floor_range`` float64 (m): how far the column's view is free along the floor (:func:`floor_range`):
      the horizontal range of the floor at the row of its :data:`FLOOR_SUPPORT`-th farthest
      *floor-consistent* pixel (one rejected as floor whose winning disparity is within
      :data:`FLOOR_TOLERANCE` of the floor's own at its row), and never less than the floor's range at
      the image's lowest row (the floor nearer than that is out of view); ``inf`` when that row does
      not look down to the floor, and for a range sensor, whose ray is its own evidence. An obstacle
      standing between the robot and that floor would have hidden it, whatever its own pixels did.
    * ``floor_seen`` float64 (m) and ``floor_bearing`` float64 (rad): how far the floor is seen without
      a break from the image's lowest rows up (:func:`floor_run`), and the bearing there; 0 and NaN
      where the column's lowest rows do not show the floor; for a range sensor ``inf`` and its
      bearing.
    * ``floor_edge`` float64 (m): where that run ends at something that hides the floor behind it
      (:func:`floor_run`), the far end of the range interval whose near end is ``floor_seen``; NaN
      where the run does not end so (and for a range sensor).
    """

    disparity: np.ndarray
    row: np.ndarray
    bearing: np.ndarray
    range: np.ndarray
    range_near: np.ndarray
    range_far: np.ndarray
    valid: np.ndarray
    support_height: np.ndarray
    floor_range: np.ndarray
    floor_seen: np.ndarray
    floor_bearing: np.ndarray
    floor_edge: np.ndarray


# A floor-consistent pixel's winner lies within this of the floor's disparity at its row (px): half the
# floor rule's slack (StereoConfig.floor_slack), so that an obstacle's foot, matched nearer than the
# floor behind it, rarely passes (at 1.7 m, 0.5 px is 0.19 m of range). Bounding every ray by the floor
# seen, lab seed 1 kept 8 false free cells at 0.5 px and 17 at 1 px.
FLOOR_TOLERANCE = 0.5
# the floor range is that of the third farthest floor-consistent pixel: two stray ones move nothing
FLOOR_SUPPORT = 3
# A floor run (floor_run) goes on over at most this many rows in a row that are not floor-consistent (a
# floor pixel the matcher could not judge); more end it. The floor's disparity falls by
# baseline / camera_height = 0.125 px per row on Spinoza's rig, so 4 rows are 0.5 px: 0.2 m at 2 m.
FLOOR_GAP = 4

# Kernel layout. The reference LoG is zero-padded on the right to a width ``wp`` (a multiple of
# VECTOR_ALIGN) and every view's LoG is zero-padded by (pad_x, pad_y) on all sides, so that every row
# operation runs over the same ``wp`` columns with no bounds test and no remainder: samples outside an
# image read padding, and only ever reach windows that are marked as outside. Three numba habits keep
# the inner loops vectorised and lean (each measured): no array slices and no inlined helper calls
# that take arrays inside the loops (each costs atomic reference counts, which took over half of the
# time), and indices that are either a ``range(n)`` counter plus a constant or unsigned
# (``np.uint64``) sums, so that numba emits no negative-index wrap-around test.
VECTOR_ALIGN = 64
_U = np.uint64


_DIRECT_DTYPES = (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float32))


@functools.lru_cache(maxsize=16)
def _gaussian_kernel(sigma: float) -> np.ndarray:
    """float32[2k + 1, 1]: the normalised Gaussian of ``sigma`` px, k = ceil(LOG_TRUNCATE sigma)."""
    return cv2.getGaussianKernel(2 * math.ceil(LOG_TRUNCATE * sigma) + 1, sigma, cv2.CV_32F)


def _gaussian_blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """float32[H, W]: the image blurred by a Gaussian of ``sigma`` px, reflected borders; the same as
    cv2.GaussianBlur, but straight from uint8 without a float copy."""
    kernel = _gaussian_kernel(float(sigma))
    array = np.asarray(image)
    if array.dtype not in _DIRECT_DTYPES:  # what cv2 filters straight into float32
        array = array.astype(np.float32)
    return cv2.sepFilter2D(array, cv2.CV_32F, kernel, kernel)


@numba.njit(cache=True, nogil=True, inline="always")
def _reflect(i, n):
    """OpenCV's BORDER_REFLECT_101 index of a neighbour one pixel outside (-1 -> 1, n -> n - 2)."""
    if n == 1:
        return 0
    return -i if i < 0 else (2 * (n - 1) - i if i > n - 1 else i)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _laplacian_into(blur, out, row0, col0):
    """out[row0 + y, col0 + x] = the 4-neighbour Laplacian of ``blur`` float32[H, W], reflected
    borders (cv2.Laplacian with ksize=1): written straight into the kernel's padded buffers."""
    h, w = blur.shape
    c0 = _U(col0)
    for y in range(h):
        up, down, oy = _reflect(y - 1, h), _reflect(y + 1, h), row0 + y
        for i in range(w - 2):
            iu = _U(i)
            out[oy, c0 + iu + _U(1)] = (
                blur[y, iu] + blur[y, iu + _U(2)] + blur[up, iu + _U(1)] + blur[down, iu + _U(1)]
            ) - 4.0 * blur[y, iu + _U(1)]
        for x in (0, w - 1):
            out[oy, col0 + x] = (
                blur[y, _reflect(x - 1, w)] + blur[y, _reflect(x + 1, w)] + blur[up, x] + blur[down, x]
            ) - 4.0 * blur[y, x]


def laplacian_of_gaussian(image: np.ndarray, sigma: float) -> np.ndarray:
    """The Laplacian of the Gaussian-smoothed image: float32[H, W] from uint8 or float [H, W].

    A Gaussian of ``sigma`` px (cv2.GaussianBlur's kernel, truncated at LOG_TRUNCATE sigma, applied
    by cv2.sepFilter2D straight from uint8), then the 4-neighbour Laplacian, both with reflected
    borders: equal to ``cv2.Laplacian(cv2.GaussianBlur(image), ksize=1)`` up to float rounding. The
    Laplacian is a numba loop that :func:`match` also uses to write straight into its padded
    buffers. Its sign and scale do not matter to SAD matching as long as every image gets it.
    """
    array = np.ascontiguousarray(image)
    if array.ndim != 2:
        raise ValueError(f"an image must be 2-D (grey), got shape {array.shape}")
    if not sigma > 0:
        raise ValueError(f"sigma must be positive, got {sigma}")
    out = np.empty(array.shape, dtype=np.float32)
    _laplacian_into(_gaussian_blur(array, float(sigma)), out, 0, 0)
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sad_rows(
    ya,
    yb,
    ref_p,
    views_p,
    shift_x,
    shift_y,
    frac_x,
    frac_y,
    pad_x,
    pad_y,
    width,
    r,
    want_costs,
    edges,
    best_d,
    best_s,
    s_minus,
    s_plus,
    second,
    blank,
    border,
):
    """Multi-baseline SAD for output rows ya .. yb - 1 (within r .. H-1-r), with running sums.

    ref_p float32[H, wp] and views_p float32[V, H + 2 pad_y, wp + 2 pad_x + 1]: the padded LoG images
    (``width`` = W real columns); shift_x, shift_y int64[V, N] and frac_x, frac_y float64[V, N]: the
    integer and fractional parts of each view's offset x d (px), with |shift| + 2 <= pad. Fills for
    columns r .. W-1-r: best_d int32 (argmin, the smallest d on ties), best_s float32 (its SAD, as for
    V views), blank float32 (V x the window's sum of |ref|), border bool (a disparity with no view
    inside its image); with want_costs also s_minus, s_plus (the SAD at best_d -+ 1, inf where absent)
    and second (the least SAD outside best_d +- 1, inf where none). Where only some views stay inside
    their image at a disparity, their SAD is scaled by V / (their count), so costs stay comparable.

    State: colsum[v, d, x], the sum over the window's rows of |ref - view| at column x; it is built
    from the block's first window, then one row enters and one leaves per output row. The row buffers
    cost, row_best, row_d and acc are indexed by column - r; lo, hi and cuts keep per disparity the
    column ranges whose windows are inside each view and the segments between their ends.

    With ``edges`` the same outputs for the columns x < r and x > W-1-r, with the window clipped to
    the image's columns: sums of the same column sums (S_blank too), so the confidence means what it
    means elsewhere; a view counts when its clipped window is inside its image, with the same
    V / count scaling. Edge slot k is column k for k < r, else W - 2r + k.
    """
    height, wp = ref_p.shape
    n_views, n_disp = shift_x.shape
    span = wp + 2 * r
    x_first, x_last = r, width - 1 - r
    n_out = x_last - x_first + 1
    ru = _U(r)
    colsum = np.zeros((n_views, n_disp, span), dtype=np.float32)
    tsum = np.zeros(span, dtype=np.float32)
    cost = np.full((n_disp, span), np.inf, dtype=np.float32)
    acc = np.zeros(span, dtype=np.float32)
    row_best = np.empty(span, dtype=np.float32)
    row_d = np.empty(span, dtype=np.int32)
    abs_col = np.zeros(span, dtype=np.float32)
    lo = np.empty((n_disp, n_views), dtype=np.int64)
    hi = np.empty((n_disp, n_views), dtype=np.int64)
    cuts = np.empty((n_disp, 2 * n_views + 2), dtype=np.int64)
    n_cuts = np.zeros(n_disp, dtype=np.int64)
    mask_of = np.full(n_disp, -1, dtype=np.int64)
    integer_d = np.empty(n_disp, dtype=np.bool_)
    n_edge = 2 * r if edges else 0
    edge_col = np.empty(n_edge, dtype=np.int64)
    edge_a = np.empty(n_edge, dtype=np.int64)  # the clipped window's first and last columns
    edge_b = np.empty(n_edge, dtype=np.int64)
    for k in range(n_edge):
        x = k if k < r else width - 2 * r + k
        edge_col[k], edge_a[k], edge_b[k] = x, max(0, x - r), min(width - 1, x + r)
    # the views whose clipped window is inside their image along x, per disparity and edge column
    edge_in_x = np.zeros((n_disp, n_edge), dtype=np.int64)
    for d in range(n_disp):
        for k in range(n_edge):
            for v in range(n_views):
                ex = 1 if frac_x[v, d] > 0.0 else 0
                if edge_a[k] + shift_x[v, d] >= 0 and edge_b[k] + shift_x[v, d] + ex <= width - 1:
                    edge_in_x[d, k] |= 1 << v
    # a left edge column's window sum is a prefix of the first 2r column sums, a right one's a suffix
    # of the last 2r
    edge_sum = np.empty(n_edge, dtype=np.float32)
    edge_total = np.empty(n_edge, dtype=np.float32)
    edge_count = np.empty(n_edge, dtype=np.int64)
    edge_cost = np.empty((n_disp, n_edge), dtype=np.float32)
    edge_best = np.empty(n_edge, dtype=np.float32)
    edge_d = np.empty(n_edge, dtype=np.int32)
    for d in range(n_disp):
        integer_d[d] = True
        for v in range(n_views):
            integer_d[d] = integer_d[d] and frac_x[v, d] == 0.0 and frac_y[v, d] == 0.0
    for y in range(ya, yb):
        # S_blank: |ref| summed afresh (no running subtraction), so a blank window gives exactly 0
        if r == 2:  # the same sums in the same order, one pass each
            for i in range(wp):
                iu = _U(i)
                column = np.float32(0.0) + abs(ref_p[y - 2, iu]) + abs(ref_p[y - 1, iu]) + abs(ref_p[y, iu])
                abs_col[iu] = column + abs(ref_p[y + 1, iu]) + abs(ref_p[y + 2, iu])
            for i in range(n_out):
                iu = _U(i)
                window = abs_col[iu] + abs_col[iu + _U(1)] + abs_col[iu + _U(2)]
                blank[y, ru + iu] = (window + abs_col[iu + _U(3)] + abs_col[iu + _U(4)]) * n_views
        else:
            for i in range(wp):
                abs_col[i] = 0.0
            for yy in range(y - r, y + r + 1):
                for i in range(wp):
                    abs_col[i] += abs(ref_p[yy, i])
            for i in range(n_out):
                blank[y, ru + _U(i)] = abs_col[i]
            for k in range(1, 2 * r + 1):
                ku = _U(k)
                for i in range(n_out):
                    blank[y, ru + _U(i)] += abs_col[_U(i) + ku]
            for i in range(n_out):
                blank[y, ru + _U(i)] *= n_views
        for k in range(n_edge):
            total = np.float32(0.0)
            for c in range(edge_a[k], edge_b[k] + 1):
                total += abs_col[c]
            blank[y, edge_col[k]] = total * n_views
            edge_best[k], edge_d[k] = np.inf, -1
        for i in range(span):
            row_best[i] = np.inf
            row_d[i] = -1
        for d in range(n_disp):
            # The window centres whose whole window is inside each view: a column range per view that
            # depends on d alone, empty on the rows where the view's window leaves the image. The
            # segments between their ends (below) change only when that row test changes: cached.
            mask = 0
            for v in range(n_views):
                ey = 1 if frac_y[v, d] > 0.0 else 0
                if y + shift_y[v, d] - r >= 0 and y + shift_y[v, d] + r + ey <= height - 1:
                    mask |= 1 << v
            if mask != mask_of[d]:
                mask_of[d] = mask
                for v in range(n_views):
                    if mask & (1 << v):
                        ex = 1 if frac_x[v, d] > 0.0 else 0
                        lo[d, v] = max(x_first, r - shift_x[v, d])
                        hi[d, v] = min(x_last, width - 1 - r - shift_x[v, d] - ex)
                    else:
                        lo[d, v], hi[d, v] = x_last + 1, x_last
                n_cut = 2
                cuts[d, 0], cuts[d, 1] = x_first, x_last + 1
                for v in range(n_views):
                    for edge in (lo[d, v], hi[d, v] + 1):
                        if x_first < edge <= x_last:
                            cuts[d, n_cut] = edge
                            n_cut += 1
                for j in range(1, n_cut):  # insertion sort of a handful
                    edge, k = cuts[d, j], j - 1
                    while k >= 0 and cuts[d, k] > edge:
                        cuts[d, k + 1] = cuts[d, k]
                        k -= 1
                    cuts[d, k + 1] = edge
                n_cuts[d] = n_cut
            integer = integer_d[d]
            y_in, y_out = y + r, y - r - 1
            if integer and y > ya and n_views == 2:
                # the trinocular steady state in one pass: both views' window step and their sum
                c0, r0 = _U(pad_x + shift_x[0, d]), pad_y + shift_y[0, d]
                c1, r1 = _U(pad_x + shift_x[1, d]), pad_y + shift_y[1, d]
                for i in range(wp):
                    iu = _U(i)
                    a_in, a_out = ref_p[y_in, iu], ref_p[y_out, iu]
                    s0 = colsum[0, d, iu] + (
                        abs(a_in - views_p[0, y_in + r0, c0 + iu])
                        - abs(a_out - views_p[0, y_out + r0, c0 + iu])
                    )
                    s1 = colsum[1, d, iu] + (
                        abs(a_in - views_p[1, y_in + r1, c1 + iu])
                        - abs(a_out - views_p[1, y_out + r1, c1 + iu])
                    )
                    colsum[0, d, iu] = s0
                    colsum[1, d, iu] = s1
                    tsum[iu] = s0 + s1
            else:
                for v in range(n_views):
                    sx, sy, fx, fy = shift_x[v, d], shift_y[v, d], frac_x[v, d], frac_y[v, d]
                    cu, row = _U(pad_x + sx), pad_y + sy  # the view's column of ref column 0, row offset
                    first = y - r if y == ya else y_in  # a block starts with its whole first window
                    if fx == 0.0 and fy == 0.0:  # exact integer offsets
                        if y == ya:
                            for yy in range(first, y + r + 1):
                                for i in range(wp):
                                    iu = _U(i)
                                    colsum[v, d, iu] += abs(ref_p[yy, iu] - views_p[v, yy + row, cu + iu])
                        else:  # one row enters, one leaves
                            for i in range(wp):
                                iu = _U(i)
                                colsum[v, d, iu] += abs(
                                    ref_p[y_in, iu] - views_p[v, y_in + row, cu + iu]
                                ) - abs(ref_p[y_out, iu] - views_p[v, y_out + row, cu + iu])
                    else:  # bilinear samples
                        w00, w01 = np.float32((1.0 - fx) * (1.0 - fy)), np.float32(fx * (1.0 - fy))
                        w10, w11 = np.float32((1.0 - fx) * fy), np.float32(fx * fy)
                        n_in = y + r + 1 - first  # rows entering (then one leaving, after the first row)
                        for step in range(n_in if y == ya else n_in + 1):
                            yy = first + step if step < n_in else y_out
                            sign = np.float32(1.0 if step < n_in else -1.0)
                            vr = yy + row
                            for i in range(wp):
                                iu = _U(i)
                                sample = (
                                    w00 * views_p[v, vr, cu + iu]
                                    + w01 * views_p[v, vr, cu + iu + _U(1)]
                                    + w10 * views_p[v, vr + 1, cu + iu]
                                    + w11 * views_p[v, vr + 1, cu + iu + _U(1)]
                                )
                                colsum[v, d, iu] += sign * abs(ref_p[yy, iu] - sample)
                # all views: their column sums added
                for i in range(wp):
                    tsum[i] = colsum[0, d, i]
                for v in range(1, n_views):
                    for i in range(wp):
                        tsum[i] += colsum[v, d, i]
            # Within a segment the set of views whose window is inside is fixed. Each segment's cost
            # is the SAD of those views, scaled by V / their count (BORDER where there are none), and
            # feeds the running minimum (ties keep the smaller d) in the same pass. The row of costs is
            # stored only when it is wanted (sub-pixel, uniqueness): 640 px wide, storing it costs a
            # sixth of the time.
            n_cut = n_cuts[d]
            for segment in range(n_cut - 1):
                a, b = cuts[d, segment], cuts[d, segment + 1] - 1
                if a > b:
                    continue
                n_in, only = 0, 0
                for v in range(n_views):
                    if lo[d, v] <= a and b <= hi[d, v]:
                        n_in += 1
                        only = v
                base, m = _U(a - r), b - a + 1
                if n_in == 0:
                    for i in range(m):
                        border[y, _U(a) + _U(i)] = True
                        cost[d, base + _U(i)] = np.inf
                    continue
                if r == 2 and not want_costs and n_in == n_views:  # the paper's 5x5 window, all views
                    # (their scale V / V is exactly 1: no multiply)
                    for i in range(m):
                        iu = base + _U(i)
                        c = tsum[iu] + tsum[iu + _U(1)] + tsum[iu + _U(2)]
                        c = c + tsum[iu + _U(3)] + tsum[iu + _U(4)]  # the same order: left to right
                        better = c < row_best[iu]
                        row_best[iu] = c if better else row_best[iu]
                        row_d[iu] = d if better else row_d[iu]
                    continue
                if r == 2 and not want_costs and n_in == 1:  # one view, scaled to V (indexed: no slice)
                    scale = np.float32(n_views)
                    for i in range(m):
                        iu = base + _U(i)
                        c = scale * (
                            colsum[only, d, iu]
                            + colsum[only, d, iu + _U(1)]
                            + colsum[only, d, iu + _U(2)]
                            + colsum[only, d, iu + _U(3)]
                            + colsum[only, d, iu + _U(4)]
                        )
                        better = c < row_best[iu]
                        row_best[iu] = c if better else row_best[iu]
                        row_d[iu] = d if better else row_d[iu]
                    continue
                if n_in == n_views or n_in == 1:
                    # every view (their summed column sums) or just one (scaled to V views)
                    src = tsum if n_in == n_views else colsum[only, d]
                    scale = np.float32(n_views / n_in)
                    for i in range(m):
                        acc[base + _U(i)] = src[base + _U(i)]
                    for k in range(1, 2 * r + 1):
                        ku = _U(k)
                        for i in range(m):
                            acc[base + _U(i)] += src[base + _U(i) + ku]
                else:  # several views but not all: add their window sums
                    for i in range(m):
                        acc[base + _U(i)] = 0.0
                    for v in range(n_views):
                        if lo[d, v] <= a and b <= hi[d, v]:
                            for k in range(2 * r + 1):
                                ku = _U(k)
                                for i in range(m):
                                    acc[base + _U(i)] += colsum[v, d, base + _U(i) + ku]
                    scale = np.float32(n_views / n_in)
                for i in range(m):
                    iu = base + _U(i)
                    c = scale * acc[iu]
                    cost[d, iu] = c
                    better = c < row_best[iu]
                    row_best[iu] = c if better else row_best[iu]
                    row_d[iu] = d if better else row_d[iu]
        for i in range(n_out):
            best_s[y, ru + _U(i)] = row_best[i]
            best_d[y, ru + _U(i)] = row_d[i]
        # the edge columns' clipped windows, from the column sums the disparities left for this row
        # (a loop of its own: inside the disparity loop it slowed the vectorised loops by a fifth)
        for d in range(n_disp if edges else 0):
            if r == 2:
                # the same sums with the four columns' totals in scalars (in arrays each view cost a
                # store and a load per column: 0.85x the edge kernel's time at 128x120x20 trinocular)
                t0 = t1 = t2 = t3 = np.float32(0.0)
                n0 = n1 = n2 = n3 = 0
                last = _U(width - 1)
                for v in range(n_views):
                    bit = 1 << v
                    if not mask_of[d] & bit:  # the view's window leaves its image on this row
                        continue
                    p2 = np.float32(0.0) + colsum[v, d, 0] + colsum[v, d, 1] + colsum[v, d, 2]
                    s2 = np.float32(0.0) + colsum[v, d, last] + colsum[v, d, last - _U(1)]
                    s2 = s2 + colsum[v, d, last - _U(2)]
                    if edge_in_x[d, 0] & bit:  # column 0: column sums 0 .. 2
                        t0 += p2
                        n0 += 1
                    if edge_in_x[d, 1] & bit:  # column 1: 0 .. 3
                        t1 += p2 + colsum[v, d, 3]
                        n1 += 1
                    if edge_in_x[d, 2] & bit:  # column W - 2: W - 4 .. W - 1, summed from the right
                        t2 += s2 + colsum[v, d, last - _U(3)]
                        n2 += 1
                    if edge_in_x[d, 3] & bit:  # column W - 1: W - 3 .. W - 1
                        t3 += s2
                        n3 += 1
                edge_total[0], edge_total[1], edge_total[2], edge_total[3] = t0, t1, t2, t3
                edge_count[0], edge_count[1], edge_count[2], edge_count[3] = n0, n1, n2, n3
            else:
                for k in range(n_edge):
                    edge_total[k], edge_count[k] = 0.0, 0
                for v in range(n_views):
                    if not mask_of[d] & (1 << v):  # the view's window leaves its image on this row
                        continue
                    prefix = suffix = np.float32(0.0)
                    for j in range(2 * r):
                        prefix += colsum[v, d, j]
                        suffix += colsum[v, d, width - 1 - j]
                        if j >= r:  # edge columns j - r (left) and W - 1 - (j - r) (right)
                            edge_sum[j - r], edge_sum[2 * r - 1 - (j - r)] = prefix, suffix
                    for k in range(n_edge):
                        if edge_in_x[d, k] & (1 << v):
                            edge_total[k] += edge_sum[k]
                            edge_count[k] += 1
            for k in range(n_edge):
                n_in = edge_count[k]
                c_edge = edge_total[k] * np.float32(n_views / n_in) if n_in > 0 else np.float32(np.inf)
                if n_in == 0:
                    border[y, edge_col[k]] = True
                edge_cost[d, k] = c_edge
                if c_edge < edge_best[k]:  # ties keep the smaller d
                    edge_best[k], edge_d[k] = c_edge, d
        for k in range(n_edge):
            x, bd = edge_col[k], edge_d[k]
            best_s[y, x], best_d[y, x] = edge_best[k], bd
            if want_costs:
                s_minus[y, x] = edge_cost[bd - 1, k] if bd >= 1 else np.inf
                s_plus[y, x] = edge_cost[bd + 1, k] if 0 <= bd < n_disp - 1 else np.inf
                other = np.float32(np.inf)
                for d in range(n_disp):
                    if abs(d - bd) > 1 and edge_cost[d, k] < other:
                        other = edge_cost[d, k]
                second[y, x] = other
        if want_costs:
            for i in range(n_out):
                bd = row_d[i]
                x = r + i
                s_minus[y, x] = cost[bd - 1, i] if bd >= 1 else np.inf
                s_plus[y, x] = cost[bd + 1, i] if bd + 1 < n_disp else np.inf
                other = np.float32(np.inf)
                for d in range(n_disp):
                    if abs(d - bd) > 1 and cost[d, i] < other:
                        other = cost[d, i]
                second[y, x] = other


@numba.njit(cache=True, nogil=True)
def _sad_blocks(first, step, block_rows, ref_p, views_p, shift_x, shift_y, frac_x, frac_y, pad_x, pad_y,
                width, r, want_costs, edges, best_d, best_s, s_minus, s_plus, second, blank,
                border):  # fmt: skip
    """:func:`_sad_rows` over the row blocks first, first + step, ... of a fixed partition into blocks of
    ``block_rows`` rows; blocks are independent, so the result does not depend on who runs which."""
    height = ref_p.shape[0]
    n_blocks = (height - 2 * r + block_rows - 1) // block_rows
    for block in range(first, n_blocks, step):
        ya = r + block * block_rows
        yb = min(ya + block_rows, height - r)
        _sad_rows(ya, yb, ref_p, views_p, shift_x, shift_y, frac_x, frac_y, pad_x, pad_y, width, r,
                  want_costs, edges, best_d, best_s, s_minus, s_plus, second, blank, border)  # fmt: skip


def _cpus() -> int:
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity is not None else os.cpu_count() or 1


# Threads that share the SAD kernel's row blocks, for frames with at least PARALLEL_MIN_WORK pixel x
# disparity x view triples. Below that (the rig's 128x120x20 trinocular frame is 0.6 M) waking a
# helper thread costs more than it saves on this 2-core machine: measured, serial 0.29 ms against
# 0.33 ms with a helper; at 640x480x64 (39 M) the helper halves the time.
SAD_THREADS = min(2, _cpus())
PARALLEL_MIN_WORK = 4_000_000


@functools.cache
def _pool(workers: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="spinoza-stereo")


def _check_inputs(reference: np.ndarray, views: Sequence[View], config: StereoConfig) -> None:
    if reference.ndim != 2:
        raise ValueError(f"the reference image must be 2-D (grey), got shape {reference.shape}")
    if len(views) == 0:
        raise ValueError("match needs at least one view besides the reference")
    for i, view in enumerate(views):
        image = np.asarray(view.image)
        if image.ndim != 2:
            raise ValueError(f"view {i}: the image must be 2-D (grey), got shape {image.shape}")
        if image.shape != reference.shape:
            raise ValueError(
                f"view {i}: image shape {image.shape} differs from the reference's {reference.shape}"
            )
        ox, oy = view.offset
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise ValueError(f"view {i}: offset {view.offset} must be finite")
        if ox == 0 and oy == 0:
            raise ValueError(f"view {i}: offset (0, 0) carries no disparity")
    h, w = reference.shape
    if h < config.window or w < config.window:
        raise ValueError(f"the images ({h}x{w}) are smaller than the {config.window}x{config.window} window")


Shifts = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _shifts(views: Sequence[View], n_disp: int) -> tuple[Shifts, tuple[int, int]]:
    """Integer and fractional parts of offset x d per view and disparity (px): shift_x, shift_y
    int64[V, N] and frac_x, frac_y float64[V, N] in [0, 1); and the views' buffer padding (pad_x, pad_y)
    px, the largest |shift| + 2. Read-only (cached per rig: the reductions cost microseconds a call)."""
    return _shifts_of(tuple((float(v.offset[0]), float(v.offset[1])) for v in views), n_disp)


@functools.lru_cache(maxsize=64)
def _shifts_of(offsets: tuple[tuple[float, float], ...], n_disp: int) -> tuple[Shifts, tuple[int, int]]:
    d = np.arange(n_disp, dtype=np.float64)
    parts = []
    for axis in (0, 1):
        p = np.array([offset[axis] * d for offset in offsets])
        nearest = np.round(p)
        snap = np.abs(p - nearest) < INTEGER_SNAP
        whole = np.where(snap, nearest, np.floor(p))
        frac = np.where(snap, 0.0, p - whole)
        parts.append((whole.astype(np.int64), frac))
    (sx, fx), (sy, fy) = parts
    for array in (sx, sy, fx, fy):
        array.flags.writeable = False
    return (sx, sy, fx, fy), (int(np.abs(sx).max()) + 2, int(np.abs(sy).max()) + 2)


_SCRATCH = threading.local()


def _scratch(name: str, shape: tuple[int, ...], dtype: type, zero: bool = False) -> np.ndarray:
    """A per-thread scratch array kept from one call to the next (allocating and first-touching a few
    MB per 640x480 frame cost milliseconds); ``zero`` ones are zeroed when first made. One per name."""
    arrays: dict[str, np.ndarray] = _SCRATCH.__dict__.setdefault("arrays", {})
    array = arrays.get(name)
    if array is None or array.shape != shape or array.dtype != dtype:
        array = np.zeros(shape, dtype=dtype) if zero else np.empty(shape, dtype=dtype)
        arrays[name] = array
    return array


def _padded_log(
    reference: np.ndarray, views: Sequence[View], sigma: float, pads: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The LoG of every image, written into the kernel's zero-padded buffers (see VECTOR_ALIGN): ref
    float32[H, wp] and views float32[V, H + 2 pad_y, wp + 2 pad_x + 1], ``pads`` = (pad_x, pad_y) px from
    :func:`_shifts`.
    The buffers are per-thread scratch: only their interiors are ever written, so the padding stays 0."""
    h, w = reference.shape
    wp = -(-w // VECTOR_ALIGN) * VECTOR_ALIGN
    pad_x, pad_y = pads
    ref_p = _scratch("ref_p", (h, wp), np.float32, zero=True)
    _laplacian_into(_gaussian_blur(reference, sigma), ref_p, 0, 0)
    views_p = _scratch("views_p", (len(views), h + 2 * pad_y, wp + 2 * pad_x + 1), np.float32, zero=True)
    for v, view in enumerate(views):
        _laplacian_into(_gaussian_blur(view.image, sigma), views_p[v], pad_y, pad_x)
    return ref_p, views_p, pad_x, pad_y


def vertical_inconsistent(winner: np.ndarray, tolerance: float = 0) -> np.ndarray:
    """bool[H, W]: the paper's vertical consistency rule, as :func:`match` applies it to its winners.

    A pixel is inconsistent when its winner (float [H, W], px; NaN = none) differs by more than
    ``tolerance`` px from the pixel above or the pixel below it; a neighbour outside the image or
    without a winner never agrees. So a single-pixel outlier rejects itself and the pixels directly
    above and below it.
    """
    w = np.asarray(winner, dtype=np.float64)
    if w.ndim != 2:
        raise ValueError(f"the winner must be 2-D, got shape {w.shape}")
    agree_up = np.zeros(w.shape, dtype=bool)
    agree_down = np.zeros(w.shape, dtype=bool)
    with np.errstate(invalid="ignore"):  # NaN compares False: it never agrees
        agree_up[1:] = np.abs(w[1:] - w[:-1]) <= tolerance
        agree_down[:-1] = np.abs(w[:-1] - w[1:]) <= tolerance
    return ~(agree_up & agree_down)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _validate(
    best_d,
    best_s,
    blank,
    border,
    s_minus,
    s_plus,
    second,
    r,
    threshold,
    uniqueness,
    vertical,
    tolerance,
    subpixel,
    edges,
    floor,
    high,
    rig,
    floor_margin,
    floor_slack,
    max_height,
    disparity,
    winner,
    confidence,
    reason,
):
    """The rules in :func:`match`'s order (border, confidence, uniqueness, vertical, floor, high),
    writing winner, confidence, disparity (NaN where invalid) and reason, all [H, W]. ``uniqueness``
    < 0 is off (s_minus, s_plus and second are then not read for any decision); ``rig`` = (fx, fy,
    cy, baseline, camera_height, cos tilt, sin tilt); ``edges``: the columns within r of the left and
    right edges have winners too (clipped windows, see :func:`_sad_rows`). Every condition is
    evaluated for every pixel and the first one that holds is selected, so the loops vectorise."""
    height, width = best_d.shape
    fx, fy, cy, baseline, camera_height, cos_tilt, sin_tilt = rig
    f_b = fx * baseline
    uniqueness_on = uniqueness >= 0.0
    factor = np.float32(1.0 + max(uniqueness, 0.0))
    x0 = 0 if edges else r
    n = width - 2 * x0
    ru = _U(x0)
    for y in range(height):  # the frame the reference window cannot reach (just it: no double writes)
        inner = r <= y < height - r
        for k in range(2 * x0 if inner else width):
            x = k if not inner or k < x0 else width - 2 * x0 + k
            winner[y, x] = np.nan
            confidence[y, x] = np.nan
            disparity[y, x] = np.nan
            reason[y, x] = REASON_BORDER
    for y in range(r, height - r):
        for i in range(n):
            xu = ru + _U(i)
            winner[y, xu] = best_d[y, xu]
            b = blank[y, xu]
            confidence[y, xu] = 1.0 - best_s[y, xu] / b if b > MIN_BLANK_SAD else 0.0
            disparity[y, xu] = winner[y, xu]  # the candidate: the winner, or (below) its parabola vertex
        if subpixel:  # a loop of its own: a branch inside the rules' loop would stop it vectorising
            for i in range(n):
                xu = ru + _U(i)
                sm, s0, sp = np.float64(s_minus[y, xu]), np.float64(best_s[y, xu]), np.float64(s_plus[y, xu])
                curvature = sm - 2.0 * s0 + sp
                ok = (curvature > 0.0) & (sm < np.inf) & (sp < np.inf)
                delta = (sm - sp) / (2.0 * curvature) if ok else 0.0
                disparity[y, xu] = winner[y, xu] + min(0.5, max(-0.5, delta))
    for y in range(r, height - r):
        # the ray's fall in robot z per metre along the optical axis: the same for the whole row
        drop = cos_tilt * (y - cy) / fy + sin_tilt
        for i in range(n):
            xu = ru + _U(i)
            w = np.float64(winner[y, xu])
            d = np.float64(disparity[y, xu])
            low = not (confidence[y, xu] >= threshold)
            ambiguous = uniqueness_on & (second[y, xu] <= best_s[y, xu] * factor)
            up, down = np.float64(winner[y - 1, xu]), np.float64(winner[y + 1, xu])
            jumps = not ((abs(w - up) <= tolerance) & (abs(w - down) <= tolerance))  # NaN never agrees
            # the point's height h = camera_height - (f b / d) drop, compared without dividing
            # (d > 0); at d <= 0 the point is at infinity: below the floor if the ray falls, above
            # everything if it rises, and at camera height if it is level
            d_far = d - floor_slack
            on_floor = (
                (camera_height - floor_margin) * d_far <= f_b * drop
                if d_far > 0.0
                else (drop > 0.0) | ((drop == 0.0) & (camera_height <= floor_margin))
            )
            too_high = (
                f_b * drop < (camera_height - max_height) * d
                if d > 0.0
                else (drop < 0.0) | ((drop == 0.0) & (camera_height > max_height))
            )
            why = REASON_HIGH if high & too_high else REASON_VALID
            why = REASON_FLOOR if floor & on_floor else why
            why = REASON_VERTICAL if vertical & jumps else why
            why = REASON_UNIQUENESS if ambiguous else why
            why = REASON_LOW_CONFIDENCE if low else why
            why = REASON_BORDER if border[y, xu] else why
            reason[y, xu] = why
            disparity[y, xu] = d if why == REASON_VALID else np.nan


def _run_sad(
    ref_p: np.ndarray,
    views_p: np.ndarray,
    shifts: Shifts,
    pads: tuple[int, int],
    width: int,
    r: int,
    want_costs: bool,
    edges: bool,
    out: tuple[np.ndarray, ...],
) -> None:
    """Run the kernel over the fixed row blocks (BLOCK_ROWS each), shared by up to SAD_THREADS threads.

    The kernel releases the GIL. Threads claim blocks one at a time from a shared counter, so a
    helper that starts late (a busy machine) costs at most one block of waiting, never a stall; and
    blocks are independent, so who runs which changes nothing in the result.
    """
    args = (BLOCK_ROWS, ref_p, views_p, *shifts, *pads, width, r, want_costs, edges, *out)
    n_blocks = -(-(ref_p.shape[0] - 2 * r) // BLOCK_ROWS)
    triples = ref_p.size * views_p.shape[0] * shifts[0].shape[1]
    threads = min(SAD_THREADS, n_blocks) if triples >= PARALLEL_MIN_WORK else 1
    if threads <= 1:
        _sad_blocks(0, 1, *args)
        return
    claim = itertools.count()  # next() on it is atomic under the GIL

    def work() -> None:
        while (block := next(claim)) < n_blocks:
            _sad_blocks(block, n_blocks, *args)  # just this block

    helpers = [_pool(threads - 1).submit(work) for _ in range(threads - 1)]
    work()
    for helper in helpers:
        helper.result()


def match(
    reference: np.ndarray,
    views: Sequence[View],
    config: StereoConfig = StereoConfig(),
    geometry: RigGeometry | None = None,
) -> StereoResult:
    """Stereo and validation (paper 3.2, 3.3) of ``reference`` uint8 or float [H, W] against ``views``.

    The floor and height rules need ``geometry``; without it they are off. Raises ValueError on images
    that are not 2-D, of different shapes or smaller than the window, on no views, and on a view
    offset of (0, 0) or not finite. Thread-safe: intermediate buffers are per-thread scratch kept
    between calls; the returned arrays are new.
    """
    reference = np.asarray(reference)
    _check_inputs(reference, views, config)
    n_disp, r = config.disparities, config.window // 2
    h, w = reference.shape
    t0 = time.perf_counter()
    shifts, pads = _shifts(views, n_disp)
    ref_p, views_p, pad_x, pad_y = _padded_log(reference, views, config.log_sigma, pads)
    t1 = time.perf_counter()
    # the kernel's outputs (scratch: it writes every pixel the rules read, border is reset here)
    best_d = _scratch("best_d", (h, w), np.int32)
    best_s = _scratch("best_s", (h, w), np.float32)
    blank = _scratch("blank", (h, w), np.float32)
    border = _scratch("border", (h, w), np.bool_)
    border.fill(False)
    want_costs = config.subpixel or config.uniqueness_ratio is not None
    if want_costs:
        s_minus, s_plus, second = (
            _scratch(name, (h, w), np.float32) for name in ("s_minus", "s_plus", "second")
        )
    else:  # not filled, and their rules are off: any array of the right shape will do
        s_minus = s_plus = second = best_s
    out = (best_d, best_s, s_minus, s_plus, second, blank, border)
    _run_sad(ref_p, views_p, shifts, (pad_x, pad_y), w, r, want_costs, config.edge_columns, out)
    t2 = time.perf_counter()

    disparity = np.empty((h, w), dtype=np.float32)
    winner = np.empty((h, w), dtype=np.float32)
    confidence = np.empty((h, w), dtype=np.float32)
    reason = np.empty((h, w), dtype=np.uint8)
    g = geometry
    if g is None:
        rig = (1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0)
    else:
        rig = (g.fx, g.fy, g.cy, g.baseline, g.camera_height, math.cos(g.tilt), math.sin(g.tilt))
    _validate(
        best_d,
        best_s,
        blank,
        border,
        s_minus,
        s_plus,
        second,
        r,
        float(config.confidence_threshold),
        -1.0 if config.uniqueness_ratio is None else float(config.uniqueness_ratio),
        config.vertical_consistency,
        float(config.vertical_tolerance),
        config.subpixel,
        config.edge_columns,
        g is not None and config.floor_rejection,
        g is not None and config.max_height is not None,
        rig,
        float(config.floor_margin),
        float(config.floor_slack),
        math.inf if config.max_height is None else float(config.max_height),
        disparity,
        winner,
        confidence,
        reason,
    )
    t3 = time.perf_counter()
    timings = {"log": (t1 - t0) * 1e3, "sad": (t2 - t1) * 1e3, "validate": (t3 - t2) * 1e3}
    return StereoResult(disparity, winner, confidence, reason, timings)


def _range_bearing(
    geometry: RigGeometry, xs: np.ndarray, ys: np.ndarray, disparity: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal range (m) from the robot's centre and bearing (rad, robot frame) of pixels (xs, ys)
    at ``disparity`` (px), float64 arrays of one shape. For d <= 0 the point is at infinity: range
    inf, bearing the ray's."""
    c, s = math.cos(geometry.tilt), math.sin(geometry.tilt)
    xn = (xs - geometry.cx) / geometry.fx
    yn = (ys - geometry.cy) / geometry.fy
    forward, left = c - s * yn, -xn  # the ray per metre along the optical axis, in robot axes
    near = disparity > 0
    z = geometry.fx * geometry.baseline / np.where(near, disparity, 1.0)
    px, py = geometry.camera_position
    x = np.where(near, px + z * forward, forward)
    y = np.where(near, py + z * left, left)
    return np.where(near, np.hypot(x, y), np.inf), np.arctan2(y, x)


@numba.njit(cache=True)
def _supported_max(disparity, min_support, tolerance, out_d, out_row):
    """Per column of disparity float32[H, W] (NaN invalid): the largest value that at least
    ``min_support`` valid pixels of the column (itself included) lie within ``tolerance`` px of, and
    its row (the topmost pixel holding it); NaN and -1 where there is none."""
    height, width = disparity.shape
    values = np.empty(height, dtype=np.float32)
    rows = np.empty(height, dtype=np.int64)
    for col in range(width):
        n = 0
        for row in range(height):
            if np.isfinite(disparity[row, col]):
                values[n], rows[n] = disparity[row, col], row
                n += 1
        order = np.argsort(-values[:n], kind="mergesort")  # largest first, topmost first on ties
        out_d[col], out_row[col] = np.nan, -1
        hi = 0  # values[order[hi:lo]] are the ones within tolerance of the candidate
        lo = 0
        for k in range(n):
            v = values[order[k]]
            while hi < n and values[order[hi]] > v + tolerance:
                hi += 1
            while lo < n and values[order[lo]] >= v - tolerance:
                lo += 1
            if lo - hi >= min_support:
                out_d[col], out_row[col] = v, rows[order[k]]
                break


def require_near_offset(near_offset: float) -> None:
    """ValueError unless ``near_offset`` (px, :func:`planar_map`) lies in (0, 0.5]."""
    if not 0 < near_offset <= 0.5:
        raise ValueError(f"near_offset must be in (0, 0.5] px, got {near_offset!r}")


def planar_map(
    result: StereoResult,
    geometry: RigGeometry,
    min_support: int = PLANAR_MIN_SUPPORT,
    surface_spread: float | None = NEAREST_SURFACE_SPREAD,
    near_offset: float = PLANAR_NEAR_OFFSET,
) -> PlanarMap:
    """The planar map (paper 3.3): per image column the nearest valid point, i.e. the largest valid
    disparity, with its bearing and horizontal range from the robot's centre and the range interval
    [range(d + 0.5), range(d - 0.5)] of the disparity. Columns without a valid pixel carry no
    information (NaN, row -1, valid False).

    Two refinements of ours, measured on six rendered ``lab`` frames (trinocular) by the share of
    columns whose interval brackets the true nearest obstacle within 4 m:

    * ``min_support`` (1 = the paper's rule): the chosen disparity must be held, within 0.5 px, by at
      least that many valid pixels of its column, so that one surviving mismatch cannot put a phantom
      obstacle in front of the robot (it also keeps every floor reading out).
    * ``surface_spread`` (px; None = the paper's rule): the reading is the median of the column's
      valid disparities within ``surface_spread`` below the chosen one, i.e. of the nearest surface's
      pixels, not their maximum: the largest of many noisy estimates of one surface is biased
      towards the robot.

    With integer disparities (``subpixel`` off) the share is 0.80 by the paper's rule and 0.86 with
    support 3; with sub-pixel disparities 0.89 by the paper's rule, 0.92 with support 3 and 0.95 with
    support 3 and the median within 0.5 px, the defaults. The robot's loop therefore runs stereo with
    ``subpixel`` on (see ``spinoza.agent.AgentConfig``).

    ``near_offset`` (px, in (0, 0.5]) puts the interval's near edge at ``range(d + near_offset)``;
    0.5, the default, is the paper's interval.
    """
    disparity = np.ascontiguousarray(result.disparity, dtype=np.float32)
    if disparity.ndim != 2:
        raise ValueError(f"the disparity must be 2-D, got shape {disparity.shape}")
    if min_support < 1:
        raise ValueError(f"min_support must be at least 1 pixel, got {min_support}")
    if surface_spread is not None and not surface_spread >= 0:
        raise ValueError(f"surface_spread must be >= 0 px or None, got {surface_spread}")
    require_near_offset(near_offset)
    width = disparity.shape[1]
    chosen = np.empty(width, dtype=np.float32)
    row = np.empty(width, dtype=np.int64)
    _supported_max(disparity, int(min_support), np.float32(PLANAR_SUPPORT_TOLERANCE), chosen, row)
    valid = row >= 0
    support = np.sum(np.abs(disparity - chosen) <= PLANAR_SUPPORT_TOLERANCE, axis=0)
    cols = np.arange(width)
    d = np.where(valid, chosen, 1.0).astype(np.float64)
    if surface_spread is not None:
        _surface_medians(disparity, d, float(surface_spread), valid)
    xs, ys = cols.astype(np.float64), row.astype(np.float64)
    evidence = _floor_evidence(result, geometry, FLOOR_TOLERANCE)  # shared by both floor readings
    farthest, _ = _floor_farthest(geometry, *evidence, FLOOR_SUPPORT)
    seen, seen_bearing, edge = _floor_run(result, geometry, *evidence, FLOOR_GAP, FLOOR_SUPPORT)
    rng, bearing = _range_bearing(geometry, xs, ys, d)
    near, _ = _range_bearing(geometry, xs, ys, d + near_offset)
    far, _ = _range_bearing(geometry, xs, ys, d - 0.5)
    return PlanarMap(
        disparity=np.where(valid, d, np.nan).astype(np.float32),
        row=row,
        bearing=np.where(valid, bearing, np.nan),
        range=np.where(valid, rng, np.nan),
        range_near=np.where(valid, near, np.nan),
        range_far=np.where(valid, far, np.nan),
        valid=valid,
        support_height=np.where(valid, support * rng / geometry.fy, 0.0),
        floor_range=floor_range(farthest, geometry, disparity.shape[0]),
        floor_seen=seen,
        floor_bearing=seen_bearing,
        floor_edge=edge,
    )


def _floor_evidence(
    result: StereoResult, geometry: RigGeometry, tolerance: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The floor's disparity per row (float64[H], px, NaN where a row does not look down), the
    floor-consistent pixels (bool[H, W]: rejected as floor, winner within ``tolerance`` px of the
    floor's disparity at their row) and their running count from the top row (int[H, W])."""
    d_floor = _floor_disparity(geometry, result.reason.shape[0])
    with np.errstate(invalid="ignore"):
        consistent = (result.reason == REASON_FLOOR) & (
            np.abs(result.winner - d_floor[:, None].astype(np.float32)) <= tolerance
        )
    return d_floor, consistent, np.cumsum(consistent, axis=0)


def floor_farthest(
    result: StereoResult,
    geometry: RigGeometry,
    tolerance: float = FLOOR_TOLERANCE,
    support: int = FLOOR_SUPPORT,
) -> tuple[np.ndarray, np.ndarray]:
    """Per column, how far it sees the floor: the horizontal range (m, float64[W]) and bearing (rad,
    robot frame, float64[W]) of the floor at the row of the ``support``-th topmost pixel that was
    rejected as floor with a winner within ``tolerance`` px of the floor's disparity at its row; 0 and
    NaN where the column has fewer. Rows whose rays do not fall to the floor never count."""
    return _floor_farthest(geometry, *_floor_evidence(result, geometry, tolerance), support)


def _floor_farthest(
    geometry: RigGeometry, d_floor: np.ndarray, consistent: np.ndarray, counts: np.ndarray, support: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`floor_farthest` on the :func:`_floor_evidence` of a result."""
    width = consistent.shape[1]
    found = np.flatnonzero(counts[-1] >= support)  # counts run from the top row: the farthest first
    seen, bearing = np.zeros(width, dtype=np.float64), np.full(width, np.nan)
    if found.size:
        rows = np.argmax(counts[:, found] >= support, axis=0)
        seen[found], bearing[found] = _range_bearing(
            geometry, found.astype(np.float64), rows.astype(np.float64), d_floor[rows]
        )
    return seen, bearing


def floor_run(
    result: StereoResult,
    geometry: RigGeometry,
    tolerance: float = FLOOR_TOLERANCE,
    gap: int = FLOOR_GAP,
    support: int = FLOOR_SUPPORT,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per column, the floor seen without a break from the bottom of the image up, and what ends it.

    Going up a column from its lowest row that looks down to the floor (:attr:`Reason.BORDER` rows,
    which the matcher could not judge, are passed over), the run takes every floor-consistent pixel
    (:func:`floor_farthest`'s rule) until more than ``gap`` rows in a row are not, a valid or
    :attr:`Reason.HIGH` pixel (something above the floor) is met, or the rows stop looking down.
    Unlike the farthest floor-consistent pixel, floor seen in a run is floor nothing stands on
    between it and the camera: the floor seen over a low obstacle is not part of it.

    Returns, all float64[W]:

    * ``seen`` (m): the range of the run's last pixel at its winner + 0.5 px, the near end of the
      integer winner's interval. An obstacle's foot stands on the floor, so the pixels just above it
      match the foot's disparity and pass as floor up to ``tolerance`` px beyond it (0.2 m at 2 m);
      the winner's near end never lies beyond the foot. 0 where the run has no pixel.
    * ``bearing`` (rad, robot frame): of that pixel; NaN where ``seen`` is 0.
    * ``edge`` (m): where the run ended by the gap rule and the column shows fewer than ``support``
      floor-consistent pixels above its end, the range of the last pixel at its winner - 0.5 px: the
      far end of that interval. Something there hides all the floor behind it, a surface the matcher
      could not see (a blank wall) standing at the run's end. NaN elsewhere (and ``inf`` when the
      winner is under 1 px).
    """
    return _floor_run(result, geometry, *_floor_evidence(result, geometry, tolerance), gap, support)


def _floor_run(
    result: StereoResult,
    geometry: RigGeometry,
    d_floor: np.ndarray,
    consistent: np.ndarray,
    counts: np.ndarray,
    gap: int,
    support: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`floor_run` on the :func:`_floor_evidence` of a result."""
    width = consistent.shape[1]
    last = np.full(width, -1, dtype=np.int64)  # the run's last (topmost) pixel
    gapped = np.zeros(width, dtype=bool)  # the run ended by the gap rule
    _floor_run_kernel(
        np.ascontiguousarray(result.reason), consistent, np.isfinite(d_floor), int(gap), last, gapped
    )
    found = np.flatnonzero(last >= 0)
    seen, bearing = np.zeros(width, dtype=np.float64), np.full(width, np.nan)
    edge = np.full(width, np.nan)
    if found.size:
        rows = last[found]
        xs, ys = found.astype(np.float64), rows.astype(np.float64)
        winner = result.winner[rows, found].astype(np.float64)
        near_end = np.maximum(winner + 0.5, d_floor[rows])
        seen[found], bearing[found] = _range_bearing(geometry, xs, ys, near_end)
        above = np.where(rows > 0, counts[np.maximum(rows - 1, 0), found], 0)
        hidden = gapped[found] & (above < support)
        edge[found[hidden]], _ = _range_bearing(geometry, xs[hidden], ys[hidden], winner[hidden] - 0.5)
    return seen, bearing, edge


@numba.njit(cache=True)
def _surface_medians(disparity, chosen, spread, valid):
    """In place, for every ``valid`` column of disparity float32[H, W] (NaN invalid): ``chosen[col]``
    (float64[W], px) becomes the median of the column's values within ``[chosen - spread, chosen]``
    (as ``np.nanmedian`` computes it in float32: the mean of the two middle values)."""
    height, width = disparity.shape
    values = np.empty(height, dtype=np.float32)
    for col in range(width):
        if not valid[col]:
            continue
        hi, lo = chosen[col] + 1e-6, chosen[col] - spread
        n = 0
        for row in range(height):
            v = disparity[row, col]
            if np.isfinite(v) and v <= hi and v >= lo:
                values[n] = v
                n += 1
        if n > 0:
            ordered = np.sort(values[:n])
            chosen[col] = (ordered[(n - 1) // 2] + ordered[n // 2]) / np.float32(2.0)


@numba.njit(cache=True)
def _floor_run_kernel(reason, consistent, looks_down, gap, last, gapped):
    """Per column of reason uint8[H, W] and consistent bool[H, W], from the lowest row up while
    ``looks_down[row]``: writes the run's last floor-consistent row into ``last`` (int64[W], -1 for
    none) and whether it ended by more than ``gap`` rows in a row without one into ``gapped``
    (bool[W]); a VALID or HIGH pixel ends it, BORDER rows are passed over (:func:`floor_run`)."""
    height, width = reason.shape
    for col in range(width):
        misses = 0
        for row in range(height - 1, -1, -1):
            if not looks_down[row]:
                break
            why = reason[row, col]
            if why in (REASON_VALID, REASON_HIGH):
                break
            if consistent[row, col]:
                last[col] = row
                misses = 0
            elif why != REASON_BORDER:
                misses += 1
                if misses > gap:
                    gapped[col] = last[col] >= 0
                    break


FLOOR_FOOT_ROWS = 6  # the lowest judged rows of each column that floor_foot counts


def floor_foot(
    result: StereoResult,
    geometry: RigGeometry,
    rows: int = FLOOR_FOOT_ROWS,
    tolerance: float = FLOOR_TOLERANCE,
) -> tuple[int, int]:
    """How much of the floor at the image's foot the matcher saw as floor: over every column's lowest
    ``rows`` rows that look down to the floor and were judged (not :attr:`Reason.BORDER` or
    :attr:`Reason.VERTICAL`), the floor-consistent pixels (rejected as floor, winner within
    ``tolerance`` px of the floor's disparity at their row) and all of them. A blank floor gives few
    (its winners are noise); a textured one, seen past what stands on it, many."""
    if rows < 1:
        raise ValueError(f"rows must be at least 1, got {rows}")
    d_floor, consistent, _ = _floor_evidence(result, geometry, tolerance)
    looks = np.flatnonzero(np.isfinite(d_floor))
    reason = result.reason[looks]
    judged = (reason != REASON_BORDER) & (reason != REASON_VERTICAL)
    from_bottom = np.cumsum(judged[::-1], axis=0)[::-1]  # judged rows at or below each row
    lowest = judged & (from_bottom <= rows)
    return int((lowest & consistent[looks]).sum()), int(lowest.sum())


def _floor_disparity(geometry: RigGeometry, height: int) -> np.ndarray:
    """float64[height]: the floor's disparity (px) at each image row, NaN where the row's rays do not
    fall to the floor (h = camera_height - (f b / d) drop = 0 gives d = f b drop / camera_height)."""
    ys = np.arange(height, dtype=np.float64)
    drop = math.cos(geometry.tilt) * (ys - geometry.cy) / geometry.fy + math.sin(geometry.tilt)
    return np.where(drop > 0, geometry.fx * geometry.baseline * drop / geometry.camera_height, np.nan)


def floor_range(seen: np.ndarray, geometry: RigGeometry, height: int) -> np.ndarray:
    """Per column (float64[W]), the range (m) up to which its view is free along the floor (see
    :class:`PlanarMap`): the larger of the range it sees the floor at (``seen``, from
    :func:`floor_farthest`) and the floor's range at the image's lowest row (``height - 1``): the floor
    nearer than that is out of the camera's view, so it is no evidence either way (a column whose
    lowest rows the matcher could not judge, as :attr:`Reason.BORDER`, still has them in view).
    ``inf`` when the lowest row does not look down to the floor."""
    width = seen.shape[0]
    d_lowest = _floor_disparity(geometry, height)[-1]
    if not np.isfinite(d_lowest):
        return np.full(width, np.inf)
    cols = np.arange(width, dtype=np.float64)
    entry, _ = _range_bearing(geometry, cols, np.full(width, height - 1.0), np.full(width, d_lowest))
    return np.maximum(entry, seen)


def blind_columns(planar: PlanarMap, min_run: int) -> np.ndarray:
    """bool[W]: the columns that see neither a surface nor the floor (no valid reading and no floor run
    from the image's lowest rows, :func:`floor_run`), in runs of at least ``min_run`` adjacent ones.

    The floor at the lowest row lies about 1 m out; a column whose lowest rows show neither it nor a
    surface stereo can range looks at something nearer than its disparity range reaches
    (f b / disparities, 0.39 m on the default rig) or a blank one within that metre. A person within
    0.4 m of the cameras fills most of the view this way; a stray unmatched column does not, hence
    the run."""
    if min_run < 1:
        raise ValueError(f"min_run must be at least 1 column, got {min_run}")
    blind = ~planar.valid & (planar.floor_seen == 0)
    out = np.zeros_like(blind)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], blind.astype(np.int8), [0]))))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start >= min_run:
            out[start:stop] = True
    return out


def column_bearings(geometry: RigGeometry, width: int, disparity: float) -> tuple[np.ndarray, np.ndarray]:
    """Range (m) and bearing (rad, robot frame) of each of ``width`` columns' point at the horizon row
    (``cy``) at ``disparity`` (px), float64[W] each."""
    xs = np.arange(width, dtype=np.float64)
    return _range_bearing(geometry, xs, np.full(width, geometry.cy), np.full(width, float(disparity)))
