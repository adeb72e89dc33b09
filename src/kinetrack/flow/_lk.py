"""Lucas-Kanade: dense (structure tensor per pixel) and sparse (Bouguet's pyramidal iterative
tracker), REFERENCE.md sec. 1 (Lucas & Kanade 1981; Bouguet, "Pyramidal implementation of the
affine Lucas Kanade feature tracker", Intel 2000)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numba
import numpy as np

__all__ = ["TrackedPoints", "lk_dense", "lk_sparse"]

_FAST = {"reassoc", "contract", "arcp", "nsz"}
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


def lk_dense(image0: np.ndarray, image1: np.ndarray, *, radius: int, levels: int, iterations: int) -> np.ndarray:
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


# long: one compiled loop per point (numba): the Lucas-Kanade iterations of a pyramid level, in scalars
@numba.njit(cache=True, fastmath=_FAST)
def _track_level(I0, I1, gx, gy, centres, guess, half, iterations, epsilon, out_d, out_eigen, out_error):  # pragma: no cover - compiled
    """Bouguet 2000, one pyramid level, every point: G from the template's gradients, then
    Gauss-Newton steps d += G^-1 sum (T - I1(x + g + d)) grad T until |step| < epsilon."""
    h, w = I0.shape
    side = 2 * half + 1
    T = np.empty((side, side))
    TX = np.empty((side, side))
    TY = np.empty((side, side))
    for n in range(centres.shape[0]):
        cx, cy = centres[n, 0], centres[n, 1]
        x0, y0 = math.floor(cx), math.floor(cy)
        ax, ay = cx - x0, cy - y0
        w00, w01, w10, w11 = (1 - ax) * (1 - ay), ax * (1 - ay), (1 - ax) * ay, ax * ay
        gxx = gxy = gyy = 0.0
        for j in range(side):
            yy = min(max(int(y0) - half + j, 0), h - 2)
            for i in range(side):
                xx = min(max(int(x0) - half + i, 0), w - 2)
                T[j, i] = w00 * I0[yy, xx] + w01 * I0[yy, xx + 1] + w10 * I0[yy + 1, xx] + w11 * I0[yy + 1, xx + 1]
                a = w00 * gx[yy, xx] + w01 * gx[yy, xx + 1] + w10 * gx[yy + 1, xx] + w11 * gx[yy + 1, xx + 1]
                b = w00 * gy[yy, xx] + w01 * gy[yy, xx + 1] + w10 * gy[yy + 1, xx] + w11 * gy[yy + 1, xx + 1]
                TX[j, i] = a
                TY[j, i] = b
                gxx += a * a
                gxy += a * b
                gyy += b * b
        det = gxx * gyy - gxy * gxy
        out_eigen[n] = 0.5 * (gxx + gyy - math.sqrt((gxx - gyy) ** 2 + 4 * gxy * gxy))
        dx = dy = 0.0
        last_x = last_y = 0.0
        if det > 1e-9:
            for step in range(iterations):
                px, py = cx + guess[n, 0] + dx, cy + guess[n, 1] + dy
                if not (-half <= px < w + half and -half <= py < h + half):
                    break
                x1, y1 = math.floor(px), math.floor(py)
                bx_, by_ = px - x1, py - y1
                v00, v01, v10, v11 = (1 - bx_) * (1 - by_), bx_ * (1 - by_), (1 - bx_) * by_, bx_ * by_
                sx = sy = 0.0
                left, top = int(x1) - half, int(y1) - half
                if left >= 0 and top >= 0 and left + side < w - 1 and top + side < h - 1:
                    for j in range(side):  # interior: no clamping, so the row loop vectorises
                        r0, r1 = I1[top + j], I1[top + j + 1]
                        for i in range(side):
                            diff = T[j, i] - (v00 * r0[left + i] + v01 * r0[left + i + 1] + v10 * r1[left + i] + v11 * r1[left + i + 1])
                            sx += diff * TX[j, i]
                            sy += diff * TY[j, i]
                else:
                    for j in range(side):
                        yy = min(max(top + j, 0), h - 2)
                        for i in range(side):
                            xx = min(max(left + i, 0), w - 2)
                            diff = T[j, i] - (v00 * I1[yy, xx] + v01 * I1[yy, xx + 1] + v10 * I1[yy + 1, xx] + v11 * I1[yy + 1, xx + 1])
                            sx += diff * TX[j, i]
                            sy += diff * TY[j, i]
                ux = (gyy * sx - gxy * sy) / det
                uy = (gxx * sy - gxy * sx) / det
                if step > 0 and abs(ux + last_x) < epsilon and abs(uy + last_y) < epsilon:
                    dx += 0.5 * ux  # oscillating between two points: take the middle (as OpenCV)
                    dy += 0.5 * uy
                    break
                dx += ux
                dy += uy
                last_x, last_y = ux, uy
                if ux * ux + uy * uy < epsilon * epsilon:
                    break
        out_d[n, 0] = dx
        out_d[n, 1] = dy
        # mean absolute difference of the windows at the final position
        px, py = cx + guess[n, 0] + dx, cy + guess[n, 1] + dy
        if not (-half <= px < w + half and -half <= py < h + half):
            out_error[n] = np.inf
            continue
        x1, y1 = math.floor(px), math.floor(py)
        bx_, by_ = px - x1, py - y1
        v00, v01, v10, v11 = (1 - bx_) * (1 - by_), bx_ * (1 - by_), (1 - bx_) * by_, bx_ * by_
        total = 0.0
        for j in range(side):
            yy = min(max(int(y1) - half + j, 0), h - 2)
            for i in range(side):
                xx = min(max(int(x1) - half + i, 0), w - 2)
                total += abs(T[j, i] - (v00 * I1[yy, xx] + v01 * I1[yy, xx + 1] + v10 * I1[yy + 1, xx] + v11 * I1[yy + 1, xx + 1]))
        out_error[n] = total / (side * side)


def lk_sparse(image0: np.ndarray, image1: np.ndarray, points: np.ndarray, *, window: int, levels: int, iterations: int, epsilon: float) -> TrackedPoints:
    """Pyramidal iterative Lucas-Kanade of points (N, 2) on gray float32 images in [0, 255]."""
    p0, p1 = _pyramid(image0, levels), _pyramid(image1, levels)
    half = window // 2
    n = len(points)
    guess = np.zeros((n, 2))
    eigen = np.zeros(n)
    error = np.zeros(n)
    d = np.zeros((n, 2))
    for level in range(len(p0) - 1, -1, -1):
        scale = 2.0**level
        # windows near the border: the images are reflected and the gradients are 0 outside, so
        # pixels beyond the border add nothing to G or b (as OpenCV's pyramids with derivatives)
        pad = half + 2
        padded0 = cv2.copyMakeBorder(p0[level], pad, pad, pad, pad, cv2.BORDER_REFLECT_101)
        padded1 = cv2.copyMakeBorder(p1[level], pad, pad, pad, pad, cv2.BORDER_REFLECT_101)
        gx, gy = (cv2.copyMakeBorder(g, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0).astype(np.float64) for g in _gradients(p0[level]))
        _track_level(padded0.astype(np.float64), padded1.astype(np.float64), gx, gy, points / scale + pad, guess, half, iterations, epsilon, d, eigen, error)
        guess = guess + d
        if level:
            guess *= 2.0
    eigen = eigen / (window * window * 255.0**2)
    tracked = points + guess
    h, w = image0.shape
    inside = (tracked[:, 0] >= 0) & (tracked[:, 0] <= w - 1) & (tracked[:, 1] >= 0) & (tracked[:, 1] <= h - 1)
    status = inside & (eigen >= MIN_EIGENVALUE) & np.isfinite(tracked).all(axis=1)
    return TrackedPoints(points=np.where(status[:, None], tracked, np.nan), status=status, error=error, min_eigenvalue=eigen)
