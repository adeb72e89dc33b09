"""Still images on disk, converted to and from the RGB convention."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from kinetrack._deprecation import renamed_keyword
from kinetrack._files import atomic_path
from kinetrack.image import as_uint8, check_image

__all__ = ["encode_jpeg", "read_image", "write_image"]


def read_image(path: str | os.PathLike[str], *, colour: bool = True, color: bool | None = None) -> np.ndarray:
    """Read an image file.

    Parameters
    ----------
    path : path-like
        Any format OpenCV reads (PNG, JPEG, ...).
    colour : bool
        True: return RGB (gray files are expanded to three channels). False: return one
        channel, the stored value for gray files (masks, label images), the luma otherwise.
    color : bool, optional
        The old spelling of ``colour`` (deprecated; the project spells it "colour").

    Returns
    -------
    ndarray, shape (H, W, 3) or (H, W), uint8

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file exists but is not a readable image.
    """
    colour = renamed_keyword("read_image", "color", "colour", color, colour, True)
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"image file not found: {path}")
    flag = cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE
    image = cv2.imread(str(path), flag)
    if image is None:
        raise ValueError(f"{path} is not a readable image (damaged or unsupported format)")
    if image.dtype != np.uint8:
        raise ValueError(f"{path} has {image.dtype} pixels; only 8-bit images are supported")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if colour else image


def write_image(path: str | os.PathLike[str], image: np.ndarray) -> Path:
    """Write ``image`` (gray or RGB, uint8 or float in [0, 1]) atomically.

    The format follows the suffix of ``path``. Returns the path written.
    """
    image = as_uint8(check_image(image, "image"))
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    path = Path(path)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise ValueError(f"cannot write an image to {path}: unsupported suffix {path.suffix!r}")
    return path


def encode_jpeg(image: np.ndarray, *, quality: int = 85) -> bytes:
    """``image`` (gray or RGB, uint8 or float in [0, 1]) as JPEG bytes, for a stream.

    Examples
    --------
    >>> data = encode_jpeg(np.zeros((8, 8, 3), np.uint8))
    >>> data[:2] == b"\\xff\\xd8"  # the JPEG start-of-image marker
    True
    """
    if not (isinstance(quality, (int, np.integer)) and 1 <= quality <= 100):
        raise ValueError(f"quality must be an integer from 1 to 100; got {quality!r}")
    image = as_uint8(check_image(image, "image"))
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buffer = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("image could not be encoded as JPEG")
    return buffer.tobytes()
