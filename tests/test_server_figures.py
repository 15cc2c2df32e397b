"""The dashboard's images of fields: viridis with a colour bar, ticks and units drawn in the PNG; the
planar plot's range rings labelled in metres; a cost image that is not black while idle."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import cv2
import numpy as np
import pytest
from fastapi.testclient import TestClient

from server import figures
from server.app import create_app
from server.runner import DEPTH_RANGE, Runner, field_figure

WHITE = 255


def decode(png: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(png, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    assert image is not None
    return image


def viridis_index(pixel: np.ndarray) -> int:
    """The index of the viridis colour nearest to a BGR pixel (and check it is one)."""
    distance = np.abs(figures.VIRIDIS.astype(int) - pixel.astype(int)).sum(axis=1)
    assert distance.min() <= 3, f"{pixel} is no viridis colour"
    return int(distance.argmin())


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app("lab", speed=20)) as c:
        yield c


def runner_of(client: TestClient) -> Runner:
    runner: Runner = client.app.state.runner  # type: ignore[attr-defined]
    return runner


# -- the figure, on a field of known values ---------------------------------------------------------
def test_the_colour_bar_runs_through_viridis_from_high_at_the_top_to_low_at_the_bottom() -> None:
    values = np.array([[0.0, 1.0], [2.0, np.nan]])
    fig = figures.figure(values, figures.ColourScale("distance (m)", 0.0, 2.0))
    x, y, w, h = fig.bar_box
    column = fig.image[y : y + h, x + w // 2]
    indices = [viridis_index(p) for p in column]
    assert indices[0] == 255 and indices[-1] == 0
    assert all(a >= b for a, b in itertools.pairwise(indices))


def test_a_reversed_bar_puts_the_bright_end_at_the_low_values() -> None:
    fig = figures.figure(np.zeros((4, 4)), figures.ColourScale("depth (m)", 0.0, DEPTH_RANGE, reverse=True))
    x, y, w, h = fig.bar_box
    assert viridis_index(fig.image[y, x + w // 2]) == 0  # far: dark
    assert viridis_index(fig.image[y + h - 1, x + w // 2]) == 255  # near: bright


def test_the_field_is_drawn_in_viridis_and_black_where_it_has_no_value() -> None:
    values = np.array([[0.0, 1.0], [2.0, np.nan]])
    fig = figures.figure(values, figures.ColourScale("distance (m)", 0.0, 2.0))
    x, y, w, h = fig.field_box

    def centre(row: int, col: int) -> np.ndarray:
        return fig.image[y + (2 * row + 1) * h // 4, x + (2 * col + 1) * w // 4]

    assert viridis_index(centre(0, 0)) == 0
    assert viridis_index(centre(0, 1)) == 128
    assert viridis_index(centre(1, 0)) == 255
    assert centre(1, 1).tolist() == list(figures.NO_VALUE)


def test_every_tick_has_a_label_beside_the_bar() -> None:
    fig = figures.figure(np.zeros((120, 128)), figures.ColourScale("depth (m)", 0.0, DEPTH_RANGE))
    assert fig.ticks == (0.0, 2.0, 4.0, 6.0)
    x, y, w, h = fig.bar_box
    label_x = x + w + figures.TICK_LENGTH + figures.LABEL_GAP
    for tick in fig.ticks:
        row = y + round((DEPTH_RANGE - tick) / DEPTH_RANGE * (h - 1))
        label = fig.image[max(0, row - 6) : row + 6, label_x : label_x + 12]
        assert (label < WHITE - 60).any(), f"no label at tick {tick}"


def test_the_title_carries_the_unit() -> None:
    blank = figures.figure(np.zeros((10, 10)), figures.ColourScale("", 0.0, 1.0))
    titled = figures.figure(np.zeros((10, 10)), figures.ColourScale("depth (m)", 0.0, 1.0)).image
    band = (slice(0, figures.TITLE_HEIGHT - 2), slice(0, blank.bar_box[0]))  # above the field
    assert (blank.image[band] == WHITE).all() and (titled[band] < WHITE - 60).any()


def test_nice_ticks_and_their_labels() -> None:
    assert figures.nice_ticks(0.0, 10.2) == [0.0, 2.5, 5.0, 7.5, 10.0]
    assert [figures.tick_label(t, 2.5) for t in (0.0, 2.5)] == ["0.0", "2.5"]
    assert figures.nice_ticks(1.0, 8.0) == [2.0, 4.0, 6.0, 8.0]
    assert figures.tick_label(4.0, 2.0) == "4"


# -- the planar plot ---------------------------------------------------------------------------------
def test_the_planar_plots_rings_are_labelled_in_metres() -> None:
    plot = figures.planar_plot(np.zeros(0), np.zeros(0))
    no_labels = plot.copy()
    for r in range(1, int(figures.PLANAR_RANGE) + 1):
        x, y = figures.ring_label_position(r)
        (width, height), _ = cv2.getTextSize(f"{r} m", figures.FONT, figures.SMALL_FONT_SCALE, 1)
        assert x >= 0 and x + width < figures.PLANAR_PIXELS and height <= y < figures.PLANAR_PIXELS
        box = plot[y - height : y + 1, x : x + width]
        assert (box <= figures.PLANAR_LABEL_GREY + 20).sum() >= 10, f"no '{r} m' label"
        no_labels[y - height : y + 1, x : x + width] = WHITE
    assert (no_labels >= figures.PLANAR_RING_GREY - 40).mean() > 0.99  # only rings and the robot otherwise


# -- the images the API serves -----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["depth", "distance", "cost"])
def test_the_field_images_are_viridis_figures_with_a_colour_bar(client: TestClient, name: str) -> None:
    client.post("/api/reset", json={"scenario": "lab"})
    client.post("/api/goal", json={"x": 2.2, "y": 2.0})
    image = decode(client.get(f"/api/images/{name}.png").content)
    assert image.ndim == 3 and image.shape[2] == 3
    values, scale, note = field_figure(name, runner_of(client).published())
    fig = figures.figure(values, scale, note)
    x, y, w, h = fig.bar_box
    assert image.shape == fig.image.shape
    column = image[y : y + h, x + w // 2]
    ends = {viridis_index(column[0]), viridis_index(column[-1])}
    assert ends == {0, 255}
    assert scale.title.endswith("(m)") or scale.title.endswith("(weighted m)")


def test_the_cost_image_is_not_black_while_idle(client: TestClient) -> None:
    client.post("/api/reset", json={"scenario": "lab"})
    state = client.get("/api/state").json()
    assert state["mode"] == "idle"
    data = runner_of(client).published()
    assert data.wave is None
    values, scale, note = field_figure("cost", data)
    assert scale.title.startswith("no plan") and note is not None
    image = decode(client.get("/api/images/cost.png").content)
    x, y, w, h = figures.figure(values, scale, note).field_box
    field = image[y : y + h, x : x + w]
    lit = (field.max(axis=2) > 0).mean()
    assert lit > 0.5, f"only {lit:.2f} of the idle cost image is not black"
    # what it shows: the planner's multiplier alpha(o), 1 far from obstacles
    assert np.nanmin(values[np.isfinite(values)]) == 1.0
