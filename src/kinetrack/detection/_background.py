"""The camera's motion from dense flow: a robust homography fitted where the flow is reliable
(REFERENCE.md sec. 5, "background motion")."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from kinetrack.geometry import find_homography

__all__ = ["BackgroundMotion", "estimate_background", "structure_tensor"]

GRID_STEP = 8  # px between flow samples
STRUCTURE_WINDOW = 7  # px, window of the structure tensor that rates a sample
MIN_EIGEN_QUANTILE = 0.3  # samples whose smaller eigenvalue is below this quantile are dropped
HOMOGRAPHY_SIGMA = 0.5  # px, noise of good flow vectors


@dataclass(frozen=True, kw_only=True)
class BackgroundMotion:
    """The background's homography from frame t to t + 1 and how well it explains the flow.

    Attributes
    ----------
    H : ndarray, shape (3, 3)
        Maps frame t into frame t + 1 (the identity when the fit failed).
    inlier_ratio : float
        Fraction of the reliable flow samples the homography explains.
    ok : bool
    """

    H: np.ndarray
    inlier_ratio: float
    ok: bool


def structure_tensor(gray: np.ndarray, window: int = STRUCTURE_WINDOW) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Window means ``(a, b, c)`` of ``Ix², Ix Iy, Iy²``, the image derivatives per pixel
    (Sobel / 8), each of the image's shape, float32: the Lucas-Kanade normal matrix of a
    ``window`` x ``window`` patch, divided by its pixel count.

    Examples
    --------
    >>> ramp = np.tile(np.arange(32, dtype=np.float32), (32, 1))  # I = x
    >>> a, b, c = structure_tensor(ramp)
    >>> float(a[16, 16]), float(b[16, 16]), float(c[16, 16])
    (1.0, 0.0, 0.0)
    """
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    size = (window, window)
    return cv2.boxFilter(gx * gx, -1, size), cv2.boxFilter(gx * gy, -1, size), cv2.boxFilter(gy * gy, -1, size)


def estimate_background(gray: np.ndarray, flow: np.ndarray, *, rng: np.random.Generator | int | None = 0, structure: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> BackgroundMotion:
    """Fit the background homography to flow sampled on a grid where the image has texture.

    Parameters
    ----------
    gray : ndarray, shape (H, W), float32
        Frame t (any intensity scale).
    flow : ndarray, shape (H, W, 2)
        Flow from t to t + 1.
    rng : Generator, int or None
        For the robust fit.
    structure : tuple of ndarray, optional
        :func:`structure_tensor` of ``gray``, when already computed.
    """
    h, w = gray.shape
    a, b, c = structure_tensor(gray) if structure is None else structure
    eigen = 0.5 * (a + c - np.sqrt((a - c) ** 2 + 4 * b * b))
    ys, xs = np.mgrid[GRID_STEP // 2 : h : GRID_STEP, GRID_STEP // 2 : w : GRID_STEP]
    ys, xs = ys.ravel(), xs.ravel()
    strength = eigen[ys, xs]
    vectors = flow[ys, xs].astype(np.float64)
    keep = (strength >= np.quantile(strength, MIN_EIGEN_QUANTILE)) & np.isfinite(vectors).all(axis=1)
    src = np.column_stack([xs[keep], ys[keep]]).astype(np.float64)
    dst = src + vectors[keep]
    result = find_homography(src, dst, sigma=HOMOGRAPHY_SIGMA, rng=rng)
    if not result.ok:
        return BackgroundMotion(H=np.eye(3), inlier_ratio=0.0, ok=False)
    return BackgroundMotion(H=result.H, inlier_ratio=float(result.inliers.mean()), ok=True)
