"""Map files as worlds (spinoza.sim.mapfiles): readers, the rectangle cover, walls, start pose, errors."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy import ndimage

from spinoza import geometry
from spinoza.sim import mapfiles
from spinoza.sim.scenario import Scenario, ScenarioError, WallSpec, load_scenario
from spinoza.sim.world import World

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
TURTLEBOT = DATA / "ros-map-turtlebot3" / "map.yaml"
WILLOW = DATA / "ros-map-willow" / "willow-full.pgm"
ARENA = DATA / "movingai-dao-arena" / "arena.map"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"reference data {path} is absent (expected ../shared/data next to the repo)")
    return path


def write_map(path: Path, rows: list[str], height: int | None = None, width: int | None = None) -> Path:
    h = len(rows) if height is None else height
    w = len(rows[0]) if width is None else width
    path.write_text(f"type octile\nheight {h}\nwidth {w}\nmap\n" + "\n".join(rows) + "\n", encoding="ascii")
    return path


def map_walls(scenario: Scenario) -> list[WallSpec]:
    """The walls made from occupied cells: all but the closing frame, which must be the last four."""
    frame = [WallSpec.model_validate(w) for w in mapfiles.frame_walls(*scenario.size)]
    assert scenario.walls[-4:] == frame
    return scenario.walls[:-4]


def raster_walls(scenario: Scenario, resolution: float, shape: tuple[int, int]) -> np.ndarray:
    """How many map walls cover each cell: int[rows, cols] (bottom-up), from their solid rectangles."""
    cover = np.zeros(shape, dtype=int)
    for wall in map_walls(scenario):
        (rect,) = geometry.wall_rectangles(wall.points, wall.thickness)
        xs, ys = rect[:, 0] / resolution, rect[:, 1] / resolution
        for values in (xs, ys):  # axis-aligned, corners on cell boundaries
            assert len(np.unique(np.round(values, 6))) == 2
            np.testing.assert_allclose(values, np.round(values), atol=1e-6)
        c0, c1 = round(xs.min()), round(xs.max())
        r0, r1 = round(ys.min()), round(ys.max())
        cover[r0:r1, c0:c1] += 1
    return cover


# -- rectangles ------------------------------------------------------------------------------------


def test_rectangles_of_a_hand_made_grid_are_exactly_the_greedy_runs() -> None:
    grid = np.array(
        [
            [1, 1, 0, 1],
            [1, 1, 0, 1],
            [0, 1, 1, 1],
            [0, 0, 0, 0],
            [1, 1, 1, 1],
        ],
        dtype=bool,
    )
    assert mapfiles.occupied_rectangles(grid) == [(0, 0, 2, 2), (0, 3, 2, 4), (2, 1, 3, 4), (4, 0, 5, 4)]


def test_rectangles_of_empty_and_full_grids() -> None:
    assert mapfiles.occupied_rectangles(np.zeros((3, 4), dtype=bool)) == []
    assert mapfiles.occupied_rectangles(np.ones((3, 4), dtype=bool)) == [(0, 0, 3, 4)]


def test_rectangles_cover_random_grids_exactly_and_disjointly() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        grid = rng.random((17, 23)) < 0.4
        cover = np.zeros(grid.shape, dtype=int)
        for r0, c0, r1, c1 in mapfiles.occupied_rectangles(grid):
            assert r0 < r1 and c0 < c1
            cover[r0:r1, c0:c1] += 1
        assert cover.max() <= 1
        np.testing.assert_array_equal(cover.astype(bool), grid)


def test_wall_specs_cover_a_wide_a_tall_and_a_square_rectangle_exactly() -> None:
    walls = mapfiles.wall_specs([(0, 0, 1, 3), (2, 5, 5, 6), (4, 0, 6, 2)], 0.5)
    assert walls[0]["points"] == [(0.25, 0.25), (1.25, 0.25)] and walls[0]["thickness"] == 0.5
    assert walls[1]["points"] == [(2.75, 1.25), (2.75, 2.25)] and walls[1]["thickness"] == 0.5
    assert walls[2]["points"] == [(0.5, 2.5), (0.5, 2.5)] and walls[2]["thickness"] == 1.0
    assert all(w["height"] == 2.5 and w["texture"] == "plaster" for w in walls)


# -- ROS maps --------------------------------------------------------------------------------------


def test_turtlebot3_counts_with_the_yaml_thresholds() -> None:
    omap = mapfiles.read_ros_map(need(TURTLEBOT))
    assert omap.occupied.shape == (384, 384)
    assert omap.resolution == 0.05 and omap.origin == (-10.0, -10.0)
    assert int(omap.occupied.sum()) == 795
    assert int(omap.free.sum()) == 7939
    assert int(omap.unknown.sum()) == 138722


def test_turtlebot3_rows_are_flipped_from_the_image() -> None:
    omap = mapfiles.read_ros_map(need(TURTLEBOT))
    image = cv2.imread(str(TURTLEBOT.parent / "map.pgm"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(omap.occupied, (image == 0)[::-1])


def test_turtlebot3_walls_rasterise_back_to_the_occupied_pixels() -> None:
    omap = mapfiles.read_ros_map(need(TURTLEBOT))
    scenario = mapfiles.load_map_scenario(TURTLEBOT)
    assert len(scenario.walls) == len(mapfiles.occupied_rectangles(omap.occupied)) + 4
    cover = raster_walls(scenario, 0.05, omap.occupied.shape)
    assert cover.max() == 1
    np.testing.assert_array_equal(cover.astype(bool), omap.occupied)


def test_turtlebot3_scenario_fields() -> None:
    scenario = load_scenario(need(TURTLEBOT))
    assert scenario.name == "map"
    assert scenario.size == pytest.approx((19.2, 19.2))
    assert scenario.grid_resolution == 0.05 and scenario.seed == 0
    assert scenario.floor.texture.name == "linoleum"
    assert "map.yaml" in scenario.description
    assert scenario.robot.start[2] == 0.0


def test_willow_loads_at_a_tenth_of_a_metre_per_pixel() -> None:
    scenario = mapfiles.load_map_scenario(need(WILLOW), resolution=0.1)
    assert scenario.name == "willow-full"
    assert scenario.size == pytest.approx((54.0, 58.7))
    omap = mapfiles.read_ros_map(WILLOW, resolution=0.1)
    cover = raster_walls(scenario, 0.1, omap.occupied.shape)
    np.testing.assert_array_equal(cover, omap.occupied.astype(int))


def test_bare_pgm_without_resolution_says_to_pass_one(tmp_path: Path) -> None:
    pgm = tmp_path / "room.pgm"
    cv2.imwrite(str(pgm), np.full((20, 30), 255, dtype=np.uint8))
    with pytest.raises(ScenarioError, match=r"room\.pgm.*resolution.*--resolution 0\.1"):
        mapfiles.load_map_scenario(pgm)
    assert mapfiles.load_map_scenario(pgm, resolution=0.1).size == pytest.approx((3.0, 2.0))


def test_bare_pgm_is_a_stage_bitmap_free_below_0_15_and_only_grey_206_unknown(tmp_path: Path) -> None:
    pgm = tmp_path / "six.pgm"
    cv2.imwrite(str(pgm), np.array([[0, 254, 217, 216, 206, 100]], dtype=np.uint8))
    omap = mapfiles.read_ros_map(pgm, resolution=1.0)
    # p = (255 - v) / 255: 1.0 occupied, 0.004 and 0.149 free; the mid greys 216 and 100 are Stage wall
    # outlines (occupied); only Stage's outside grey 206 is unknown
    np.testing.assert_array_equal(omap.occupied[0], [True, False, False, True, False, True])
    np.testing.assert_array_equal(omap.free[0], [False, True, True, False, False, False])
    np.testing.assert_array_equal(omap.unknown[0], [False, False, False, False, True, False])


def test_yaml_without_thresholds_uses_map_servers_usual_ones(tmp_path: Path) -> None:
    image = np.array([[0, 89, 90, 206, 205, 254]], dtype=np.uint8)
    omap = mapfiles.read_ros_map(write_ros(tmp_path, image, occupied_thresh=None, free_thresh=None))
    # p: 1.0 and 0.651 occupied (> 0.65), 0.647 unknown, 0.192 free (< 0.196), 0.196 unknown, 0.004 free
    np.testing.assert_array_equal(omap.occupied[0], [True, True, False, False, False, False])
    np.testing.assert_array_equal(omap.free[0], [False, False, False, True, False, True])


def test_willow_start_is_inside_the_building() -> None:
    # the building is the largest region of known-free cells once streaks narrower than 0.5 m (laser
    # rays drawn into the outside grey) are opened away; it is closed, so it does not reach the edge
    scenario = mapfiles.load_map_scenario(need(WILLOW), resolution=0.1)
    omap = mapfiles.read_ros_map(WILLOW, resolution=0.1)
    image = cv2.imread(str(WILLOW), cv2.IMREAD_UNCHANGED)[::-1]
    np.testing.assert_array_equal(omap.unknown[image == 206], True)
    x, y, _ = scenario.robot.start
    row, col = int(y / 0.1), int(x / 0.1)
    assert omap.free[row, col] and image[row, col] == 255
    labels, _ = ndimage.label(ndimage.binary_opening(omap.free, structure=np.ones((5, 5), dtype=bool)))
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    building = labels == int(np.argmax(sizes))
    assert building[row, col]
    edge = np.ones(building.shape, dtype=bool)
    edge[1:-1, 1:-1] = False
    assert not (building & edge).any()


def write_ros(tmp_path: Path, pixels: np.ndarray, **keys: object) -> Path:
    cv2.imwrite(str(tmp_path / "m.pgm"), pixels)
    fields = {"image": "m.pgm", "resolution": 0.1, "origin": [1.0, 2.0, 0.0], "negate": 0}
    fields |= {"occupied_thresh": 0.65, "free_thresh": 0.196} | keys
    fields = {k: v for k, v in fields.items() if v is not None}
    text = "".join(f"{k}: {v}\n" for k, v in fields.items())
    path = tmp_path / "m.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_negate_swaps_black_and_white(tmp_path: Path) -> None:
    image = np.array([[0, 255]], dtype=np.uint8)
    plain = mapfiles.read_ros_map(write_ros(tmp_path, image, negate=0))
    negated = mapfiles.read_ros_map(write_ros(tmp_path, image, negate=1))
    np.testing.assert_array_equal(plain.occupied[0], [True, False])
    np.testing.assert_array_equal(negated.occupied[0], [False, True])


def test_given_resolution_overrides_the_yaml(tmp_path: Path) -> None:
    path = write_ros(tmp_path, np.full((30, 40), 254, dtype=np.uint8))
    assert mapfiles.read_ros_map(path).resolution == 0.1
    assert mapfiles.read_ros_map(path).origin == (1.0, 2.0)
    assert mapfiles.load_map_scenario(path, resolution=0.2).size == pytest.approx((8.0, 6.0))


def test_fine_map_gets_a_grid_at_its_own_resolution(tmp_path: Path) -> None:
    path = write_ros(tmp_path, np.full((100, 100), 254, dtype=np.uint8), resolution=0.02)
    assert mapfiles.load_map_scenario(path).grid_resolution == 0.02


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"image": None}, "no 'image' key"),
        ({"image": "nothere.pgm"}, "nothere.pgm does not exist"),
        ({"resolution": 0}, "positive"),
        ({"resolution": -0.05}, "positive"),
        ({"origin": [0.0, 0.0, 0.5]}, "yaw"),
        ({"negate": 2}, "negate"),
        ({"mode": "raw"}, "mode"),
    ],
)
def test_bad_yaml_is_refused_with_a_reason(tmp_path: Path, keys: dict[str, object], message: str) -> None:
    path = write_ros(tmp_path, np.full((30, 30), 254, dtype=np.uint8), **keys)
    with pytest.raises(ScenarioError, match=message) as info:
        mapfiles.load_map_scenario(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_unreadable_image_is_refused(tmp_path: Path) -> None:
    path = write_ros(tmp_path, np.full((30, 30), 254, dtype=np.uint8))
    (tmp_path / "m.pgm").write_bytes(b"not an image at all")
    with pytest.raises(ScenarioError, match="cannot read the map image"):
        mapfiles.load_map_scenario(path)


def test_missing_file_is_named(tmp_path: Path) -> None:
    for name in ("gone.yaml", "gone.pgm", "gone.map"):
        with pytest.raises(ScenarioError, match=rf"{name}: no such map file"):
            load_scenario(tmp_path / name, resolution=0.1)


# -- Moving AI maps --------------------------------------------------------------------------------


def test_arena_size_and_blocked_cells_match_the_text() -> None:
    lines = need(ARENA).read_text(encoding="ascii").splitlines()
    rows = lines[lines.index("map") + 1 :]
    blocked = sum(ch not in ".GS" for row in rows for ch in row)
    omap = mapfiles.read_movingai_map(ARENA)
    assert omap.occupied.shape == (49, 49)
    assert int(omap.occupied.sum()) == blocked
    assert not omap.unknown.any()
    assert omap.resolution == 0.5 and omap.origin == (0.0, 0.0)
    top_row = np.array([ch not in ".GS" for ch in rows[0]])
    np.testing.assert_array_equal(omap.occupied[-1], top_row)


def test_arena_scenario_walls_cover_the_blocked_cells() -> None:
    scenario = load_scenario(need(ARENA))
    assert scenario.size == (24.5, 24.5)
    omap = mapfiles.read_movingai_map(ARENA)
    np.testing.assert_array_equal(raster_walls(scenario, 0.5, (49, 49)), omap.occupied.astype(int))


def test_top_left_blocked_cell_is_the_last_row(tmp_path: Path) -> None:
    omap = mapfiles.read_movingai_map(write_map(tmp_path / "tiny.map", ["@.", "..", ".."]))
    assert omap.occupied.shape == (3, 2)
    assert omap.occupied[2, 0]
    assert int(omap.occupied.sum()) == 1


def test_every_character_but_dot_g_s_is_blocked(tmp_path: Path) -> None:
    omap = mapfiles.read_movingai_map(write_map(tmp_path / "chars.map", [".GS@OTWx"]))
    np.testing.assert_array_equal(omap.occupied[0], [False, False, False, True, True, True, True, True])


def test_short_row_is_refused(tmp_path: Path) -> None:
    path = write_map(tmp_path / "short.map", ["....", "...", "...."], width=4)
    with pytest.raises(
        ScenarioError, match=r"short\.map: map row 1 .* 3 characters, the header says width 4"
    ):
        load_scenario(path)


def test_missing_rows_are_refused(tmp_path: Path) -> None:
    path = write_map(tmp_path / "few.map", ["....", "...."], height=3)
    with pytest.raises(
        ScenarioError, match=r"few\.map: the header says height 3 but the file has 2 map rows"
    ):
        load_scenario(path)


@pytest.mark.parametrize(
    ("header", "message"),
    [
        ("type octile\nheight 2\nwidth two\nmap\n", "width 'two' is not an integer"),
        ("type octile\nheight 2\nmap\n", "no 'width' line"),
        ("type octile\nheight 2\nwidth 4\n", "bad Moving AI header at line 4: '....'"),
        ("octile map\nheight 2\nwidth 4\nmap\n", "bad Moving AI header at line 1"),
        ("type octile\nheight 0\nwidth 4\nmap\n", "height must be positive"),
    ],
)
def test_bad_header_is_refused(tmp_path: Path, header: str, message: str) -> None:
    path = tmp_path / "bad.map"
    path.write_text(header + "....\n....\n", encoding="ascii")
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_map_wider_than_the_world_limit_is_refused(tmp_path: Path) -> None:
    path = write_map(tmp_path / "long.map", ["." * 600] * 8)  # 300 m at 0.5 m per cell
    with pytest.raises(ScenarioError, match=r"long\.map: .*limit of 250 m per side"):
        load_scenario(path)


def test_large_map_falls_back_to_its_own_grid_resolution(tmp_path: Path) -> None:
    path = write_map(tmp_path / "big.map", ["." * 450] * 450)  # 225 m: 4500^2 cells at 0.05 m is too many
    assert load_scenario(path).grid_resolution == 0.5


def test_huge_blocked_block_is_cut_into_walls_within_the_side_limit(tmp_path: Path) -> None:
    path = write_map(tmp_path / "block.map", ["@" * 120 + "." * 10] * 120)  # a 60 m x 60 m block
    scenario = load_scenario(path)
    assert max(w.thickness for w in scenario.walls) <= 50.0
    assert len(map_walls(scenario)) == 2
    omap = mapfiles.read_movingai_map(path)
    np.testing.assert_array_equal(raster_walls(scenario, 0.5, (120, 130)), omap.occupied.astype(int))


def test_header_without_map_line_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "headless.map"
    path.write_text("type octile\nheight 2\nwidth 4\n", encoding="ascii")
    with pytest.raises(ScenarioError, match=r"headless\.map: bad Moving AI header: no 'map' line"):
        load_scenario(path)


def test_map_without_room_for_the_robot_is_refused(tmp_path: Path) -> None:
    path = write_map(tmp_path / "cramped.map", ["...", ".@.", "..."])  # best clearance: 1 cell = 0.5 m
    with pytest.raises(ScenarioError, match=r"cramped\.map: no free cell has room for the robot"):
        load_scenario(path)


def test_non_positive_movingai_resolution_is_refused(tmp_path: Path) -> None:
    path = write_map(tmp_path / "ok.map", ["....."] * 5)
    with pytest.raises(ScenarioError, match=r"ok\.map: .*positive"):
        load_scenario(path, resolution=0.0)


# -- the start pose --------------------------------------------------------------------------------


@pytest.mark.parametrize("path", [TURTLEBOT, ARENA], ids=["turtlebot3", "arena"])
def test_start_lies_in_a_free_cell_with_clearance_beyond_the_radius(path: Path) -> None:
    scenario = load_scenario(need(path))
    omap = mapfiles.read_ros_map(path) if path.suffix == ".yaml" else mapfiles.read_movingai_map(path)
    x, y, heading = scenario.robot.start
    col, row = int(x // omap.resolution), int(y // omap.resolution)
    assert heading == 0.0
    assert omap.free[row, col]
    padded = np.pad(omap.free, 1, constant_values=False)
    clearance = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * omap.resolution
    assert clearance[row, col] > scenario.robot.radius + omap.resolution
    assert clearance[row, col] == pytest.approx(clearance.max())


def test_start_ties_go_to_the_smallest_row_and_column(tmp_path: Path) -> None:
    # two identical 7x7 rooms, one above the other, each with its best cell at its centre: the tie goes
    # to the smaller bottom-up row, the room at the END of the file (the south), then the smaller column
    room = ["@" + "." * 7 + "@"] * 7
    rows = ["@" * 9, *room, "@" * 9, *room, "@" * 9]
    scenario = load_scenario(write_map(tmp_path / "twins.map", rows))
    assert scenario.robot.start == pytest.approx((2.25, 2.25, 0.0))
    side_by_side = ["@" * 17] + ["@" + "." * 7 + "@" + "." * 7 + "@"] * 7 + ["@" * 17]
    assert load_scenario(write_map(tmp_path / "pair.map", side_by_side)).robot.start == pytest.approx(
        (2.25, 2.25, 0)
    )


# -- the closing frame -----------------------------------------------------------------------------


def test_frame_walls_lie_just_outside_the_world_and_close_it() -> None:
    width, height, t = 3.0, 2.0, 0.2
    walls = mapfiles.frame_walls(width, height)
    assert [w["points"] for w in walls] == [
        [(-0.1, -0.1), (3.1, -0.1)],
        [(3.1, -0.1), (3.1, 2.1)],
        [(3.1, 2.1), (-0.1, 2.1)],
        [(-0.1, 2.1), (-0.1, -0.1)],
    ]
    assert all(w["thickness"] == t and w["height"] == 2.5 and w["texture"] == "plaster" for w in walls)
    bounds = []
    for wall in walls:
        (rect,) = geometry.wall_rectangles(wall["points"], wall["thickness"])
        lo, hi = rect.min(axis=0), rect.max(axis=0)
        bounds.append((*lo.round(9), *hi.round(9)))
    # south, east, north, west: each touches the world along one whole side, corners overlapping
    assert bounds == [
        (-t, -t, width + t, 0.0),
        (width, -t, width + t, height + t),
        (-t, height, width + t, height + t),
        (-t, -t, 0.0, height + t),
    ]


@pytest.mark.parametrize(
    ("path", "resolution"),
    [(TURTLEBOT, None), (ARENA, None), (WILLOW, 0.1)],
    ids=["turtlebot3", "arena", "willow"],
)
def test_map_world_has_the_frame_and_rasterises_to_exactly_the_occupied_cells(
    path: Path, resolution: float | None
) -> None:
    scenario = load_scenario(need(path), resolution=resolution)
    map_walls(scenario)  # asserts the frame is there
    if path.suffix == ".map":
        omap = mapfiles.read_movingai_map(path)
    else:
        omap = mapfiles.read_ros_map(path, resolution)
    raster = World(scenario).raster(omap.resolution)
    np.testing.assert_array_equal(raster, omap.occupied)


def test_frame_closes_a_map_whose_free_cells_touch_the_edge(tmp_path: Path) -> None:
    scenario = load_scenario(write_map(tmp_path / "open.map", ["." * 8] * 6))  # 4 m x 3 m, no blocked cell
    assert len(map_walls(scenario)) == 0
    solids = World(scenario).solids()
    assert len(solids) == 4
    # the robot's disc would overlap a frame wall anywhere just beyond each side of the world
    radius = scenario.robot.radius
    for x, y in [(2.0, -0.01), (4.01, 1.5), (2.0, 3.01), (-0.01, 1.5), (-0.01, -0.01), (4.01, 3.01)]:
        assert any(geometry.circle_overlaps_polygon((x, y), radius, s.outline) for s in solids)
