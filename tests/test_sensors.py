"""The range sensors (spinoza.sim.sensors): a planar laser and a sonar ring on hand-built worlds, and
each in the closed loop.

The robot stands at the origin facing +x; the laser sits 0.10 m ahead of it, the sonar's
transducer 0 on the ring at (0.20, 0) facing +x. With the noise off the ranges are exact.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from spinoza.agent import Agent, Observation
from spinoza.geometry import Pose2, wall_rectangles
from spinoza.mapping import grid
from spinoza.perception.frames import RangeScan, planar_from_scan
from spinoza.perception.stereo import RigGeometry
from spinoza.sim import sensors
from spinoza.sim.scenario import (
    CeilingSpec,
    FloorSpec,
    ScenarioError,
    TextureSpec,
    load_scenario,
    parse_scenario,
)
from spinoza.sim.world import Solid, World, WorldSnapshot
from spinoza.simulation import Simulation, SimulationConfig

ORIGIN = Pose2(0.0, 0.0, 0.0)
TEXTURE = TextureSpec(name="plaster")
EXACT_LASER = sensors.LaserConfig(range_sigma=0.0)
EXACT_SONAR = sensors.SonarConfig(range_noise=0.0)


def world(*solids: Solid, movers: tuple[Solid, ...] = ()) -> WorldSnapshot:
    return WorldSnapshot(0.0, (20.0, 20.0), solids, movers, FloorSpec(), CeilingSpec(), ORIGIN, 0)


def box(x0: float, x1: float, y0: float, y1: float, height: float = 1.0, base: float = 0.0) -> Solid:
    outline = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
    return Solid("obstacle", 1, height, TEXTURE, outline=outline, base=base)


def pole(x: float, y: float, radius: float = 0.015, height: float = 1.0) -> Solid:
    return Solid("obstacle", 2, height, TEXTURE, center=(x, y), radius=radius)


def walls(*points: tuple[float, float]) -> list[Solid]:
    return [
        Solid("wall", i, 2.5, TEXTURE, outline=r) for i, r in enumerate(wall_rectangles(list(points), 0.1))
    ]


def laser(snapshot: WorldSnapshot, config: sensors.LaserConfig = EXACT_LASER, seed: int = 0) -> np.ndarray:
    return sensors.laser_scan(snapshot, ORIGIN, config, np.random.default_rng(seed)).range


def sonar(snapshot: WorldSnapshot, config: sensors.SonarConfig = EXACT_SONAR, seed: int = 0) -> np.ndarray:
    return sensors.sonar_scan(snapshot, ORIGIN, config, np.random.default_rng(seed)).range


# -- the laser -------------------------------------------------------------------------------------


def test_the_laser_has_361_beams_over_180_degrees_from_ahead_of_the_centre() -> None:
    layout = EXACT_LASER.layout()
    assert len(layout.bearing) == 361
    assert layout.bearing[0] == pytest.approx(-math.pi / 2) and layout.bearing[-1] == pytest.approx(
        math.pi / 2
    )
    assert layout.bearing[180] == 0.0 and np.diff(layout.bearing) == pytest.approx(math.radians(0.5))
    np.testing.assert_array_equal(layout.origin, np.tile([0.10, 0.0], (361, 1)))


def test_the_laser_sees_a_box_across_its_plane_at_its_true_range() -> None:
    scan = sensors.laser_scan(world(box(2.0, 2.5, -1.0, 1.0)), ORIGIN, EXACT_LASER, np.random.default_rng(0))
    layout = EXACT_LASER.layout()
    lateral = 1.9 * np.tan(layout.bearing)  # where a beam from (0.1, 0) meets the face x = 2
    hits = np.abs(lateral) <= 1.0
    np.testing.assert_allclose(scan.range[hits], np.hypot(2.0, lateral[hits]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(scan.bearing[hits], np.arctan2(lateral[hits], 2.0), rtol=0, atol=1e-12)
    assert np.isnan(scan.range[~hits]).all() and hits.sum() == 111
    assert scan.range[180] == 2.0 and scan.beam_width == 0.0
    assert scan.no_return_range == 8.0  # a beam that met nothing saw free space to the laser's reach


def test_the_laser_range_noise_is_its_sigma() -> None:
    ranges = np.concatenate(
        [laser(world(box(2.0, 2.5, -1.0, 1.0)), sensors.LaserConfig(), s) for s in range(20)]
    )
    ranges = ranges[np.isfinite(ranges)]
    exact = np.tile(laser(world(box(2.0, 2.5, -1.0, 1.0))), 20)
    error = ranges - exact[np.isfinite(exact)]
    assert np.abs(error).max() < 0.05 and np.std(error) == pytest.approx(0.01, rel=0.1)


def test_the_laser_sees_only_what_crosses_its_plane() -> None:
    table_top = box(1.0, 2.0, -0.5, 0.5, height=0.75, base=0.6)  # a raised slab above the 0.30 m plane
    low_box = box(1.0, 2.0, -0.5, 0.5, height=0.2)
    assert np.isnan(laser(world(table_top))).all()
    assert np.isnan(laser(world(low_box))).all()
    # the same slab lowered across the plane is seen
    assert laser(world(box(1.0, 2.0, -0.5, 0.5, height=0.75, base=0.25)))[180] == 1.0


def test_the_laser_sees_a_thin_pole_and_a_walker() -> None:
    assert laser(world(pole(2.0, 0.0)))[180] == pytest.approx(1.985, abs=1e-12)
    walker = Solid("mover", 0, 1.7, TEXTURE, center=(0.1, 3.0), radius=0.25)
    # the +90 degree beam runs up x = 0.1 and meets the walker at (0.1, 2.75)
    assert laser(world(movers=(walker,)))[360] == pytest.approx(math.hypot(0.1, 2.75), abs=1e-12)


def test_the_laser_sees_nothing_beyond_its_reach() -> None:
    assert np.isnan(laser(world(box(8.2, 9.0, -1.0, 1.0)))).all()
    assert laser(world(box(8.0, 9.0, -1.0, 1.0)))[180] == 8.0  # 7.9 m from the scanner


# a beam that met nothing keeps its bearing, or the grid has nothing to clear along: the corridor
# ahead, when it runs on beyond the laser's 8 m, never cleared (corridor_loop stalled at 0.40)
def test_a_laser_beam_that_meets_nothing_keeps_its_bearing_and_clears_the_grid_along_it() -> None:
    scan = sensors.laser_scan(world(box(2.0, 2.5, -1.0, 1.0)), ORIGIN, EXACT_LASER, np.random.default_rng(0))
    layout = EXACT_LASER.layout()
    none = np.isnan(scan.range)
    assert none.sum() == 361 - 111
    # from the robot's centre, a beam's reach ends within atan(0.10 / 8) of the beam's own direction
    np.testing.assert_allclose(scan.bearing[none], layout.bearing[none], rtol=0, atol=0.0125)
    geometry = RigGeometry(fx=76.3, fy=76.3, cx=63.5, cy=59.5, baseline=0.1, camera_height=0.5)
    planar = planar_from_scan(scan, geometry)
    assert (planar.floor_seen[none] == 8.0).all()  # free space to the laser's reach
    config = grid.GridConfig(floor_clears=True)  # the agent's grid rule (AgentConfig.grid)
    empty = grid.OccupancyGrid.empty((10.0, 10.0), config)
    pose = Pose2(5.0, 5.0, 0.0)
    after = grid.update(
        empty, pose, planar.bearing, planar.range_near, planar.range_far, planar.valid, config,
        planar.floor_range, planar.floor_seen, planar.floor_bearing, planar.floor_edge,
    )  # fmt: skip
    classes = grid.classify(after.values, config)
    for degrees in (-60.0, 45.0, 80.0):  # beams that miss the box: clear out to the 2 m mapping range
        a = math.radians(degrees)
        for r in (0.5, 1.0, 1.5, 1.9):
            row, col = after.world_to_cell(pose.x + r * math.cos(a), pose.y + r * math.sin(a))
            assert classes[row, col] == grid.CLEAR, (degrees, r)


# -- the sonar -------------------------------------------------------------------------------------


def test_the_sonar_ring_has_16_transducers_the_first_facing_forward() -> None:
    layout = EXACT_SONAR.layout()
    np.testing.assert_allclose(np.degrees(layout.bearing[:3]), [0.0, 22.5, 45.0])
    np.testing.assert_allclose(np.hypot(*layout.origin.T), 0.20)
    scan = sensors.sonar_scan(world(), ORIGIN, EXACT_SONAR, np.random.default_rng(0))
    assert scan.beam_width == pytest.approx(math.radians(25.0)) and scan.beam_origin == 0.20
    assert np.isnan(scan.range).all() and scan.no_return_range == 0.0  # no echo says nothing


def test_the_sonar_sees_a_wall_face_on_at_its_range() -> None:
    ranges = sonar(world(*walls((3.05, -5.0), (3.05, 5.0))))
    assert ranges[0] == pytest.approx(3.0, abs=1e-12)  # 2.8 m from the transducer, 0.2 m on the ring


def test_the_sonar_hears_nothing_from_a_wall_at_60_degrees_incidence() -> None:
    normal = np.array([-math.cos(math.radians(60.0)), math.sin(math.radians(60.0))])
    along = np.array([normal[1], -normal[0]])
    face = np.array([3.0, 0.0])
    wall = walls(tuple(face - 5 * along), tuple(face + 5 * along))
    assert np.isnan(sonar(world(*wall))[0])
    assert np.isnan(sonar(world(*wall), sensors.SonarConfig(range_noise=0.0, bounces=0))[0])
    # the transducer that faces the wall's normal within the critical angle hears it
    assert np.isfinite(sonar(world(*wall))[-4])


def test_the_sonar_misses_a_thin_pole_at_2_m_and_sees_it_at_0_4_m() -> None:
    assert np.isnan(sonar(world(pole(2.2, 0.0)))[0])
    assert sonar(world(pole(0.6, 0.0)))[0] == pytest.approx(0.585, abs=1e-12)
    assert sonar(world(pole(2.2, 0.0, radius=0.25)))[0] == pytest.approx(1.95, abs=1e-12)  # a thick one


def test_the_sonar_hears_a_corner_at_its_range_after_two_reflections() -> None:
    # a right-angled corner facing the robot, both faces at 45 degrees to transducer 0's axis: no
    # face returns the beam directly; the two faces together send it back. The inner corner lies at
    # x = 3 - 0.05 sqrt 2.
    corner = world(*walls((2.0, 1.0), (3.0, 0.0), (2.0, -1.0)))
    assert sonar(corner)[0] == pytest.approx(3.0 - 0.05 * math.sqrt(2.0), abs=0.002)
    assert np.isnan(sonar(corner, sensors.SonarConfig(range_noise=0.0, bounces=0))[0])


def test_the_sonar_sees_a_table_top_only_from_where_its_cone_reaches_up_to_it() -> None:
    # the vertical cone reaches 0.6 m at 1.35 m from a transducer 0.30 m high (tan 12.5 deg = 0.222)
    assert np.isnan(sonar(world(box(1.5, 2.5, -1.0, 1.0, height=0.75, base=0.6)))[0])  # 1.3 m away
    assert sonar(world(box(1.6, 2.6, -1.0, 1.0, height=0.75, base=0.6)))[0] == pytest.approx(1.6)


def test_the_sonar_keeps_readings_within_its_range_bounds() -> None:
    assert np.isnan(sonar(world(box(0.3, 1.0, -1.0, 1.0)))[0])  # 0.10 m from the transducer
    assert np.isnan(sonar(world(*walls((10.35, -9.0), (10.35, 9.0))))[0])  # 10.1 m


def test_the_same_seed_gives_the_same_scans() -> None:
    snap = World(load_scenario("lab")).snapshot()
    pose = snap.T_world_robot

    def scans(seed: int) -> tuple[np.ndarray, np.ndarray]:
        laser = sensors.laser_scan(snap, pose, sensors.LaserConfig(), np.random.default_rng(seed))
        sonar = sensors.sonar_scan(snap, pose, sensors.SonarConfig(), np.random.default_rng(seed))
        return laser.range, sonar.range

    for a, b, c in zip(scans(5), scans(5), scans(6), strict=True):
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, c, equal_nan=True)


def test_bad_sensor_values_are_refused_naming_the_field() -> None:
    with pytest.raises(ValueError, match=r"LaserConfig\.step_deg"):
        sensors.LaserConfig(step_deg=0.0)
    with pytest.raises(ValueError, match=r"LaserConfig\.step_deg"):
        sensors.LaserConfig(step_deg=0.7)  # 180 / 0.7 is not whole
    with pytest.raises(ValueError, match=r"LaserConfig\.range_sigma"):
        sensors.LaserConfig(range_sigma=math.nan)
    with pytest.raises(ValueError, match=r"SonarConfig\.count"):
        sensors.SonarConfig(count=0)
    with pytest.raises(ValueError, match=r"SonarConfig\.sub_rays"):
        sensors.SonarConfig(sub_rays=24)
    with pytest.raises(ValueError, match=r"SonarConfig\.min_range"):
        sensors.SonarConfig(min_range=11.0)
    with pytest.raises(ValueError, match=r"SonarConfig\.echo_threshold"):
        sensors.SonarConfig(echo_threshold=0.0)
    base = {"name": "t", "size": [4.0, 4.0]}
    with pytest.raises(ScenarioError, match=r"sensors\.sonar\.beam_width_deg"):
        parse_scenario({**base, "sensors": {"sonar": {"beam_width_deg": -1}}})
    with pytest.raises(ScenarioError, match=r"sensors\.laser.*step_deg"):
        parse_scenario({**base, "sensors": {"laser": {"step_deg": 0.7}}})
    with pytest.raises(ScenarioError, match=r"sensors\.laser\.range"):
        parse_scenario({**base, "sensors": {"laser": {"range": 3}}})


def test_the_scenario_sets_the_sensors_parameters() -> None:
    scenario = parse_scenario(
        {"name": "t", "size": [4.0, 4.0], "sensors": {"laser": {"mount_height": 0.5}, "sonar": {"count": 24}}}
    )
    assert sensors.LaserConfig.from_spec(scenario.sensors.laser) == sensors.LaserConfig(mount_height=0.5)
    assert sensors.SonarConfig.from_spec(scenario.sensors.sonar) == sensors.SonarConfig(count=24)
    default = load_scenario("lab").sensors
    assert sensors.LaserConfig.from_spec(default.laser) == sensors.LaserConfig()
    assert sensors.SonarConfig.from_spec(default.sonar) == sensors.SonarConfig()


# -- in the agent ----------------------------------------------------------------------------------


def test_the_agent_maps_a_sonar_scan_by_its_cones_and_a_bump_made_track_still_ages_out() -> None:
    sim = Simulation(SimulationConfig(carried="sonar"))
    first = sim.reset(load_scenario("lab"))
    agent = Agent()
    agent.reset(sim.spec)
    assert first.scan is not None and first.scan.is_cone
    agent.observe(first)
    before = agent.grid.values.astype(int) - 128
    assert (before > 0).sum() > 0 and (before < 0).sum() > (before > 0).sum()  # arcs and cleared cones
    # the short-term layer holds the arcs' points: more than one per echo
    assert len(agent.costmap.short_term.points) > 3 * np.isfinite(first.scan.range).sum()
    # a bump makes a standing track; frames without one let it age out as with stereo (2 s)
    silent = RangeScan(first.scan.bearing, np.full(16, np.nan), 0.05, first.scan.beam_width, 0.2)
    still = Pose2(0.0, 0.0, 0.0)
    agent.observe(Observation(0.5, still, scan=silent, bumps=(0.3,)))
    assert len(agent.tracks.tracks) == 1
    for k in range(2, 8):
        agent.observe(Observation(0.5 * k, still, scan=silent))
    assert agent.tracks.tracks == ()


# -- in the closed loop ----------------------------------------------------------------------------


def run_lab(sensor: str, capsys: pytest.CaptureFixture[str]) -> dict[str, object]:
    from spinoza import cli

    code = cli.main(
        [
            "run",
            "--scenario",
            "lab",
            "--explore",
            "--sensor",
            sensor,
            "--max-sim-time",
            "60",
            "--json",
            "--quiet",
        ]
    )
    assert code == cli.EXIT_NOT_COMPLETED  # 60 s do not explore lab
    summary: dict[str, object] = json.loads(capsys.readouterr().out)
    assert summary["sensor"] == sensor
    return summary


def test_the_laser_robot_maps_lab_accurately_without_touching_anything(
    capsys: pytest.CaptureFixture[str],
) -> None:
    summary = run_lab("laser", capsys)
    assert summary["collisions"] == 0
    assert float(summary["map_accuracy"]) > 0.97  # type: ignore[arg-type]
    assert float(summary["explored_fraction"]) > 0.4  # type: ignore[arg-type]


def test_the_sonar_robot_maps_its_first_minute_of_lab_worse_without_touching_anything(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # (later, at 77 s, it touches the partition's end by the doorway, whose faces it meets edge-on and
    # never hears: the README's "The sensors")
    summary = run_lab("sonar", capsys)
    assert summary["collisions"] == 0
    assert 0.75 < float(summary["map_accuracy"]) < 0.97  # type: ignore[arg-type]
    assert float(summary["explored_fraction"]) > 0.25  # type: ignore[arg-type]


def test_the_laser_robot_gets_past_the_corridor_that_runs_on_beyond_its_reach(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # corridor_loop's corridors run 10 m and more: the beams along them meet nothing within 8 m.
    # Without their bearings the robot stood at (3.22, 8.67) from 30 s on, turning to look at the
    # unknown wedge ahead of it, and the run ended at 0.40 explored; with them it is 0.84 at 60 s
    # (0.998 at 71.5 s)
    from spinoza import cli

    code = cli.main(
        ["run", "--scenario", "corridor_loop", "--explore", "--sensor", "laser", "--seed", "1",
         "--max-sim-time", "60", "--json", "--quiet"]
    )  # fmt: skip
    assert code == cli.EXIT_NOT_COMPLETED
    summary: dict[str, object] = json.loads(capsys.readouterr().out)
    assert summary["collisions"] == 0
    assert float(summary["explored_fraction"]) > 0.6  # type: ignore[arg-type]
