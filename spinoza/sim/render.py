"""The trinocular camera rig and its renderer (DESIGN 3, "Cameras and rendering").

Three cameras as on Spinoza: the reference (right) camera, one ``baseline`` to its left and one
``baseline`` above it, ``camera_height`` above the floor, 80 degrees horizontal field of view. Each
renders a grey 128x120 image of the world's textured extrusions, floor (optionally mirror-like, the
paper's linoleum) and ceiling, anti-aliased by ``supersample`` x ``supersample`` box filtering on top
of mip-mapped textures, then adds its own gain and noise. The renderer also returns every pixel's true
depth and the reference camera's true disparity ``f * b / Z``; that truth is for metrics and tests only.

Frames and conventions:

* Robot frame: x forward, y left, z up, origin on the floor under the robot's centre of rotation.
* Camera frame (OpenCV): x right, y down, z forward; pixel centres at integer coordinates, so the
  principal point of an ideal 128x120 camera is (63.5, 59.5).
* ``depth`` is Z along the camera's optical axis in metres (``inf`` where no surface is seen).
* The views' pixel offsets per unit disparity (DESIGN 3): ``ref(x, y) ~ left(x + d, y) ~ top(x, y + d)``.

How it works: every camera is rendered as a *level* pinhole camera (optical axis horizontal), where
all pixels of one image column share one azimuth. So each column is a single 2-D ray cast against
the world's outlines, giving the ordered intervals where the ray is inside a solid; each pixel of the
column then walks those intervals with its own slope to find the face, top, floor or ceiling it sees.
A solid spans the heights ``[base, height]`` (:class:`~spinoza.sim.world.Solid`; a table's top has
``base`` > 0): a ray that passes below its base or above its top goes on to what lies behind, its top
is seen from above and its underside (at ``base``, shaded :data:`UNDERSIDE_SHADE`) from below; only
a solid from the floor to the ceiling hides everything behind it (the cast of a column stops there).
A camera that is tilted is rendered through the level camera and a remap: a rotation about the
optical centre is an exact homography, so nothing is approximated but the resampling. A raw camera
(:func:`make_raw_rig`: 320x240, lens distortion, misalignment) is rendered the same way: the level
camera, at the lens's central pixel density and adaptively supersampled, is resampled bilinearly
along each raw pixel's undistorted ray (measured: the target's corners found in these images sit
within 0.1 px RMS of the true lens's projection). For a raw rig ``RigFrame.disparity`` is
``f b / Z`` of the raw reference camera, indicative only; the truth in the rectified camera comes
from :func:`spinoza.perception.calibration.rectify_frame`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cv2
import numba
import numpy as np

from spinoza.conventions import CAMERA_NAMES
from spinoza.geometry import Pose2
from spinoza.sim import textures
from spinoza.sim.scenario import RigSpec, TextureSpec
from spinoza.sim.world import Solid, WorldSnapshot

"""Pixel offset per unit disparity of each non-reference view: ``ref(x, y) ~ view(x + ox d, y + oy d)``."""

LIGHT_DIRECTION = (0.6, 0.8)  # horizontal direction towards the key light (unit vector)
FACE_AMBIENT, FACE_DIFFUSE = 0.72, 0.28
TOP_SHADE, FLOOR_SHADE, CEILING_SHADE = 1.0, 0.9, 1.05
UNDERSIDE_SHADE = 0.55  # the underside of a raised solid (a table's top) faces the floor, away from the light
MIN_COS_INCIDENCE = 0.05  # clamps the texture footprint on grazing surfaces
MAX_HITS_PER_COLUMN = 512


@dataclass(frozen=True)
class RigConfig:
    """The rig's parameters (defaults: DESIGN 3 and the paper).

    baseline (m) between reference and left, and reference and top; camera_height (m) of the
    reference camera's centre above the floor; tilt (rad, positive looks down); hfov_deg (deg);
    image_size (width, height) px; noise_sigma (grey levels); gains of (ref, left, top);
    forward_offset (m) of the optical centres ahead of the robot's centre; supersample (odd).

    The raw cameras (:func:`make_raw_rig`, used when ``model`` is ``"raw"``): ``raw_size`` (width,
    height) px; ``raw_supersample`` (odd) the adaptive supersampling of the level image they are
    resampled from (1: none; the rectification's area average antialiases); ``raw_focal`` (px)
    the nominal focal length; ``distortion`` the nominal OpenCV
    coefficients (k1, k2, p1, p2, k3); each camera's misalignment is drawn from ``rig_seed``: a
    rotation of up to ``misalignment_deg`` (deg) about a random axis, an offset of up to
    ``offset_mm`` (mm) of its optical centre, a principal-point offset of up to
    ``principal_offset_px`` (px) per axis, and +-1 % on the focal length and +-5 % on each
    distortion coefficient (no two lenses are alike). :func:`make_rig` ignores these fields: it
    is the ideal rig, and the rectified geometry the stereo stage sees.
    """

    baseline: float = 0.10
    camera_height: float = 0.80
    tilt: float = 0.0
    hfov_deg: float = 80.0
    image_size: tuple[int, int] = (128, 120)
    noise_sigma: float = 1.5
    gains: tuple[float, float, float] = (1.0, 0.96, 1.04)
    forward_offset: float = 0.0
    supersample: int = 3
    raw_supersample: int = 1
    model: str = "ideal"
    raw_size: tuple[int, int] = (320, 240)
    raw_focal: float = 165.0
    distortion: tuple[float, float, float, float, float] = (-0.30, 0.09, 0.0008, -0.0006, 0.0)
    misalignment_deg: float = 1.0
    offset_mm: float = 2.0
    principal_offset_px: float = 4.0
    rig_seed: int = 1

    @staticmethod
    def from_spec(spec: RigSpec) -> RigConfig:
        return RigConfig(**spec.model_dump())


@dataclass(frozen=True)
class Camera:
    """A pinhole camera of the rig.

    ``position`` (m) of the optical centre in the robot frame; ``R_robot_camera`` float64[3, 3] maps
    camera-frame directions to robot-frame directions; intrinsics in pixels.
    """

    name: str
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    position: tuple[float, float, float]
    R_robot_camera: np.ndarray
    gain: float
    noise_sigma: float
    dist: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def distorted(self) -> bool:
        return any(k != 0.0 for k in self.dist)

    @property
    def K(self) -> np.ndarray:  # noqa: N802 (the conventional name of the intrinsic matrix)
        """The 3x3 intrinsic matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def project(self, points_robot: np.ndarray) -> np.ndarray:
        """Pixel coordinates float64[N, 2] of robot-frame points float64[N, 3] (m), through the lens
        distortion if any."""
        p = (np.asarray(points_robot, dtype=float) - np.asarray(self.position)) @ self.R_robot_camera
        if self.distorted:
            zero = np.zeros(3)
            pixels, _ = cv2.projectPoints(p.reshape(-1, 1, 3), zero, zero, self.K, np.asarray(self.dist))
            return np.asarray(pixels, dtype=float).reshape(-1, 2)
        return np.stack(
            [self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy], axis=1
        )


# Camera axes (x right, y down, z forward) in robot axes (x forward, y left, z up), for a level camera.
_R_ROBOT_LEVEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class Rig:
    """The three cameras, in the order of :data:`CAMERA_NAMES`, with the rig's configuration."""

    config: RigConfig
    cameras: tuple[Camera, Camera, Camera]

    def camera(self, name: str) -> Camera:
        return self.cameras[CAMERA_NAMES.index(name)]

    @property
    def focal(self) -> float:
        """The reference camera's focal length (px), the ``f`` of ``d = f b / Z``."""
        return self.cameras[0].fx


def make_rig(config: RigConfig = RigConfig()) -> Rig:
    """The ideal rectified rig: identical intrinsics, parallel optical axes, exact baselines."""
    width, height = config.image_size
    f = (width / 2.0) / math.tan(math.radians(config.hfov_deg) / 2.0)
    c, s = math.cos(config.tilt), math.sin(config.tilt)
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])  # about camera x: positive looks down
    R = _R_ROBOT_LEVEL @ tilt
    b, h, fo = config.baseline, config.camera_height, config.forward_offset
    positions = {"ref": (fo, -b / 2, h), "left": (fo, b / 2, h), "top": (fo, -b / 2, h + b)}
    cams = tuple(
        Camera(
            name,
            width,
            height,
            f,
            f,
            (width - 1) / 2.0,
            (height - 1) / 2.0,
            positions[name],
            R,
            gain,
            config.noise_sigma,
        )
        for name, gain in zip(CAMERA_NAMES, config.gains, strict=True)
    )
    return Rig(config, (cams[0], cams[1], cams[2]))


def _rotation(rng: np.random.Generator, max_angle: float) -> np.ndarray:
    """A rotation by up to ``max_angle`` rad about a uniformly random axis."""
    axis = rng.normal(size=3)
    rvec = axis / np.linalg.norm(axis) * rng.uniform(0.0, max_angle)
    return np.asarray(cv2.Rodrigues(rvec)[0])


def make_raw_rig(config: RigConfig = RigConfig()) -> Rig:
    """The physical rig: ``raw_size`` cameras with lens distortion and a small misalignment each,
    drawn from ``config.rig_seed`` (one physical robot, one rig, whatever the run's seed).

    This is the truth the renderer draws; the robot only knows what calibration recovers of it.
    """
    ideal = make_rig(config)
    rng = np.random.default_rng(config.rig_seed)
    width, height = config.raw_size
    cams = []
    for cam in ideal.cameras:
        R_mis = _rotation(rng, math.radians(config.misalignment_deg))
        direction = rng.normal(size=3)
        offset = direction / np.linalg.norm(direction) * rng.uniform(0.0, config.offset_mm / 1000.0)
        principal = rng.uniform(-config.principal_offset_px, config.principal_offset_px, 2)
        fx = config.raw_focal * (1.0 + rng.uniform(-0.01, 0.01))
        fy = fx * (1.0 + rng.uniform(-0.002, 0.002))
        dist = np.asarray(config.distortion) * (1.0 + rng.uniform(-0.05, 0.05, 5))
        cams.append(
            dataclasses.replace(
                cam,
                width=width,
                height=height,
                fx=float(fx),
                fy=float(fy),
                cx=(width - 1) / 2.0 + float(principal[0]),
                cy=(height - 1) / 2.0 + float(principal[1]),
                position=tuple(float(v) for v in np.asarray(cam.position) + offset),  # type: ignore[arg-type]
                R_robot_camera=cam.R_robot_camera @ R_mis,
                dist=tuple(float(k) for k in dist),
            )
        )
    return Rig(config, (cams[0], cams[1], cams[2]))


def undistorted(cam: Camera, pixels: np.ndarray) -> np.ndarray:
    """Normalised ideal coordinates float64[N, 2] (x / z, y / z in the camera frame) of the pixel
    coordinates float64[N, 2] of ``cam``, inverting its distortion to 1e-10 px."""
    pts = np.ascontiguousarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    if not cam.distorted:
        return (pts.reshape(-1, 2) - [cam.cx, cam.cy]) / [cam.fx, cam.fy]
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
    out = cv2.undistortPoints(pts, cam.K, np.asarray(cam.dist), criteria=criteria)
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


@dataclass(frozen=True)
class RigFrame:
    """One rendered rig frame.

    ``images``: uint8[H, W] per camera name; ``depth``: float32[H, W] true Z (m) per camera name;
    ``disparity``: float32[H, W] the reference camera's true disparity f b / Z (px, NaN where no
    surface); ``T_world_robot``: the true pose the frame was rendered from.
    """

    images: dict[str, np.ndarray]
    depth: dict[str, np.ndarray]
    disparity: np.ndarray
    T_world_robot: Pose2


INDEX_CELL = 1.0  # m: side of the uniform grid that indexes static edges and circles for ray casting
INDEX_MAX_CELLS = 1 << 18  # the cell side grows for worlds that would need more cells
HIT_FIELDS = 5  # t, solid, u, shade, |cos| per ray hit
IV_FIELDS = 6  # t_in, t_out, solid, u, shade, |cos| per interval inside a solid


@dataclass(frozen=True)
class _Scene:
    """The world flattened into arrays for the kernel.

    edges: float64[E, 4] x0, y0, x1, y1 (m) of counter-clockwise outlines; edge_solid int64[E];
    edge_u0 float64[E] arc length of each edge's start along its outline (m); circles float64[C, 3]
    cx, cy, r (m); circle_solid int64[C]; solid_height float64[S] (m); solid_texture float64[S, 5]
    (texture index, tile side m, contrast, mean grey, tile mean grey); solid_base float64[S] (m, the
    bottom of each solid, 0 for those standing on the floor). The first ``n_indexed_edges``
    edges and ``n_indexed_circles`` circles (the static world) are found through the grid index
    (grid = x0, y0, cell, nx, ny; cell_start int64[nx*ny + 1]; cell_items int64[K], an edge's index
    or E + a circle's index); the rest (movers) are tested by every ray.
    """

    edges: np.ndarray
    edge_solid: np.ndarray
    edge_u0: np.ndarray
    circles: np.ndarray
    circle_solid: np.ndarray
    solid_height: np.ndarray
    solid_texture: np.ndarray
    n_indexed_edges: int
    n_indexed_circles: int
    grid: np.ndarray
    cell_start: np.ndarray
    cell_items: np.ndarray
    solid_base: np.ndarray

    def kernel_args(self) -> tuple[object, ...]:
        return (
            self.edges, self.edge_solid, self.edge_u0, self.circles, self.circle_solid, self.solid_height,
            self.solid_texture, self.n_indexed_edges, self.n_indexed_circles, self.grid, self.cell_start,
            self.cell_items, self.solid_base,
        )  # fmt: skip


def _texture_row(spec: TextureSpec, atlas: textures.TextureAtlas) -> list[float]:
    index = atlas.index(spec.name)
    tile = spec.scale if spec.scale is not None else float(atlas.tile_metres[index])
    mean = spec.brightness * 255.0 if spec.brightness is not None else float(atlas.mean[index])
    return [float(index), tile, spec.contrast, mean, float(atlas.mean[index])]


@dataclass(frozen=True)
class _Geometry:
    edges: np.ndarray
    edge_solid: np.ndarray
    edge_u0: np.ndarray
    circles: np.ndarray
    circle_solid: np.ndarray
    heights: np.ndarray
    texture: np.ndarray
    bases: np.ndarray


def _geometry(
    solids: list[Solid] | tuple[Solid, ...], atlas: textures.TextureAtlas, first: int = 0
) -> _Geometry:
    edges, edge_solid, edge_u0 = [], [], []
    circles: list[tuple[float, float, float]] = []
    circle_solid: list[int] = []
    for index, solid in enumerate(solids, start=first):
        if solid.outline is None:
            circles.append((solid.center[0], solid.center[1], solid.radius))
            circle_solid.append(index)
            continue
        a = solid.outline
        b = np.roll(a, -1, axis=0)
        lengths = np.hypot(*(b - a).T)
        edges.append(np.hstack([a, b]))
        edge_solid.append(np.full(len(a), index, dtype=np.int64))
        edge_u0.append(np.concatenate([[0.0], np.cumsum(lengths)[:-1]]))
    return _Geometry(
        edges=np.vstack(edges) if edges else np.zeros((0, 4)),
        edge_solid=np.concatenate(edge_solid) if edge_solid else np.zeros(0, dtype=np.int64),
        edge_u0=np.concatenate(edge_u0) if edge_u0 else np.zeros(0),
        circles=np.array(circles, dtype=float).reshape(-1, 3),
        circle_solid=np.array(circle_solid, dtype=np.int64),
        heights=np.array([s.height for s in solids], dtype=float),
        texture=np.array([_texture_row(s.texture, atlas) for s in solids], dtype=float).reshape(-1, 5),
        bases=np.array([s.base for s in solids], dtype=float),
    )


def _grid_index(static: _Geometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bucket the static edges and circles into a uniform grid (see :class:`_Scene`)."""
    lo_e = np.minimum(static.edges[:, :2], static.edges[:, 2:])
    hi_e = np.maximum(static.edges[:, :2], static.edges[:, 2:])
    lo_c = static.circles[:, :2] - static.circles[:, 2:3]
    hi_c = static.circles[:, :2] + static.circles[:, 2:3]
    lo, hi = np.vstack([lo_e, lo_c]), np.vstack([hi_e, hi_c])
    if len(lo) == 0:
        return np.array([0.0, 0.0, 1.0, 1.0, 1.0]), np.zeros(2, dtype=np.int64), np.zeros(0, dtype=np.int64)
    pad = 1e-6  # items touching a cell boundary are listed on both sides
    origin = lo.min(axis=0) - 2 * pad
    span = hi.max(axis=0) + 2 * pad - origin
    cell = max(INDEX_CELL, float(np.sqrt(span[0] * span[1] / INDEX_MAX_CELLS)))
    nx, ny = (int(v) for v in np.maximum(np.ceil(span / cell), 1))
    c0 = np.clip(np.floor((lo - pad - origin) / cell).astype(np.int64), 0, [nx - 1, ny - 1])
    c1 = np.clip(np.floor((hi + pad - origin) / cell).astype(np.int64), 0, [nx - 1, ny - 1])
    counts = (c1[:, 0] - c0[:, 0] + 1) * (c1[:, 1] - c0[:, 1] + 1)
    item = np.repeat(np.arange(len(lo)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    k = np.arange(len(item)) - first
    width = (c1[:, 0] - c0[:, 0] + 1)[item]
    cx = c0[item, 0] + k % width
    cy = c0[item, 1] + k // width
    cells = cy * nx + cx
    order = np.argsort(cells, kind="stable")
    cell_start = np.zeros(nx * ny + 1, dtype=np.int64)
    np.add.at(cell_start, cells + 1, 1)
    return (
        np.array([origin[0], origin[1], cell, nx, ny], dtype=float),
        np.cumsum(cell_start),
        item[order].astype(np.int64),
    )


def _scene(static: _Geometry, index: tuple[np.ndarray, np.ndarray, np.ndarray], movers: _Geometry) -> _Scene:
    n_static = len(static.heights)
    circle_items = static.circles.shape[0]
    grid, cell_start, cell_items = index
    # circle items are numbered after all edges (static and mover), so renumber them
    n_edges = static.edges.shape[0] + movers.edges.shape[0]
    items = np.where(
        cell_items >= static.edges.shape[0], cell_items - static.edges.shape[0] + n_edges, cell_items
    )
    return _Scene(
        edges=np.vstack([static.edges, movers.edges]),
        edge_solid=np.concatenate([static.edge_solid, movers.edge_solid + n_static]),
        edge_u0=np.concatenate([static.edge_u0, movers.edge_u0]),
        circles=np.vstack([static.circles, movers.circles]),
        circle_solid=np.concatenate([static.circle_solid, movers.circle_solid + n_static]),
        solid_height=np.concatenate([static.heights, movers.heights]),
        solid_texture=np.vstack([static.texture, movers.texture]),
        n_indexed_edges=static.edges.shape[0],
        n_indexed_circles=circle_items,
        grid=grid,
        cell_start=cell_start,
        cell_items=items,
        solid_base=np.concatenate([static.bases, movers.bases]),
    )


@numba.njit(cache=True, inline="always")
def _shade_sample(atlas, tex, i, u, v, footprint, shade):
    """Grey of texture row ``tex[i]`` (index, tile m, contrast, mean, tile mean) at (u, v) m, x ``shade``."""
    texels, level_offset, level_size, n_levels = atlas
    value = textures.sample_texel(
        texels, level_offset, level_size, n_levels, int(tex[i, 0]), u, v, footprint, tex[i, 1]
    )
    return shade * (tex[i, 3] + tex[i, 2] * (value - tex[i, 4]))


@numba.njit(cache=True, inline="always")
def _insert_hit(hits, n, t, solid, u, shade, cos_i):
    """Insert a hit into hits[:, :n] kept sorted by t; returns the new count."""
    if n >= hits.shape[1]:
        return n
    k = n
    while k > 0 and hits[0, k - 1] > t:
        for f in range(HIT_FIELDS):
            hits[f, k] = hits[f, k - 1]
        k -= 1
    hits[0, k] = t
    hits[1, k] = solid
    hits[2, k] = u
    hits[3, k] = shade
    hits[4, k] = cos_i
    return n + 1


@numba.njit(cache=True, inline="always")
def _hit_item(item, ox, oy, hx, hy, t_lo, t_hi, scene, light, hits, n):
    """Intersect the ray with one edge or circle; insert hits with t in [t_lo, t_hi)."""
    edges, edge_solid, edge_u0, circles, circle_solid = scene[0], scene[1], scene[2], scene[3], scene[4]
    n_edges = edges.shape[0]
    if item < n_edges:
        ax, ay, bx, by = edges[item, 0], edges[item, 1], edges[item, 2], edges[item, 3]
        ex, ey = bx - ax, by - ay
        denom = hx * ey - hy * ex
        if denom == 0.0:
            return n
        wx, wy = ax - ox, ay - oy
        t = (wx * ey - wy * ex) / denom
        s = (wx * hy - wy * hx) / denom
        if t <= 1e-9 or t < t_lo or t >= t_hi or s < 0.0 or s >= 1.0:
            return n
        elen = math.sqrt(ex * ex + ey * ey)
        nx, ny = ey / elen, -ex / elen  # outward normal of a counter-clockwise outline
        shade = FACE_AMBIENT + FACE_DIFFUSE * max(0.0, nx * light[0] + ny * light[1])
        return _insert_hit(
            hits, n, t, edge_solid[item], edge_u0[item] + s * elen, shade, abs(nx * hx + ny * hy)
        )
    c = item - n_edges
    cx, cy, r = circles[c, 0], circles[c, 1], circles[c, 2]
    wx, wy = ox - cx, oy - cy
    bq = wx * hx + wy * hy
    cq = wx * wx + wy * wy - r * r
    disc = bq * bq - cq
    if disc <= 0.0 or cq <= 0.0:
        return n
    root = math.sqrt(disc)
    for t in (-bq - root, -bq + root):
        if t <= 1e-9 or t < t_lo or t >= t_hi:
            continue
        nx, ny = (ox + t * hx - cx) / r, (oy + t * hy - cy) / r
        shade = FACE_AMBIENT + FACE_DIFFUSE * max(0.0, nx * light[0] + ny * light[1])
        n = _insert_hit(
            hits, n, t, circle_solid[c], r * (math.atan2(ny, nx) + math.pi), shade, abs(nx * hx + ny * hy)
        )
    return n


@numba.njit(cache=True, inline="always")
def _first_blocking(hits, n, solid_height, solid_base, full_height):
    """Distance of the first hit on a solid that stands on the floor and reaches ``full_height``
    (nothing is seen past it; a raised solid, base > 0, lets rays pass below it)."""
    for k in range(n):
        sid = int(hits[1, k])
        if solid_height[sid] >= full_height and solid_base[sid] <= 0.0:
            return hits[0, k]
    return math.inf


@numba.njit(cache=True, inline="always")
def _cast_column(ox, oy, hx, hy, scene, light, full_height, open_interval, hits, iv):
    """Cast one horizontal ray (unit direction hx, hy) and fill ``iv[:, :n]`` with the intervals where
    it is inside a solid, ordered by entry: t_in, t_out (m; inf if the exit lies past the first
    full-height face), solid, the entry face's u (m), shade and |cos| of the horizontal incidence.
    Returns n. Static items come from the grid index by a DDA walk that stops behind the first
    full-height face (of a solid from the floor to ``full_height``); movers are tested directly. The
    ray starts outside every solid."""
    edges, circles, solid_height, solid_base = scene[0], scene[3], scene[5], scene[12]
    n_idx_e, n_idx_c, grid, cell_start, cell_items = scene[7], scene[8], scene[9], scene[10], scene[11]
    n_edges = edges.shape[0]
    n = 0
    for e in range(n_idx_e, n_edges):
        n = _hit_item(e, ox, oy, hx, hy, 0.0, math.inf, scene, light, hits, n)
    for c in range(n_idx_c, circles.shape[0]):
        n = _hit_item(n_edges + c, ox, oy, hx, hy, 0.0, math.inf, scene, light, hits, n)
    gx, gy, cell, nx, ny = grid[0], grid[1], grid[2], int(grid[3]), int(grid[4])
    # clip the ray to the grid's box (slab method)
    t_enter, t_exit = 0.0, math.inf
    for o, h, lo, size in ((ox, hx, gx, nx * cell), (oy, hy, gy, ny * cell)):
        if h == 0.0:
            if o < lo or o >= lo + size:
                t_exit = -1.0
        else:
            ta, tb = (lo - o) / h, (lo + size - o) / h
            t_enter = max(t_enter, min(ta, tb))
            t_exit = min(t_exit, max(ta, tb))
    if cell_items.shape[0] > 0 and t_enter < t_exit:
        t = t_enter
        ix = min(max(math.floor((ox + t * hx - gx) / cell), 0), nx - 1)
        iy = min(max(math.floor((oy + t * hy - gy) / cell), 0), ny - 1)
        step_x = 1 if hx > 0.0 else -1
        step_y = 1 if hy > 0.0 else -1
        t_next_x = (gx + (ix + (1 if hx > 0.0 else 0)) * cell - ox) / hx if hx != 0.0 else math.inf
        t_next_y = (gy + (iy + (1 if hy > 0.0 else 0)) * cell - oy) / hy if hy != 0.0 else math.inf
        dt_x = cell / abs(hx) if hx != 0.0 else math.inf
        dt_y = cell / abs(hy) if hy != 0.0 else math.inf
        t_lo = 0.0
        while True:
            t_hi = min(t_next_x, t_next_y, t_exit)
            c = iy * nx + ix
            for k in range(cell_start[c], cell_start[c + 1]):
                n = _hit_item(cell_items[k], ox, oy, hx, hy, t_lo, t_hi, scene, light, hits, n)
            if t_hi >= t_exit or _first_blocking(hits, n, solid_height, solid_base, full_height) <= t_hi:
                break
            t_lo = t_hi
            if t_next_x < t_next_y:
                ix += step_x
                t_next_x += dt_x
            else:
                iy += step_y
                t_next_y += dt_y
            if ix < 0 or ix >= nx or iy < 0 or iy >= ny:
                break
    # pair each solid's entry with its next exit; ``open_interval`` lists the intervals still open
    # (a few at once), so the work follows the hits, not the number of solids in the world
    n_iv = 0
    n_open = 0
    for k in range(n):
        sid = int(hits[1, k])
        slot = -1
        for j in range(n_open):
            if int(iv[2, open_interval[j]]) == sid:
                slot = j
                break
        if slot < 0:
            iv[0, n_iv] = hits[0, k]
            iv[1, n_iv] = math.inf
            for f in range(1, HIT_FIELDS):
                iv[f + 1, n_iv] = hits[f, k]
            open_interval[n_open] = n_iv
            n_open += 1
            n_iv += 1
        else:
            iv[1, open_interval[slot]] = hits[0, k]
            n_open -= 1
            open_interval[slot] = open_interval[n_open]
    return n_iv


@numba.njit(cache=True, inline="always")
def _shade_ray(slope, pixel_angle, ox, oy, oz, hx, hy, n_iv, iv, scene, planes, atlas):
    """What one ray of a column sees: (grey, horizontal distance m, surface key).

    ``slope`` is dz per horizontal metre; ``pixel_angle`` the angular size of the sample (rad), which
    sets the texture footprint; planes = (floor texture row, reflectivity, ceiling height, ceiling
    texture row). The key tells surfaces apart for edge detection: solid s's face is s, its top s + S,
    the floor 2S (+ 1 + s when it mirrors solid s), the ceiling 3S + 1, the underside of a raised
    solid s 3S + 2 + s, nothing -1.

    A ray meets an interval's entry face when it is between the solid's base and top there; below
    the base it goes on (rising, it may meet the underside within the interval), above the top it
    goes on (falling, it may meet the top). The floor's mirror image walks the intervals the same way
    (faces and undersides; a rising mirrored ray meets no top).
    """
    solid_height, solid_tex, solid_base = scene[5], scene[6], scene[12]
    floor_tex, reflectivity, ceiling_height, ceiling_tex = planes
    n_solids = solid_height.shape[0]
    t_floor = oz / -slope if slope < 0.0 else math.inf
    t_ceiling = (ceiling_height - oz) / slope if slope > 0.0 else math.inf
    t_plane = min(t_floor, t_ceiling)
    secant = math.sqrt(1.0 + slope * slope)
    # the nearest of: a face at an interval's entry, a solid's top seen from above, or a raised
    # solid's underside seen from below (surface 0, 1, 2)
    best_t = t_plane
    best_k = -1
    best_surface = 0
    for k in range(n_iv):
        t_in = iv[0, k]
        if t_in >= best_t:
            break
        sid = int(iv[2, k])
        h = min(solid_height[sid], ceiling_height)
        base = solid_base[sid]
        if base > 0.0:
            if base >= h:
                continue  # above the ceiling: not in the room
            if oz + slope * t_in < base:
                if slope > 0.0:
                    t_under = (base - oz) / slope
                    if t_under < iv[1, k] and t_under < best_t:
                        best_t, best_k, best_surface = t_under, k, 2
                continue
        if oz + slope * t_in <= h:
            best_t, best_k, best_surface = t_in, k, 0
            break
        if slope < 0.0:
            t_top = (h - oz) / slope
            if t_top < iv[1, k] and t_top < best_t:
                best_t, best_k, best_surface = t_top, k, 1
    if best_k >= 0:
        sid = int(iv[2, best_k])
        if best_surface != 0:
            footprint = best_t * secant * pixel_angle / max(abs(slope) / secant, MIN_COS_INCIDENCE)
            shade = TOP_SHADE if best_surface == 1 else UNDERSIDE_SHADE
            value = _shade_sample(atlas, solid_tex, sid, ox + best_t * hx, oy + best_t * hy, footprint, shade)
            return value, best_t, sid + n_solids if best_surface == 1 else 3 * n_solids + 2 + sid
        footprint = best_t * secant * pixel_angle / max(iv[5, best_k] / secant, MIN_COS_INCIDENCE)
        value = _shade_sample(
            atlas, solid_tex, sid, iv[3, best_k], oz + slope * best_t, footprint, iv[4, best_k]
        )
        return value, best_t, sid
    if t_plane == math.inf:
        return floor_tex[0, 3], math.inf, -1
    px, py = ox + t_plane * hx, oy + t_plane * hy
    footprint = t_plane * secant * pixel_angle / max(abs(slope) / secant, MIN_COS_INCIDENCE)
    if t_plane == t_ceiling:
        return (
            _shade_sample(atlas, ceiling_tex, 0, px, py, footprint, CEILING_SHADE),
            t_plane,
            3 * n_solids + 1,
        )
    value = _shade_sample(atlas, floor_tex, 0, px, py, footprint, FLOOR_SHADE)
    key = 2 * n_solids
    if reflectivity > 0.0:
        # the mirrored ray: the same intervals walked with |z|, up to the ceiling's mirror image
        t_top = t_floor + ceiling_height / -slope
        mirrored = -1.0
        t_mirror = t_top
        mirror_k = -1
        mirror_under = False
        for k in range(n_iv):
            t_in = iv[0, k]
            if t_in <= t_floor:
                continue
            if t_in >= t_mirror:
                break
            sid = int(iv[2, k])
            z_in = -(oz + slope * t_in)
            h = min(solid_height[sid], ceiling_height)
            base = solid_base[sid]
            if base > 0.0:
                if base >= h:
                    continue
                if z_in < base:
                    t_under = t_floor + base / -slope
                    if t_under < iv[1, k] and t_under < t_mirror:
                        t_mirror, mirror_k, mirror_under = t_under, k, True
                    continue
            if z_in <= h:
                t_mirror, mirror_k, mirror_under = t_in, k, False
                break
        if mirror_k >= 0:
            sid = int(iv[2, mirror_k])
            if mirror_under:
                mirrored = _shade_sample(
                    atlas, solid_tex, sid, ox + t_mirror * hx, oy + t_mirror * hy,
                    t_mirror * secant * pixel_angle / max(abs(slope) / secant, MIN_COS_INCIDENCE),
                    UNDERSIDE_SHADE,
                )  # fmt: skip
            else:
                mirrored = _shade_sample(
                    atlas, solid_tex, sid, iv[3, mirror_k], -(oz + slope * t_mirror),
                    t_mirror * secant * pixel_angle, iv[4, mirror_k],
                )  # fmt: skip
            key += 1 + sid
        if mirrored < 0.0:
            mirrored = _shade_sample(
                atlas,
                ceiling_tex,
                0,
                ox + t_top * hx,
                oy + t_top * hy,
                t_top * secant * pixel_angle,
                CEILING_SHADE,
            )
        value = (1.0 - reflectivity) * value + reflectivity * mirrored
    return value, t_plane, key


@numba.njit(cache=True, parallel=True, nogil=True)
def _render_level(ox, oy, oz, yaw, xn, yn, px_x, px_y, ss, supersample_all, scene, planes, atlas, light,
                  out_value, out_depth):  # fmt: skip
    """Render level cameras of one heading ``yaw`` rad and one pixel grid, camera ``c`` with optical
    centre (ox[c], oy[c], oz[c]) m (float64[N] each).

    xn: float64[W], yn: float64[H]: normalised coordinates (x - cx) / fx, (y - cy) / fy of the pixel
    centres; px_x, px_y: one pixel in those units. Every pixel centre is shaded once with a
    pixel-sized texture footprint (trilinear mip-mapping prefilters the texture); pixels where the
    surface changes within the 3x3 neighbourhood of their camera's image (or all pixels, with
    ``supersample_all``) are re-shaded as the box mean of ss x ss sub-samples. Writes out_value
    float32[N, H, W] (grey before gain and noise) and out_depth float32[N, H, W] (Z at the pixel
    centre, m; inf where nothing is seen). The cameras' columns share one parallel loop per pass
    (a camera's pixels come out the same whether it is rendered alone or with others).
    """
    n_cams = ox.shape[0]
    n_cols, n_rows = xn.shape[0], yn.shape[0]
    full_height = planes[2]
    key = np.empty((n_cams, n_rows, n_cols), dtype=np.int64)
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    for job in numba.prange(n_cams * n_cols):
        cam, col = job // n_cols, job % n_cols
        cx, cy, cz = ox[cam], oy[cam], oz[cam]
        open_interval = np.empty(MAX_HITS_PER_COLUMN, dtype=np.int64)
        hits = np.empty((HIT_FIELDS, MAX_HITS_PER_COLUMN))
        iv = np.empty((IV_FIELDS, MAX_HITS_PER_COLUMN))
        length = math.sqrt(1.0 + xn[col] * xn[col])
        hx = (cos_yaw + xn[col] * sin_yaw) / length
        hy = (sin_yaw - xn[col] * cos_yaw) / length
        n_iv = _cast_column(cx, cy, hx, hy, scene, light, full_height, open_interval, hits, iv)
        for row in range(n_rows):
            slope = -yn[row] / length
            value, t_hit, k = _shade_ray(
                slope, px_x / length, cx, cy, cz, hx, hy, n_iv, iv, scene, planes, atlas
            )
            out_value[cam, row, col] = value
            out_depth[cam, row, col] = t_hit / length
            key[cam, row, col] = k
    if ss <= 1:
        return
    for job in numba.prange(n_cams * n_cols):
        cam, col = job // n_cols, job % n_cols
        cx, cy, cz = ox[cam], oy[cam], oz[cam]
        edge = np.zeros(n_rows, dtype=np.bool_)
        any_edge = False
        for row in range(n_rows):
            if supersample_all:
                edge[row] = True
            else:
                k0 = key[cam, row, col]
                for dr in range(-1, 2):
                    for dc in range(-1, 2):
                        r2, c2 = row + dr, col + dc
                        if 0 <= r2 < n_rows and 0 <= c2 < n_cols and key[cam, r2, c2] != k0:
                            edge[row] = True
            any_edge = any_edge or edge[row]
        if not any_edge:
            continue
        open_interval = np.empty(MAX_HITS_PER_COLUMN, dtype=np.int64)
        hits = np.empty((HIT_FIELDS, MAX_HITS_PER_COLUMN))
        iv = np.empty((IV_FIELDS, MAX_HITS_PER_COLUMN))
        total = np.zeros(n_rows)
        for i in range(ss):
            x = xn[col] + (i - (ss - 1) / 2.0) / ss * px_x
            length = math.sqrt(1.0 + x * x)
            hx = (cos_yaw + x * sin_yaw) / length
            hy = (sin_yaw - x * cos_yaw) / length
            n_iv = _cast_column(cx, cy, hx, hy, scene, light, full_height, open_interval, hits, iv)
            pixel_angle = px_x / (ss * length)
            for row in range(n_rows):
                if not edge[row]:
                    continue
                for j in range(ss):
                    y = yn[row] + (j - (ss - 1) / 2.0) / ss * px_y
                    slope = -y / length
                    value, _, _ = _shade_ray(
                        slope, pixel_angle, cx, cy, cz, hx, hy, n_iv, iv, scene, planes, atlas
                    )
                    total[row] += value
        for row in range(n_rows):
            if edge[row]:
                out_value[cam, row, col] = total[row] / (ss * ss)


@dataclass(frozen=True)
class _CameraPlan:
    """How one camera is rendered through a level camera.

    xn, yn: float64 normalised coordinates of the level camera's pixel (or sample) centres; px_x, px_y:
    one level pixel in those units; ss: sub-samples per side inside the kernel. For a camera that is
    not level, the level camera samples at ss x the density, and map_x, map_y (float32[H*ss, W*ss])
    give each camera sub-sample's level coordinates, with Z_camera = Z_level * z_scale.
    """

    xn: np.ndarray
    yn: np.ndarray
    px_x: float
    px_y: float
    ss: int
    map_x: np.ndarray | None = None
    map_y: np.ndarray | None = None
    z_scale: np.ndarray | None = None
    subsampled: bool = True
    needed: np.ndarray | None = None
    box: tuple[int, int, int, int] | None = None


def _plan(cam: Camera, ss: int, raw_ss: int, needed: np.ndarray | None = None) -> _CameraPlan:
    R_level_camera = _R_ROBOT_LEVEL.T @ cam.R_robot_camera
    if cam.distorted:
        return _plan_distorted(cam, raw_ss, R_level_camera, needed)
    if np.allclose(R_level_camera, np.eye(3), atol=1e-12):
        xn = (np.arange(cam.width) - cam.cx) / cam.fx
        yn = (np.arange(cam.height) - cam.cy) / cam.fy
        return _CameraPlan(xn, yn, 1.0 / cam.fx, 1.0 / cam.fy, ss)
    offsets = (np.arange(ss) - (ss - 1) / 2.0) / ss
    xs = (np.arange(cam.width)[:, None] + offsets[None, :]).ravel()
    ys = (np.arange(cam.height)[:, None] + offsets[None, :]).ravel()
    X, Y = np.meshgrid((xs - cam.cx) / cam.fx, (ys - cam.cy) / cam.fy)
    rays = np.stack([X, Y, np.ones_like(X)], axis=-1) @ R_level_camera.T
    if np.any(rays[..., 2] <= 1e-3):
        raise ValueError(f"camera {cam.name}: the field of view reaches behind the level camera")
    lx, ly = rays[..., 0] / rays[..., 2], rays[..., 1] / rays[..., 2]
    step_x, step_y = 1.0 / (cam.fx * ss), 1.0 / (cam.fy * ss)
    level_xn = np.arange(lx.min() - 2 * step_x, lx.max() + 2 * step_x, step_x)
    level_yn = np.arange(ly.min() - 2 * step_y, ly.max() + 2 * step_y, step_y)
    map_x = ((lx - level_xn[0]) / step_x).astype(np.float32)
    map_y = ((ly - level_yn[0]) / step_y).astype(np.float32)
    return _CameraPlan(
        level_xn, level_yn, step_x, step_y, 1, map_x, map_y, (1.0 / rays[..., 2]).astype(np.float32)
    )


def _plan_distorted(
    cam: Camera, ss: int, R_level_camera: np.ndarray, needed: np.ndarray | None
) -> _CameraPlan:
    """A raw camera: the level camera, at the lens's central pixel density and adaptively
    supersampled by the kernel (``ss``: the rig's ``raw_supersample``), is resampled bilinearly at
    every raw pixel's undistorted ray. With ``needed`` (bool[H, W]), only those raw pixels are drawn:
    the level image covers just their rays, the remap just their bounding box.

    Rendering the level camera at ss x density and area-averaging per raw pixel (as for a tilt) would
    cost ss^2 as much; measured on the calibration target, the corners found in the bilinear
    resampling are as accurate as the calibration needs (tests/test_calibration.py). The level
    pixels sit on one lattice (multiples of ``step``) whatever ``needed`` is, so a raw pixel has the
    same value drawn alone or in the whole image.
    """
    if needed is None:
        needed = np.ones((cam.height, cam.width), dtype=bool)
    rows, cols = np.nonzero(needed)
    if rows.size == 0:
        raise ValueError(f"camera {cam.name}: no raw pixel is needed")
    x0, y0, x1, y1 = int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1
    X, Y = np.meshgrid(np.arange(x0, x1, dtype=float), np.arange(y0, y1, dtype=float))
    xy = undistorted(cam, np.stack([X.ravel(), Y.ravel()], axis=1))
    rays = np.column_stack([xy, np.ones(len(xy))]) @ R_level_camera.T
    if np.any(rays[:, 2] <= 1e-3):
        raise ValueError(f"camera {cam.name}: the field of view reaches behind the level camera")
    lx = (rays[:, 0] / rays[:, 2]).reshape(X.shape)
    ly = (rays[:, 1] / rays[:, 2]).reshape(X.shape)
    inside = needed[y0:y1, x0:x1]
    step = 1.0 / max(cam.fx, cam.fy)
    # 2 level pixels of margin: the bilinear taps and the adaptive supersampling's 3x3 neighbourhood
    kx0, kx1 = math.floor(lx[inside].min() / step) - 2, math.ceil(lx[inside].max() / step) + 2
    ky0, ky1 = math.floor(ly[inside].min() / step) - 2, math.ceil(ly[inside].max() / step) + 2
    level_xn = np.arange(kx0, kx1 + 1) * step
    level_yn = np.arange(ky0, ky1 + 1) * step
    full = bool(inside.all()) and (x0, y0, x1, y1) == (0, 0, cam.width, cam.height)
    return _CameraPlan(
        level_xn,
        level_yn,
        step,
        step,
        ss,
        ((lx - level_xn[0]) / step).astype(np.float32),
        ((ly - level_yn[0]) / step).astype(np.float32),
        (1.0 / rays[:, 2]).reshape(X.shape).astype(np.float32),
        subsampled=False,
        needed=None if full else inside,
        box=None if full else (x0, y0, x1, y1),
    )


def _level_groups(cameras: Sequence[Camera], plans: Mapping[str, _CameraPlan]) -> list[list[Camera]]:
    """The cameras in groups rendered by one :func:`_render_level` call each: those whose level
    cameras share one pixel grid (a level rig's three), in rig order; any other alone."""
    groups: list[list[Camera]] = []
    for cam in cameras:
        plan = plans[cam.name]
        for group in groups:
            first = plans[group[0].name]
            if (
                first.ss == plan.ss
                and first.px_x == plan.px_x
                and first.px_y == plan.px_y
                and np.array_equal(first.xn, plan.xn)
                and np.array_equal(first.yn, plan.yn)
            ):
                group.append(cam)
                break
        else:
            groups.append([cam])
    return groups


class Renderer:
    """Renders a :class:`Rig` from :class:`WorldSnapshot` values.

    ``supersample_all`` shades every pixel as ss x ss sub-samples (the reference for the adaptive
    default, which supersamples only where the surface changes). ``needed`` (raw cameras only)
    draws just those raw pixels of each named camera (bool[H, W]), as the robot's warp tables read
    them (:attr:`spinoza.perception.calibration.WarpTables.needed`): elsewhere the image is 0 and the
    depth inf.
    """

    def __init__(
        self, rig: Rig, supersample_all: bool = False, needed: Mapping[str, np.ndarray] | None = None
    ) -> None:
        self.rig = rig
        self.supersample_all = supersample_all
        self._atlas = textures.build_atlas()
        ss, raw_ss = rig.config.supersample, rig.config.raw_supersample
        if ss % 2 == 0 or raw_ss % 2 == 0:
            raise ValueError("supersample must be odd so that a sub-sample sits on every pixel centre")
        needed = {} if needed is None else needed
        self._plans = {cam.name: _plan(cam, ss, raw_ss, needed.get(cam.name)) for cam in rig.cameras}
        self._groups = _level_groups(rig.cameras, self._plans)
        self._static_key: tuple[int, int] | None = None
        self._static_cache: tuple[_Geometry, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None

    def _tex(self, spec: TextureSpec) -> np.ndarray:
        return np.array([_texture_row(spec, self._atlas)])

    def _static(self, snapshot: WorldSnapshot) -> tuple[_Geometry, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        key = (snapshot.world_token, snapshot.static_version)
        if self._static_key != key or self._static_cache is None:
            geometry = _geometry(snapshot.static_solids, self._atlas)
            self._static_cache = (geometry, _grid_index(geometry))
            self._static_key = key
        return self._static_cache

    def render(self, snapshot: WorldSnapshot, rng: np.random.Generator | None = None) -> RigFrame:
        """Render the three cameras at the snapshot's true robot pose. ``rng`` draws the camera noise
        (None renders noise-free images)."""
        atlas = self._atlas
        static, index = self._static(snapshot)
        scene = _scene(static, index, _geometry(snapshot.movers, atlas)).kernel_args()
        planes = (
            self._tex(snapshot.floor.texture),
            float(snapshot.floor.reflectivity),
            float(snapshot.ceiling.height),
            self._tex(snapshot.ceiling.texture),
        )
        atlas_args = (atlas.texels, atlas.level_offset, atlas.level_size, atlas.n_levels)
        pose = snapshot.T_world_robot
        ss = self.rig.config.supersample
        images: dict[str, np.ndarray] = {}
        depths: dict[str, np.ndarray] = {}
        level: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for group in self._groups:
            plan = self._plans[group[0].name]
            centres = pose.apply(np.array([cam.position[:2] for cam in group], dtype=np.float64))
            heights = np.array([cam.position[2] for cam in group], dtype=np.float64)
            values = np.empty((len(group), len(plan.yn), len(plan.xn)), dtype=np.float32)
            depths_level = np.empty_like(values)
            _render_level(
                np.ascontiguousarray(centres[:, 0]), np.ascontiguousarray(centres[:, 1]), heights,
                pose.theta, plan.xn, plan.yn, plan.px_x, plan.px_y, plan.ss, self.supersample_all,
                scene, planes, atlas_args, LIGHT_DIRECTION, values, depths_level,
            )  # fmt: skip
            for k, cam in enumerate(group):
                level[cam.name] = (values[k], depths_level[k])
        for cam in self.rig.cameras:
            plan = self._plans[cam.name]
            value, depth = level[cam.name]
            if plan.map_x is not None and plan.map_y is not None and plan.z_scale is not None:
                value = cv2.remap(
                    value, plan.map_x, plan.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
                )
                depth = cv2.remap(depth, plan.map_x, plan.map_y, cv2.INTER_NEAREST) * plan.z_scale
                if plan.subsampled:
                    value = cv2.resize(value, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
                    depth = depth[ss // 2 :: ss, ss // 2 :: ss]
            grey = value * cam.gain
            if rng is not None and cam.noise_sigma > 0:
                grey = grey + rng.normal(0.0, cam.noise_sigma, grey.shape)
            image = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
            depth = np.ascontiguousarray(depth, dtype=np.float32)
            if plan.box is not None and plan.needed is not None:
                x0, y0, x1, y1 = plan.box
                image_full = np.zeros((cam.height, cam.width), dtype=np.uint8)
                depth_full = np.full((cam.height, cam.width), np.inf, dtype=np.float32)
                image_full[y0:y1, x0:x1] = np.where(plan.needed, image, 0)
                depth_full[y0:y1, x0:x1] = np.where(plan.needed, depth, np.inf)
                image, depth = image_full, depth_full
            images[cam.name] = image
            depths[cam.name] = depth
        with np.errstate(divide="ignore"):
            disparity = (self.rig.focal * self.rig.config.baseline / depths["ref"]).astype(np.float32)
        disparity[~np.isfinite(disparity) | ~np.isfinite(depths["ref"])] = np.nan
        return RigFrame(images=images, depth=depths, disparity=disparity, T_world_robot=pose)
