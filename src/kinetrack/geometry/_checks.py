"""Validation of point arrays, shared by every geometry function."""

from __future__ import annotations

import numpy as np

__all__ = ["as_points", "as_pair", "as_homography"]


def as_points(points: object, name: str, *, dim: int = 2, minimum: int = 0) -> np.ndarray:
    """``points`` as a float64 array of shape (N, dim), finite, with N >= ``minimum``."""
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"{name} must have shape (N, {dim}); got {array.shape}")
    if len(array) < minimum:
        raise ValueError(f"{name} needs at least {minimum} points; got {len(array)}")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array).all(axis=1))[0])
        raise ValueError(f"{name} must be finite; row {bad} is {array[bad].tolist()}")
    return array


def as_pair(src: object, dst: object, *, minimum: int, dims: tuple[int, int] = (2, 2), names: tuple[str, str] = ("src", "dst")) -> tuple[np.ndarray, np.ndarray]:
    """Two point arrays of equal length."""
    a = as_points(src, names[0], dim=dims[0], minimum=minimum)
    b = as_points(dst, names[1], dim=dims[1], minimum=minimum)
    if len(a) != len(b):
        raise ValueError(f"{names[0]} and {names[1]} must have the same number of points; got {len(a)} and {len(b)}")
    return a, b


def as_homography(matrix: object, name: str = "H") -> np.ndarray:
    """``matrix`` as a finite float64 (3, 3) array."""
    array = np.asarray(matrix, dtype=np.float64)
    if array.shape != (3, 3):
        raise ValueError(f"{name} must have shape (3, 3); got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return array
