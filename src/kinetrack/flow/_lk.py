"""Lucas-Kanade: dense (structure tensor per pixel) and sparse (Bouguet's pyramidal iterative
tracker), REFERENCE.md sec. 1 (Lucas & Kanade 1981; Bouguet, "Pyramidal implementation of the
affine Lucas Kanade feature tracker", Intel 2000)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["TrackedPoints", "lk_dense", "lk_sparse"]

TIKHONOV = 1e-2  # added to the structure tensor's diagonal (grey levels^2): keeps flat areas finite
MIN_EIGENVALUE = 1e-4  # of the window-normalised structure tensor in [0, 1] intensity units (as OpenCV)


def _pyramid(image: np.ndarray, levels: int) -> list[np.ndarray]:
    out = [image]
    for _ in range(levels - 1):
        if min(out[-1].shape) < 16:
            break
        out.append(cv2.pyrDown(out[-1]))
    return out


def _gradients(image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return cv2.Scharr(image, cv2.CV_32F, 1, 0) / 32.0, cv2.Scharr(image, cv2.CV_32F, 0, 1) / 32.0


def lk_dense(image0: np.ndarray, image1: np.ndarray, *, radius: int = 7, levels: int = 4, iterations: int = 3) -> np.ndarray:
    """Dense pyramidal Lucas-Kanade on gray float32 images (see :func:`kinetrack.flow.lucas_kanade`)."""
    p0, p1 = _pyramid(image0, levels), _pyramid(image1, levels)
    flow = np.zeros(p0[-1].shape + (2,), np.float32)
    size = (2 * radius + 1, 2 * radius + 1)
    for level in range(len(p0) - 1, -1, -1):
        I0, I1 = p0[level], p1[level]
        h, w = I0.shape
        if flow.shape[:2] != (h, w):
            flow = 2.0 * cv2.resize(flow, (w, h), interpolation=cv2.INTER_LINEAR)
        xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        gx0, gy0 = _gradients(I0)
        for _ in range(iterations):
            warped = cv2.remap(I1, xs + flow[..., 0], ys + flow[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            gx1, gy1 = _gradients(warped)
            gx, gy = 0.5 * (gx0 + gx1), 0.5 * (gy0 + gy1)
            # REFERENCE.md 1: [sum Ix^2, sum IxIy; sum IxIy, sum Iy^2] [u v]^T = -[sum IxIt, sum IyIt]^T,
            # linearised around the current flow u0 and solved for the total flow (as
            # scikit-image's optical_flow_ilk): It' = It - grad I . u0. Solving for increments
            # instead diverges once converged, since the window mixes pixels warped differently.
            it = warped - I0 - (gx * flow[..., 0] + gy * flow[..., 1])
            a = cv2.boxFilter(gx * gx, -1, size, normalize=False) + TIKHONOV
            b = cv2.boxFilter(gx * gy, -1, size, normalize=False)
            c = cv2.boxFilter(gy * gy, -1, size, normalize=False) + TIKHONOV
            e = -cv2.boxFilter(gx * it, -1, size, normalize=False)
            f = -cv2.boxFilter(gy * it, -1, size, normalize=False)
            det = a * c - b * b
            flow = np.stack([(c * e - b * f) / det, (a * f - b * e) / det], axis=-1).astype(np.float32)
    return flow


@dataclass(frozen=True, kw_only=True)
class TrackedPoints:
    """Result of :func:`kinetrack.flow.track_points`.

    Attributes
    ----------
    points : ndarray, shape (N, 2)
        Positions in the second image (NaN where ``status`` is False).
    status : ndarray, shape (N,), bool
        False when the window is untrackable (the structure tensor's smaller eigenvalue is
        below the threshold: the aperture problem) or the point left the image.
    error : ndarray, shape (N,)
        Mean absolute intensity difference of the windows at the end, grey levels.
    min_eigenvalue : ndarray, shape (N,)
        Smaller eigenvalue of the window-normalised structure tensor (intensities in [0, 1]).
    """

    points: np.ndarray
    status: np.ndarray
    error: np.ndarray
    min_eigenvalue: np.ndarray


def _windows(image: np.ndarray, centres: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Bilinear samples of ``image`` at ``centres`` (N, 2) + ``offsets`` (W, W, 2): (N, W, W)."""
    n, win = len(centres), offsets.shape[0]
    mx = (centres[:, 0, None, None] + offsets[None, ..., 0]).astype(np.float32).reshape(n * win, win)
    my = (centres[:, 1, None, None] + offsets[None, ..., 1]).astype(np.float32).reshape(n * win, win)
    return cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).reshape(n, win, win)


def lk_sparse(image0: np.ndarray, image1: np.ndarray, points: np.ndarray, *, window: int, levels: int, iterations: int, epsilon: float) -> TrackedPoints:
    """Pyramidal iterative Lucas-Kanade of points (N, 2) on gray float32 images in [0, 255]."""
    p0, p1 = _pyramid(image0, levels), _pyramid(image1, levels)
    half = window // 2
    grid = np.arange(-half, half + 1, dtype=np.float32)
    offsets = np.stack(np.meshgrid(grid, grid), axis=-1)
    n = len(points)
    guess = np.zeros((n, 2))
    eigen = np.zeros(n)
    for level in range(len(p0) - 1, -1, -1):
        scale = 2.0**level
        I0, I1 = p0[level], p1[level]
        gx, gy = _gradients(I0)
        centre = points / scale
        t = _windows(I0, centre, offsets)
        ix, iy = _windows(gx, centre, offsets), _windows(gy, centre, offsets)
        gxx, gxy, gyy = (ix * ix).sum((1, 2)), (ix * iy).sum((1, 2)), (iy * iy).sum((1, 2))
        det = gxx * gyy - gxy * gxy
        eigen = 0.5 * (gxx + gyy - np.sqrt((gxx - gyy) ** 2 + 4 * gxy * gxy)) / (window * window * 255.0**2)
        d = np.zeros((n, 2))
        active = np.flatnonzero(det > 1e-9)
        for _ in range(iterations):
            if len(active) == 0:
                break
            warped = _windows(I1, centre[active] + guess[active] + d[active], offsets)
            diff = t[active] - warped
            bx, by = (diff * ix[active]).sum((1, 2)), (diff * iy[active]).sum((1, 2))
            g11, g12, g22, dt = gxx[active], gxy[active], gyy[active], det[active]
            step = np.column_stack([(g22 * bx - g12 * by) / dt, (g11 * by - g12 * bx) / dt])
            d[active] += step
            active = active[np.linalg.norm(step, axis=1) >= epsilon]
        guess = guess + d
        if level:
            guess *= 2.0
    tracked = points + guess
    h, w = image0.shape
    final = _windows(image1, tracked, offsets)
    error = np.abs(_windows(image0, points, offsets) - final).mean(axis=(1, 2))
    inside = (tracked[:, 0] >= 0) & (tracked[:, 0] <= w - 1) & (tracked[:, 1] >= 0) & (tracked[:, 1] <= h - 1)
    status = inside & (eigen >= MIN_EIGENVALUE) & np.isfinite(tracked).all(axis=1)
    return TrackedPoints(points=np.where(status[:, None], tracked, np.nan), status=status, error=error, min_eigenvalue=eigen)
