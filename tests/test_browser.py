"""A real browser on the dashboard: Debian's headless Chromium driven by Playwright (no browser
download: ``executable_path`` is /usr/bin/chromium, which ``.ci/run`` installs with apt-get).

Loads the dashboard of a live server (uvicorn on a free loopback port, simulation at 20x, viser on
another free port), clicks the map to set a goal and sees the robot reach it, draws a box by dragging
and finds it in ``GET /api/obstacles``; then loads the viser page and finds the occupancy grid's
colours on its canvas. Screenshots go to ``test-artifacts/``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
from conftest import live_server

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"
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


def wait_for(predicate, timeout: float) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.2)
    return False


def test_click_sets_a_goal_the_robot_reaches_and_a_drag_draws_an_obstacle(server: str) -> None:
    from playwright.sync_api import sync_playwright

    ARTIFACTS.mkdir(exist_ok=True)
    size = httpx.get(f"{server}/api/map").json()
    width_m, height_m = size["width"] * size["resolution"], size["height"] * size["resolution"]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(server + "/")
        page.wait_for_function("document.getElementById('map').width > 0")
        page.wait_for_timeout(1500)  # the first map and state have arrived
        box = page.locator("#map").bounding_box()
        assert box is not None

        def pixel(x: float, y: float) -> tuple[float, float]:
            return box["x"] + x / width_m * box["width"], box["y"] + (height_m - y) / height_m * box["height"]

        goal = (2.2, 2.0)  # free floor 1 m ahead of the lab's start
        page.mouse.click(*pixel(*goal))
        reached = wait_for(lambda: httpx.get(f"{server}/api/state").json()["status"] == "reached", 60)
        page.screenshot(path=str(ARTIFACTS / "dashboard_goal_reached.png"))
        state = httpx.get(f"{server}/api/state").json()
        assert reached, f"the robot did not reach the goal: {state['status']}"
        assert state["goal"] == pytest.approx(list(goal), abs=0.05)
        assert abs(state["pose"]["x"] - goal[0]) < 0.2 and abs(state["pose"]["y"] - goal[1]) < 0.2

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
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000})

        page.goto(viser_url)
        page.wait_for_selector("canvas", timeout=60_000)
        shot = ARTIFACTS / "viser.png"

        def grid_seen() -> bool:
            page.screenshot(path=str(shot))
            unknown, clear = grid_share(shot)
            return unknown > 0.01 and clear > 0.001

        assert wait_for(grid_seen, 60), f"no occupancy grid on the viser canvas (see {shot})"

        # the same view, embedded in the dashboard: the frame holds viser's client and its canvas
        # (no screenshot of it: software WebGL in a frame makes page screenshots take minutes)
        page.goto(server + "/")
        frame = page.locator("#viser-frame")
        frame.wait_for(timeout=20_000)
        assert frame.get_attribute("src") == viser_url
        frame.scroll_into_view_if_needed()
        page.frame_locator("#viser-frame").locator("canvas").first.wait_for(timeout=60_000)
        browser.close()
