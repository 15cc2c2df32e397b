"""A real browser on the dashboard: Debian's headless Chromium driven by Playwright (no browser
download: ``executable_path`` is /usr/bin/chromium, which ``.ci/run`` installs with apt-get).

Loads the dashboard of a live server (uvicorn on a free loopback port, simulation at 20x, viser on
another free port), clicks the map to set a goal and sees the robot reach it, draws a box by dragging
and finds it in ``GET /api/obstacles``; then loads the viser page and finds the occupancy grid's
colours on its canvas, and sees the dashboard make viser's frame only once its panel is in view.
Then the true world on the map: ``maze``'s walls where the scenario has them,
``people``'s walkers where ``GET /api/world/movers`` has them (and again after they walked on), the
status line's wording of each outcome, the map's scale bar, and a state's tracks drawn (with their
legend). Screenshots go to
``test-artifacts/``; those of ``maze`` and ``people`` also to ``web/`` for the README.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import httpx
import numpy as np
import pytest
from conftest import live_server

from spinoza import geometry
from spinoza.sim.scenario import load_scenario

CHROMIUM = Path("/usr/bin/chromium")
ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "test-artifacts"
WEB = ROOT / "web"
WALL_RGB = (0x9C, 0x5B, 0x34)  # web/dashboard.js COLOURS.wall
MOVER_RGB = (0x8E, 0x24, 0xAA)  # COLOURS.mover
TRACK_RGB = (0x00, 0xAC, 0xC1)  # COLOURS.track
COLOUR_TOLERANCE = 8  # per channel
WALL_SAMPLE_STEP = 0.25  # m between samples along a wall's centre line
VIEWPORT = {"width": 1400, "height": 1000}
CHROMIUM_ARGS = [
    "--no-sandbox",
    # WebGL for the viser view without a GPU: ANGLE on SwiftShader, Chromium's CPU renderer
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="Debian's chromium is not installed (.ci/run installs it)"
)


@pytest.fixture(scope="module")
def server() -> Iterator[str]:
    with live_server(speed=20.0, viser=True) as base:
        yield base


def wait_for(predicate, timeout: float, page=None) -> bool:  # type: ignore[no-untyped-def]
    """Poll ``predicate`` for ``timeout`` s. With a ``page``, pause through Playwright: its sync API
    takes in the browser's events (new frames, their URLs) only during its own calls, so a predicate
    that reads ``page.frames`` would otherwise see the same list for ever."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if page is None:
            time.sleep(0.2)
        else:
            page.wait_for_timeout(200)
    return False


def test_click_sets_a_goal_the_robot_reaches_and_a_drag_draws_an_obstacle(server: str) -> None:
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(server + "/")
        page.wait_for_function("document.getElementById('map').width > 0")
        page.wait_for_timeout(1500)  # the first map and state have arrived
        box = page.locator("#map").bounding_box()
        assert box is not None
        world_size = httpx.get(f"{server}/api/world").json()["size"]
        pixel = map_pixel(page, (world_size[0], world_size[1]))

        goal = (2.2, 2.0)  # free floor 1 m ahead of the lab's start
        page.mouse.click(*pixel(*goal))
        reached = wait_for(lambda: httpx.get(f"{server}/api/state").json()["status"] == "reached", 60)
        page.screenshot(path=str(ARTIFACTS / "dashboard_goal_reached.png"))
        state = httpx.get(f"{server}/api/state").json()
        assert reached, f"the robot did not reach the goal: {state['status']}"
        assert state["goal"] == pytest.approx(list(goal), abs=0.05)
        assert abs(state["pose"]["x"] - goal[0]) < 0.2 and abs(state["pose"]["y"] - goal[1]) < 0.2
        page.wait_for_function("document.getElementById('status').textContent.startsWith('Reached')")

        before = {o["id"] for o in httpx.get(f"{server}/api/obstacles").json()}
        start, end = pixel(9.0, 2.0), pixel(9.6, 2.8)
        page.mouse.move(*start)
        page.mouse.down()
        page.mouse.move((start[0] + end[0]) / 2, (start[1] + end[1]) / 2, steps=4)
        page.mouse.move(*end, steps=4)
        page.mouse.up()
        new = []

        def appeared() -> bool:
            new[:] = [o for o in httpx.get(f"{server}/api/obstacles").json() if o["id"] not in before]
            return bool(new)

        assert wait_for(appeared, 10), "no obstacle was created by the drag"
        page.wait_for_timeout(1500)
        page.screenshot(path=str(ARTIFACTS / "dashboard_obstacle.png"))
        page.screenshot(path=str(WEB / "screenshot.png"))  # the README's
        spec = new[0]["spec"]
        assert spec["type"] == "box"
        assert spec["center"] == pytest.approx([9.3, 2.4], abs=0.1)
        assert spec["size"] == pytest.approx([0.6, 0.8], abs=0.1)
        browser.close()


def grid_share(image_path: Path) -> tuple[float, float]:
    """The fractions of a screenshot's pixels in the occupancy texture's unknown and clear colours
    (nothing else in the viser scene has them)."""
    from server.viz import CLEAR_RGB, UNKNOWN_RGB

    rgb = cv2.imread(str(image_path))[:, :, ::-1].astype(int)

    def share(colour: tuple[int, int, int]) -> float:
        return float((np.abs(rgb - np.array(colour)).max(axis=2) <= 6).mean())

    return share(UNKNOWN_RGB), share(CLEAR_RGB)


def test_the_viser_view_loads_shows_the_grid_and_is_embedded_in_the_dashboard(server: str) -> None:
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    port = httpx.get(f"{server}/api/viewer").json()["viser_port"]
    assert isinstance(port, int) and port > 0
    viser_url = f"http://127.0.0.1:{port}/"
    # software WebGL needs the CPU the 20x simulation would take
    assert httpx.post(f"{server}/api/sim", json={"speed": 1.0}).status_code == 200
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1200, "height": 800})

        page.goto(viser_url)
        page.wait_for_selector("canvas", timeout=60_000)
        shot = ARTIFACTS / "viser.png"

        def grid_seen() -> bool:
            page.screenshot(path=str(shot), timeout=120_000)
            unknown, clear = grid_share(shot)
            return unknown > 0.01 and clear > 0.001

        assert wait_for(grid_seen, 120), f"no occupancy grid on the viser canvas (see {shot})"

        # the same view, embedded in the dashboard once its panel is in view. The frame is made only
        # then (none before), and it loads viser's page; what that page draws is checked above: once
        # the frame is in view, software WebGL holds the page's thread for minutes, so nothing here
        # waits on the frame's content (Playwright's list of frames is kept by the browser).
        page.goto(server + "/")
        page.wait_for_function("document.getElementById('map').width > 0")
        assert page.locator("#viser-frame").count() == 0
        page.locator("#viser").scroll_into_view_if_needed()
        frame = page.locator("#viser-frame")
        frame.wait_for(timeout=20_000)
        assert frame.get_attribute("src") == viser_url
        loaded = wait_for(lambda: any(f.url == viser_url for f in page.frames), 60, page)
        assert loaded, "the frame did not load viser"
        browser.close()


# -- the true world on the map ----------------------------------------------------------------------
def open_dashboard(browser: Any, server: str, scenario: str) -> Any:
    """A page on the dashboard once it has drawn ``scenario``'s true world."""
    page = browser.new_page(viewport=VIEWPORT)
    page.goto(server + "/")
    page.wait_for_function(
        "(name) => { const d = window.spinozaDashboard; const w = d && d.world();"
        " return w && w.scenario === name && document.getElementById('map').width > 0; }",
        arg=scenario,
    )
    return page


def view_bounds(page: Any) -> dict[str, float]:
    """The map canvas's view (m): ``x0``, ``y0`` its lower-left corner, ``widthM``, ``heightM``; it
    spans the world and the robot's map, which grows with what it sees."""
    page.wait_for_function(
        "() => { const d = window.spinozaDashboard, v = d.view(), w = d.world();"
        " return v && w && v.x0 <= 0 && v.y0 <= 0 && v.x0 + v.widthM >= w.size[0]"
        " && v.y0 + v.heightM >= w.size[1]; }"
    )
    view: dict[str, float] = page.evaluate("() => window.spinozaDashboard.view()")
    return view


def map_pixel(page: Any, world_size: tuple[float, float]) -> Any:
    """World (x, y) m -> the screenshot's pixel (column, row) of the map canvas (the view holds the
    world of ``world_size``)."""
    box = page.locator("#map").bounding_box()
    assert box is not None
    view = view_bounds(page)
    assert view["x0"] <= 0 and view["x0"] + view["widthM"] >= world_size[0]
    assert view["y0"] <= 0 and view["y0"] + view["heightM"] >= world_size[1]

    def pixel(x: float, y: float) -> tuple[int, int]:
        return (
            round(box["x"] + (x - view["x0"]) / view["widthM"] * box["width"]),
            round(box["y"] + (view["y0"] + view["heightM"] - y) / view["heightM"] * box["height"]),
        )

    return pixel


def rgb_at(image: np.ndarray, pixel: tuple[int, int]) -> np.ndarray:
    column, row = pixel
    return image[row, column, ::-1].astype(int)  # cv2 reads BGR


def is_colour(image: np.ndarray, pixel: tuple[int, int], rgb: tuple[int, int, int]) -> bool:
    return bool(np.abs(rgb_at(image, pixel) - np.array(rgb)).max() <= COLOUR_TOLERANCE)


def reset(server: str, scenario: str) -> None:
    assert httpx.post(f"{server}/api/reset", json={"scenario": scenario}, timeout=60).status_code == 200


def explore_then_pause(server: str, seconds: float) -> None:
    assert httpx.post(f"{server}/api/sim", json={"running": True, "speed": 10.0}).status_code == 200
    assert httpx.post(f"{server}/api/explore").status_code == 200
    time.sleep(seconds)
    assert httpx.post(f"{server}/api/sim", json={"running": False}).status_code == 200


def test_the_maze_walls_are_drawn_where_the_scenario_has_them(server: str) -> None:
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    reset(server, "maze")
    scenario = load_scenario("maze")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = open_dashboard(browser, server, "maze")
        explore_then_pause(server, 8.0)
        page.wait_for_timeout(2000)  # the map, the state and the images have arrived
        page.screenshot(path=str(WEB / "maze.png"))
        image = cv2.imread(str(WEB / "maze.png"))
        pixel = map_pixel(page, scenario.size)
        page.locator(".images").screenshot(path=str(WEB / "images.png"))  # scrolls: after map_pixel
        samples = []
        for wall in scenario.walls:
            for a, b in zip(wall.points[:-1], wall.points[1:], strict=True):
                steps = max(1, math.ceil(math.dist(a, b) / WALL_SAMPLE_STEP))
                samples += [
                    (a[0] + (b[0] - a[0]) * k / steps, a[1] + (b[1] - a[1]) * k / steps)
                    for k in range(steps + 1)
                ]
        on_walls = [is_colour(image, pixel(x, y), WALL_RGB) for x, y in samples]
        # off the walls: the middles of the 1 m cells of the maze's grid that no wall rectangle covers
        rects = [r for w in scenario.walls for r in geometry.wall_rectangles(w.points, w.thickness)]
        off = [
            (x + 0.5, y + 0.5)
            for x in range(10)
            for y in range(10)
            if not any(
                cv2.pointPolygonTest(r.astype(np.float32), (x + 0.5, y + 0.5), True) > -0.2 for r in rects
            )
        ]
        off_walls = [is_colour(image, pixel(x, y), WALL_RGB) for x, y in off]
        browser.close()
    assert len(samples) > 100 and len(off) > 30
    assert np.mean(on_walls) > 0.9, (
        f"{np.mean(on_walls):.2f} of the wall samples are wall-coloured (see web/maze.png)"
    )
    assert not any(off_walls), "wall colour away from the walls"


def test_the_walkers_are_drawn_where_the_simulation_has_them_and_follow_them(server: str) -> None:
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    reset(server, "people")
    size = tuple(httpx.get(f"{server}/api/world").json()["size"])
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = open_dashboard(browser, server, "people")
        # the robot's tracks of the walkers are drawn over them; this test is of the truth's walkers
        page.uncheck("#show-tracks")
        explore_then_pause(server, 8.0)
        seen = []
        for shot in (WEB / "people.png", ARTIFACTS / "people_later.png"):
            truth = httpx.get(f"{server}/api/world/movers").json()
            assert truth["truth"] is True and len(truth["movers"]) == 4
            centres = [m["center"] for m in truth["movers"]]
            page.wait_for_function(
                "(c) => { const m = window.spinozaDashboard.movers(); return m.length === c.length &&"
                " m.every((w, i) => Math.hypot(w.center[0] - c[i][0], w.center[1] - c[i][1]) < 1e-6); }",
                arg=centres,
            )
            page.wait_for_timeout(1500)
            page.screenshot(path=str(shot))
            image = cv2.imread(str(shot))
            pixel = map_pixel(page, size)
            assert all(is_colour(image, pixel(x, y), MOVER_RGB) for x, y in centres), (
                f"a walker is missing in {shot}"
            )
            seen.append((centres, image, pixel))
            # walk on for a while, then look again
            assert httpx.post(f"{server}/api/sim", json={"running": True}).status_code == 200
            time.sleep(2.0)
            assert httpx.post(f"{server}/api/sim", json={"running": False}).status_code == 200
        browser.close()
    (first, _, _), (later, image, pixel) = seen
    moved = [a for a, b in zip(first, later, strict=True) if math.dist(a, b) > 0.6]
    assert moved, "no walker walked more than 0.6 m"
    assert not any(is_colour(image, pixel(x, y), MOVER_RGB) for x, y in moved), "a walker stayed where it was"


STATUS_CASES = [
    (
        {
            "mode": "done",
            "status": "explored",
            "running": True,
            "metrics": {
                "unknown_left": {
                    "unknown_cells": 12,
                    "too_close_to_obstacles": 9,
                    "enclosed": 3,
                    "unobservable": 0,
                }
            },
        },
        "Explored (12 unknown cells left: 9 too close to obstacles, 3 enclosed)",
    ),
    (
        {
            "mode": "done",
            "status": "explored",
            "running": True,
            "metrics": {"unknown_left": {"unknown_cells": 0}},
        },
        "Explored (no unknown cell left)",
    ),
    (
        {"mode": "idle", "status": "unreachable", "running": True, "goal": [3, 4]},
        "Unreachable: no safe path to the goal (3.00, 4.00) m",
    ),
    (
        {"mode": "idle", "status": "reached", "running": True, "goal": [2.2, 2]},
        "Reached the goal (2.20, 2.00) m",
    ),
    (
        {"mode": "explore", "status": "moving", "running": False},
        "Exploring \u2013 paused: nothing moves until Resume",
    ),
    (
        {"mode": "goto", "status": "moving", "running": False, "goal": [1, 1]},
        "Going to (1.00, 1.00) m \u2013 paused",
    ),
    (
        {"mode": "explore", "status": "moving", "running": True, "metrics": {"explored_fraction": 0.5}},
        "Exploring: 50.0 % explored",
    ),
    (
        {"mode": "idle", "status": "stopped", "running": True, "error": "step failed: ValueError: x"},
        "Stopped by an error: step failed",
    ),
]


def test_the_status_line_says_how_things_ended_and_that_a_pause_holds_everything(server: str) -> None:
    from playwright.sync_api import sync_playwright

    reset(server, "lab")
    assert httpx.post(f"{server}/api/sim", json={"running": False}).status_code == 200
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = open_dashboard(browser, server, "lab")
        for state, expected in STATUS_CASES:
            text = page.evaluate("(s) => window.spinozaDashboard.describe(s).text", state)
            assert text.startswith(expected), (state, text)
        # Explore while paused: the line says paused, and nothing moves
        pose = httpx.get(f"{server}/api/state").json()["pose"]
        page.click("#explore")
        page.wait_for_function("document.getElementById('status').textContent.includes('paused')")
        assert page.locator("#status").text_content().startswith("Exploring \u2013 paused")
        page.wait_for_timeout(1000)
        state = httpx.get(f"{server}/api/state").json()
        assert state["mode"] == "explore" and state["pose"] == pose
        # resumed, it explores
        page.click("#pause")
        page.wait_for_function("document.getElementById('status').textContent.startsWith('Exploring:')")
        browser.close()


def draws_a_state_s_track(page: Any, size: tuple[float, float]) -> None:
    """Shown a state with one moving track (:meth:`server.tracks.track_json`'s fields) in the middle of
    the map, the page draws its ring and its predicted path in the tracks' colour, and nothing of that
    colour 1 m off the track. The simulation must be paused (no newer state overwrites it)."""
    centre, radius, end = (size[0] / 2, size[1] / 2), 0.5, (size[0] / 2 + 1.5, size[1] / 2)
    track = {
        "id": 1,
        "x": centre[0],
        "y": centre[1],
        "vx": 0.75,
        "vy": 0.0,
        "radius": radius,
        "moving": True,
        "settled": False,
        "stamp": 0.0,
        "predicted": [[centre[0] + 0.375 * k, centre[1]] for k in (1, 2, 3)] + [list(end)],
    }
    page.wait_for_function("window.spinozaDashboard.state() !== null")
    page.evaluate(
        "(t) => { const d = window.spinozaDashboard;"
        " d.showState(Object.assign({}, d.state(), {tracks: [t]})); }",
        track,
    )
    page.wait_for_timeout(300)  # the next animation frame has drawn it
    shot = ARTIFACTS / "dashboard_tracks.png"
    page.screenshot(path=str(shot))
    image = cv2.imread(str(shot))
    pixel = map_pixel(page, size)

    def near(x: float, y: float) -> bool:  # the line is 2-3 px wide: any pixel of 3x3 around the point
        column, row = pixel(x, y)
        return any(
            is_colour(image, (column + dc, row + dr), TRACK_RGB) for dc in (-1, 0, 1) for dr in (-1, 0, 1)
        )

    ring = [
        (centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a))
        for a in (1.0, 2.0, 3.0, 4.0, 5.0)
    ]
    assert all(near(x, y) for x, y in ring), f"the track's ring is missing (see {shot})"
    assert near(centre[0] + 1.0, centre[1]) and near(*end), f"the predicted path is missing (see {shot})"
    # the legend's checkbox hides the tracks, and shows them again
    page.uncheck("#show-tracks")
    page.wait_for_timeout(300)
    page.screenshot(path=str(shot))
    image = cv2.imread(str(shot))
    assert not any(near(x, y) for x, y in [*ring, end]), f"tracks drawn though hidden (see {shot})"
    page.check("#show-tracks")
    assert not near(centre[0], centre[1] + 1.0), f"track colour away from the track (see {shot})"


def test_the_map_has_a_scale_bar_of_its_scale_and_draws_the_tracks_of_its_legend(server: str) -> None:
    """One page for both (a browser's start costs seconds): the scale bar, then the tracks."""
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    assert httpx.post(f"{server}/api/sim", json={"running": False}).status_code == 200
    size = httpx.get(f"{server}/api/world").json()["size"]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = open_dashboard(browser, server, httpx.get(f"{server}/api/state").json()["scenario"])
        page.wait_for_selector("#scale-bar:not([hidden])")
        view = view_bounds(page)  # once it holds the world (the paused map keeps it so), the scale holds
        page.wait_for_timeout(200)  # the frame drawn at that view
        metres = float(page.locator("#scale-bar").get_attribute("data-metres") or "nan")
        assert page.locator("#scale-bar-label").text_content() == f"{metres:g} m"
        line = page.locator("#scale-bar-line").bounding_box()
        canvas = page.locator("#map").bounding_box()
        assert line is not None and canvas is not None
        px_per_m = canvas["width"] / view["widthM"]
        assert line["width"] == pytest.approx(metres * px_per_m, abs=1.5)
        assert line["width"] >= 60
        assert page.locator("#legend-track-moving .sw-track").count() == 1
        assert page.locator("#legend-track-standing .sw-track-standing").count() == 1
        draws_a_state_s_track(page, (size[0], size[1]))
        browser.close()
