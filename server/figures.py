"""The dashboard's images of fields, drawn as small figures (BGR uint8, for PNG): a title with the
quantity and its unit, the field in viridis, a colour bar with ticks, and a footer saying what black
means (and a note, when there is one). The colour bars are drawn here, in the PNGs, so that an image
fetched from the API explains itself.

Also the planar-map plot: the planar map's readings in the robot's frame, with range rings labelled
in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

FONT = cv2.FONT_HERSHEY_SIMPLEX
FONT_SCALE = 0.5
SMALL_FONT_SCALE = 0.45
INK = (48, 35, 29)  # BGR: the dashboard's ink colour (#1d2330)
MUTED = (122, 107, 95)  # BGR (#5f6b7a)
PAPER = (255, 255, 255)
NO_VALUE = (0, 0, 0)  # BGR of a pixel with no value (not finite)
VIRIDIS = cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(-1, 1), cv2.COLORMAP_VIRIDIS)[:, 0, :]

IMAGE_HEIGHT = 300  # px: a field is scaled to this height ...
MAX_IMAGE_WIDTH = 400  # px: ... or to this width, whichever is smaller
PAD = 6  # px around the figure
TITLE_HEIGHT = 24  # px above the field
FOOTER_HEIGHT = 22  # px below it
BAR_GAP = 10  # px between the field and the colour bar
BAR_WIDTH = 14  # px
TICK_LENGTH = 4  # px
LABEL_GAP = 3  # px between a tick and its label
SWATCH = 10  # px: the side of the footer's "no value" swatch
TARGET_TICKS = 5
MAX_DECIMALS = 4  # of a tick label

PLANAR_PIXELS = 320  # side of the planar map plot
PLANAR_RANGE = 4.0  # m shown ahead of the robot in the plot
PLANAR_MARGIN = 12  # px between the robot and the bottom edge, and above the farthest ring
PLANAR_RING_GREY = 200
PLANAR_LABEL_GREY = 90
LABEL_OFFSET = 2  # px from the ring to its label
PLANAR_LABEL_BEARING = math.radians(50)  # ring labels this far right of forward: outside the 80-degree view


@dataclass(frozen=True)
class ColourScale:
    """How a field's values become colours: ``low`` .. ``high`` spread over viridis (dark blue to
    yellow), or yellow to dark blue with ``reverse``; values outside are clipped, values that are not
    finite are black and the footer names them ``none_label``."""

    title: str  # the quantity and its unit, e.g. "depth (m)"
    low: float
    high: float
    reverse: bool = False
    none_label: str = "no value"


@dataclass(frozen=True)
class Figure:
    """A drawn figure and where its parts lie (x, y, width, height in px)."""

    image: np.ndarray  # uint8[H, W, 3] BGR
    field_box: tuple[int, int, int, int]
    bar_box: tuple[int, int, int, int]
    ticks: tuple[float, ...]


def nice_step(span: float, target: int = TARGET_TICKS) -> float:
    """The step of 1, 2, 2.5 or 5 times a power of ten nearest (in ratio) to ``span / (target - 1)``."""
    raw = span / max(target - 1, 1) if span > 0 else 1.0
    magnitude = 10.0 ** math.floor(math.log10(raw))
    steps = [m * magnitude for m in (1.0, 2.0, 2.5, 5.0, 10.0)]
    return min(steps, key=lambda s: abs(math.log(s / raw)))


def nice_ticks(low: float, high: float, target: int = TARGET_TICKS) -> list[float]:
    """The multiples of :func:`nice_step` in ``[low, high]``."""
    step = nice_step(high - low, target)
    first = math.ceil(low / step - 1e-9)
    ticks = []
    k = first
    while k * step <= high + 1e-9 * step:
        ticks.append(round(k * step, 10))
        k += 1
    return ticks


def tick_label(value: float, step: float) -> str:
    """``value`` with as many decimals as multiples of ``step`` need (2.5 -> one, 0.25 -> two)."""
    decimals = 0
    while decimals < MAX_DECIMALS and abs(step * 10**decimals - round(step * 10**decimals)) > 1e-6:
        decimals += 1
    return f"{value:.{decimals}f}"


def colour_indices(values: np.ndarray, scale: ColourScale) -> np.ndarray:
    """Each value's index in :data:`VIRIDIS` (int16[...]), -1 where it is not finite."""
    high = scale.high if scale.high > scale.low else scale.low + 1.0
    finite = np.isfinite(values)
    t = np.zeros(values.shape, dtype=np.float64)
    t[finite] = np.clip((values[finite] - scale.low) / (high - scale.low), 0.0, 1.0)
    index = np.rint(t * 255).astype(np.int16)
    if scale.reverse:
        index = 255 - index
    index[~finite] = -1
    return index


def colourise(values: np.ndarray, scale: ColourScale) -> np.ndarray:
    """uint8[H, W, 3] BGR: viridis through ``scale``, :data:`NO_VALUE` where not finite."""
    index = colour_indices(values, scale)
    out = VIRIDIS[np.clip(index, 0, 255)]
    out[index < 0] = NO_VALUE
    return out


def _text_width(text: str, font_scale: float = FONT_SCALE) -> int:
    return int(cv2.getTextSize(text, FONT, font_scale, 1)[0][0])


def _put(image: np.ndarray, text: str, x: int, y: int, colour: tuple[int, int, int], scale: float) -> None:
    cv2.putText(image, text, (x, y), FONT, scale, colour, 1, cv2.LINE_AA)


def figure(values: np.ndarray, scale: ColourScale, note: str | None = None) -> Figure:
    """The field ``values`` (float[H, W], row 0 at the top as shown) as a figure with its colour bar.

    The field is scaled to :data:`IMAGE_HEIGHT` (or :data:`MAX_IMAGE_WIDTH`), nearest-neighbour when
    enlarged, area-averaged when shrunk. The bar's top is ``scale.high`` and its bottom ``scale.low``;
    its ticks are :func:`nice_ticks` labelled without units (the title carries them).
    """
    rows, cols = values.shape
    factor = min(IMAGE_HEIGHT / rows, MAX_IMAGE_WIDTH / cols)
    width, height = max(1, round(cols * factor)), max(1, round(rows * factor))
    interpolation = cv2.INTER_NEAREST if factor >= 1 else cv2.INTER_AREA
    field_image = cv2.resize(colourise(values, scale), (width, height), interpolation=interpolation)

    high = scale.high if scale.high > scale.low else scale.low + 1.0
    ticks = [t for t in nice_ticks(scale.low, high) if scale.low - 1e-9 <= t <= high + 1e-9]
    step = nice_step(high - scale.low)
    labels = [tick_label(t, step) for t in ticks]
    label_width = max((_text_width(label, SMALL_FONT_SCALE) for label in labels), default=0)
    footer = f"black: {scale.none_label}" + (f" - {note}" if note else "")

    bar_x = PAD + width + BAR_GAP
    content_width = bar_x + BAR_WIDTH + TICK_LENGTH + LABEL_GAP + label_width + PAD
    footer_width = PAD + SWATCH + 4 + _text_width(footer, SMALL_FONT_SCALE) + PAD
    total_width = max(content_width, PAD + _text_width(scale.title) + PAD, footer_width)
    total_height = TITLE_HEIGHT + height + FOOTER_HEIGHT + PAD // 2
    image = np.full((total_height, total_width, 3), PAPER, dtype=np.uint8)

    _put(image, scale.title, PAD, TITLE_HEIGHT - 7, INK, FONT_SCALE)
    top = TITLE_HEIGHT
    image[top : top + height, PAD : PAD + width] = field_image

    # the bar: row i shows the value high - (high - low) i / (height - 1)
    levels = high - (high - scale.low) * np.arange(height) / max(height - 1, 1)
    bar_colours = colourise(levels.reshape(-1, 1), ColourScale(scale.title, scale.low, high, scale.reverse))
    image[top : top + height, bar_x : bar_x + BAR_WIDTH] = bar_colours
    cv2.rectangle(image, (bar_x - 1, top - 1), (bar_x + BAR_WIDTH, top + height), MUTED, 1)
    for tick, label in zip(ticks, labels, strict=True):
        y = top + round((high - tick) / (high - scale.low) * (height - 1))
        x0 = bar_x + BAR_WIDTH
        cv2.line(image, (x0, y), (x0 + TICK_LENGTH, y), INK, 1)
        text_height = cv2.getTextSize(label, FONT, SMALL_FONT_SCALE, 1)[0][1]
        baseline = min(max(y + text_height // 2, text_height), total_height - 1)
        _put(image, label, x0 + TICK_LENGTH + LABEL_GAP, baseline, INK, SMALL_FONT_SCALE)

    y_footer = top + height + 5
    cv2.rectangle(image, (PAD, y_footer), (PAD + SWATCH, y_footer + SWATCH), NO_VALUE, -1)
    _put(image, footer, PAD + SWATCH + 4, y_footer + SWATCH, MUTED, SMALL_FONT_SCALE)
    return Figure(image, (PAD, top, width, height), (bar_x, top, BAR_WIDTH, height), tuple(ticks))


# -- the planar map plot ---------------------------------------------------------------------------
def planar_scale() -> float:
    """px per m of :func:`planar_plot`."""
    return (PLANAR_PIXELS - 2 * PLANAR_MARGIN) / PLANAR_RANGE


def planar_origin() -> tuple[int, int]:
    """The robot's pixel in :func:`planar_plot` (bottom centre)."""
    return PLANAR_PIXELS // 2, PLANAR_PIXELS - PLANAR_MARGIN


def ring_label_position(radius_m: float) -> tuple[int, int]:
    """Where the label of the ring of ``radius_m`` starts (its text's lower left corner, px): on the
    ring at :data:`PLANAR_LABEL_BEARING` right of forward, or nearer forward where that lies outside
    the plot."""
    ox, oy = planar_origin()
    radius = radius_m * planar_scale()
    room = PLANAR_PIXELS - 2 * LABEL_OFFSET - _text_width(f"{radius_m:g} m", SMALL_FONT_SCALE) - ox
    bearing = min(PLANAR_LABEL_BEARING, math.asin(min(1.0, room / radius)))
    x = round(ox + radius * math.sin(bearing)) + LABEL_OFFSET
    return x, round(oy - radius * math.cos(bearing)) - LABEL_OFFSET


def planar_plot(forward: np.ndarray, left: np.ndarray) -> np.ndarray:
    """Top-down plot of planar-map readings (``forward``, ``left``: m in the robot frame) as uint8 grey:
    the robot at the bottom centre facing up, range rings every metre labelled ``1 m``, ``2 m``, ..."""
    side = PLANAR_PIXELS
    image = np.full((side, side), 255, dtype=np.uint8)
    scale = planar_scale()
    origin = planar_origin()
    rings = range(1, int(PLANAR_RANGE) + 1)
    for r in rings:
        cv2.circle(image, origin, int(r * scale), PLANAR_RING_GREY, 1, cv2.LINE_AA)
    cv2.circle(image, origin, 5, 0, -1, cv2.LINE_AA)
    cv2.line(image, origin, (origin[0], origin[1] - 12), 0, 2)
    us = np.rint(origin[0] - left * scale).astype(int)
    vs = np.rint(origin[1] - forward * scale).astype(int)
    inside = (us >= 0) & (us < side) & (vs >= 0) & (vs < side)
    for u, v in zip(us[inside], vs[inside], strict=True):
        cv2.circle(image, (int(u), int(v)), 2, 0, -1)
    for r in rings:
        x, y = ring_label_position(r)
        cv2.putText(image, f"{r} m", (x, y), FONT, SMALL_FONT_SCALE, PLANAR_LABEL_GREY, 1, cv2.LINE_AA)
    return image
