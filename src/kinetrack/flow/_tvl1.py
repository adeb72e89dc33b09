"""TV-L1 optical flow (Zach, Pock & Bischof, DAGM 2007; Wedel, Pock, Zach, Bischof & Cremers,
"An improved algorithm for TV-L1 optical flow", 2009; the scheme of Sanchez, Meinhardt-Llopis
& Facciolo, IPOL 2013): minimise ``sum |grad u| + lambda |I1(x + u) - I0(x)|`` by alternating a
pointwise thresholding step on the linearised data term and a Chambolle projection step on the
total variation, inside warps and a coarse-to-fine pyramid; a 5x5 median filter after each warp.
"""

from __future__ import annotations

import math

import cv2
import numba
import numpy as np

__all__ = ["tvl1_flow"]

_FAST = {"reassoc", "contract", "arcp", "nsz"}
MIN_LEVEL_SIDE = 16


@numba.njit(cache=True, fastmath=_FAST)
def _tvl1_warp(I0, warped, gx, gy, u, p, attachment, tightness, tau, iterations):  # pragma: no cover - compiled
    """One warp: ``iterations`` of thresholding + dual TV steps on u (H, W, 2) in place.

    ``p`` (H, W, 2, 2) holds the dual variables of both flow components.
    """
    h, w = I0.shape
    u0 = u.copy()
    v = np.empty((h, w, 2))
    lt = attachment * tightness
    for _ in range(iterations):
        # thresholding step (Zach 2007, Prop. 3)
        for y in range(h):
            for x in range(w):
                ix, iy = gx[y, x], gy[y, x]
                g2 = ix * ix + iy * iy
                rho = warped[y, x] - I0[y, x] + ix * (u[y, x, 0] - u0[y, x, 0]) + iy * (u[y, x, 1] - u0[y, x, 1])
                if rho < -lt * g2:
                    dx, dy = lt * ix, lt * iy
                elif rho > lt * g2:
                    dx, dy = -lt * ix, -lt * iy
                elif g2 > 1e-10:
                    dx, dy = -rho * ix / g2, -rho * iy / g2
                else:
                    dx = dy = 0.0
                v[y, x, 0] = u[y, x, 0] + dx
                v[y, x, 1] = u[y, x, 1] + dy
        # u = v + theta div p (backward differences, Chambolle 2004)
        for y in range(h):
            for x in range(w):
                for c in range(2):
                    div = 0.0
                    if x < w - 1:
                        div += p[y, x, c, 0]
                    if x > 0:
                        div -= p[y, x - 1, c, 0]
                    if y < h - 1:
                        div += p[y, x, c, 1]
                    if y > 0:
                        div -= p[y - 1, x, c, 1]
                    u[y, x, c] = v[y, x, c] + tightness * div
        # p = (p + tau/theta grad u) / (1 + tau/theta |grad u|) (forward differences)
        step = tau / tightness
        for y in range(h):
            for x in range(w):
                for c in range(2):
                    ux = u[y, x + 1, c] - u[y, x, c] if x < w - 1 else 0.0
                    uy = u[y + 1, x, c] - u[y, x, c] if y < h - 1 else 0.0
                    norm = 1.0 + step * math.sqrt(ux * ux + uy * uy)
                    p[y, x, c, 0] = (p[y, x, c, 0] + step * ux) / norm
                    p[y, x, c, 1] = (p[y, x, c, 1] + step * uy) / norm


def tvl1_flow(
    image0: np.ndarray,
    image1: np.ndarray,
    *,
    attachment: float,
    tightness: float,
    warps: int,
    iterations: int,
    median: bool,
) -> np.ndarray:
    """TV-L1 on gray float32 images in [0, 1]; the settings and their defaults are documented
    once, in :func:`kinetrack.flow.tvl1`."""
    height, width = image0.shape
    p0, p1 = [image0.astype(np.float64)], [image1.astype(np.float64)]
    while min(p0[-1].shape) // 2 >= MIN_LEVEL_SIDE:
        p0.append(cv2.pyrDown(p0[-1]))
        p1.append(cv2.pyrDown(p1[-1]))
    u = np.zeros(p0[-1].shape + (2,))
    p = np.zeros(p0[-1].shape + (2, 2))
    tau = 0.25  # dual step, stable for tau <= 1/4 (Chambolle 2004)
    for level in range(len(p0) - 1, -1, -1):
        I0, I1 = p0[level], p1[level]
        h, w = I0.shape
        if u.shape[:2] != (h, w):
            scale_x, scale_y = w / u.shape[1], h / u.shape[0]
            u = cv2.resize(u, (w, h), interpolation=cv2.INTER_LINEAR)
            u[..., 0] *= scale_x
            u[..., 1] *= scale_y
            p = np.stack([cv2.resize(np.ascontiguousarray(p[..., c, :]), (w, h), interpolation=cv2.INTER_LINEAR) for c in range(2)], axis=2)
        xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        I1f = I1.astype(np.float32)
        gx_full = cv2.Sobel(I1f, cv2.CV_32F, 1, 0, ksize=3) / 8.0
        gy_full = cv2.Sobel(I1f, cv2.CV_32F, 0, 1, ksize=3) / 8.0
        for _ in range(warps):
            mx, my = (xs + u[..., 0]).astype(np.float32), (ys + u[..., 1]).astype(np.float32)
            warped = cv2.remap(I1f, mx, my, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
            gx = cv2.remap(gx_full, mx, my, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
            gy = cv2.remap(gy_full, mx, my, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE).astype(np.float64)
            _tvl1_warp(I0, warped, gx, gy, u, p, attachment, tightness, tau, iterations)
            if median:
                filtered = cv2.medianBlur(u.astype(np.float32), 5)
                u = filtered.astype(np.float64)
    return u.astype(np.float32)
