"""Procedural grey textures for the surfaces of the simulated world.

Every texture is a square, periodic (seamlessly tileable left-right and top-bottom) tile of grey levels
0..255, generated deterministically (each texture has its own ``numpy.random.default_rng`` seeded by the CRC32
of its name; no global RNG).  Most textures are built from noise filtered in the Fourier domain, which is
periodic by construction.  The stereo matcher (5x5 SAD on Laplacian-of-Gaussian images, ~76 px focal length)
sees surfaces from 0.5 m to 5 m, i.e. one pixel covers ~6.5 mm to ~65 mm of surface, so the "stereo" textures
carry structure at every scale from ~1 cm to ~0.5 m (~1/f amplitude spectra: equal contrast per octave).

Conventions: a tile is ``float32[size, size]`` indexed ``tile[row, col]``; ``col`` runs along ``u`` (the
horizontal axis along a surface, metres) and ``row`` along ``v`` (height on a wall, or the second floor axis,
metres).  A tile covers ``tile_metres x tile_metres`` (its default physical side), so a texel is
``tile_metres / size`` metres; texel ``(r, c)`` covers ``[c, c+1) x [r, r+1)`` in texel units (centre at
``c + 0.5``).  Texture coordinate (0, 0) is the corner of texel (0, 0).

Textures (``TEXTURE_NAMES``, in atlas order; default tile side in brackets):

- ``plaster`` (2.0 m): light grey (mean 170) painted wall, mottled 1/f noise plus soft blotches (std ~20);
  the "ordinary" wall, plain to the eye but still with stereo texture at every scale.
- ``brick`` (0.9 m): running-bond bricks 0.225 x 0.075 m (incl. 1 cm light mortar joints), 4 x 12 bricks
  per tile, per-brick grey plus fine noise; strong regular structure (a test for repetitive patterns).
- ``wood`` (1.0 m): planks 0.125 m wide running along ``u`` with end joints, warped grain stretched along
  ``u``, a few knots; mean ~120.  Strongly anisotropic but varies along ``u`` too.
- ``noise`` (1.0 m): high-contrast (std ~40) multi-octave 1/f noise, 1 cm..0.5 m: the easy case for stereo.
- ``checker`` (0.2 m): noise-free checkerboard of 0.1 m squares (grey 40 / 215), 2 x 2 squares per tile, with
  square edges exactly on texel boundaries 0 and size/2: corners sit at texture coordinates that are integer
  multiples of tile/2, for geometric tests.  Square (0, 0) (rows and cols < size/2) is dark.
- ``linoleum`` (0.6 m): floor covering, mottled speckle (mean 140) with faint darker seams of 0.3 m tiles.
- ``cloth`` (0.5 m): fine plain weave (period ~4 mm, averaged out by the mip pyramid at range), slubs and
  blotches; darker (mean 100).
- ``poster`` (1.5 m): overlapping rectangles, discs and text-like blocks of varied grey; high contrast,
  mean 128.
- ``stripes_h`` (1.0 m): horizontal stripes only (value depends only on the row), random widths 1..8 cm:
  stereo along horizontal epipolar lines has no texture (aperture problem), by design.
- ``stripes_v`` (1.0 m): vertical stripes only (value depends only on the column): the converse.
- ``blank`` (1.0 m): uniform grey 160: no texture at all, by design.

The renderer uses the ``TextureAtlas`` from ``build_atlas()`` (all tiles with their 2x2 box-filtered mip
pyramids in one flat array) and calls ``sample_texel`` from its numba kernel.
"""

from __future__ import annotations

import functools
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

TEXTURE_NAMES: tuple[str, ...] = (
    "plaster",
    "brick",
    "wood",
    "noise",
    "checker",
    "linoleum",
    "cloth",
    "poster",
    "stripes_h",
    "stripes_v",
    "blank",
)

#: Default physical side of each texture's tile, metres.
TILE_METRES: dict[str, float] = {
    "plaster": 2.0,
    "brick": 0.9,
    "wood": 1.0,
    "noise": 1.0,
    "checker": 0.2,
    "linoleum": 0.6,
    "cloth": 0.5,
    "poster": 1.5,
    "stripes_h": 1.0,
    "stripes_v": 1.0,
    "blank": 1.0,
}

#: Side, in texels, of every tile in the atlas (level 0).
ATLAS_SIZE: int = 512

_SQRT2 = 1.4142135623730951

Rng = np.random.Generator
F64 = np.ndarray


# ---------------------------------------------------------------------------------------------------------
# Periodic building blocks
# ---------------------------------------------------------------------------------------------------------


def _freqs(size: int, tile_m: float) -> tuple[F64, F64]:
    """Frequencies (cycles/metre) of the rfft2 of a [size, size] tile: fv[size, 1], fu[1, size//2+1]."""
    d = tile_m / size
    return np.fft.fftfreq(size, d)[:, None], np.fft.rfftfreq(size, d)[None, :]


def _spectral_noise(
    rng: Rng,
    size: int,
    tile_m: float,
    lo_m: float,
    hi_m: float,
    slope: float = 1.0,
    stretch_u: float = 1.0,
) -> F64:
    """Periodic noise, float64[size, size], zero mean and unit std.

    White noise filtered in the Fourier domain with amplitude ~ f**-slope (slope 1 = 1/f: equal contrast per
    octave) for wavelengths between ``lo_m`` and ``hi_m`` metres (soft roll-offs on both sides: gain
    0.61 at ``lo_m``, 0.63 at ``hi_m``).
    ``stretch_u`` > 1 elongates features along u (columns) by that factor.
    """
    fv, fu = _freqs(size, tile_m)
    f = np.hypot(fu * stretch_u, fv)
    f[0, 0] = 1.0
    amp = f**-slope * np.exp(-0.5 * (f * lo_m) ** 2) * (1.0 - np.exp(-((f * hi_m) ** 4)))
    amp[0, 0] = 0.0
    x = np.fft.irfft2(np.fft.rfft2(rng.standard_normal((size, size))) * amp, s=(size, size))
    return (x - x.mean()) / x.std()


def _blur(x: F64, sigma_texels: float) -> F64:
    """Periodic Gaussian blur of a square float64 tile (sigma in texels), via the FFT."""
    n = x.shape[0]
    fv, fu = _freqs(n, float(n))  # cycles per texel
    g = np.exp(-2.0 * np.pi**2 * sigma_texels**2 * (fu**2 + fv**2))
    return np.fft.irfft2(np.fft.rfft2(x) * g, s=x.shape)


def _coords(size: int, tile_m: float) -> tuple[F64, F64]:
    """Texel-centre coordinates in metres: v[size, 1] (rows) and u[1, size] (columns)."""
    c = (np.arange(size) + 0.5) * (tile_m / size)
    return c[:, None], c[None, :]


def _wrapped(d: F64, period: float) -> F64:
    """Signed periodic difference in [-period/2, period/2)."""
    return (d + 0.5 * period) % period - 0.5 * period


def _paint_rect(img: F64, r0: int, c0: int, h: int, w: int, value: float) -> None:
    """Fill a rectangle (wrapping across the tile edges) with ``value``, in place."""
    n = img.shape[0]
    img[np.ix_(np.arange(r0, r0 + min(h, n)) % n, np.arange(c0, c0 + min(w, n)) % n)] = value


def _paint_disc(img: F64, rc: float, cc: float, radius: float, value: float) -> None:
    """Fill a disc of centre (rc, cc) and ``radius`` (texels, wrapping), in place."""
    n = img.shape[0]
    lo_r, lo_c, k = int(np.floor(rc - radius)), int(np.floor(cc - radius)), min(int(2 * radius) + 2, n)
    rr, cc_ = np.arange(lo_r, lo_r + k), np.arange(lo_c, lo_c + k)
    inside = (rr[:, None] + 0.5 - rc) ** 2 + (cc_[None, :] + 0.5 - cc) ** 2 <= radius**2
    ix = np.ix_(rr % n, cc_ % n)
    img[ix] = np.where(inside, value, img[ix])


# ---------------------------------------------------------------------------------------------------------
# The textures: each returns float64[size, size], not yet clipped
# ---------------------------------------------------------------------------------------------------------


def _plaster(rng: Rng, n: int, t: float) -> F64:
    mottle = _spectral_noise(rng, n, t, 0.006, 1.0)
    blotch = np.tanh(1.5 * _spectral_noise(rng, n, t, 0.05, 0.8, slope=1.5))
    return 170.0 + 17.0 * mottle + 12.0 * blotch


def _brick(rng: Rng, n: int, t: float) -> F64:
    length, height, mortar = t / 4, t / 12, 0.01  # 4 bricks per course, 12 courses per tile
    v, u = _coords(n, t)
    course = np.floor(v / height).astype(int)  # [n, 1]
    shifted = u + 0.5 * length * (course % 2)  # running bond: odd courses offset by half a brick
    col = np.floor(shifted / length).astype(int) % 4
    is_mortar = ((v % height) < mortar) | ((shifted % length) < mortar)
    brick_grey = rng.normal(110.0, 22.0, size=(12, 4))[course % 12, col]
    body = brick_grey + 9.0 * _spectral_noise(rng, n, t, 0.004, 0.06)
    joint = 185.0 + 6.0 * _spectral_noise(rng, n, t, 0.004, 0.05)
    return _blur(np.where(is_mortar, joint, body), 0.6)


def _wood(rng: Rng, n: int, t: float) -> F64:
    v, u = _coords(n, t)
    n_planks = 8
    plank_w = t / n_planks
    plank = np.floor(v / plank_w).astype(int)  # [n, 1]
    # End joints: two per plank per tile at random u; each board segment gets its own tone and grain phase.
    first = rng.uniform(0.0, t, size=n_planks)
    joints = np.stack([first, first + rng.uniform(0.3, 0.7, size=n_planks) * t], axis=1) % t
    joints.sort(axis=1)
    seg = ((u >= joints[:, 0][plank]).astype(int) + (u >= joints[:, 1][plank])) % 2  # [n, n]
    board = plank * 2 + seg
    tone = rng.normal(0.0, 12.0, size=2 * n_planks)[board]
    phase0 = rng.uniform(0.0, 2 * np.pi, size=2 * n_planks)[board]
    rings = rng.uniform(60.0, 110.0, size=2 * n_planks)[board]  # rings per metre across the board
    warp = _spectral_noise(rng, n, t, 0.02, 0.5, slope=1.5, stretch_u=6.0)
    phase = 2 * np.pi * rings * (v % plank_w) + phase0 + 4.0 * warp
    knots = np.zeros((n, n))
    for _ in range(7):
        ku, kv = rng.uniform(0.0, t), (rng.integers(n_planks) + rng.uniform(0.3, 0.7)) * plank_w
        ru, rv = rng.uniform(0.012, 0.025), rng.uniform(0.008, 0.015)
        d2 = (_wrapped(u - ku, t) / ru) ** 2 + (_wrapped(v - kv, t) / rv) ** 2
        halo = np.exp(-d2 / 6.0)
        phase += 5.0 * halo  # the grain flows around the knot
        knots += (halo * halo * halo) ** 2  # exp(-d2): the dark core
    grain = (0.5 + 0.5 * np.sin(phase)) ** 3
    streaks = _spectral_noise(rng, n, t, 0.004, 0.3, stretch_u=8.0)
    fine = _spectral_noise(rng, n, t, 0.004, 0.1)
    gap = (v % plank_w < 0.002) | (np.abs(_wrapped(u - joints[:, 0][plank], t)) < 0.001)
    gap |= np.abs(_wrapped(u - joints[:, 1][plank], t)) < 0.001
    wood = 135.0 + tone - 30.0 * grain + 9.0 * streaks + 5.0 * fine - 70.0 * knots
    return _blur(np.where(gap, 50.0, wood), 0.5)


def _noise(rng: Rng, n: int, t: float) -> F64:
    return 128.0 + 40.0 * _spectral_noise(rng, n, t, 0.008, 0.5)


def _checker(rng: Rng, n: int, t: float) -> F64:
    half = np.arange(n) >= n // 2
    return np.where(half[:, None] ^ half[None, :], 215.0, 40.0)


def _linoleum(rng: Rng, n: int, t: float) -> F64:
    v, u = _coords(n, t)
    cell = 0.3
    tile_tone = rng.normal(0.0, 4.0, size=(2, 2))[(v // cell).astype(int) % 2, (u // cell).astype(int) % 2]
    mottle = _spectral_noise(rng, n, t, 0.008, 0.3)
    clouds = _spectral_noise(rng, n, t, 0.05, 0.6, slope=1.5)
    chips = _spectral_noise(rng, n, t, 0.003, 0.02)
    speckle = np.where(chips > 1.8, 30.0, 0.0) + np.where(chips < -2.0, -30.0, 0.0)
    seam = (np.abs(_wrapped(v, cell)) < 0.0015) | (np.abs(_wrapped(u, cell)) < 0.0015)
    return _blur(140.0 + tile_tone + 14.0 * mottle + 8.0 * clouds + speckle - 20.0 * seam, 0.5)


def _cloth(rng: Rng, n: int, t: float) -> F64:
    r, c = np.arange(n)[:, None], np.arange(n)[None, :]
    over = ((r // 2 + c // 2) % 2).astype(float)  # plain weave, 2 texels (~2 mm) per thread
    shade = np.cos(np.pi * ((np.where(over > 0, c, r) % 2) - 0.5))  # round threads
    weave = 10.0 * (over - 0.5) + 6.0 * shade
    slubs = rng.normal(0.0, 5.0, size=n // 2)[r // 2] + rng.normal(0.0, 5.0, size=n // 2)[c // 2]
    blotch = _spectral_noise(rng, n, t, 0.005, 0.4)
    return 100.0 + weave + slubs + 16.0 * blotch


def _poster(rng: Rng, n: int, t: float) -> F64:
    px = n / t  # texels per metre
    img = 128.0 + 20.0 * _spectral_noise(rng, n, t, 0.05, 0.7)
    shapes: list[tuple[float, Callable[[], None]]] = []
    for _ in range(70):
        h, w = np.exp(rng.uniform(np.log(0.02), np.log(0.45), size=2)) * px
        r0, c0, val = int(rng.integers(n)), int(rng.integers(n)), float(rng.uniform(25.0, 240.0))
        shapes.append((h * w, functools.partial(_paint_rect, img, r0, c0, int(h) + 1, int(w) + 1, val)))
    for _ in range(45):
        rad = float(np.exp(rng.uniform(np.log(0.01), np.log(0.2)))) * px
        rc, cc, val = float(rng.uniform(0, n)), float(rng.uniform(0, n)), float(rng.uniform(25.0, 240.0))
        shapes.append((np.pi * rad**2, functools.partial(_paint_disc, img, rc, cc, rad, val)))
    for _, paint in sorted(shapes, key=lambda s: -s[0]):  # large shapes first, small ones stay visible
        paint()
    for _ in range(14):  # text-like blocks: lines of "words" made of letter-sized dark/light marks
        r0, c0 = int(rng.integers(n)), int(rng.integers(n))
        lh = max(2, int(rng.uniform(0.008, 0.03) * px))  # letter height, texels
        width = int(rng.uniform(0.1, 0.4) * px)
        ink = float(rng.choice([rng.uniform(25.0, 70.0), rng.uniform(190.0, 235.0)]))
        _paint_rect(
            img, r0 - lh // 2, c0 - lh // 2, int(rng.integers(3, 9)) * 2 * lh, width + lh, 255.0 - ink
        )
        for line in range(int(rng.integers(3, 9))):
            col = 0
            while col < width:
                letter = max(1, int(lh * rng.uniform(0.3, 0.8)))
                if rng.uniform() > 0.15:  # else a space between words
                    _paint_rect(img, r0 + 2 * line * lh, c0 + col, lh, letter, ink)
                col += letter + max(1, lh // 4)
    img += 3.0 * _spectral_noise(rng, n, t, 0.003, 0.05)
    return img - img.mean() + 128.0


def _stripe_profile(rng: Rng, n: int, t: float) -> F64:
    """float64[n]: periodic random stripes of 1..8 cm with grey steps of at least 40 between neighbours."""
    widths: list[float] = []
    while sum(widths) < t:
        widths.append(float(rng.uniform(0.01, 0.08)))
    if abs(sum(widths[:-1]) - t) < abs(sum(widths) - t) and len(widths) > 2:
        widths.pop()  # rescale by the factor closest to 1
    edges = np.round(np.cumsum(widths) * (n / sum(widths))).astype(int)
    values = [float(rng.uniform(30.0, 225.0))]
    while len(values) < len(widths) + 1:
        x = float(rng.uniform(30.0, 225.0))
        if abs(x - values[-1]) >= 40.0:
            values.append(x)
    if abs(values[-1] - values[0]) < 40.0:  # the wrapped first/last stripes must differ too
        values[-1] = (values[0] + 97.5) % 195.0 + 30.0
    profile = np.asarray(values[1:])[np.searchsorted(edges, np.arange(n), side="right")]
    return np.roll(profile, -(int(edges[0]) // 2))  # texel 0 in mid-stripe: no edge at the wrap


def _stripes_h(rng: Rng, n: int, t: float) -> F64:
    return np.repeat(_stripe_profile(rng, n, t)[:, None], n, axis=1)


def _stripes_v(rng: Rng, n: int, t: float) -> F64:
    return np.repeat(_stripe_profile(rng, n, t)[None, :], n, axis=0)


def _blank(rng: Rng, n: int, t: float) -> F64:
    return np.full((n, n), 160.0)


_GENERATORS: dict[str, Callable[[Rng, int, float], F64]] = {
    "plaster": _plaster,
    "brick": _brick,
    "wood": _wood,
    "noise": _noise,
    "checker": _checker,
    "linoleum": _linoleum,
    "cloth": _cloth,
    "poster": _poster,
    "stripes_h": _stripes_h,
    "stripes_v": _stripes_v,
    "blank": _blank,
}


def _check_name(name: str) -> None:
    if name not in _GENERATORS:
        raise ValueError(f"unknown texture {name!r}; known textures: {', '.join(TEXTURE_NAMES)}")


def texture_tile(name: str, size: int = ATLAS_SIZE) -> np.ndarray:
    """Level-0 tile of texture ``name``: float32[size, size], grey 0..255, periodic, deterministic.

    The tile covers ``TILE_METRES[name]`` metres on each side (texel = TILE_METRES[name] / size metres).
    ``size`` must be a power of two, 16..4096.  Raises ValueError naming the texture if ``name`` is unknown.
    A fresh array is returned on every call.
    """
    _check_name(name)
    if not (16 <= size <= 4096 and size & (size - 1) == 0):
        raise ValueError(f"texture {name!r}: size must be a power of two in 16..4096, got {size}")
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    return np.clip(_GENERATORS[name](rng, size, TILE_METRES[name]), 0.0, 255.0).astype(np.float32)


def mip_pyramid(tile: np.ndarray) -> list[np.ndarray]:
    """Mip levels of a square power-of-two tile: [tile, 2x2 box mean of it, ..., 1x1], all float32.

    Level k has side ``size >> k``; the aligned 2x2 blocks make every level as periodic as the tile.
    """
    levels = [np.ascontiguousarray(tile, dtype=np.float32)]
    while levels[-1].shape[0] > 1:
        a = levels[-1]
        h = a.shape[0] // 2
        levels.append(a.reshape(h, 2, h, 2).mean(axis=(1, 3), dtype=np.float32))
    return levels


@dataclass(frozen=True)
class TextureAtlas:
    """All textures with their mip pyramids, as plain (read-only) arrays that numba kernels can take.

    Texture ``i``'s level ``L`` is the row-major float32[s, s] block ``texels[o : o + s*s]`` with
    ``o = level_offset[i, L]`` and ``s = level_size[i, L] = level_size[i, 0] >> L``.
    """

    names: tuple[str, ...]
    texels: np.ndarray  # float32[N]: all mip levels of all textures, flattened row-major, level 0 first
    level_offset: np.ndarray  # int64[n_textures, max_levels]: start index in texels (-1 past the last level)
    level_size: (
        np.ndarray
    )  # int64[n_textures, max_levels]: side of each level (size >> level), 0 past the last
    n_levels: np.ndarray  # int64[n_textures]: number of mip levels (log2(size) + 1)
    tile_metres: np.ndarray  # float64[n_textures]: default tile side, metres
    mean: np.ndarray  # float64[n_textures]: mean grey of level 0

    def index(self, name: str) -> int:
        """Atlas index of texture ``name``; ValueError naming it if unknown."""
        if name not in self.names:
            raise ValueError(f"unknown texture {name!r}; known textures: {', '.join(self.names)}")
        return self.names.index(name)


@functools.lru_cache(maxsize=1)
def build_atlas() -> TextureAtlas:
    """Atlas of all ``TEXTURE_NAMES`` at ``ATLAS_SIZE`` texels (cached, deterministic, read-only arrays)."""
    pyramids = [mip_pyramid(texture_tile(name, ATLAS_SIZE)) for name in TEXTURE_NAMES]
    max_levels = max(len(p) for p in pyramids)
    offset = np.full((len(pyramids), max_levels), -1, dtype=np.int64)
    side = np.zeros((len(pyramids), max_levels), dtype=np.int64)
    start = 0
    for i, levels in enumerate(pyramids):
        for k, level in enumerate(levels):
            offset[i, k], side[i, k] = start, level.shape[0]
            start += level.size
    texels = np.concatenate([level.ravel() for levels in pyramids for level in levels])
    arrays = [
        texels,
        offset,
        side,
        np.array([len(p) for p in pyramids], dtype=np.int64),
        np.array([TILE_METRES[name] for name in TEXTURE_NAMES], dtype=np.float64),
        np.array([p[0].mean(dtype=np.float64) for p in pyramids], dtype=np.float64),
    ]
    for a in arrays:
        a.flags.writeable = False
    return TextureAtlas(TEXTURE_NAMES, *arrays)


@numba.njit(cache=True, inline="always")
def _bilinear(texels: np.ndarray, base: int, s: int, u: float, v: float, tile_m: float) -> float:
    """Bilinear, wrapping sample of the level of side ``s`` starting at ``texels[base]``."""
    mask = s - 1
    scale = s / tile_m  # level texels per metre
    x = u * scale - 0.5  # texel centres at integers
    y = v * scale - 0.5
    xf = np.floor(x)
    yf = np.floor(y)
    fx = x - xf
    fy = y - yf
    c0 = int(xf) & mask  # two's complement: also wraps negative coordinates
    r0 = int(yf) & mask
    c1 = (c0 + 1) & mask
    row0 = base + r0 * s
    row1 = base + ((r0 + 1) & mask) * s
    a = texels[row0 + c0]
    b = texels[row0 + c1]
    c = texels[row1 + c0]
    d = texels[row1 + c1]
    top = a + fx * (b - a)
    return float(top + fy * (c + fx * (d - c) - top))


@numba.njit(cache=True)
def sample_texel(
    texels: np.ndarray,
    level_offset: np.ndarray,
    level_size: np.ndarray,
    n_levels: np.ndarray,
    tex: int,
    u: float,
    v: float,
    footprint_m: float,
    tile_m: float,
) -> float:
    """Anti-aliased grey value (0..255) of texture ``tex`` at surface point (u, v), metres.

    The texture repeats with period ``tile_m`` metres in u and v. ``footprint_m`` is the side of the
    pixel's footprint on the surface (metres). With r = footprint_m / texel_m (texel_m = tile_m /
    level_size[tex, 0]) in level-0 texels, the lower level is L = floor(log2(r)) (0 when r <= 1) and the
    result blends the bilinear, wrapping samples of levels L and L + 1 with weight r / 2^L - 1 on L + 1
    (trilinear filtering, linear in r between levels), so the filter changes smoothly with distance and
    never steps between levels. Texel (r, c) is centred at (c + 0.5, r + 0.5) texels. No allocation, no
    transcendental calls; level sides must be powers of two (wrapping is a bit mask).
    """
    ratio = footprint_m * level_size[tex, 0] / tile_m  # footprint in level-0 texels
    last = n_levels[tex] - 1
    level = 0
    power = 1.0
    # a short loop of compares beats log2 (a libm call) here
    while ratio >= 2.0 * power and level < last:
        level += 1
        power *= 2.0
    low = _bilinear(texels, level_offset[tex, level], level_size[tex, level], u, v, tile_m)
    if level >= last or ratio <= power:
        return low
    weight = min(ratio / power - 1.0, 1.0)
    high = _bilinear(texels, level_offset[tex, level + 1], level_size[tex, level + 1], u, v, tile_m)
    return low + weight * (high - low)


def sample(atlas: TextureAtlas, tex: int, u: float, v: float, footprint_m: float, tile_m: float) -> float:
    """Plain-Python convenience wrapper of ``sample_texel`` on an atlas (see there for the arguments)."""
    return float(
        sample_texel(
            atlas.texels, atlas.level_offset, atlas.level_size, atlas.n_levels, tex, u, v, footprint_m, tile_m
        )
    )
