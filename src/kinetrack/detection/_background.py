"""The camera's motion from dense flow: a robust homography fitted where the flow is reliable
(REFERENCE.md sec. 5, "background motion")."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from kinetrack.geometry import find_homography

__all__ = ["BackgroundMotion", "background_field", "estimate_background"]

GRID_STEP = 8  # px between flow samples
STRUCTURE_WINDOW = 7  # px, window of the structure tensor that rates a sample
MIN_EIGEN_QUANTILE = 0.3  # samples whose smaller eigenvalue is below this quantile are dropped
HOMOGRAPHY_SIGMA = 0.5  # px, noise of good flow vectors
MAX_HYPOTHESES = 1000  # RANSAC's minimal samples at most: the adaptive stop asks 2 700 at the inlier ratio of water (0.22), at 0.14 s per frame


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
    ys, xs = np.mgrid[GRID_STEP // 2 : h : GRID_STEP, GRID_STEP // 2 : w : GRID_STEP]
    ys, xs = ys.ravel(), xs.ravel()
    a, b, c = (cv2.boxFilter(v, -1, size)[ys, xs] for v in (gx * gx, gx * gy, gy * gy))
    strength = 0.5 * (a + c - np.sqrt((a - c) ** 2 + 4 * b * b))  # the smaller eigenvalue, at the samples only
    vectors = flow[ys, xs].astype(np.float64)
    keep = (strength >= np.quantile(strength, MIN_EIGEN_QUANTILE)) & np.isfinite(vectors).all(axis=1)
    src = np.column_stack([xs[keep], ys[keep]]).astype(np.float64)
    dst = src + vectors[keep]
    result = find_homography(src, dst, sigma=HOMOGRAPHY_SIGMA, max_iterations=MAX_HYPOTHESES, rng=rng)
    if not result.ok:
        return BackgroundMotion(H=np.eye(3), inlier_ratio=0.0, ok=False)
    return BackgroundMotion(H=result.H, inlier_ratio=float(result.inliers.mean()), ok=True)



def background_field(vectors: np.ndarray, exclude: np.ndarray, cells: int, shrink: float = 0.0) -> np.ndarray | None:
    """The background's motion that the homography leaves over (H x W x 2, float32, in frame
    t-1's pixels), as a smooth field: the median of the residual ``vectors`` in each of a
    grid of cells (``cells`` along the longer side), then the median over each 3 x 3 block of
    cells, interpolated bilinearly. A compact mover covering less than half of a block is an
    outlier to both medians; what spans the view (water the camera moves past, the parallax of
    a ground plane) is background. ``exclude`` (followed objects) is left out. The field is
    shrunk towards 0 by ``shrink`` px (soft threshold of each cell's vector: below the flow's
    accuracy it is noise, which would only blur a slow object's brightness residual). None
    when ``cells`` is 0 or nothing is left.

    Parameters
    ----------
    vectors : ndarray, shape (H, W, 2)
        The flow's residual after the homography.
    exclude : ndarray, shape (H, W), bool
    cells : int
    shrink : float

    Returns
    -------
    ndarray, shape (H, W, 2), float32, or None
    """
    if not cells:
        return None
    h, w = vectors.shape[:2]
    step = max(w, h) / cells
    gw, gh = max(round(w / step), 1), max(round(h / step), 1)
    keep = ~exclude
    grid = np.zeros((gh, gw, 2), np.float32)
    known = np.zeros((gh, gw), bool)
    ys = np.linspace(0, h, gh + 1).astype(int)
    xs = np.linspace(0, w, gw + 1).astype(int)
    for i in range(gh):
        for j in range(gw):
            cell = vectors[ys[i] : ys[i + 1] : 2, xs[j] : xs[j + 1] : 2]
            ok = keep[ys[i] : ys[i + 1] : 2, xs[j] : xs[j + 1] : 2]
            if ok.sum() >= 0.25 * ok.size:
                grid[i, j] = np.median(cell[ok], axis=0)
                known[i, j] = True
    if not known.any():
        return None
    smooth = np.zeros_like(grid)
    for i in range(gh):
        for j in range(gw):
            block = known[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2]
            smooth[i, j] = np.median(grid[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2][block], axis=0)
    # below the flow's accuracy the field is noise (the medians of a static scene's residual
    # wander by some 0.05 px), and it would only blur a slow object's brightness residual
    size = np.linalg.norm(smooth, axis=2, keepdims=True)
    smooth *= np.maximum(1.0 - shrink / np.maximum(size, 1e-9), 0.0)
    if not smooth.any():
        return None
    return cv2.resize(smooth, (w, h), interpolation=cv2.INTER_LINEAR)
