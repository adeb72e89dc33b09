"""The camera's motion from dense flow: a robust homography fitted where the flow is reliable
(REFERENCE.md sec. 5, "background motion")."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from kinetrack.geometry import find_homography

__all__ = ["BackgroundMotion", "estimate_background"]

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


def estimate_background(gray: np.ndarray, flow: np.ndarray, *, rng: np.random.Generator | int | None = 0) -> BackgroundMotion:
    """Fit the background homography to flow sampled on a grid where the image has texture.

    Parameters
    ----------
    gray : ndarray, shape (H, W), float32
        Frame t (any intensity scale).
    flow : ndarray, shape (H, W, 2)
        Flow from t to t + 1.
    rng : Generator, int or None
        For the robust fit.
    """
    h, w = gray.shape
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    size = (STRUCTURE_WINDOW, STRUCTURE_WINDOW)
    a, b, c = (cv2.boxFilter(v, -1, size) for v in (gx * gx, gx * gy, gy * gy))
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
