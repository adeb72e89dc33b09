"""Sampling an image at arbitrary points."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["sample_bilinear"]

# OpenCV's remap takes maps of fewer than SHRT_MAX (32767) columns and rows; points are laid
# out in rows of this many, so any number of them fits.
_ROW = 4096


def sample_bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Values of ``image`` at the points ``(x, y)``, bilinear between pixel centres, the border
    replicated outside the image.

    The points are laid out as a 2-D map of rows of at most 4096 points before
    ``cv2.remap``, whose maps must have fewer than 32767 rows and columns: a list of any
    length is sampled, where a ``1 x N`` map fails for N >= 32767.

    Parameters
    ----------
    image : ndarray, shape (H, W), float32 or uint8
    x, y : ndarray, shape (N,)
        Pixel coordinates (pixel centres at integers).

    Returns
    -------
    ndarray, shape (N,)
        Of ``image``'s dtype.

    Examples
    --------
    >>> image = np.array([[0, 1], [2, 3]], np.float32)
    >>> sample_bilinear(image, np.array([0.5, 1.0]), np.array([0.5, 0.0]))
    array([1.5, 1. ], dtype=float32)
    >>> sample_bilinear(image, np.zeros(40000), np.ones(40000)).shape
    (40000,)
    """
    if not isinstance(image, np.ndarray) or image.ndim != 2:
        raise ValueError(f"image must be a 2-D array (H, W); got {getattr(image, 'shape', type(image).__name__)}")
    x = np.asarray(x, dtype=np.float32).ravel()
    y = np.asarray(y, dtype=np.float32).ravel()
    if x.shape != y.shape:
        raise ValueError(f"x and y must have the same length; got {x.size} and {y.size}")
    n = x.size
    if n == 0:
        return np.zeros(0, image.dtype)
    rows = -(-n // _ROW)
    cols = min(n, _ROW)
    mx = np.zeros(rows * cols, np.float32)
    my = np.zeros(rows * cols, np.float32)
    mx[:n], my[:n] = x, y
    out = cv2.remap(image, mx.reshape(rows, cols), my.reshape(rows, cols), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.ravel()[:n]
