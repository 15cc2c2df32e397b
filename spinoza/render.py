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
A camera that is tilted (or, later, misaligned or distorted) is rendered through the level camera and
a remap: a rotation about the optical centre is an exact homography, so nothing is approximated but
the resampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numba
import numpy as np

from spinoza import textures
from spinoza.geometry import Pose2
from spinoza.scenario import RigSpec, TextureSpec
from spinoza.world import Solid, WorldSnapshot

CAMERA_NAMES = ("ref", "left", "top")
VIEW_OFFSETS = {"left": (1.0, 0.0), "top": (0.0, 1.0)}
"""Pixel offset per unit disparity of each non-reference view: ``ref(x, y) ~ view(x + ox d, y + oy d)``."""

LIGHT_DIRECTION = (0.6, 0.8)  # horizontal direction towards the key light (unit vector)
FACE_AMBIENT, FACE_DIFFUSE = 0.72, 0.28
TOP_SHADE, FLOOR_SHADE, CEILING_SHADE = 1.0, 0.9, 1.05
MIN_COS_INCIDENCE = 0.05  # clamps the texture footprint on grazing surfaces
MAX_HITS_PER_COLUMN = 512


@dataclass(frozen=True)
class RigConfig:
    """The rig's parameters (defaults: DESIGN 3 and the paper).

    baseline (m) between reference and left, and reference and top; camera_height (m) of the
    reference camera's centre above the floor; tilt (rad, positive looks down); hfov_deg (deg);
    image_size (width, height) px; noise_sigma (grey levels); gains of (ref, left, top);
    forward_offset (m) of the optical centres ahead of the robot's centre; supersample (odd).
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

    @property
    def K(self) -> np.ndarray:  # noqa: N802 (the conventional name of the intrinsic matrix)
        """The 3x3 intrinsic matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def project(self, points_robot: np.ndarray) -> np.ndarray:
        """Pixel coordinates float64[N, 2] of robot-frame points float64[N, 3] (m)."""
        p = (np.asarray(points_robot, dtype=float) - np.asarray(self.position)) @ self.R_robot_camera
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


@dataclass(frozen=True)
class _Scene:
    """The world flattened into arrays for the kernel (see :func:`_flatten`)."""

    edges: np.ndarray  # float64[E, 4]: x0, y0, x1, y1 (m), outlines counter-clockwise
    edge_solid: np.ndarray  # int64[E]
    edge_u0: np.ndarray  # float64[E]: arc length of the edge's start along its outline (m)
    circles: np.ndarray  # float64[C, 3]: cx, cy, r (m)
    circle_solid: np.ndarray  # int64[C]
    solid_height: np.ndarray  # float64[S] (m)
    solid_texture: np.ndarray  # float64[S, 4]: texture index, tile side (m), contrast, mean grey


def _texture_row(spec: TextureSpec, atlas: textures.TextureAtlas) -> list[float]:
    index = atlas.index(spec.name)
    tile = spec.scale if spec.scale is not None else float(atlas.tile_metres[index])
    mean = spec.brightness * 255.0 if spec.brightness is not None else float(atlas.mean[index])
    return [float(index), tile, spec.contrast, mean]


def _flatten(solids: list[Solid] | tuple[Solid, ...], atlas: textures.TextureAtlas) -> _Scene:
    edges: list[np.ndarray] = []
    edge_solid: list[np.ndarray] = []
    edge_u0: list[np.ndarray] = []
    circles: list[tuple[float, float, float]] = []
    circle_solid: list[int] = []
    heights: list[float] = []
    tex: list[list[float]] = []
    for index, solid in enumerate(solids):
        heights.append(solid.height)
        tex.append(_texture_row(solid.texture, atlas))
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
    return _Scene(
        edges=np.vstack(edges) if edges else np.zeros((0, 4)),
        edge_solid=np.concatenate(edge_solid) if edge_solid else np.zeros(0, dtype=np.int64),
        edge_u0=np.concatenate(edge_u0) if edge_u0 else np.zeros(0),
        circles=np.array(circles, dtype=float).reshape(-1, 3),
        circle_solid=np.array(circle_solid, dtype=np.int64),
        solid_height=np.array(heights, dtype=float),
        solid_texture=np.array(tex, dtype=float).reshape(-1, 4),
    )


@numba.njit(cache=True, inline="always")
def _shade_sample(texels, level_offset, level_size, n_levels, tex, i, u, v, footprint, shade):
    """Grey of texture row ``tex[i]`` (index, tile m, contrast, mean, tile mean) at (u, v) m, x ``shade``."""
    value = textures.sample_texel(
        texels, level_offset, level_size, n_levels, int(tex[i, 0]), u, v, footprint, tex[i, 1]
    )
    return shade * (tex[i, 3] + tex[i, 2] * (value - tex[i, 4]))


@numba.njit(cache=True, inline="always")
def _cast_column(
    ox,
    oy,
    hx,
    hy,
    edges,
    edge_solid,
    edge_u0,
    circles,
    circle_solid,
    light_x,
    light_y,
    open_interval,
    hit_t,
    hit_solid,
    hit_u,
    hit_shade,
    hit_cos,
    iv_in,
    iv_out,
    iv_solid,
    iv_u,
    iv_shade,
    iv_cos,
):
    """Cast one horizontal ray (unit direction hx, hy) and fill the intervals where it is inside a solid,
    ordered by entry distance: iv_in/iv_out (m), the solid, the entry face's u (m), shade and |cos| of
    the horizontal incidence. Returns the interval count. The ray starts outside every solid."""
    n_hits = 0
    for e in range(edges.shape[0]):
        ax, ay, bx, by = edges[e, 0], edges[e, 1], edges[e, 2], edges[e, 3]
        ex, ey = bx - ax, by - ay
        denom = hx * ey - hy * ex
        if denom == 0.0:
            continue
        wx, wy = ax - ox, ay - oy
        t = (wx * ey - wy * ex) / denom
        s = (wx * hy - wy * hx) / denom
        if t <= 1e-9 or s < 0.0 or s >= 1.0 or n_hits >= MAX_HITS_PER_COLUMN:
            continue
        elen = math.sqrt(ex * ex + ey * ey)
        nx, ny = ey / elen, -ex / elen  # outward normal of a counter-clockwise outline
        k = n_hits
        while k > 0 and hit_t[k - 1] > t:  # insertion keeps the hits sorted by t
            hit_t[k] = hit_t[k - 1]
            hit_solid[k] = hit_solid[k - 1]
            hit_u[k] = hit_u[k - 1]
            hit_shade[k] = hit_shade[k - 1]
            hit_cos[k] = hit_cos[k - 1]
            k -= 1
        hit_t[k] = t
        hit_solid[k] = edge_solid[e]
        hit_u[k] = edge_u0[e] + s * elen
        hit_shade[k] = FACE_AMBIENT + FACE_DIFFUSE * max(0.0, nx * light_x + ny * light_y)
        hit_cos[k] = abs(nx * hx + ny * hy)
        n_hits += 1
    for c in range(circles.shape[0]):
        cx, cy, r = circles[c, 0], circles[c, 1], circles[c, 2]
        wx, wy = ox - cx, oy - cy
        bq = wx * hx + wy * hy
        cq = wx * wx + wy * wy - r * r
        disc = bq * bq - cq
        if disc <= 0.0 or cq <= 0.0:
            continue
        root = math.sqrt(disc)
        for t in (-bq - root, -bq + root):
            if t <= 1e-9 or n_hits >= MAX_HITS_PER_COLUMN:
                continue
            nx, ny = (ox + t * hx - cx) / r, (oy + t * hy - cy) / r
            k = n_hits
            while k > 0 and hit_t[k - 1] > t:
                hit_t[k] = hit_t[k - 1]
                hit_solid[k] = hit_solid[k - 1]
                hit_u[k] = hit_u[k - 1]
                hit_shade[k] = hit_shade[k - 1]
                hit_cos[k] = hit_cos[k - 1]
                k -= 1
            hit_t[k] = t
            hit_solid[k] = circle_solid[c]
            hit_u[k] = r * (math.atan2(ny, nx) + math.pi)
            hit_shade[k] = FACE_AMBIENT + FACE_DIFFUSE * max(0.0, nx * light_x + ny * light_y)
            hit_cos[k] = abs(nx * hx + ny * hy)
            n_hits += 1
    n_iv = 0
    for k in range(n_hits):
        sid = hit_solid[k]
        if open_interval[sid] < 0:
            iv_in[n_iv] = hit_t[k]
            iv_out[n_iv] = math.inf
            iv_solid[n_iv] = sid
            iv_u[n_iv] = hit_u[k]
            iv_shade[n_iv] = hit_shade[k]
            iv_cos[n_iv] = hit_cos[k]
            open_interval[sid] = n_iv
            n_iv += 1
        else:
            iv_out[open_interval[sid]] = hit_t[k]
            open_interval[sid] = -1
    for k in range(n_iv):
        open_interval[iv_solid[k]] = -1
    return n_iv


@numba.njit(cache=True, inline="always")
def _shade_ray(
    slope,
    pixel_angle,
    ox,
    oy,
    oz,
    hx,
    hy,
    n_iv,
    iv_in,
    iv_out,
    iv_solid,
    iv_u,
    iv_shade,
    iv_cos,
    solid_height,
    solid_tex,
    floor_tex,
    reflectivity,
    ceiling_height,
    ceiling_tex,
    texels,
    level_offset,
    level_size,
    n_levels,
):
    """What one ray of a column sees: (grey, horizontal distance m, surface key).

    ``slope`` is dz per horizontal metre; ``pixel_angle`` the angular size of the sample (rad), which
    sets the texture footprint. The key tells surfaces apart for edge detection: solid s's face is s,
    its top s + S, the floor 2S (+ 1 + s when it mirrors solid s), the ceiling 3S + 1, nothing -1.
    """
    n_solids = solid_height.shape[0]
    t_floor = oz / -slope if slope < 0.0 else math.inf
    t_ceiling = (ceiling_height - oz) / slope if slope > 0.0 else math.inf
    t_plane = min(t_floor, t_ceiling)
    secant = math.sqrt(1.0 + slope * slope)
    for k in range(n_iv):
        t_in = iv_in[k]
        if t_in >= t_plane:
            break
        sid = iv_solid[k]
        h = min(solid_height[sid], ceiling_height)
        z_in = oz + slope * t_in
        if z_in <= h:
            footprint = t_in * secant * pixel_angle / max(iv_cos[k] / secant, MIN_COS_INCIDENCE)
            value = _shade_sample(
                texels,
                level_offset,
                level_size,
                n_levels,
                solid_tex,
                sid,
                iv_u[k],
                z_in,
                footprint,
                iv_shade[k],
            )
            return value, t_in, sid
        if slope < 0.0:
            t_top = (h - oz) / slope
            if t_top < iv_out[k]:
                footprint = t_top * secant * pixel_angle / max(-slope / secant, MIN_COS_INCIDENCE)
                value = _shade_sample(
                    texels,
                    level_offset,
                    level_size,
                    n_levels,
                    solid_tex,
                    sid,
                    ox + t_top * hx,
                    oy + t_top * hy,
                    footprint,
                    TOP_SHADE,
                )
                return value, t_top, sid + n_solids
    if t_plane == math.inf:
        return floor_tex[0, 3], math.inf, -1
    px, py = ox + t_plane * hx, oy + t_plane * hy
    footprint = t_plane * secant * pixel_angle / max(abs(slope) / secant, MIN_COS_INCIDENCE)
    if t_plane == t_ceiling:
        value = _shade_sample(
            texels, level_offset, level_size, n_levels, ceiling_tex, 0, px, py, footprint, CEILING_SHADE
        )
        return value, t_plane, 3 * n_solids + 1
    value = _shade_sample(
        texels, level_offset, level_size, n_levels, floor_tex, 0, px, py, footprint, FLOOR_SHADE
    )
    key = 2 * n_solids
    if reflectivity > 0.0:
        # the mirrored ray: the same intervals walked with |z|, up to the ceiling's mirror image
        t_top = t_floor + ceiling_height / -slope
        mirrored = -1.0
        for k in range(n_iv):
            t_in = iv_in[k]
            if t_in <= t_floor:
                continue
            if t_in >= t_top:
                break
            sid = iv_solid[k]
            z_in = -(oz + slope * t_in)
            if z_in <= min(solid_height[sid], ceiling_height):
                mirrored = _shade_sample(
                    texels,
                    level_offset,
                    level_size,
                    n_levels,
                    solid_tex,
                    sid,
                    iv_u[k],
                    z_in,
                    t_in * secant * pixel_angle,
                    iv_shade[k],
                )
                key += 1 + sid
                break
        if mirrored < 0.0:
            mirrored = _shade_sample(
                texels,
                level_offset,
                level_size,
                n_levels,
                ceiling_tex,
                0,
                ox + t_top * hx,
                oy + t_top * hy,
                t_top * secant * pixel_angle,
                CEILING_SHADE,
            )
        value = (1.0 - reflectivity) * value + reflectivity * mirrored
    return value, t_plane, key


@numba.njit(cache=True, parallel=True)
def _render_level(
    ox,
    oy,
    oz,
    yaw,
    xn,
    yn,
    px_x,
    px_y,
    ss,
    supersample_all,
    edges,
    edge_solid,
    edge_u0,
    circles,
    circle_solid,
    solid_height,
    solid_tex,
    floor_tex,
    reflectivity,
    ceiling_height,
    ceiling_tex,
    texels,
    level_offset,
    level_size,
    n_levels,
    light_x,
    light_y,
    out_value,
    out_depth,
):
    """Render a level camera with optical centre (ox, oy, oz) m and heading ``yaw`` rad.

    xn: float64[W], yn: float64[H]: normalised coordinates (x - cx) / fx, (y - cy) / fy of the pixel
    centres; px_x, px_y: one pixel in those units. Every pixel centre is shaded once with a
    pixel-sized texture footprint (mip-mapping prefilters the texture); pixels where the surface
    changes within the 3x3 neighbourhood (or all pixels, with ``supersample_all``) are re-shaded as
    the box mean of ss x ss sub-samples. Writes out_value float32[H, W] (grey before gain and noise)
    and out_depth float32[H, W] (Z at the pixel centre, m; inf where nothing is seen).
    """
    n_cols, n_rows = xn.shape[0], yn.shape[0]
    n_solids = max(solid_height.shape[0], 1)
    key = np.empty((n_rows, n_cols), dtype=np.int64)
    cy_, sy_ = math.cos(yaw), math.sin(yaw)
    for col in numba.prange(n_cols):
        open_interval = np.full(n_solids, -1, dtype=np.int64)
        hit_t = np.empty(MAX_HITS_PER_COLUMN)
        hit_solid = np.empty(MAX_HITS_PER_COLUMN, dtype=np.int64)
        hit_u = np.empty(MAX_HITS_PER_COLUMN)
        hit_shade = np.empty(MAX_HITS_PER_COLUMN)
        hit_cos = np.empty(MAX_HITS_PER_COLUMN)
        iv_in = np.empty(MAX_HITS_PER_COLUMN)
        iv_out = np.empty(MAX_HITS_PER_COLUMN)
        iv_solid = np.empty(MAX_HITS_PER_COLUMN, dtype=np.int64)
        iv_u = np.empty(MAX_HITS_PER_COLUMN)
        iv_shade = np.empty(MAX_HITS_PER_COLUMN)
        iv_cos = np.empty(MAX_HITS_PER_COLUMN)
        length = math.sqrt(1.0 + xn[col] * xn[col])
        hx = (cy_ + xn[col] * sy_) / length
        hy = (sy_ - xn[col] * cy_) / length
        n_iv = _cast_column(
            ox,
            oy,
            hx,
            hy,
            edges,
            edge_solid,
            edge_u0,
            circles,
            circle_solid,
            light_x,
            light_y,
            open_interval,
            hit_t,
            hit_solid,
            hit_u,
            hit_shade,
            hit_cos,
            iv_in,
            iv_out,
            iv_solid,
            iv_u,
            iv_shade,
            iv_cos,
        )
        pixel_angle = px_x / length
        for row in range(n_rows):
            value, t_hit, k = _shade_ray(
                -yn[row] / length,
                pixel_angle,
                ox,
                oy,
                oz,
                hx,
                hy,
                n_iv,
                iv_in,
                iv_out,
                iv_solid,
                iv_u,
                iv_shade,
                iv_cos,
                solid_height,
                solid_tex,
                floor_tex,
                reflectivity,
                ceiling_height,
                ceiling_tex,
                texels,
                level_offset,
                level_size,
                n_levels,
            )
            out_value[row, col] = value
            out_depth[row, col] = t_hit / length
            key[row, col] = k
    if ss <= 1:
        return
    for col in numba.prange(n_cols):
        edge = np.zeros(n_rows, dtype=np.bool_)
        any_edge = False
        for row in range(n_rows):
            if supersample_all:
                edge[row] = True
            else:
                k0 = key[row, col]
                for dr in range(-1, 2):
                    for dc in range(-1, 2):
                        r2, c2 = row + dr, col + dc
                        if 0 <= r2 < n_rows and 0 <= c2 < n_cols and key[r2, c2] != k0:
                            edge[row] = True
            any_edge = any_edge or edge[row]
        if not any_edge:
            continue
        open_interval = np.full(n_solids, -1, dtype=np.int64)
        hit_t = np.empty(MAX_HITS_PER_COLUMN)
        hit_solid = np.empty(MAX_HITS_PER_COLUMN, dtype=np.int64)
        hit_u = np.empty(MAX_HITS_PER_COLUMN)
        hit_shade = np.empty(MAX_HITS_PER_COLUMN)
        hit_cos = np.empty(MAX_HITS_PER_COLUMN)
        iv_in = np.empty(MAX_HITS_PER_COLUMN)
        iv_out = np.empty(MAX_HITS_PER_COLUMN)
        iv_solid = np.empty(MAX_HITS_PER_COLUMN, dtype=np.int64)
        iv_u = np.empty(MAX_HITS_PER_COLUMN)
        iv_shade = np.empty(MAX_HITS_PER_COLUMN)
        iv_cos = np.empty(MAX_HITS_PER_COLUMN)
        total = np.zeros(n_rows)
        for i in range(ss):
            x = xn[col] + (i - (ss - 1) / 2.0) / ss * px_x
            length = math.sqrt(1.0 + x * x)
            hx = (cy_ + x * sy_) / length
            hy = (sy_ - x * cy_) / length
            n_iv = _cast_column(
                ox,
                oy,
                hx,
                hy,
                edges,
                edge_solid,
                edge_u0,
                circles,
                circle_solid,
                light_x,
                light_y,
                open_interval,
                hit_t,
                hit_solid,
                hit_u,
                hit_shade,
                hit_cos,
                iv_in,
                iv_out,
                iv_solid,
                iv_u,
                iv_shade,
                iv_cos,
            )
            pixel_angle = px_x / (ss * length)
            for row in range(n_rows):
                if not edge[row]:
                    continue
                for j in range(ss):
                    y = yn[row] + (j - (ss - 1) / 2.0) / ss * px_y
                    value, _, _ = _shade_ray(
                        -y / length,
                        pixel_angle,
                        ox,
                        oy,
                        oz,
                        hx,
                        hy,
                        n_iv,
                        iv_in,
                        iv_out,
                        iv_solid,
                        iv_u,
                        iv_shade,
                        iv_cos,
                        solid_height,
                        solid_tex,
                        floor_tex,
                        reflectivity,
                        ceiling_height,
                        ceiling_tex,
                        texels,
                        level_offset,
                        level_size,
                        n_levels,
                    )
                    total[row] += value
        for row in range(n_rows):
            if edge[row]:
                out_value[row, col] = total[row] / (ss * ss)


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


def _plan(cam: Camera, ss: int) -> _CameraPlan:
    R_level_camera = _R_ROBOT_LEVEL.T @ cam.R_robot_camera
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


class Renderer:
    """Renders a :class:`Rig` from :class:`WorldSnapshot` values.

    ``supersample_all`` shades every pixel as ss x ss sub-samples (the reference for the adaptive
    default, which supersamples only where the surface changes).
    """

    def __init__(self, rig: Rig, supersample_all: bool = False) -> None:
        self.rig = rig
        self.supersample_all = supersample_all
        self._atlas = textures.build_atlas()
        ss = rig.config.supersample
        if ss % 2 == 0:
            raise ValueError("supersample must be odd so that a sub-sample sits on every pixel centre")
        self._plans = {cam.name: _plan(cam, ss) for cam in rig.cameras}

    def _tex(self, spec: TextureSpec) -> np.ndarray:
        row = _texture_row(spec, self._atlas)
        return np.array([[*row, float(self._atlas.mean[int(row[0])])]])

    def render(self, snapshot: WorldSnapshot, rng: np.random.Generator | None = None) -> RigFrame:
        """Render the three cameras at the snapshot's true robot pose. ``rng`` draws the camera noise
        (None renders noise-free images)."""
        atlas = self._atlas
        scene = _flatten(list(snapshot.static_solids) + list(snapshot.movers), atlas)
        tile_mean = atlas.mean[scene.solid_texture[:, 0].astype(np.int64)]
        tex = np.ascontiguousarray(np.column_stack([scene.solid_texture, tile_mean]).reshape(-1, 5))
        floor_tex, ceiling_tex = self._tex(snapshot.floor.texture), self._tex(snapshot.ceiling.texture)
        pose = snapshot.T_world_robot
        ss = self.rig.config.supersample
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        images: dict[str, np.ndarray] = {}
        depths: dict[str, np.ndarray] = {}
        for cam in self.rig.cameras:
            plan = self._plans[cam.name]
            px, py, pz = cam.position
            value: np.ndarray = np.empty((len(plan.yn), len(plan.xn)), dtype=np.float32)
            depth: np.ndarray = np.empty((len(plan.yn), len(plan.xn)), dtype=np.float32)
            _render_level(
                pose.x + c * px - s * py,
                pose.y + s * px + c * py,
                pz,
                pose.theta,
                plan.xn,
                plan.yn,
                plan.px_x,
                plan.px_y,
                plan.ss,
                self.supersample_all,
                scene.edges,
                scene.edge_solid,
                scene.edge_u0,
                scene.circles,
                scene.circle_solid,
                scene.solid_height,
                tex,
                floor_tex,
                snapshot.floor.reflectivity,
                snapshot.ceiling.height,
                ceiling_tex,
                atlas.texels,
                atlas.level_offset,
                atlas.level_size,
                atlas.n_levels,
                LIGHT_DIRECTION[0],
                LIGHT_DIRECTION[1],
                value,
                depth,
            )
            if plan.map_x is not None and plan.map_y is not None and plan.z_scale is not None:
                value = cv2.remap(
                    value, plan.map_x, plan.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
                )
                depth = cv2.remap(depth, plan.map_x, plan.map_y, cv2.INTER_NEAREST) * plan.z_scale
                value = cv2.resize(value, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
                depth = depth[ss // 2 :: ss, ss // 2 :: ss]
            grey = value * cam.gain
            if rng is not None and cam.noise_sigma > 0:
                grey = grey + rng.normal(0.0, cam.noise_sigma, grey.shape)
            images[cam.name] = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
            depths[cam.name] = np.ascontiguousarray(depth, dtype=np.float32)
        with np.errstate(divide="ignore"):
            disparity = (self.rig.focal * self.rig.config.baseline / depths["ref"]).astype(np.float32)
        disparity[~np.isfinite(disparity) | ~np.isfinite(depths["ref"])] = np.nan
        return RigFrame(images=images, depth=depths, disparity=disparity, T_world_robot=pose)
