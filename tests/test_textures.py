"""Tests of spinoza.sim.textures: periodic, deterministic procedural tiles, their mip pyramids and the
sampler."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from spinoza.sim import textures as tx

NAMES = tx.TEXTURE_NAMES
TEXTURED = tuple(n for n in NAMES if n != "blank")
SIZE = tx.ATLAS_SIZE
FOCAL_PX = 76.0


@pytest.fixture(scope="module")
def tiles() -> dict[str, np.ndarray]:
    return {name: tx.texture_tile(name) for name in NAMES}


@pytest.fixture(scope="module")
def atlas() -> tx.TextureAtlas:
    return tx.build_atlas()


def level(atlas: tx.TextureAtlas, tex: int, k: int) -> np.ndarray:
    s = int(atlas.level_size[tex, k])
    o = int(atlas.level_offset[tex, k])
    return atlas.texels[o : o + s * s].reshape(s, s)


def normalised_log(tile: np.ndarray, sigma_texels: float) -> np.ndarray:
    """Periodic scale-normalised Laplacian of Gaussian, sigma**2 * LoG, computed in the Fourier domain."""
    n = tile.shape[0]
    f2 = np.fft.fftfreq(n)[:, None] ** 2 + np.fft.rfftfreq(n)[None, :] ** 2
    s2 = sigma_texels**2
    gain = -4.0 * np.pi**2 * f2 * s2 * np.exp(-2.0 * np.pi**2 * s2 * f2)
    return np.fft.irfft2(np.fft.rfft2(tile.astype(np.float64)) * gain, s=tile.shape)


def wraps_seamlessly(tile: np.ndarray) -> bool:
    """The wrap seam (last row/col next to the first) is no rougher than the roughest interior seam.

    Checked for both axes with the max and the mean absolute difference across the seam.
    """
    for a in (tile, tile.T):
        a = a.astype(np.float64)
        interior = np.abs(np.diff(a, axis=1))
        seam = np.abs(a[:, 0] - a[:, -1])
        if seam.max() > interior.max() or seam.mean() > interior.mean(axis=0).max():
            return False
    return True


def test_names_in_documented_order() -> None:
    assert NAMES == (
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
    assert set(tx.TILE_METRES) == set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_tile_is_float32_square_within_grey_range(tiles: dict[str, np.ndarray], name: str) -> None:
    t = tiles[name]
    assert t.shape == (SIZE, SIZE) and t.dtype == np.float32
    assert t.min() >= 0.0 and t.max() <= 255.0


@pytest.mark.parametrize("name", NAMES)
def test_tile_is_deterministic(tiles: dict[str, np.ndarray], name: str) -> None:
    assert tx.texture_tile(name).tobytes() == tiles[name].tobytes()


def test_tiles_differ_from_each_other(tiles: dict[str, np.ndarray]) -> None:
    # Each texture has its own seed: e.g. the two stripe textures are not transposes of each other.
    assert not np.array_equal(tiles["stripes_h"], tiles["stripes_v"].T)
    assert len({tiles[n].tobytes() for n in NAMES}) == len(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_tile_is_periodic(tiles: dict[str, np.ndarray], name: str) -> None:
    assert wraps_seamlessly(tiles[name])


def test_periodicity_check_catches_a_non_periodic_tile(tiles: dict[str, np.ndarray]) -> None:
    # A crop of a periodic tile is not periodic: the check above must be able to fail.
    assert not wraps_seamlessly(tiles["noise"][:384, :384])
    assert not wraps_seamlessly(tiles["plaster"][:384, :384])


@pytest.mark.parametrize("size", [64, 256])
def test_other_sizes_are_valid_periodic_tiles(size: int) -> None:
    for name in NAMES:
        t = tx.texture_tile(name, size)
        assert t.shape == (size, size) and t.min() >= 0.0 and t.max() <= 255.0
        assert wraps_seamlessly(t)


def test_blank_is_uniform(tiles: dict[str, np.ndarray]) -> None:
    assert np.all(tiles["blank"] == tiles["blank"][0, 0])


def test_stripes_h_depend_only_on_the_row(tiles: dict[str, np.ndarray]) -> None:
    t = tiles["stripes_h"]
    assert np.all(np.diff(t, axis=1) == 0.0)
    assert np.count_nonzero(np.diff(t, axis=0)) >= 10


def test_stripes_v_depend_only_on_the_column(tiles: dict[str, np.ndarray]) -> None:
    t = tiles["stripes_v"]
    assert np.all(np.diff(t, axis=0) == 0.0)
    assert np.count_nonzero(np.diff(t, axis=1)) >= 10


@pytest.mark.parametrize("name", ["stripes_h", "stripes_v"])
def test_stripe_widths_are_1_to_8_cm(tiles: dict[str, np.ndarray], name: str) -> None:
    t = tiles[name]
    profile = t[:, 0] if name == "stripes_h" else t[0, :]
    edges = np.flatnonzero(profile != np.roll(profile, 1))  # stripe starts, cyclically
    widths_m = np.diff(np.append(edges, edges[0] + SIZE)) * tx.TILE_METRES[name] / SIZE
    # 1..8 cm drawn, rescaled by < 8 % to fit the tile exactly, rounded to texels of 2 mm.
    assert widths_m.min() >= 0.007 and widths_m.max() <= 0.09
    assert len(widths_m) >= 15


@pytest.mark.parametrize("name", TEXTURED)
@pytest.mark.parametrize("distance_m", [0.5, 5.0])
def test_texture_has_stereo_contrast_at_the_pixel_scale(
    tiles: dict[str, np.ndarray], name: str, distance_m: float
) -> None:
    """Scale-normalised LoG std at sigma = one pixel footprint (6.6 mm at 0.5 m, 66 mm at 5 m) >= 3 grey.

    These sigmas tune the LoG to structures of ~1.5-3 cm and ~15-30 cm, the two ends of the brief's
    1 cm..10 cm range seen by the matcher.  The scale-normalised response is invariant under magnification,
    so this is what the matcher's LoG at sigma = 1 px sees of the surface at that distance.  For comparison,
    white sensor noise of std 2 grey gives std 2 / (sigma * sqrt(2 pi)) = 0.8 at sigma = 1 px: the threshold
    asks for a per-pixel SNR of about 4 before the 5x5 SAD aggregation.
    """
    sigma_texels = (distance_m / FOCAL_PX) / (tx.TILE_METRES[name] / SIZE)
    assert normalised_log(tiles[name], sigma_texels).std() >= 3.0


def test_stereo_contrast_check_can_fail(tiles: dict[str, np.ndarray]) -> None:
    # Plaster blurred to 3 cm and the blank wall must fail the fine-scale contrast requirement.
    texel = tx.TILE_METRES["plaster"] / SIZE
    f2 = np.fft.fftfreq(SIZE)[:, None] ** 2 + np.fft.rfftfreq(SIZE)[None, :] ** 2
    gauss = np.exp(-2.0 * np.pi**2 * (0.03 / texel) ** 2 * f2)
    blurred = np.fft.irfft2(np.fft.rfft2(tiles["plaster"].astype(np.float64)) * gauss, s=(SIZE, SIZE))
    assert normalised_log(blurred, (0.5 / FOCAL_PX) / texel).std() < 3.0
    assert normalised_log(tiles["blank"], 5.0).std() < 1e-6


@pytest.mark.parametrize(
    ("name", "mean_lo", "mean_hi"),
    [
        ("plaster", 165, 175),
        ("wood", 112, 128),
        ("linoleum", 134, 146),
        ("cloth", 95, 105),
        ("poster", 123, 133),
    ],
)
def test_mean_grey_levels(tiles: dict[str, np.ndarray], name: str, mean_lo: float, mean_hi: float) -> None:
    assert mean_lo <= tiles[name].mean() <= mean_hi


def test_contrasts(tiles: dict[str, np.ndarray]) -> None:
    assert 15.0 <= tiles["plaster"].std() <= 25.0
    assert 35.0 <= tiles["noise"].std() <= 45.0
    assert tiles["poster"].std() >= 40.0


def test_wood_varies_along_u(tiles: dict[str, np.ndarray]) -> None:
    # Not mere stripes along u: the spread along each row is substantial.
    assert tiles["wood"].std(axis=1).mean() >= 8.0


def test_brick_has_light_bed_joints_between_12_courses(tiles: dict[str, np.ndarray]) -> None:
    t = tiles["brick"]
    texel = tx.TILE_METRES["brick"] / SIZE
    height = tx.TILE_METRES["brick"] / 12
    v = (np.arange(SIZE) + 0.5) * texel
    in_joint = (v % height > 0.002) & (v % height < 0.008)  # well inside the 1 cm bed joints
    in_brick = (v % height > 0.015) & (v % height < height - 0.005)
    row_mean = t.mean(axis=1)
    assert row_mean[in_joint].min() > 170.0 > row_mean[in_brick].max()
    assert len(np.unique(np.floor(v[in_joint] / height))) == 12


def test_checker_squares_and_corner(tiles: dict[str, np.ndarray]) -> None:
    t = tiles["checker"]
    h = SIZE // 2
    assert np.all(t[:h, :h] == 40.0) and np.all(t[h:, h:] == 40.0)
    assert np.all(t[:h, h:] == 215.0) and np.all(t[h:, :h] == 215.0)
    assert np.all(t[:, h - 1] != t[:, h]) and np.all(t[h - 1, :] != t[h, :])  # edges exactly at size/2
    assert np.all(t[:, -1] != t[:, 0]) and np.all(t[-1, :] != t[0, :])  # and at 0 (the wrap)


def test_checker_edges_stay_put_in_every_mip_level(atlas: tx.TextureAtlas) -> None:
    i = atlas.index("checker")
    for k in range(int(atlas.n_levels[i]) - 1):  # every level down to 2x2 is a sharp 2x2-square checker
        s = SIZE >> k
        upper = np.arange(s) >= s // 2
        assert np.array_equal(level(atlas, i, k), np.where(upper[:, None] ^ upper[None, :], 215.0, 40.0))


def test_checker_edge_is_exactly_at_half_tile_when_sampled(atlas: tx.TextureAtlas) -> None:
    i = atlas.index("checker")
    tm = tx.TILE_METRES["checker"]
    half_texel = tm / SIZE / 2
    y = 0.25 * tm  # inside the top row of squares
    assert tx.sample(atlas, i, tm / 2, y, 1e-6, tm) == pytest.approx(127.5)
    assert tx.sample(atlas, i, 0.0, y, 1e-6, tm) == pytest.approx(127.5)
    assert tx.sample(atlas, i, tm / 2 - half_texel, y, 1e-6, tm) == pytest.approx(40.0)
    assert tx.sample(atlas, i, tm / 2 + half_texel, y, 1e-6, tm) == pytest.approx(215.0)
    assert tx.sample(atlas, i, tm / 2, tm / 2, 1e-6, tm) == pytest.approx(127.5)  # the corner


def test_atlas_layout(atlas: tx.TextureAtlas, tiles: dict[str, np.ndarray]) -> None:
    n_levels = SIZE.bit_length()
    assert atlas.names == NAMES
    assert atlas.texels.dtype == np.float32 and atlas.texels.ndim == 1
    assert atlas.level_offset.dtype == np.int64 and atlas.level_size.dtype == np.int64
    assert atlas.n_levels.dtype == np.int64 and np.all(atlas.n_levels == n_levels)
    assert atlas.texels.size == len(NAMES) * sum((SIZE >> k) ** 2 for k in range(n_levels))
    assert np.array_equal(atlas.tile_metres, [tx.TILE_METRES[n] for n in NAMES])
    for i, name in enumerate(NAMES):
        assert atlas.index(name) == i
        assert np.array_equal(level(atlas, i, 0), tiles[name])
        assert atlas.mean[i] == pytest.approx(tiles[name].mean(dtype=np.float64), abs=1e-9)
        assert list(atlas.level_size[i, :n_levels]) == [SIZE >> k for k in range(n_levels)]
        assert np.all(atlas.level_offset[i, n_levels:] == -1) and np.all(atlas.level_size[i, n_levels:] == 0)


def test_mip_levels_are_2x2_means_down_to_the_mean(atlas: tx.TextureAtlas) -> None:
    for i in range(len(NAMES)):
        for k in range(1, int(atlas.n_levels[i])):
            prev = level(atlas, i, k - 1).astype(np.float64)
            s = prev.shape[0] // 2
            np.testing.assert_allclose(
                level(atlas, i, k), prev.reshape(s, 2, s, 2).mean(axis=(1, 3)), atol=1e-4
            )
        last = level(atlas, i, int(atlas.n_levels[i]) - 1)
        assert last.shape == (1, 1) and last[0, 0] == pytest.approx(atlas.mean[i], abs=1e-3)


def test_atlas_is_cached_and_read_only(atlas: tx.TextureAtlas) -> None:
    assert tx.build_atlas() is atlas
    with pytest.raises(ValueError):
        atlas.texels[0] = 1.0


def test_sample_at_texel_centres_returns_texels(atlas: tx.TextureAtlas) -> None:
    rng = np.random.default_rng(1)
    for i, name in enumerate(NAMES):
        tm = tx.TILE_METRES[name]
        lv = level(atlas, i, 0)
        for r, c in rng.integers(0, SIZE, size=(20, 2)):
            u, v = (c + 0.5) * tm / SIZE, (r + 0.5) * tm / SIZE
            assert tx.sample(atlas, i, u, v, 1e-5, tm) == pytest.approx(float(lv[r, c]), abs=1e-3)


def test_sample_interpolates_bilinearly_between_texel_centres(atlas: tx.TextureAtlas) -> None:
    i = atlas.index("noise")
    tm = tx.TILE_METRES["noise"]
    lv = level(atlas, i, 0).astype(np.float64)
    r, c = 100, 200
    u, v = (c + 0.5 + 0.25) * tm / SIZE, (r + 0.5 + 0.5) * tm / SIZE
    expected = 0.5 * (0.75 * lv[r, c] + 0.25 * lv[r, c + 1]) + 0.5 * (
        0.75 * lv[r + 1, c] + 0.25 * lv[r + 1, c + 1]
    )
    assert tx.sample(atlas, i, u, v, 0.0, tm) == pytest.approx(expected, abs=1e-3)
    # Across the wrap: between the last and the first texel.
    assert tx.sample(atlas, i, tm, 0.5 * tm / SIZE, 0.0, tm) == pytest.approx(
        0.5 * (lv[0, -1] + lv[0, 0]), abs=1e-3
    )


def test_sample_wraps_with_the_tile_period(atlas: tx.TextureAtlas) -> None:
    rng = np.random.default_rng(2)
    for i, name in enumerate(NAMES):
        tm = 1.7 * tx.TILE_METRES[name]  # any tile side, not only the default
        for u, v, fp in zip(
            rng.uniform(0, tm, 10), rng.uniform(0, tm, 10), rng.uniform(0, 0.05, 10), strict=True
        ):
            ref = tx.sample(atlas, i, u, v, fp, tm)
            assert tx.sample(atlas, i, u + tm, v - 3 * tm, fp, tm) == pytest.approx(ref, abs=1e-3)
            assert tx.sample(atlas, i, u - 7 * tm, v + 11 * tm, fp, tm) == pytest.approx(ref, abs=1e-3)


def test_sample_with_huge_footprint_returns_the_mean(atlas: tx.TextureAtlas) -> None:
    for i, name in enumerate(NAMES):
        tm = tx.TILE_METRES[name]
        assert tx.sample(atlas, i, 0.123, -4.56, 100.0, tm) == pytest.approx(atlas.mean[i], abs=1e-3)


def test_sample_at_a_power_of_two_footprint_is_that_level_alone(atlas: tx.TextureAtlas) -> None:
    i = atlas.index("noise")
    tm = tx.TILE_METRES["noise"]
    texel = tm / SIZE
    for k in range(1, 5):
        lv = level(atlas, i, k)
        s = SIZE >> k
        u, v = (7 + 0.5) * tm / s, (3 + 0.5) * tm / s  # centre of level-k texel (3, 7)
        assert tx.sample(atlas, i, u, v, 2.0**k * texel, tm) == pytest.approx(float(lv[3, 7]), abs=1e-3)


def test_sample_blends_neighbouring_levels_continuously(atlas: tx.TextureAtlas) -> None:
    # trilinear: no step in value as the footprint crosses a level boundary
    i = atlas.index("noise")
    tm = tx.TILE_METRES["noise"]
    texel = tm / SIZE
    u, v = 0.3137, 0.7071
    below = tx.sample(atlas, i, u, v, 4.0 * texel * (1 - 1e-6), tm)
    above = tx.sample(atlas, i, u, v, 4.0 * texel * (1 + 1e-6), tm)
    assert below == pytest.approx(above, abs=1e-3)
    halfway = tx.sample(atlas, i, u, v, 3.0 * texel, tm)
    l1 = tx.sample(atlas, i, u, v, 2.0 * texel, tm)
    l2 = tx.sample(atlas, i, u, v, 4.0 * texel, tm)
    assert halfway == pytest.approx(0.5 * (l1 + l2), abs=1e-3)


def reference_sample(atlas: tx.TextureAtlas, tex: int, u: float, v: float, fp: float, tile_m: float) -> float:
    """Straightforward restatement of the documented sampling rule (trilinear, modulo wrap, bilinear)."""
    size0 = int(atlas.level_size[tex, 0])
    ratio = max(fp, 1e-300) / (tile_m / size0)
    last = int(atlas.n_levels[tex]) - 1
    k = int(np.clip(np.floor(np.log2(ratio)), 0, last)) if ratio >= 2.0 else 0
    low = bilinear_reference(atlas, tex, k, u, v, tile_m)
    if k >= last or ratio <= 2.0**k:
        return low
    weight = min(ratio / 2.0**k - 1.0, 1.0)
    return low + weight * (bilinear_reference(atlas, tex, k + 1, u, v, tile_m) - low)


def bilinear_reference(atlas: tx.TextureAtlas, tex: int, k: int, u: float, v: float, tile_m: float) -> float:
    lv = level(atlas, tex, k).astype(np.float64)
    s = lv.shape[0]
    x, y = u / tile_m * s - 0.5, v / tile_m * s - 0.5
    c, r = int(np.floor(x)), int(np.floor(y))
    fx, fy = x - c, y - r
    w = [
        ((r + dr) % s, (c + dc) % s, (fy if dr else 1 - fy) * (fx if dc else 1 - fx))
        for dr in (0, 1)
        for dc in (0, 1)
    ]
    return sum(lv[i, j] * wt for i, j, wt in w)


def test_sample_matches_the_documented_rule(atlas: tx.TextureAtlas) -> None:
    rng = np.random.default_rng(3)
    for i, name in enumerate(NAMES):
        tm = tx.TILE_METRES[name] * rng.uniform(0.5, 2.0)
        for _ in range(200):
            u, v = rng.uniform(-20.0, 20.0, size=2)
            fp = 10.0 ** rng.uniform(-4.0, 1.0)
            assert tx.sample(atlas, i, u, v, fp, tm) == pytest.approx(
                reference_sample(atlas, i, u, v, fp, tm), abs=2e-3
            )


def test_sampled_stripes_h_stay_constant_along_u(atlas: tx.TextureAtlas) -> None:
    i = atlas.index("stripes_h")
    tm = tx.TILE_METRES["stripes_h"]
    for v in (0.0, 0.013, 0.5, 0.987):
        for fp in (0.0, 0.007, 0.07, 0.3):
            values = {tx.sample(atlas, i, u, v, fp, tm) for u in np.linspace(-1.0, 3.0, 57)}
            assert len(values) == 1


@numba.njit
def _mean_along_u(texels, level_offset, level_size, n_levels, tex, v, fp, tile_m, n):  # type: ignore[no-untyped-def]
    total = 0.0
    for k in range(n):
        total += tx.sample_texel(
            texels, level_offset, level_size, n_levels, tex, k * tile_m / n, v, fp, tile_m
        )
    return total / n


def test_sample_texel_is_callable_from_numba_kernels(atlas: tx.TextureAtlas) -> None:
    i = atlas.index("stripes_v")
    tm = tx.TILE_METRES["stripes_v"]
    got = _mean_along_u(
        atlas.texels, atlas.level_offset, atlas.level_size, atlas.n_levels, i, 0.3, 0.0, tm, SIZE
    )
    # u = k texels is midway between texel centres k-1 and k: the samples average to the row's mean.
    assert got == pytest.approx(float(level(atlas, i, 0)[0].mean()), abs=1e-3)


def test_unknown_texture_names_raise_naming_the_texture(atlas: tx.TextureAtlas) -> None:
    with pytest.raises(ValueError, match="marble"):
        tx.texture_tile("marble")
    with pytest.raises(ValueError, match="granite"):
        atlas.index("granite")


def test_bad_sizes_raise() -> None:
    for size in (0, 100, 8, 8192):
        with pytest.raises(ValueError, match="plaster"):
            tx.texture_tile("plaster", size)
