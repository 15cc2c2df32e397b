"""Reading and writing images, depth and disparity (DESIGN 2, "Images").

* Grey images: ``uint8[H, W]``, row 0 at the top, as PNG.
* Disparity and depth for numbers: PFM (Middlebury: little-endian float32, rows stored bottom-up),
  with NaN or inf kept as they are; disparity for people: 16-bit PNG holding disparity x 16, 0 = invalid.
* Depth for people: 8-bit PNG, lighter is nearer, black where unknown (the paper's Figure 5).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


class ImageFileError(ValueError):
    """An image file could not be read or written; the message names the file and the reason."""


def write_pfm(path: Path, data: np.ndarray) -> None:
    """Write float32[H, W] as a little-endian grey PFM."""
    array = np.asarray(data, dtype="<f4")
    if array.ndim != 2:
        raise ValueError(f"{path}: PFM needs a 2-D array, got shape {array.shape}")
    height, width = array.shape
    with open(path, "wb") as f:
        f.write(f"Pf\n{width} {height}\n-1.0\n".encode("ascii"))
        f.write(np.ascontiguousarray(array[::-1]).tobytes())


def read_pfm(path: Path) -> np.ndarray:
    """Read a grey PFM as float32[H, W] (row 0 at the top)."""
    try:
        with open(path, "rb") as f:
            header = f.readline().strip()
            dims = f.readline().split()
            scale = float(f.readline().strip())
            payload = f.read()
    except OSError as error:
        raise ImageFileError(f"{path}: cannot read: {error.strerror}") from None
    except ValueError:
        raise ImageFileError(f"{path}: not a PFM file (bad scale line)") from None
    if header != b"Pf" or len(dims) != 2:
        raise ImageFileError(f"{path}: not a grey PFM file (header {header[:8]!r})")
    width, height = int(dims[0]), int(dims[1])
    dtype = "<f4" if scale < 0 else ">f4"
    if len(payload) < width * height * 4:
        raise ImageFileError(f"{path}: truncated PFM ({len(payload)} bytes for {width}x{height})")
    array = np.frombuffer(payload[: width * height * 4], dtype=dtype).reshape(height, width)
    return array[::-1].astype(np.float32)


def write_png(path: Path, image: np.ndarray) -> None:
    """Write a uint8 or uint16 image as PNG."""
    if not cv2.imwrite(str(path), image):
        raise ImageFileError(f"{path}: could not write PNG")


def disparity_to_png16(disparity: np.ndarray) -> np.ndarray:
    """uint16[H, W] = round(disparity x 16), 0 where invalid (NaN, non-positive or too large)."""
    scaled = np.where(np.isfinite(disparity), np.asarray(disparity, dtype=np.float64) * 16.0, 0.0)
    return np.clip(np.rint(scaled), 0, 65535).astype(np.uint16)


def depth_to_grey(depth: np.ndarray, max_depth: float = 10.0) -> np.ndarray:
    """uint8[H, W] for people: lighter is nearer, black where depth is unknown or beyond ``max_depth``."""
    valid = np.isfinite(depth) & (depth > 0) & (depth <= max_depth)
    grey = np.zeros(depth.shape, dtype=np.uint8)
    grey[valid] = np.clip(255.0 * (1.0 - depth[valid] / max_depth) + 0.5, 1, 255).astype(np.uint8)
    return grey


def read_grey(path: Path) -> np.ndarray:
    """Read an image file as uint8[H, W] grey (colour converted); :class:`ImageFileError` if unreadable."""
    if not Path(path).is_file():
        raise ImageFileError(f"{path}: no such file")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ImageFileError(f"{path}: not a readable image")
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        image = cv2.cvtColor(image, code)
    if image.dtype != np.uint8:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return image
