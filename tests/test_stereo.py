"""Facts about the stereo stage (spinoza.perception.stereo): Tsukuba accuracy, synthetic depth, each rule, the
planar map, the fused kernel against a direct computation, and the input errors."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from spinoza.perception import stereo
from spinoza.perception.stereo import (
    PlanarMap,
    Reason,
    RigGeometry,
    StereoConfig,
    StereoResult,
    View,
    laplacian_of_gaussian,
    match,
    planar_map,
    vertical_inconsistent,
)

TSUKUBA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "tsukuba"
H, W = 60, 80
R = StereoConfig().window // 2


def texture(x: np.ndarray, y: np.ndarray, seed: int = 0, waves: int = 60) -> np.ndarray:
    """A band-limited random texture defined at any real (x, y) px: a sum of plane waves of 0.3..1.5
    rad/px in random directions (below Nyquist, where the LoG responds), grey mean 128, std ~30."""
    rng = np.random.default_rng(seed)
    freq = rng.uniform(0.3, 1.5, waves)
    angle = rng.uniform(0.0, 2.0 * math.pi, waves)
    phase = rng.uniform(0.0, 2.0 * math.pi, waves)
    value = np.zeros(np.broadcast(x, y).shape)
    for f, a, p in zip(freq, angle, phase, strict=True):
        value += np.sin(f * (x * math.cos(a) + y * math.sin(a)) + p)
    return 128.0 + 30.0 * value * math.sqrt(2.0 / waves)


def grid(height: int = H, width: int = W) -> tuple[np.ndarray, np.ndarray]:
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float64)
    return xs, ys


def interior(result: StereoResult) -> np.ndarray:
    """The pixels that the border rule keeps."""
    return result.reason != Reason.BORDER


def exact_fraction(result: StereoResult, truth: float | np.ndarray) -> float:
    """Of the non-border pixels, the fraction that are valid with exactly the true disparity."""
    keep = interior(result)
    hit = (result.reason == Reason.VALID) & (result.disparity == truth)
    return float(hit[keep].mean())


# --- Tsukuba (Middlebury 2001): the bars of the brief --------------------------------------------


def tsukuba(name: str) -> np.ndarray:
    path = TSUKUBA / f"scene1.row3.{name}.ppm"
    if not path.exists():
        pytest.skip(f"reference data {path} is absent (expected ../shared/data next to the repo)")
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert image is not None, path
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def tsukuba_scores(views: list[View]) -> tuple[float, float]:
    """(density over the ground-truth pixels, bad-pixel rate |d - d_true| > 1 among the valid ones)."""
    truth_path = TSUKUBA / "truedisp.row3.col3.pgm"
    if not truth_path.exists():
        pytest.skip(f"reference data {truth_path} is absent")
    raw = cv2.imread(str(truth_path), cv2.IMREAD_UNCHANGED)
    assert raw is not None, truth_path
    truth = raw.astype(np.float64) / 16.0
    result = match(tsukuba("col3"), views)
    known = truth > 0
    valid = known & np.isfinite(result.disparity)
    density = valid.sum() / known.sum()
    bad = float(np.mean(np.abs(result.disparity[valid] - truth[valid]) > 1.0))
    return float(density), bad


def test_tsukuba_binocular_meets_density_and_bad_pixel_bars() -> None:
    density, bad = tsukuba_scores([View(tsukuba("col4"), (-1.0, 0.0))])
    assert density >= 0.65
    assert bad <= 0.05


def test_tsukuba_trinocular_meets_density_and_bad_pixel_bars() -> None:
    density, bad = tsukuba_scores([View(tsukuba("col4"), (-1.0, 0.0)), View(tsukuba("col2"), (1.0, 0.0))])
    assert density >= 0.65
    assert bad <= 0.04


# --- synthetic images of known disparity -----------------------------------------------------------


@pytest.mark.parametrize("offset", [(1.0, 0.0), (0.0, 1.0)])
def test_fronto_parallel_plane_gives_its_integer_disparity(offset: tuple[float, float]) -> None:
    d = 6
    xs, ys = grid()
    ref = np.rint(texture(xs, ys)).astype(np.uint8)
    view = np.rint(texture(xs - offset[0] * d, ys - offset[1] * d)).astype(np.uint8)
    result = match(ref, [View(view, offset)])
    assert exact_fraction(result, d) >= 0.95


def test_slanted_plane_is_recovered_within_one_pixel() -> None:
    # disparity d(x) = 2 + 0.08 x across the columns: view(x + d(x)) = ref(x), so the view samples the
    # texture at (u - 2) / 1.08
    xs, ys = grid()
    truth = 2.0 + 0.08 * xs
    ref = texture(xs, ys)
    view = texture((xs - 2.0) / 1.08, ys)
    result = match(ref, [View(view, (1.0, 0.0))])
    keep = interior(result)
    valid = result.reason == Reason.VALID
    assert valid[keep].mean() >= 0.8
    assert np.mean(np.abs(result.disparity[valid] - truth[valid]) <= 1.0) >= 0.98


def test_fractional_offset_view_matches_through_interpolation() -> None:
    # offset (0.5, 0): disparity 7 is a 3.5 px shift, sampled between pixels
    d = 7
    xs, ys = grid()
    result = match(texture(xs, ys), [View(texture(xs - 3.5, ys), (0.5, 0.0))])
    assert exact_fraction(result, d) >= 0.9


def test_two_views_of_different_baselines_agree_on_one_disparity() -> None:
    # offsets (1, 0) and (0, 2): the same depth is 4 px in one view and 8 px (rows) in the other
    d = 4
    xs, ys = grid()
    views = [View(texture(xs - d, ys), (1.0, 0.0)), View(texture(xs, ys - 2 * d), (0.0, 2.0))]
    result = match(texture(xs, ys), views)
    assert exact_fraction(result, d) >= 0.95


# --- the fused kernel against a direct computation -------------------------------------------------


def direct_costs(
    ref: np.ndarray, views: list[View], config: StereoConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cost volume float64[N, H, W] by the definition (bilinear samples, SAD over the window of each
    view whose window stays inside its image, summed and scaled by V / their count), S_blank [H, W]
    and the border mask (a disparity with no view inside). With ``edge_columns`` the window is
    clipped to the image's columns (the zero border of filter2D sums just the clipped part)."""
    r, n = config.window // 2, config.disparities
    ref_log = laplacian_of_gaussian(ref, config.log_sigma).astype(np.float64)
    logs = [laplacian_of_gaussian(v.image, config.log_sigma).astype(np.float64) for v in views]
    h, w = ref.shape
    xs, ys = grid(h, w)
    ones = np.ones((2 * r + 1, 2 * r + 1))
    costs = np.full((n, h, w), np.inf)
    no_view = np.zeros((h, w), dtype=bool)
    # the reference window's first and last columns
    left = np.maximum(xs - r, 0) if config.edge_columns else xs - r
    right = np.minimum(xs + r, w - 1) if config.edge_columns else xs + r
    for d in range(n):
        total = np.zeros((h, w))
        count = np.zeros((h, w))
        for view, log in zip(views, logs, strict=True):
            px, py = xs + view.offset[0] * d, ys + view.offset[1] * d
            x0, y0 = np.floor(px + 1e-9), np.floor(py + 1e-9)
            fx, fy = np.clip(px - x0, 0, None), np.clip(py - y0, 0, None)
            fx[fx < 1e-6], fy[fy < 1e-6] = 0.0, 0.0
            x1, y1 = x0 + (fx > 0), y0 + (fy > 0)
            inside = (x0 - xs + left >= 0) & (x1 - xs + right <= w - 1) & (y0 - r >= 0) & (y1 + r <= h - 1)
            xi0, yi0 = np.clip(x0, 0, w - 1).astype(int), np.clip(y0, 0, h - 1).astype(int)
            xi1, yi1 = np.clip(x1, 0, w - 1).astype(int), np.clip(y1, 0, h - 1).astype(int)
            sample = (
                (1 - fx) * (1 - fy) * log[yi0, xi0]
                + fx * (1 - fy) * log[yi0, xi1]
                + (1 - fx) * fy * log[yi1, xi0]
                + fx * fy * log[yi1, xi1]
            )
            sad = cv2.filter2D(np.abs(ref_log - sample), -1, ones, borderType=cv2.BORDER_CONSTANT)
            total += np.where(inside, sad, 0.0)
            count += inside
        costs[d] = np.where(count > 0, total * len(views) / np.maximum(count, 1), np.inf)
        no_view |= count == 0
    blank = len(views) * cv2.filter2D(np.abs(ref_log), -1, ones, borderType=cv2.BORDER_CONSTANT)
    return costs, blank, no_view


@pytest.mark.parametrize(
    "offsets",
    [
        [(1.0, 0.0)],
        [(1.0, 0.0), (0.0, 1.0)],  # the trinocular rig's fused path
        [(1.0, 0.0), (-0.5, 0.0), (0.3, 0.7), (0.0, -1.0)],  # interpolated along x, along both, upwards
    ],
)
@pytest.mark.parametrize("edge_columns", [True, False])
def test_fused_kernel_equals_the_direct_cost_computation(
    offsets: list[tuple[float, float]], edge_columns: bool
) -> None:
    # small enough that views leave the image at large disparities (the partial-view segments)
    rng = np.random.default_rng(3)
    ref = rng.integers(0, 256, (36, 48)).astype(np.uint8)
    views = [View(rng.integers(0, 256, ref.shape).astype(np.uint8), offset) for offset in offsets]
    config = StereoConfig(disparities=12, edge_columns=edge_columns)
    result = match(ref, views, config)
    costs, blank, no_view = direct_costs(ref, views, config)
    h, w = ref.shape
    inside = np.zeros((h, w), dtype=bool)
    inside[R : h - R, 0 if edge_columns else R : w if edge_columns else w - R] = True
    best = costs.min(axis=0)
    expected_confidence = 1.0 - best / blank
    np.testing.assert_allclose(result.confidence[inside], expected_confidence[inside], atol=1e-4)
    # the winner where the minimum is clear of the runner-up (float sums may order near-ties either way)
    ordered = np.sort(costs[:, inside], axis=0)
    clear = np.zeros_like(inside)
    clear[inside] = ordered[1] - ordered[0] > 1e-3 * ordered[0]
    assert clear.mean() > 0.5
    np.testing.assert_array_equal(result.winner[clear], np.argmin(costs, axis=0)[clear])
    np.testing.assert_array_equal(result.reason == Reason.BORDER, ~inside | no_view)


@pytest.mark.parametrize(
    "offsets",
    [[(1.0, 0.0)], [(1.0, 0.0), (0.0, 1.0)], [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -2.0)]],
)
@pytest.mark.parametrize("edge_columns", [True, False])
def test_the_fast_5x5_paths_equal_the_general_cost_path_bit_for_bit(
    offsets: list[tuple[float, float]], edge_columns: bool
) -> None:
    # With sub-pixel on the kernel stores every cost and sums each window in a general loop (the
    # reference path); without it the 5x5 window has its own loops (all views unscaled, one view
    # scaled, no slices). Both sum in the same order, so winners and confidences must agree to the
    # bit, on random images (views leaving the image: the partial segments) and on a rendered frame.
    rng = np.random.default_rng(5)
    ref = rng.integers(0, 256, (36, 48)).astype(np.uint8)
    cases = [(ref, [View(rng.integers(0, 256, ref.shape).astype(np.uint8), o) for o in offsets], 12)]
    xs, ys = grid(120, 128)
    shifted = [View(texture(xs - 6 * ox, ys - 6 * oy, seed=1), (ox, oy)) for ox, oy in offsets]
    cases.append((texture(xs, ys, seed=1), shifted, 20))
    for image, views, disparities in cases:
        config = StereoConfig(disparities=disparities, edge_columns=edge_columns)
        fast = match(image, views, config)
        general = match(image, views, dataclasses.replace(config, subpixel=True))
        assert np.isfinite(fast.winner).mean() > 0.5
        for name in ("winner", "confidence", "reason"):  # no geometry: subpixel changes no rule
            np.testing.assert_array_equal(getattr(fast, name), getattr(general, name))


def test_edge_columns_change_nothing_but_the_edge_columns() -> None:
    rng = np.random.default_rng(4)
    ref = rng.integers(0, 256, (40, 52)).astype(np.uint8)
    views = [View(rng.integers(0, 256, ref.shape).astype(np.uint8), o) for o in ((1.0, 0.0), (0.0, 1.0))]
    for config in (StereoConfig(), StereoConfig(subpixel=True, uniqueness_ratio=0.1)):
        on = match(ref, views, dataclasses.replace(config, edge_columns=True))
        off = match(ref, views, dataclasses.replace(config, edge_columns=False))
        for name in ("disparity", "winner", "confidence", "reason"):
            np.testing.assert_array_equal(getattr(on, name)[:, R:-R], getattr(off, name)[:, R:-R])
        assert np.all(off.reason[:, :R] == Reason.BORDER) and np.all(off.reason[:, -R:] == Reason.BORDER)
        assert np.isfinite(on.winner[R:-R, :R]).all()


def test_result_does_not_depend_on_the_thread_split(monkeypatch: pytest.MonkeyPatch) -> None:
    xs, ys = grid(120, 128)
    ref = texture(xs, ys)
    views = [View(texture(xs - 5, ys), (1.0, 0.0)), View(texture(xs, ys - 5), (0.0, 1.0))]
    config = StereoConfig(uniqueness_ratio=0.1, subpixel=True)
    monkeypatch.setattr(stereo, "SAD_THREADS", 1)
    serial = match(ref, views, config)
    monkeypatch.setattr(stereo, "SAD_THREADS", 2)
    monkeypatch.setattr(stereo, "PARALLEL_MIN_WORK", 0)
    threaded = match(ref, views, config)
    again = match(ref, views, config)
    for name in ("disparity", "winner", "confidence", "reason"):
        np.testing.assert_array_equal(getattr(serial, name), getattr(threaded, name))
        np.testing.assert_array_equal(getattr(threaded, name), getattr(again, name))


# --- each validation rule alone ---------------------------------------------------------------------


def test_textureless_region_is_low_confidence() -> None:
    xs, ys = grid()
    ref, view = texture(xs, ys), texture(xs - 4, ys)
    ref[15:45, 25:60] = 128.0  # blank in both images (the view's patch is the same surface, shifted)
    view[15:45, 29:64] = 128.0
    result = match(ref, [View(view, (1.0, 0.0))])
    core = (slice(23, 37), slice(33, 52))  # farther than the LoG and window radii from the patch edge
    assert np.all(result.reason[core] == Reason.LOW_CONFIDENCE)
    assert np.all(result.confidence[core] == 0.0)
    textured = (slice(5, 55), slice(3, 20))
    assert np.mean(result.reason[textured] == Reason.VALID) >= 0.9


def test_vertical_rule_rejects_a_single_pixel_outlier_and_its_vertical_neighbours() -> None:
    winner = np.full((9, 9), 5.0, dtype=np.float32)
    winner[4, 4] = 9.0
    bad = vertical_inconsistent(winner)
    assert bad[4, 4] and bad[3, 4] and bad[5, 4]
    assert not bad[4, 3] and not bad[4, 5] and not bad[2, 4] and not bad[6, 4]
    assert bad[0].all() and bad[-1].all()  # the first and last rows have no neighbour to agree with
    assert not vertical_inconsistent(winner, tolerance=4)[1:-1].any()
    winner[2, 2] = np.nan  # no winner: never agrees
    assert vertical_inconsistent(winner)[1, 2] and vertical_inconsistent(winner)[3, 2]


def test_match_applies_the_vertical_rule_to_its_winners() -> None:
    rng = np.random.default_rng(5)
    ref = rng.integers(0, 256, (50, 70)).astype(np.uint8)
    view = np.roll(ref, 3, axis=1)
    view[20:30] = rng.integers(0, 256, (10, 70))  # a band that matches nothing: noisy winners
    result = match(ref, [View(view, (1.0, 0.0))], StereoConfig(confidence_threshold=-np.inf))
    rule = vertical_inconsistent(result.winner)
    earlier = result.reason == Reason.BORDER
    np.testing.assert_array_equal(result.reason == Reason.VERTICAL, rule & ~earlier)
    assert (result.reason == Reason.VERTICAL).sum() > 50
    off = match(
        ref, [View(view, (1.0, 0.0))], StereoConfig(confidence_threshold=-np.inf, vertical_consistency=False)
    )
    assert not np.any(off.reason == Reason.VERTICAL)


LEVEL = RigGeometry(fx=60.0, fy=60.0, cx=39.5, cy=29.5, baseline=0.1, camera_height=0.8)
LOW_HORIZON = RigGeometry(fx=60.0, fy=60.0, cx=39.5, cy=10.0, baseline=0.1, camera_height=0.8)


def floor_scene() -> tuple[np.ndarray, np.ndarray, int]:
    """A wall at disparity 3 (Z = 2 m) down to the row where the floor in front of it begins; below,
    the floor plane of a level camera with the horizon at row 10: d = fx b (y - cy) / (fy h), 3 .. 6 px."""
    g = LOW_HORIZON
    xs, ys = grid()
    floor_d = g.fx * g.baseline * (ys - g.cy) / (g.fy * g.camera_height)
    shift = np.where(floor_d > 3.0, floor_d, 3.0)
    first_floor_row = int(np.argmax(floor_d[:, 0] > 3.0))
    return texture(xs, ys), texture(xs - shift, ys), first_floor_row


def test_floor_points_are_rejected_with_floor_rejection_and_kept_without() -> None:
    ref, view, first = floor_scene()
    floor_rows = slice(first + 3, H - R)
    views = [View(view, (1.0, 0.0))]
    on = match(ref, views, StereoConfig(max_height=None), LOW_HORIZON)
    off = match(ref, views, StereoConfig(max_height=None, floor_rejection=False), LOW_HORIZON)
    keep = interior(on)[floor_rows]
    # the rest of the floor is VERTICAL: rows where the rounded floor disparity steps
    assert np.mean(on.reason[floor_rows][keep] == Reason.FLOOR) >= 0.6
    assert not np.any(on.reason[floor_rows] == Reason.VALID)
    assert np.all(off.reason[floor_rows][on.reason[floor_rows] == Reason.FLOOR] == Reason.VALID)
    wall_rows = slice(R + 1, 20)  # 0.4 m and more above the floor, even at the far end d - 0.5
    assert np.mean(on.reason[wall_rows][interior(on)[wall_rows]] == Reason.VALID) >= 0.9


def test_points_above_max_height_are_high() -> None:
    # a wall at disparity 2 (Z = 3 m): row y is at 0.8 + (29.5 - y) * 3 / 60 m, above 1.8 m for y < 9.5
    # (row R itself is VERTICAL: the row above it has no winner to agree with)
    xs, ys = grid()
    ref, view = texture(xs, ys), texture(xs - 2, ys)
    on = match(ref, [View(view, (1.0, 0.0))], StereoConfig(floor_rejection=False), LEVEL)
    off = match(ref, [View(view, (1.0, 0.0))], StereoConfig(floor_rejection=False, max_height=None), LEVEL)
    high_rows, low_rows = slice(R + 1, 9), slice(11, 40)
    assert np.mean(on.reason[high_rows][interior(on)[high_rows]] == Reason.HIGH) >= 0.9
    assert not np.any(on.reason[low_rows] == Reason.HIGH)
    assert not np.any(off.reason == Reason.HIGH)
    assert np.mean(off.reason[high_rows][interior(off)[high_rows]] == Reason.VALID) >= 0.9


def test_no_geometry_means_no_floor_or_high_rule() -> None:
    ref, view, _ = floor_scene()
    result = match(ref, [View(view, (1.0, 0.0))])
    assert not np.any((result.reason == Reason.FLOOR) | (result.reason == Reason.HIGH))


@pytest.mark.parametrize("edge_columns", [True, False])
def test_border_is_the_frame_and_the_disparities_no_view_can_see(edge_columns: bool) -> None:
    config = StereoConfig(edge_columns=edge_columns)
    n = config.disparities
    xs, ys = grid()
    ref = texture(xs, ys)
    ys_i, xs_i = np.mgrid[0:H, 0:W]
    # the rows the window cannot reach, and without edge_columns the columns too
    frame = (ys_i < R) | (ys_i > H - 1 - R)
    edges = (xs_i < R) | (xs_i > W - 1 - R)
    if not edge_columns:
        frame |= edges
    right = xs_i > W - 1 - R - (n - 1)  # the left view's window leaves the image at d = n - 1
    bottom = ys_i > H - 1 - R - (n - 1)  # so does the top view's
    binocular = match(ref, [View(texture(xs - 3, ys), (1.0, 0.0))], config)
    np.testing.assert_array_equal(binocular.reason == Reason.BORDER, frame | right)
    # trinocular: the top view keeps the right strip usable, except where it leaves the image too
    trinocular = match(
        ref, [View(texture(xs - 3, ys), (1.0, 0.0)), View(texture(xs, ys - 3), (0.0, 1.0))], config
    )
    np.testing.assert_array_equal(trinocular.reason == Reason.BORDER, frame | (right & bottom))
    strip = right & ~bottom & ~frame
    assert np.mean(trinocular.disparity[strip] == 3) >= 0.9
    assert np.all(np.isnan(binocular.winner[frame]))
    if edge_columns:  # the clipped windows find the disparity in the edge columns too
        assert np.mean(trinocular.disparity[edges & ~frame & ~bottom] == 3) >= 0.9
        # the left pair alone: the reference's LoG there holds its reflected border, the view's does
        # not, so fewer pass the confidence test; those that do are right
        left_edge = binocular.disparity[edges & ~frame & ~right]
        assert np.mean(left_edge == 3) >= 0.7
        assert np.all(left_edge[np.isfinite(left_edge)] == 3)


def test_uniqueness_rejects_a_repeating_pattern_when_enabled() -> None:
    # a random 6-px-wide strip tiled along x, with a little noise of its own in each image:
    # disparities 4, 10 and 16 match about equally well
    rng = np.random.default_rng(2)
    pattern = np.tile(rng.integers(0, 256, (H, 6)), (1, W // 6 + 1))[:, :W].astype(np.float64)
    ref = pattern + rng.normal(0.0, 1.0, pattern.shape)
    views = [View(np.roll(pattern, 4, axis=1) + rng.normal(0.0, 1.0, pattern.shape), (1.0, 0.0))]
    on = match(ref, views, StereoConfig(uniqueness_ratio=0.5))
    off = match(ref, views)
    assert np.mean(on.reason[interior(on)] == Reason.UNIQUENESS) >= 0.8
    assert not np.any(off.reason == Reason.UNIQUENESS)
    # a random texture has one clear minimum: the test leaves it alone
    xs, ys = grid()
    plain = match(
        texture(xs, ys), [View(texture(xs - 4, ys), (1.0, 0.0))], StereoConfig(uniqueness_ratio=0.5)
    )
    assert np.mean(plain.reason[interior(plain)] == Reason.UNIQUENESS) <= 0.05


def test_subpixel_finds_a_half_pixel_disparity_when_enabled() -> None:
    # true disparity 4.5: the costs at 4 and 5 tie, so the vertical rule (which compares integer
    # winners) is off here
    xs, ys = grid()
    ref, view = texture(xs, ys), texture(xs - 4.5, ys)
    views = [View(view, (1.0, 0.0))]
    fine = match(ref, views, StereoConfig(subpixel=True, vertical_consistency=False))
    coarse = match(ref, views, StereoConfig(vertical_consistency=False))
    valid = fine.reason == Reason.VALID
    assert valid[interior(fine)].mean() >= 0.75  # half a pixel off, the best SAD halves the confidence
    assert abs(float(np.median(fine.disparity[valid])) - 4.5) <= 0.05
    assert np.mean(np.abs(fine.disparity[valid] - 4.5) <= 0.25) >= 0.95
    coarse_valid = coarse.disparity[np.isfinite(coarse.disparity)]
    assert np.mean((coarse_valid == 4.0) | (coarse_valid == 5.0)) >= 0.95  # without: whole pixels
    np.testing.assert_array_equal(fine.winner, coarse.winner)


# --- the planar map ------------------------------------------------------------------------------


def robot_point(geometry: RigGeometry, x: float, y: float, d: float) -> np.ndarray:
    """The robot-frame point (m) of pixel (x, y) at disparity d, by explicit rotations (render.py's
    frames: level camera axes in robot axes, then the tilt about the camera's x axis)."""
    z = geometry.fx * geometry.baseline / d
    camera = np.array([(x - geometry.cx) / geometry.fx * z, (y - geometry.cy) / geometry.fy * z, z])
    level = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    c, s = math.cos(geometry.tilt), math.sin(geometry.tilt)
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])
    origin = np.array([*geometry.camera_position, geometry.camera_height])
    return origin + level @ tilt @ camera


@pytest.mark.parametrize("tilt", [0.0, 0.25])
def test_planar_map_gives_bearing_range_and_interval_of_the_nearest_point(tilt: float) -> None:
    geometry = RigGeometry(
        fx=50.0,
        fy=52.0,
        cx=2.0,
        cy=4.5,
        baseline=0.1,
        camera_height=0.8,
        tilt=tilt,
        camera_position=(0.12, -0.03),
    )
    disparity = np.full((10, 5), np.nan, dtype=np.float32)
    disparity[3, 0], disparity[6, 0] = 4.0, 2.0  # column 0: the nearest (largest) is 4 at row 3
    disparity[[2, 5], 2] = 7.5  # a tie: the topmost row
    disparity[8, 3] = 0.4  # d - 0.5 <= 0: the far end is at infinity
    disparity[1, 4] = 12.0
    result = StereoResult(disparity, disparity.copy(), np.ones_like(disparity), np.zeros((10, 5), np.uint8))
    pm = planar_map(result, geometry, min_support=1, surface_spread=None)
    assert isinstance(pm, PlanarMap)
    np.testing.assert_array_equal(pm.valid, [True, False, True, True, True])
    np.testing.assert_array_equal(pm.row, [3, -1, 2, 8, 1])
    np.testing.assert_allclose(pm.disparity[pm.valid], [4.0, 7.5, 0.4, 12.0], rtol=1e-6)
    for name in ("disparity", "bearing", "range", "range_near", "range_far"):
        assert np.isnan(getattr(pm, name)[1])
    for col in (0, 2, 3, 4):
        row, d = int(pm.row[col]), float(pm.disparity[col])
        point = robot_point(geometry, col, row, d)
        assert pm.bearing[col] == pytest.approx(math.atan2(point[1], point[0]), abs=1e-9)
        assert pm.range[col] == pytest.approx(math.hypot(point[0], point[1]), rel=1e-9)
        near = robot_point(geometry, col, row, d + 0.5)
        assert pm.range_near[col] == pytest.approx(math.hypot(near[0], near[1]), rel=1e-9)
        assert pm.range_near[col] < pm.range[col] < pm.range_far[col]
    assert pm.range_far[3] == math.inf
    far = robot_point(geometry, 0, 3, 3.5)
    assert pm.range_far[0] == pytest.approx(math.hypot(far[0], far[1]), rel=1e-9)
    assert pm.bearing[0] > 0 > pm.bearing[4]  # column 0 is left of the optical axis: counter-clockwise
    # a near edge 0.25 px off: only range_near moves, to the point at d + 0.25
    narrow = planar_map(result, geometry, min_support=1, surface_spread=None, near_offset=0.25)
    for name in ("disparity", "bearing", "range", "range_far"):
        np.testing.assert_array_equal(getattr(narrow, name), getattr(pm, name))
    near = robot_point(geometry, 0, 3, 4.25)
    assert narrow.range_near[0] == pytest.approx(math.hypot(near[0], near[1]), rel=1e-9)
    assert pm.range_near[0] < narrow.range_near[0] < pm.range[0]
    for bad in (0.0, 0.6):
        with pytest.raises(ValueError, match="near_offset"):
            planar_map(result, geometry, near_offset=bad)


def test_planar_map_support_ignores_a_lone_near_disparity() -> None:
    disparity = np.full((12, 3), np.nan, dtype=np.float32)
    disparity[1, 0] = 15.0  # one stray pixel, nearer than the rest
    disparity[4:9, 0] = [4.0, 4.0, 4.3, 3.8, 4.0]  # an obstacle five pixels tall
    disparity[[2, 3], 1] = 9.0  # only two pixels
    result = StereoResult(disparity, disparity.copy(), np.ones_like(disparity), np.zeros((12, 3), np.uint8))
    paper = planar_map(result, LEVEL, min_support=1, surface_spread=None)
    np.testing.assert_array_equal(paper.disparity[:2], [15.0, 9.0])
    supported = planar_map(result, LEVEL, min_support=3, surface_spread=None)
    np.testing.assert_allclose(supported.disparity[0], 4.3, rtol=1e-6)  # 4.3 has all five within 0.5
    assert supported.row[0] == 6
    np.testing.assert_array_equal(supported.valid, [True, False, False])
    with pytest.raises(ValueError, match="min_support"):
        planar_map(result, LEVEL, min_support=0)


def test_planar_map_of_a_matched_wall_gives_its_distance() -> None:
    # a fronto-parallel wall at disparity 5 seen by a level camera at the robot's centre: Z = fx b / 5
    xs, ys = grid()
    result = match(texture(xs, ys), [View(texture(xs - 5, ys), (1.0, 0.0))])
    pm = planar_map(result, LEVEL)
    z = LEVEL.fx * LEVEL.baseline / 5.0
    cols = np.flatnonzero(pm.valid)
    assert len(cols) >= 0.6 * W
    expected = z * np.hypot(1.0, (cols - LEVEL.cx) / LEVEL.fx)
    np.testing.assert_allclose(pm.range[cols], expected, rtol=1e-9)


def test_floor_range_is_the_third_farthest_floor_consistent_pixel_or_the_lowest_row() -> None:
    # a level camera 0.1 m up, horizon at row 1.5: the floor's disparity at row y is
    # fx b (y - cy) / (fy h) = y - 1.5 px; row 9 is the image's lowest
    geometry = RigGeometry(fx=50.0, fy=50.0, cx=1.0, cy=1.5, baseline=0.1, camera_height=0.1)
    rows = np.arange(10, dtype=np.float32)[:, None]
    winner = np.repeat(rows - 1.5, 4, axis=1)
    reason = np.full((10, 4), Reason.FLOOR, dtype=np.uint8)
    reason[:4] = Reason.LOW_CONFIDENCE  # above row 4: nothing seen (rows 0, 1 look up at the sky)
    reason[0, :] = Reason.FLOOR  # above the horizon: never floor evidence, whatever the winner
    winner[:, 1] += 1.0  # column 1: matches 1 px nearer than the floor (an obstacle's foot): none count
    winner[4, 1] = 2.5  # ... but one, and one stray pixel is not enough
    reason[6:, 2] = Reason.LOW_CONFIDENCE  # column 2: only two floor pixels (rows 4, 5)
    reason[:, 3] = Reason.BORDER  # column 3: nothing judged
    result = StereoResult(np.full((10, 4), np.nan, np.float32), winner, np.ones((10, 4), np.float32), reason)
    seen, bearing = stereo.floor_farthest(result, geometry)
    floor = stereo.floor_range(seen, geometry, 10)

    def on_floor(col: int, row: int) -> tuple[float, float]:
        point = robot_point(geometry, col, row, row - 1.5)
        assert point[2] == pytest.approx(0.0, abs=1e-12)
        return math.hypot(point[0], point[1]), math.atan2(point[1], point[0])

    # column 0: rows 4, 5, 6 are its three farthest floor pixels: the floor at row 6 (d = 4.5)
    rng, ray = on_floor(0, 6)
    assert seen[0] == pytest.approx(rng, rel=1e-12) and bearing[0] == pytest.approx(ray, abs=1e-12)
    assert seen[1:].tolist() == [0.0] * 3 and np.isnan(bearing[1:]).all()
    # the floor range: the others have no three: the floor at the lowest row, 9 (d = 7.5), since
    # the floor nearer than that is out of view
    for col, row in ((0, 6), (1, 9), (2, 9), (3, 9)):
        assert floor[col] == pytest.approx(on_floor(col, row)[0], rel=1e-12)
    pm = planar_map(result, geometry)
    np.testing.assert_array_equal(pm.floor_range, floor)
    # a camera whose lowest row looks level or up sees no floor: nothing bounds its rays
    up = dataclasses.replace(geometry, cy=12.0)
    assert stereo.floor_range(stereo.floor_farthest(result, up)[0], up, 10).tolist() == [math.inf] * 4


def test_the_floor_run_goes_up_from_the_lowest_row_and_says_what_ends_it() -> None:
    # a level camera 0.1 m up, horizon at row 1.5: the floor's disparity at row y is y - 1.5 px;
    # rows 2..11 look down, row 11 is the lowest. Gap 2: three rows in a row without floor end a run.
    geometry = RigGeometry(fx=50.0, fy=50.0, cx=1.0, cy=1.5, baseline=0.1, camera_height=0.1)
    rows = np.arange(12, dtype=np.float32)[:, None]
    winner = np.repeat(rows - 1.5, 6, axis=1)
    reason = np.full((12, 6), Reason.FLOOR, dtype=np.uint8)
    reason[:2] = Reason.LOW_CONFIDENCE  # rows 0, 1 look up
    # column 0: floor from the lowest row to the horizon
    reason[5:8, 1] = Reason.VALID  # column 1: a low obstacle (rows 5..7), the floor seen over it (2..4)
    reason[5:8, 2] = Reason.LOW_CONFIDENCE  # column 2: the same, its pixels unjudged: 3 floor pixels above
    reason[2:8, 3] = Reason.LOW_CONFIDENCE  # column 3: a blank wall from row 7 up, hiding all floor beyond
    winner[8, 3] = 6.875  # ... whose foot, 0.375 px nearer than the floor at row 8, still passes as floor
    reason[10:, 4] = Reason.BORDER  # column 4: lowest rows unjudged (passed over), a gap of two bridged
    reason[5:7, 4] = Reason.LOW_CONFIDENCE
    reason[9:, 5] = Reason.LOW_CONFIDENCE  # column 5: its lowest three rows show no floor: no run
    result = StereoResult(np.full((12, 6), np.nan, np.float32), winner, np.ones((12, 6), np.float32), reason)
    seen, bearing, edge = stereo.floor_run(result, geometry, gap=2)

    def at(col: int, row: int, d: float) -> tuple[float, float]:
        point = robot_point(geometry, col, row, d)
        return math.hypot(point[0], point[1]), math.atan2(point[1], point[0])

    # the run's last pixel at its winner + 0.5 px (never beyond the floor at its row)
    expected = {0: (2, 1.0), 1: (8, 7.0), 2: (8, 7.0), 3: (8, 7.375), 4: (2, 1.0)}
    for col, (row, d) in expected.items():
        rng, ray = at(col, row, d)
        assert seen[col] == pytest.approx(rng, rel=1e-12), col
        assert bearing[col] == pytest.approx(ray, abs=1e-12), col
    assert seen[5] == 0.0 and np.isnan(bearing[5])
    # only column 3 ends at something that hides the floor: its interval's far end, winner - 0.5 px
    assert edge[3] == pytest.approx(at(3, 8, 6.375)[0], rel=1e-12)
    assert np.isnan(edge[[0, 1, 2, 4, 5]]).all()
    # the farthest floor pixel sees over the low obstacle; the run does not
    farthest, _ = stereo.floor_farthest(result, geometry)
    assert farthest[1] == pytest.approx(at(1, 4, 2.5)[0], rel=1e-12) and farthest[1] > 2 * seen[1]
    pm = planar_map(result, geometry)  # with the default gap (FLOOR_GAP)
    run = stereo.floor_run(result, geometry)
    for got, want in zip((pm.floor_seen, pm.floor_bearing, pm.floor_edge), run, strict=True):
        np.testing.assert_array_equal(got, want)


# --- LoG and bad input ----------------------------------------------------------------------------


def test_log_equals_opencv_gaussian_blur_then_laplacian() -> None:
    rng = np.random.default_rng(4)
    image = rng.integers(0, 256, (50, 70)).astype(np.uint8)
    sigma = StereoConfig().log_sigma
    side = 2 * math.ceil(stereo.LOG_TRUNCATE * sigma) + 1
    blurred = cv2.GaussianBlur(image.astype(np.float32), (side, side), sigma)
    expected = cv2.Laplacian(blurred, cv2.CV_32F, ksize=1)
    np.testing.assert_allclose(laplacian_of_gaussian(image, sigma), expected, atol=1e-3)
    np.testing.assert_allclose(laplacian_of_gaussian(image.astype(np.float64), sigma), expected, atol=1e-3)


def test_log_is_zero_on_flat_and_linear_images() -> None:
    xs, ys = grid()
    assert np.all(laplacian_of_gaussian(np.full((H, W), 77, dtype=np.uint8), 1.0) == 0.0)
    ramp = laplacian_of_gaussian(2.0 * xs + 0.5 * ys, 1.0)
    assert np.abs(ramp[6:-6, 6:-6]).max() < 1e-3
    spot = np.zeros((21, 21))
    spot[10, 10] = 100.0
    assert laplacian_of_gaussian(spot, 1.0)[10, 10] < 0  # the LoG of a bright dot is a dip


def test_images_of_different_sizes_are_refused_with_both_shapes() -> None:
    with pytest.raises(ValueError, match=r"\(60, 81\).*\(60, 80\)"):
        match(np.zeros((60, 80)), [View(np.zeros((60, 81)), (1.0, 0.0))])


def test_images_that_are_not_2d_are_refused() -> None:
    with pytest.raises(ValueError, match="2-D"):
        match(np.zeros((60, 80, 3)), [View(np.zeros((60, 80, 3)), (1.0, 0.0))])
    with pytest.raises(ValueError, match=r"view 0.*2-D"):
        match(np.zeros((60, 80)), [View(np.zeros((60, 80, 3)), (1.0, 0.0))])


def test_no_views_is_refused() -> None:
    with pytest.raises(ValueError, match="at least one view"):
        match(np.zeros((60, 80)), [])


@pytest.mark.parametrize("disparities", [1, 0, -3])
def test_fewer_than_two_disparities_are_refused(disparities: int) -> None:
    with pytest.raises(ValueError, match="disparities must be at least 2"):
        StereoConfig(disparities=disparities)


@pytest.mark.parametrize("window", [4, 1, 2, 0])
def test_even_or_small_windows_are_refused(window: int) -> None:
    with pytest.raises(ValueError, match="window must be odd and at least 3"):
        StereoConfig(window=window)


def test_a_view_offset_of_zero_is_refused() -> None:
    with pytest.raises(ValueError, match="offset"):
        match(np.zeros((60, 80)), [View(np.zeros((60, 80)), (0.0, 0.0))])


def test_planar_map_reads_the_median_of_the_nearest_surface() -> None:
    disparity = np.full((12, 2), np.nan, dtype=np.float32)
    disparity[2:9, 0] = [6.3, 6.1, 6.2, 6.0, 6.4, 3.0, 3.1]  # a surface at ~6.2 px in front of a wall
    disparity[3:6, 1] = [5.0, 5.6, 5.2]  # 5.6 is the largest; 5.2 lies within 0.5 px, 5.0 does not
    result = StereoResult(disparity, disparity.copy(), np.ones_like(disparity), np.zeros((12, 2), np.uint8))
    pm = planar_map(result, LEVEL, min_support=1, surface_spread=0.5)
    np.testing.assert_allclose(pm.disparity, [6.2, 5.4], rtol=1e-6)
    paper = planar_map(result, LEVEL, min_support=1, surface_spread=None)
    np.testing.assert_allclose(paper.disparity, [6.4, 5.6], rtol=1e-6)


def test_floor_foot_counts_the_floor_consistent_pixels_of_the_lowest_judged_rows() -> None:
    geometry = RigGeometry(fx=50.0, fy=52.0, cx=1.0, cy=4.5, baseline=0.1, camera_height=0.8)
    reason = np.full((10, 3), Reason.LOW_CONFIDENCE, dtype=np.uint8)  # rows 5..9 look down
    rows = np.arange(10, dtype=np.float32)
    # the floor's disparity at each row: fx b drop / camera_height (0.06 px at row 5, 0.54 at row 9)
    winner = np.repeat((50.0 * 0.1 * (rows - 4.5) / 52.0 / 0.8)[:, None], 3, axis=1).astype(np.float32)
    reason[5:9, 0] = Reason.FLOOR
    winner[8, 0] += 2.0  # rejected as floor, but its winner is 2 px off the floor's: not consistent
    reason[9, 0] = Reason.BORDER  # not judged: col 0's lowest two judged rows are 7 and 8
    reason[[6, 9], 1] = Reason.FLOOR
    reason[8, 1] = Reason.VERTICAL  # not judged: col 1's are 7 (low confidence) and 9 (floor)
    reason[3, 2] = Reason.FLOOR  # above the horizon: never counted
    nan = np.full((10, 3), np.nan, dtype=np.float32)
    result = StereoResult(nan, winner, np.zeros((10, 3), np.float32), reason)
    assert stereo.floor_foot(result, geometry, rows=2) == (2, 6)
    assert stereo.floor_foot(result, geometry, rows=4) == (5, 12)  # col 0: 3 of 4, col 1: 2 of 4
    with pytest.raises(ValueError, match="rows"):
        stereo.floor_foot(result, geometry, rows=0)
