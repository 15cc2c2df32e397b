"""Facts about the image, depth and disparity files."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from spinoza import imageio


def test_pfm_round_trip_keeps_values_orientation_and_nan(tmp_path: Path) -> None:
    data = np.arange(12, dtype=np.float32).reshape(3, 4) / 7
    data[0, 1] = np.nan
    data[2, 3] = np.inf
    imageio.write_pfm(tmp_path / "d.pfm", data)
    back = imageio.read_pfm(tmp_path / "d.pfm")
    np.testing.assert_array_equal(back, data)


def test_pfm_stores_rows_bottom_up_as_middlebury_does(tmp_path: Path) -> None:
    data = np.array([[1.0], [2.0]], dtype=np.float32)
    imageio.write_pfm(tmp_path / "d.pfm", data)
    payload = (tmp_path / "d.pfm").read_bytes().split(b"-1.0\n", 1)[1]
    assert np.frombuffer(payload, "<f4").tolist() == [2.0, 1.0]


def test_a_truncated_or_foreign_pfm_is_refused(tmp_path: Path) -> None:
    (tmp_path / "bad.pfm").write_bytes(b"Pf\n4 3\n-1.0\n" + b"\0" * 10)
    with pytest.raises(imageio.ImageFileError, match="truncated"):
        imageio.read_pfm(tmp_path / "bad.pfm")
    (tmp_path / "png.pfm").write_bytes(b"\x89PNG\r\n")
    with pytest.raises(imageio.ImageFileError, match=r"png\.pfm"):
        imageio.read_pfm(tmp_path / "png.pfm")


def test_disparity_png16_is_sixteen_times_disparity_with_zero_invalid() -> None:
    png = imageio.disparity_to_png16(np.array([[1.5, np.nan, 19.0625]], dtype=np.float32))
    assert png.dtype == np.uint16
    assert png.tolist() == [[24, 0, 305]]


def test_depth_grey_is_lighter_nearer_and_black_where_unknown() -> None:
    grey = imageio.depth_to_grey(np.array([[1.0, 5.0, np.inf, 20.0]]), max_depth=10.0)
    assert grey[0, 0] > grey[0, 1] > 0
    assert grey[0, 2] == 0 and grey[0, 3] == 0


def test_read_grey_converts_colour_and_names_bad_files(tmp_path: Path) -> None:
    colour = np.zeros((4, 5, 3), np.uint8)
    colour[..., 2] = 255  # red in BGR
    cv2.imwrite(str(tmp_path / "c.png"), colour)
    grey = imageio.read_grey(tmp_path / "c.png")
    assert grey.shape == (4, 5) and grey.dtype == np.uint8 and int(grey[0, 0]) == 76
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(imageio.ImageFileError, match=r"junk\.png: not a readable image"):
        imageio.read_grey(tmp_path / "junk.png")
    with pytest.raises(imageio.ImageFileError, match="no such file"):
        imageio.read_grey(tmp_path / "missing.png")
