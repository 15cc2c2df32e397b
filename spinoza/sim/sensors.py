"""Range sensors beside stereo (issue 14): a planar laser scanner and a sonar ring, cast in the world.

Simulation side: both read the truth (a :class:`~spinoza.sim.world.WorldSnapshot`'s solids, walls,
obstacles and walkers, each with its vertical extent ``[base, height]``) and hand the agent a
:class:`~spinoza.perception.frames.RangeScan`, bearing and range from the robot's centre in its
frame, the range NaN where a beam brought nothing back. Every random draw comes from the generator the
simulation passes in, so the same scenario and seed give the same scans.

**Laser** (:class:`LaserConfig`, :func:`laser_scan`): a planar scanner like the SICK LMS-200: 361
beams over 180 degrees (0.5-degree steps, -90 to +90 degrees from forward) from a point
``forward_offset`` (0.10 m) ahead of the robot's centre, 8 m reach, 1 cm Gaussian range noise. It
lies in the horizontal plane at ``mount_height`` (0.30 m): a beam sees the nearest solid whose
``[base, height]`` holds that height, so it misses a table's top (raised above the plane) and a box
lower than the plane, and sees a thin pole exactly as anything else. A beam that meets nothing within
reach has a NaN range but keeps its bearing, and the scan says that such a beam saw free space to
its reach (``RangeScan.no_return_range``): a laser's beam goes out and comes back or meets nothing.

**Sonar** (:class:`SonarConfig`, :func:`sonar_scan`): a ring of ``count`` (16) Polaroid-like
transducers evenly spaced, the first facing forward, on a ring of ``ring_radius`` (0.20 m, the
body's edge), each a cone ``beam_width_deg`` (25 degrees) wide horizontally and vertically, 0.15 to
10 m, 1 % range noise. A beam is ``sub_rays`` (25) rays across its width, each weighted by the beam
pattern (a Gaussian approximation of the main lobe, its edges at two sigma: weight exp(-2) of the
axis's). A sub-ray sees a solid whose vertical extent meets the cone's at that range
(``mount_height +- r tan(beam_width / 2)``: a table's top only from afar).

Acoustic reflection is mostly specular (Kuc and Siegel, "Physically based simulation model for
acoustic sensor robot navigation", IEEE PAMI 1987; Leonard and Durrant-Whyte, "Directed Sonar
Sensing for Mobile Robot Navigation", 1992). A sub-ray meeting a surface at an incidence (from its
normal) under ``critical_angle_deg`` (30 degrees: a model parameter standing for the surfaces'
roughness, not a measured figure) returns its weight from there; beyond it the surface reflects it
away. With ``bounces = 1`` (the default) that reflection is followed once, and where it meets a
second surface it comes back either straight to the transducer (when the second surface's lobe,
twice the critical angle about its specular direction, holds the way home, that way is clear and
it arrives within the beam: a corner's two faces send a beam back where it came from, at about the
corner's range) or, the second surface met within the critical angle, back along its way (a path
longer than the first surface's range: a phantom beyond it). With ``bounces = 0`` a sub-ray beyond
the critical angle brings nothing back. Nothing else comes back; the floor is smooth and met at
grazing incidence, so it reflects everything away.

The echo is the nearest range at which the weight returned within ``range_gate`` (0.05 m, about the
Polaroid's 16-cycle pulse at 49.4 kHz) reaches ``echo_threshold`` (0.10) of the whole beam's: a
plane faced within the critical angle echoes at once, a pole a few centimetres thick only from up
close (it returns a sub-ray or two, a small cross-section: a 3 cm pole is heard at 0.4 m, not at
0.6 m), a wall met obliquely not at all. The reading is the echo's range along the transducer's
axis (a sonar knows only the time of flight), with its noise; one outside ``[min_range,
max_range]`` is NaN (a sonar's NaN says nothing of free space: ``RangeScan.no_return_range`` 0), and
the scan carries ``beam_width`` and the ring's radius, so that the agent can map the cone (Moravec
and Elfes, :func:`spinoza.mapping.grid.update_cones`).

The casting is a numba kernel over (ray, primitive) pairs, primitives being the solids' outline
edges and circles within the sensor's reach (a path back to the sensor of at most twice its reach
stays within it). At ``lab``'s start a laser scan takes 0.8 ms and a sonar scan (400 sub-rays and
their bounces) 1.5 ms; the same casts vectorised in numpy over the pairs took 12 and 25 ms (both
measured on this 2-core machine while it ran other work).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from spinoza.geometry import Pose2, wrap_angles
from spinoza.perception.frames import RangeScan
from spinoza.sim.scenario import LaserSpec, SonarSpec
from spinoza.sim.world import Solid, WorldSnapshot

# m a ray starts beyond a surface it leaves (a bounce), so that it does not meet that surface again
RAY_EPSILON = 1e-6


def _require(name: str, value: object, low: float, high: float, low_open: bool = False) -> float:
    """``value`` as a float, or ValueError naming the field when it is not a finite number in range."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = (v > low if low_open else v >= low) and v <= high
    if not ok:
        bracket = "(" if low_open else "["
        raise ValueError(f"{name} must be a number in {bracket}{low:g}, {high:g}], not {value!r}")
    return float(value)  # type: ignore[arg-type]


@dataclass(frozen=True)
class BeamLayout:
    """Where a sensor's beams start and point, robot frame: ``bearing`` float64[N] (rad, each beam's
    axis, counter-clockwise from forward), ``origin`` float64[N, 2] (m, where it starts),
    ``max_range`` (m)."""

    bearing: np.ndarray
    origin: np.ndarray
    max_range: float


@dataclass(frozen=True)
class LaserConfig:
    """A planar laser scanner (module docstring); the defaults are the SICK LMS-200's.

    Attributes:
        fov_deg: field of view (degrees), centred on forward.
        step_deg: angle between beams (degrees); ``fov_deg / step_deg`` must be whole.
        max_range: reach (m); nothing beyond is seen.
        range_sigma: the range noise's standard deviation (m, Gaussian).
        mount_height: the scanning plane's height above the floor (m).
        forward_offset: how far ahead of the robot's centre the scanner sits (m; 0.10 m, within the
            body's 0.20 m radius, as on a Pioneer-class base).

    Raises:
        ValueError: naming the field, for a value out of range.
    """

    fov_deg: float = 180.0
    step_deg: float = 0.5
    max_range: float = 8.0
    range_sigma: float = 0.01
    mount_height: float = 0.30
    forward_offset: float = 0.10

    def __post_init__(self) -> None:
        fov = _require("LaserConfig.fov_deg", self.fov_deg, 0.0, 360.0, low_open=True)
        step = _require("LaserConfig.step_deg", self.step_deg, 0.0, 45.0, low_open=True)
        _require("LaserConfig.max_range", self.max_range, 0.0, 100.0, low_open=True)
        _require("LaserConfig.range_sigma", self.range_sigma, 0.0, 1.0)
        _require("LaserConfig.mount_height", self.mount_height, 0.0, 10.0)
        _require("LaserConfig.forward_offset", self.forward_offset, -1.0, 1.0)
        beams = fov / step
        if abs(beams - round(beams)) > 1e-9:
            raise ValueError(
                f"LaserConfig.step_deg must divide fov_deg {fov:g} into whole steps, not {self.step_deg!r}"
            )

    @classmethod
    def from_spec(cls, spec: LaserSpec) -> LaserConfig:
        """The scanner a scenario's ``sensors.laser`` section describes."""
        return cls(**spec.model_dump())

    @property
    def beams(self) -> int:
        """How many beams a scan has (361 by default: both ends of the field included)."""
        beams = round(self.fov_deg / self.step_deg)
        return beams if self.fov_deg >= 360.0 else beams + 1

    def layout(self) -> BeamLayout:
        half = math.radians(self.fov_deg) / 2
        bearing = -half + math.radians(self.step_deg) * np.arange(self.beams)
        origin = np.tile([self.forward_offset, 0.0], (self.beams, 1))
        return BeamLayout(bearing, origin, self.max_range)


@dataclass(frozen=True)
class SonarConfig:
    """A ring of sonar transducers (module docstring); the defaults are a Polaroid-like ring's.

    Attributes:
        count: transducers, evenly spaced, the first facing forward (at most 64).
        beam_width_deg: the cone's full width (degrees), horizontally and vertically.
        min_range, max_range: the readings kept (m from the transducer); others are NaN.
        range_noise: the range noise's standard deviation, a fraction of the range (Gaussian).
        mount_height: the transducers' height above the floor (m).
        ring_radius: the ring's radius (m from the robot's centre; each transducer faces outwards).
        critical_angle_deg: the incidence (degrees from a surface's normal) beyond which a surface
            reflects a sub-ray away instead of back (a model parameter: the surfaces' roughness).
        echo_threshold: the share of the beam's weight that must come back within ``range_gate`` to
            make an echo (0 < t <= 1).
        range_gate: m of range over which returns add up into one echo (the pulse's length).
        sub_rays: rays sampled across the beam's width (odd: one on the axis).
        bounces: specular reflections followed (0: beyond the critical angle nothing returns; 1: one).

    Raises:
        ValueError: naming the field, for a value out of range.
    """

    count: int = 16
    beam_width_deg: float = 25.0
    min_range: float = 0.15
    max_range: float = 10.0
    range_noise: float = 0.01
    mount_height: float = 0.30
    ring_radius: float = 0.20
    critical_angle_deg: float = 30.0
    echo_threshold: float = 0.10
    range_gate: float = 0.05
    sub_rays: int = 25
    bounces: int = 1

    def __post_init__(self) -> None:
        for name, high in (("count", 64), ("sub_rays", 201), ("bounces", 1)):
            value = getattr(self, name)
            low = 0 if name == "bounces" else 1
            if not (isinstance(value, int) and not isinstance(value, bool) and low <= value <= high):
                raise ValueError(
                    f"SonarConfig.{name} must be a whole number in [{low}, {high}], not {value!r}"
                )
        if self.sub_rays % 2 == 0:
            raise ValueError(f"SonarConfig.sub_rays must be odd (one ray on the axis), not {self.sub_rays}")
        _require("SonarConfig.beam_width_deg", self.beam_width_deg, 0.0, 90.0, low_open=True)
        near = _require("SonarConfig.min_range", self.min_range, 0.0, 100.0)
        far = _require("SonarConfig.max_range", self.max_range, 0.0, 100.0, low_open=True)
        if not near < far:
            raise ValueError(f"SonarConfig.min_range {near:g} must be under max_range {far:g}")
        _require("SonarConfig.range_noise", self.range_noise, 0.0, 0.5)
        _require("SonarConfig.mount_height", self.mount_height, 0.0, 10.0)
        _require("SonarConfig.ring_radius", self.ring_radius, 0.0, 2.0)
        _require("SonarConfig.critical_angle_deg", self.critical_angle_deg, 0.0, 90.0)
        _require("SonarConfig.echo_threshold", self.echo_threshold, 0.0, 1.0, low_open=True)
        _require("SonarConfig.range_gate", self.range_gate, 0.0, 1.0, low_open=True)

    @classmethod
    def from_spec(cls, spec: SonarSpec) -> SonarConfig:
        """The ring a scenario's ``sensors.sonar`` section describes."""
        return cls(**spec.model_dump())

    @property
    def half_width(self) -> float:
        """Half the beam's width (rad)."""
        return math.radians(self.beam_width_deg) / 2

    def layout(self) -> BeamLayout:
        axis = np.asarray(wrap_angles(2 * np.pi * np.arange(self.count) / self.count))
        origin = self.ring_radius * np.column_stack([np.cos(axis), np.sin(axis)])
        return BeamLayout(axis, origin, self.max_range)

    def pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """The sub-rays' angles off the axis (float64[S], rad) and their beam-pattern weights
        (float64[S], 1 on the axis, exp(-2) at the edges)."""
        half = self.half_width
        offset = np.linspace(-half, half, self.sub_rays)
        sigma = half / 2
        return offset, np.exp(-0.5 * (offset / sigma) ** 2)


# -- casting -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scene:
    """The solids as primitives to cast against, world frame: outline edges ``a`` to ``b``
    (float64[K, 2], m; counter-clockwise, so each edge's outside lies on its right) with their
    solids' ``edge_base`` and ``edge_top`` (float64[K], m above the floor), and circles ``center``
    (float64[L, 2]), ``radius``, ``circle_base``, ``circle_top`` (float64[L])."""

    a: np.ndarray
    b: np.ndarray
    edge_base: np.ndarray
    edge_top: np.ndarray
    center: np.ndarray
    radius: np.ndarray
    circle_base: np.ndarray
    circle_top: np.ndarray


def scene(snapshot: WorldSnapshot, around: tuple[float, float], reach: float) -> Scene:
    """The snapshot's static solids and walkers within ``reach`` (m) of ``around`` (m): nothing
    farther can be met by a path that starts there and is at most ``2 reach`` long back."""
    a: list[np.ndarray] = []
    b: list[np.ndarray] = []
    edge_z: list[tuple[float, float, int]] = []
    circles: list[tuple[float, float, float, float, float]] = []
    px, py = around
    solids: tuple[Solid, ...] = snapshot.static_solids + snapshot.movers
    for solid in solids:
        if solid.outline is None:
            cx, cy = solid.center
            if math.hypot(cx - px, cy - py) - solid.radius <= reach:
                circles.append((cx, cy, solid.radius, solid.base, solid.height))
            continue
        outline = np.asarray(solid.outline, dtype=np.float64)
        x, y = outline[:, 0], outline[:, 1]
        if float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) < 0:
            outline = outline[::-1]  # counter-clockwise: each edge's outside is on its right
        lo, hi = outline.min(axis=0), outline.max(axis=0)
        gap = math.hypot(max(lo[0] - px, 0.0, px - hi[0]), max(lo[1] - py, 0.0, py - hi[1]))
        if gap > reach:
            continue
        a.append(outline)
        b.append(np.roll(outline, -1, axis=0))
        edge_z.append((solid.base, solid.height, len(outline)))
    if a:
        base = np.concatenate([np.full(n, lo_z) for lo_z, _, n in edge_z])
        top = np.concatenate([np.full(n, hi_z) for _, hi_z, n in edge_z])
        ea, eb = np.concatenate(a), np.concatenate(b)
    else:
        ea = eb = np.zeros((0, 2))
        base = top = np.zeros(0)
    c = np.asarray(circles, dtype=np.float64).reshape(-1, 5)
    return Scene(ea, eb, base, top, c[:, :2].copy(), c[:, 2].copy(), c[:, 3].copy(), c[:, 4].copy())


@dataclass(frozen=True)
class Hits:
    """The first surface each ray meets: ``t`` float64[M] (m along the ray, ``inf`` for none),
    ``point`` float64[M, 2] (m) and the surface's unit ``normal`` float64[M, 2] there (facing the
    ray)."""

    t: np.ndarray
    point: np.ndarray
    normal: np.ndarray


def cast(
    world: Scene,
    origin: np.ndarray,
    direction: np.ndarray,
    height: float,
    spread: float,
    t_before: np.ndarray | None = None,
    max_t: float = math.inf,
) -> Hits:
    """The first surface each ray meets (``origin`` float64[M, 2] m, unit ``direction`` float64[M, 2]).

    A primitive is met at ``t`` only where its solid's vertical extent meets the beam's at that
    distance: ``[height - s spread, height + s spread]`` with ``s = t_before + t`` the path's length
    so far (``t_before`` float64[M], m, default 0; ``spread`` the tangent of the beam's vertical
    half-width, 0 for a plane). Meetings beyond ``max_t`` are not counted.
    """
    m = len(origin)
    before = np.zeros(m) if t_before is None else np.ascontiguousarray(t_before, dtype=np.float64)
    t = np.full(m, np.inf)
    normal = np.zeros((m, 2))
    _cast_kernel(
        np.ascontiguousarray(origin, dtype=np.float64), np.ascontiguousarray(direction, dtype=np.float64),
        before, float(height), float(spread), float(max_t), world.a, world.b, world.edge_base,
        world.edge_top, world.center, world.radius, world.circle_base, world.circle_top, t, normal,
    )  # fmt: skip
    point = origin + np.where(np.isfinite(t), t, 0.0)[:, None] * direction
    return Hits(t, point, normal)


@numba.njit(cache=True, nogil=True)
def _cast_kernel(
    origin, direction, t_before, height, spread, max_t, a, b, edge_base, edge_top, center, radius,
    circle_base, circle_top, t_out, normal_out,
):  # fmt: skip # pragma: no cover - compiled
    """:func:`cast`'s loop over rays and primitives: writes each ray's first meeting into ``t_out``
    (float64[M], ``inf`` for none) and the surface's unit normal, facing the ray, into
    ``normal_out`` (float64[M, 2]). Only a surface's outside is met: an edge seen from its inner
    side (a ray that passed under or over a solid's near face and meets its far face from within)
    and a circle the ray starts inside are not."""
    for i in range(origin.shape[0]):
        ox, oy = origin[i, 0], origin[i, 1]
        dx, dy = direction[i, 0], direction[i, 1]
        best, nx, ny = math.inf, 0.0, 0.0
        for k in range(a.shape[0]):
            ex, ey = b[k, 0] - a[k, 0], b[k, 1] - a[k, 1]
            denom = dx * ey - dy * ex
            if denom >= 0.0:
                continue  # parallel, or the edge's inner side (its outward normal is (ey, -ex))
            wx, wy = a[k, 0] - ox, a[k, 1] - oy
            t = (wx * ey - wy * ex) / denom
            if t <= RAY_EPSILON or t > max_t or t >= best:
                continue
            s = (wx * dy - wy * dx) / denom
            if s < 0.0 or s > 1.0:
                continue
            reach = (t_before[i] + t) * spread
            if edge_base[k] > height + reach or edge_top[k] < height - reach:
                continue
            length = math.sqrt(ex * ex + ey * ey)
            best, nx, ny = t, ey / length, -ex / length
        for k in range(radius.shape[0]):
            fx, fy = ox - center[k, 0], oy - center[k, 1]
            half_b = fx * dx + fy * dy
            c = fx * fx + fy * fy - radius[k] * radius[k]
            disc = half_b * half_b - c
            if c <= 0.0 or disc < 0.0:
                continue
            t = -half_b - math.sqrt(disc)
            if t <= RAY_EPSILON or t > max_t or t >= best:
                continue
            reach = (t_before[i] + t) * spread
            if circle_base[k] > height + reach or circle_top[k] < height - reach:
                continue
            best = t
            nx, ny = (fx + t * dx) / radius[k], (fy + t * dy) / radius[k]
        t_out[i] = best
        normal_out[i, 0], normal_out[i, 1] = nx, ny


def _directions(heading: np.ndarray) -> np.ndarray:
    return np.column_stack([np.cos(heading), np.sin(heading)])


def to_robot(pose: Pose2, points: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bearing and range (float64[N], rad and m from the robot's centre) of world ``points``
    (float64[N, 2]); NaN where not ``valid``."""
    local = pose.inverse().apply(np.where(valid[:, None], points, 0.0))
    rng = np.where(valid, np.hypot(local[:, 0], local[:, 1]), np.nan)
    bearing = np.where(valid, np.arctan2(local[:, 1], local[:, 0]), np.nan)
    return bearing, rng


# -- the laser ---------------------------------------------------------------------------------------


def laser_scan(
    snapshot: WorldSnapshot,
    T_world_robot: Pose2,
    config: LaserConfig,
    rng: np.random.Generator,
    resolution: float = 0.05,
) -> RangeScan:
    """One scan of the laser at ``T_world_robot`` (module docstring): bearing and range from the
    robot's centre (robot frame), the range NaN where a beam met nothing within ``max_range`` (its
    bearing kept: the direction to its reach's end, along which it saw free space); ``resolution``
    (m) the grid's cell, the far end of a reading's interval half of it beyond the range. Draws one
    normal variate per beam from ``rng``."""
    layout = config.layout()
    pose = T_world_robot
    start = pose.apply(layout.origin)
    heading = pose.theta + layout.bearing
    direction = _directions(heading)
    world = scene(snapshot, (pose.x, pose.y), config.max_range + abs(config.forward_offset))
    hits = cast(world, start, direction, config.mount_height, 0.0, max_t=config.max_range)
    noise = rng.standard_normal(len(heading)) * config.range_sigma
    seen = np.isfinite(hits.t)
    measured = np.maximum(np.where(seen, hits.t + noise, config.max_range), 0.0)
    # every beam keeps its bearing: one that met nothing is free space along it to the reach's end
    bearing, distance = to_robot(pose, start + measured[:, None] * direction, np.ones_like(seen))
    distance = np.where(seen, distance, np.nan)
    return RangeScan(bearing=bearing, range=distance, resolution=resolution, no_return_range=config.max_range)


# -- the sonar ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Returns:
    """What came back of each sub-ray (float64[M], M = transducers x sub-rays, transducer-major):
    ``range`` (m, half the path's length; ``inf`` for nothing) and ``weight`` (its beam weight, 0
    for nothing)."""

    range: np.ndarray
    weight: np.ndarray


def sonar_returns(
    world: Scene, origin: np.ndarray, axis: np.ndarray, config: SonarConfig
) -> tuple[Returns, np.ndarray]:
    """Every sub-ray's return (module docstring) for transducers at ``origin`` (float64[N, 2], m,
    world) facing ``axis`` (float64[N], rad, world); and each beam's whole weight (float64[N])."""
    offset, weight = config.pattern()
    n, s = len(axis), len(offset)
    heading = (axis[:, None] + offset[None, :]).ravel()
    start = np.repeat(origin, s, axis=0)
    u = _directions(heading)
    spread = math.tan(config.half_width)
    critical = math.cos(math.radians(config.critical_angle_deg))
    reach = config.max_range
    first = cast(world, start, u, config.mount_height, spread, max_t=reach)
    cos_i = -(u * first.normal).sum(axis=1)  # the incidence's cosine: the normal faces the ray
    met = np.isfinite(first.t)
    direct = met & (cos_i >= critical)
    out_range = np.where(direct, first.t, np.inf)
    weights = np.tile(weight, n)
    if config.bounces >= 1:
        away = np.flatnonzero(met & ~direct)
        if away.size:
            bounce_range = _one_bounce(world, start[away], u[away], first, away, axis, s, config)
            out_range[away] = bounce_range
    returned = np.where(np.isfinite(out_range), weights, 0.0)
    return Returns(out_range, returned), np.full(n, weight.sum())


def _one_bounce(
    world: Scene,
    start: np.ndarray,
    u: np.ndarray,
    first: Hits,
    away: np.ndarray,
    axis: np.ndarray,
    sub_rays: int,
    config: SonarConfig,
) -> np.ndarray:
    """The range (m; ``inf`` for none) each sub-ray ``away`` (indices into ``first``) returns from
    after one specular reflection off the surface ``first`` met it at (module docstring)."""
    reach = config.max_range
    spread = math.tan(config.half_width)
    lobe = math.cos(min(2 * math.radians(config.critical_angle_deg), math.pi))
    critical = math.cos(math.radians(config.critical_angle_deg))
    t1 = first.t[away]
    p1, n1 = first.point[away], first.normal[away]
    r1 = u - 2 * (u * n1).sum(axis=1)[:, None] * n1  # the specular reflection
    second = cast(world, p1, r1, config.mount_height, spread, t_before=t1, max_t=2 * reach)
    met = np.isfinite(second.t)
    t2 = np.where(met, second.t, 0.0)
    p2, n2 = second.point, second.normal
    r2 = r1 - 2 * (r1 * n2).sum(axis=1)[:, None] * n2
    home = start - p2  # the transducer, seen from the second surface
    t3 = np.hypot(home[:, 0], home[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        back = home / t3[:, None]
    # straight back: the second surface's lobe about its specular direction holds the way home, the
    # way is clear, and the echo arrives within the beam
    arrival = np.arctan2(-back[:, 1], -back[:, 0]) - np.repeat(axis, sub_rays)[away]
    within = np.abs(wrap_angles(arrival)) <= config.half_width
    straight = met & ((r2 * back).sum(axis=1) >= lobe) & within & (t1 + t2 + t3 <= 2 * reach)
    if straight.any():
        index = np.flatnonzero(straight)
        check = cast(
            world, p2[index], back[index], config.mount_height, spread, t_before=(t1 + t2)[index],
            max_t=math.inf,
        )  # fmt: skip
        straight[index] = ~(check.t < t3[index] - 1e-6)
    # back along its way: the second surface met within the critical angle
    retrace = met & ~straight & (-(r1 * n2).sum(axis=1) >= critical) & (t1 + t2 <= reach)
    out = np.full(len(away), np.inf)
    out = np.where(straight, (t1 + t2 + t3) / 2, out)
    return np.where(retrace, t1 + t2, out)


def echoes(returns: Returns, total: np.ndarray, config: SonarConfig) -> np.ndarray:
    """Each transducer's echo range (float64[N], m; ``inf`` for none): the nearest return range at
    which the weight returned within ``range_gate`` beyond it reaches ``echo_threshold`` of the
    beam's whole ``total`` (float64[N])."""
    n = len(total)
    rng = returns.range.reshape(n, -1)
    weight = returns.weight.reshape(n, -1)
    order = np.argsort(rng, axis=1)
    rng = np.take_along_axis(rng, order, axis=1)
    weight = np.take_along_axis(weight, order, axis=1)
    # gated[k, i]: the weight of the returns within [rng[k, i], rng[k, i] + gate]
    inside = (rng[:, None, :] >= rng[:, :, None]) & (rng[:, None, :] <= rng[:, :, None] + config.range_gate)
    gated = (inside * weight[:, None, :]).sum(axis=2)
    loud = np.isfinite(rng) & (gated >= config.echo_threshold * total[:, None] - 1e-12)
    first = np.argmax(loud, axis=1)
    return np.where(loud.any(axis=1), rng[np.arange(n), first], np.inf)


def sonar_scan(
    snapshot: WorldSnapshot,
    T_world_robot: Pose2,
    config: SonarConfig,
    rng: np.random.Generator,
    resolution: float = 0.05,
) -> RangeScan:
    """One reading of every transducer of the ring at ``T_world_robot`` (module docstring): bearing
    (each transducer's axis) and range from the robot's centre (the ring's radius plus the echo's
    range), NaN where no echo came within ``[min_range, max_range]``; the scan's ``beam_width`` and
    ``beam_origin`` describe the cones. Draws one normal variate per transducer from ``rng``."""
    layout = config.layout()
    pose = T_world_robot
    origin = pose.apply(layout.origin)
    axis = pose.theta + layout.bearing
    world = scene(snapshot, (pose.x, pose.y), config.max_range + config.ring_radius)
    returns, total = sonar_returns(world, origin, axis, config)
    echo = echoes(returns, total, config)
    noise = rng.standard_normal(config.count) * config.range_noise
    finite = np.isfinite(echo)
    measured = np.where(finite, echo, 0.0) * (1.0 + noise)
    kept = finite & (measured >= config.min_range) & (measured <= config.max_range)
    return RangeScan(
        bearing=layout.bearing.copy(),
        range=np.where(kept, config.ring_radius + measured, np.nan),
        resolution=resolution,
        beam_width=math.radians(config.beam_width_deg),
        beam_origin=config.ring_radius,
    )
