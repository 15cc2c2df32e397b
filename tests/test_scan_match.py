"""The scan matcher (spinoza.mapping.scan_match, issue 13): readings' samples, the likelihood field
and the correlative search, on synthetic rooms whose answers are known (conftest's rooms)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import FB, exact_readings, room_ranges, wall_points

from spinoza.geometry import Pose2
from spinoza.mapping import scan_match
from spinoza.mapping.scan_match import LikelihoodField, MatchConfig

CORNER = [("x", 3.0), ("y", 2.5), ("x", -0.5)]  # a wall ahead, one to the left, one behind
BEARINGS = np.linspace(-0.7, 0.7, 128)  # the rig's 80 degrees


def field_about(points: np.ndarray, pose: Pose2, config: MatchConfig) -> LikelihoodField:
    return scan_match.likelihood_field(points, (pose.x, pose.y), 3.0, config)


def test_a_reading_is_sampled_at_disparity_offsets_along_its_ray_weighted_by_their_gaussian() -> None:
    config = MatchConfig(disparity_sigma=0.25, max_range=2.2)
    rng = np.array([1.0, 2.0, 4.0, np.nan])
    near = FB / (FB / np.nan_to_num(rng, nan=1.0) + 0.5)
    bearing = np.array([0.0, 0.3, 0.0, 0.0])
    valid = np.array([True, True, True, False])
    samples = scan_match.readings(bearing, rng, near, valid, config)
    assert samples.count == 2  # 4 m is beyond max_range; the last is invalid
    expected_weights = np.exp(-0.5 * np.array(scan_match.SAMPLE_OFFSETS) ** 2)
    for i, (r, b) in enumerate([(1.0, 0.0), (2.0, 0.3)]):
        own = slice(samples.starts[i], samples.starts[i + 1])
        ranges = np.hypot(samples.x[own], samples.y[own])
        d = FB / r
        wanted = FB / (d + np.array(scan_match.SAMPLE_OFFSETS) * 0.25)
        inside = wanted <= config.max_range  # at 2 m, the farthest (d - 0.5: 2.30 m) is beyond
        assert ranges == pytest.approx(wanted[inside])
        assert samples.weight[own] == pytest.approx(expected_weights[inside])
        assert np.allclose(np.arctan2(samples.y[own], samples.x[own]), b)
    assert np.diff(samples.starts).tolist() == [5, 4]


def test_the_field_peaks_at_a_surface_point_not_at_its_cells_centre() -> None:
    config = MatchConfig(sigma=0.04, field_resolution=0.025)
    point = np.array([[1.013, 0.987]])
    field = scan_match.likelihood_field(point, (1.0, 1.0), 0.5, config)
    r, c = np.unravel_index(int(np.argmax(field.values)), field.values.shape)
    x = field.origin[0] + (c + 0.5) * field.resolution
    y = field.origin[1] + (r + 0.5) * field.resolution
    assert abs(x - 1.013) <= field.resolution / 2 and abs(y - 0.987) <= field.resolution / 2
    d2 = (x - 1.013) ** 2 + (y - 0.987) ** 2
    assert field.values[r, c] == pytest.approx(math.exp(-d2 / (2 * 0.04**2)), rel=1e-5)
    assert field.surface == 1


def test_unseen_lattice_points_are_the_unknown_cells_beyond_every_splat() -> None:
    config = MatchConfig(sigma=0.04, field_resolution=0.025)
    unknown = np.ones((40, 40), dtype=bool)
    unknown[:, :20] = False  # the map has seen x < 1 m
    field = scan_match.likelihood_field(
        np.array([[1.5, 1.0]]), (1.0, 1.0), 0.8, config, (unknown, (0.0, 0.0), 0.05)
    )

    def at(x: float, y: float) -> bool:
        return bool(field.unseen(np.array([x]), np.array([y]))[0])

    assert not at(0.6, 1.0)  # seen
    assert at(1.2, 1.4)  # unknown, far from the surface point
    assert not at(1.52, 1.0)  # unknown but on the surface: a reading there is evidence


@pytest.mark.parametrize("offset", [(0.08, -0.05, math.radians(3.0)), (-0.2, 0.25, math.radians(-9.0))])
def test_the_match_recovers_a_known_offset_in_a_corner(offset: tuple[float, float, float]) -> None:
    config = MatchConfig(max_range=3.5)
    true = Pose2(1.0, 0.5, 0.4)
    samples = exact_readings(room_ranges(true, BEARINGS, CORNER), BEARINGS, config)
    predicted = true.compose(Pose2(*offset))
    field = field_about(wall_points(CORNER, (-1.0, 4.0)), predicted, config)
    # the first within the prior's reach, the second (a kidnap's size) searched without a prior
    prior = (0.1, 0.1) if abs(offset[0]) < 0.1 else None
    result = scan_match.match(field, samples, predicted, prior, config)
    error = true.between(result.T_map_robot)
    assert result.status == "matched" and result.score > 0.85
    # the field's lattice (2.5 cm) flattens a wall's peak to within about a centimetre
    assert math.hypot(error.x, error.y) < 0.02 and abs(error.theta) < math.radians(0.5)
    before = true.between(predicted)
    assert math.hypot(before.x, before.y) > 0.05  # the test starts off


def test_a_corridor_pins_the_pose_across_it_not_along_it() -> None:
    corridor = [("y", 0.6), ("y", -0.6)]
    config = MatchConfig(max_range=3.0)
    true = Pose2(1.0, 0.0, 0.0)
    bearings = np.linspace(-0.7, 0.7, 128)
    samples = exact_readings(room_ranges(true, bearings, corridor), bearings, config)
    field = field_about(wall_points(corridor, (-2.0, 5.0)), true, config)
    result = scan_match.match(field, samples, true, (0.1, 0.05), config)
    cov = result.covariance
    assert result.status == "matched"
    # along x nothing changes: the prior's spread stays; across, the walls pin it within the coarse
    # lattice's step (5 cm)
    assert math.sqrt(cov[0, 0]) > 0.08
    assert cov[0, 0] > 10 * cov[1, 1] and math.sqrt(cov[1, 1]) < 0.04


def test_a_match_without_enough_readings_or_map_keeps_the_prediction() -> None:
    config = MatchConfig(max_range=3.5)
    true = Pose2(1.0, 0.5, 0.4)
    samples = exact_readings(room_ranges(true, BEARINGS, CORNER), BEARINGS, config)
    points = wall_points(CORNER, (-1.0, 4.0))
    few = samples.subset(np.arange(samples.count) < config.min_readings - 1)
    result = scan_match.match(field_about(points, true, config), few, true, (0.1, 0.1), config)
    assert result.status == "few_readings" and result.T_map_robot == true
    empty = field_about(np.zeros((0, 2)), true, config)
    assert scan_match.match(empty, samples, true, (0.1, 0.1), config).status == "no_map"
    # a map of another room: the readings find nothing where it saw free space
    elsewhere = field_about(wall_points([("x", 1.3), ("y", 0.0)], (-1.0, 4.0)), true, config)
    poor = scan_match.match(elsewhere, samples, true, (0.05, 0.05), config)
    assert poor.status == "poor" and poor.T_map_robot == true


def test_readings_in_unseen_space_take_no_part() -> None:
    config = MatchConfig(max_range=3.5)
    true = Pose2(1.0, 0.5, 0.4)
    samples = exact_readings(room_ranges(true, BEARINGS, CORNER), BEARINGS, config)
    unknown = np.ones((100, 100), dtype=bool)  # a map that has seen nothing but one wall's points
    field = scan_match.likelihood_field(
        wall_points([("x", 3.0)], (-1.0, 4.0)), (true.x, true.y), 3.0, config, (unknown, (-1.0, -1.0), 0.05)
    )
    unseen = scan_match.unseen_readings(field, samples, true)
    ranges = room_ranges(true, BEARINGS, CORNER)
    hit_x = (true.x + ranges * np.cos(true.theta + BEARINGS))[
        np.isfinite(ranges) & (ranges <= config.max_range)
    ]
    on_known_wall = np.isclose(hit_x, 3.0)
    assert on_known_wall.sum() > 20 and (~on_known_wall).sum() > 20
    assert not unseen[on_known_wall].any()
    # the other wall's readings, away from the known wall's splats (3 sigma), are unseen
    assert unseen[hit_x < 3.0 - 0.3].all()


def test_bad_match_configs_name_the_field() -> None:
    with pytest.raises(ValueError, match="sigma"):
        MatchConfig(sigma=0.0)
    with pytest.raises(ValueError, match="coarse_step"):
        MatchConfig(coarse_step=0.06, field_resolution=0.025)
    with pytest.raises(ValueError, match="min_readings"):
        MatchConfig(min_readings=0)
    with pytest.raises(ValueError, match="floor"):
        MatchConfig(floor=0.0)
