"""Dense inverse search (Kroeger, Timofte, Dai & Van Gool, "Fast optical flow using dense
inverse search", ECCV 2016; REFERENCE.md sec. 1).

Per pyramid level, coarse to fine: a grid of patches, each aligned to the next frame by
inverse-compositional Lucas-Kanade (the Hessian of the template is computed once, so an
iteration is a warp and a 2x2 solve); the patch flows are densified by weighting each patch
at each pixel by its photometric error there; a few iterations of variational refinement
(robust brightness constancy + quadratic smoothness) polish the dense field. The per-patch
and per-pixel loops are compiled with numba (DESIGN.md).
"""

from __future__ import annotations

import math

import cv2
import numba
import numpy as np

__all__ = ["dis_flow"]

_FAST = {"reassoc", "contract", "arcp", "nsz"}
CHARBONNIER_EPS = 1e-3 * 255.0
DATA_WEIGHT = 5.0  # delta of OpenCV's VariationalRefinement
ZETA2 = 0.1**2 * 255.0**2  # regulariser of the gradient normalisation, squared
SMOOTH_EPS2 = 1e-3**2
SOR_SWEEPS = 5


@numba.njit(cache=True, fastmath=_FAST, nogil=True, inline="always")
def _sample(image, x, y):  # pragma: no cover - compiled
    """Bilinear sample with clamping at the border."""
    h, w = image.shape
    if x < 0.0:
        x = 0.0
    if y < 0.0:
        y = 0.0
    if x > w - 1.001:
        x = w - 1.001
    if y > h - 1.001:
        y = h - 1.001
    x0, y0 = int(x), int(y)
    ax, ay = x - x0, y - y0
    return (1 - ay) * ((1 - ax) * image[y0, x0] + ax * image[y0, x0 + 1]) + ay * ((1 - ax) * image[y0 + 1, x0] + ax * image[y0 + 1, x0 + 1])


@numba.njit(cache=True, fastmath=_FAST, nogil=True, inline="always")
def _fill_patch(I1, px, py, size, u, v, buffer):  # pragma: no cover - compiled
    """Sample I1 over the patch at (px, py) moved by (u, v) into ``buffer`` (size * size);
    returns the samples' mean. Inside the image one shift moves every pixel of the patch, so
    the four bilinear weights are computed once; near the border each sample is clamped."""
    h, w = I1.shape
    X, Y = px + u, py + v
    total = 0.0
    if X >= 0.0 and Y >= 0.0 and X + size < w - 1.001 and Y + size < h - 1.001:
        x0, y0 = int(X), int(Y)
        ax, ay = X - x0, Y - y0
        w00, w01, w10, w11 = (1 - ay) * (1 - ax), (1 - ay) * ax, ay * (1 - ax), ay * ax
        for j in range(size):
            r = y0 + j
            for i in range(size):
                c = x0 + i
                value = w00 * I1[r, c] + w01 * I1[r, c + 1] + w10 * I1[r + 1, c] + w11 * I1[r + 1, c + 1]
                buffer[j * size + i] = value
                total += value
    else:
        for j in range(size):
            for i in range(size):
                value = _sample(I1, px + i + u, py + j + v)
                buffer[j * size + i] = value
                total += value
    return total / (size * size)


@numba.njit(cache=True, fastmath=_FAST, nogil=True)
def _patch_cost(I0, I1, px, py, size, u, v, mean0, buffer):  # pragma: no cover - compiled
    """Mean-normalised sum of squared differences of a patch under flow (u, v); ``buffer``
    (size * size) receives the patch's samples of I1, each taken once."""
    mean1 = _fill_patch(I1, px, py, size, u, v, buffer)
    cost = 0.0
    for j in range(size):
        for i in range(size):
            d = (buffer[j * size + i] - mean1) - (I0[py + j, px + i] - mean0)
            cost += d * d
    return cost


# long: one compiled loop over the patch grid (numba, nogil): DIS's inverse-compositional search of each patch, in scalars
@numba.njit(cache=True, fastmath=_FAST, nogil=True)
def _inverse_search(I0, I1, Ix, Iy, initial, size, stride, iterations, out):  # pragma: no cover - compiled
    """Align every patch of the grid; ``out[j, i]`` is the flow of patch (i, j)."""
    ny, nx = out.shape[0], out.shape[1]
    costs = np.empty((ny, nx))
    means = np.empty((ny, nx))
    buffer = np.empty(size * size)  # a patch's samples of I1, taken once per pass over it
    for j in range(ny):
        for i in range(nx):
            px, py = i * stride, j * stride
            m = 0.0
            for b in range(size):
                for a in range(size):
                    m += I0[py + b, px + a]
            means[j, i] = m / (size * size)
            c = py + size // 2
            r = px + size // 2
            out[j, i, 0] = initial[c, r, 0]
            out[j, i, 1] = initial[c, r, 1]
            costs[j, i] = _patch_cost(I0, I1, px, py, size, out[j, i, 0], out[j, i, 1], means[j, i], buffer)
    # spatial propagation (Kroeger 2016 sec. 2.1): try the left/upper neighbour's flow, then the
    # right/lower one's in a reverse pass
    for direction in range(2):
        step = 1 if direction == 0 else -1
        j_range = range(ny) if direction == 0 else range(ny - 1, -1, -1)
        for j in j_range:
            i_range = range(nx) if direction == 0 else range(nx - 1, -1, -1)
            for i in i_range:
                for dj, di in ((0, -step), (-step, 0)):
                    jj, ii = j + dj, i + di
                    if 0 <= jj < ny and 0 <= ii < nx:
                        c = _patch_cost(I0, I1, i * stride, j * stride, size, out[jj, ii, 0], out[jj, ii, 1], means[j, i], buffer)
                        if c < costs[j, i]:
                            costs[j, i] = c
                            out[j, i, 0] = out[jj, ii, 0]
                            out[j, i, 1] = out[jj, ii, 1]
    for j in range(ny):
        for i in range(nx):
            px, py = i * stride, j * stride
            hxx = hxy = hyy = 0.0
            for b in range(size):
                for a in range(size):
                    gx, gy = Ix[py + b, px + a], Iy[py + b, px + a]
                    hxx += gx * gx
                    hxy += gx * gy
                    hyy += gy * gy
            det = hxx * hyy - hxy * hxy
            if det <= 1e-6 * (hxx + hyy + 1e-12) ** 2 or det <= 0.0:
                continue
            u0, v0 = out[j, i, 0], out[j, i, 1]
            u, v = u0, v0
            for _ in range(iterations):
                mean1 = _fill_patch(I1, px, py, size, u, v, buffer)
                bx = by = 0.0
                for b in range(size):
                    for a in range(size):
                        r = (buffer[b * size + a] - mean1) - (I0[py + b, px + a] - means[j, i])
                        bx += Ix[py + b, px + a] * r
                        by += Iy[py + b, px + a] * r
                du = (hyy * bx - hxy * by) / det
                dv = (hxx * by - hxy * bx) / det
                u -= du  # inverse compositional: the template moves, so the flow goes against it
                v -= dv
                if du * du + dv * dv < 1e-4:
                    break
            c = _patch_cost(I0, I1, px, py, size, u, v, means[j, i], buffer)
            if c < costs[j, i]:
                costs[j, i] = c
                out[j, i, 0] = u
                out[j, i, 1] = v


@numba.njit(cache=True, fastmath=_FAST, nogil=True)
def _densify(I0, I1, patches, size, stride, out):  # pragma: no cover - compiled
    """Each pixel: the patches covering it, weighted by 1 / max(1, |I1(x + u_p) - I0(x)|)."""
    h, w = I0.shape
    ny, nx = patches.shape[0], patches.shape[1]
    total = np.zeros((h, w))
    acc = np.zeros((h, w, 2))
    buffer = np.empty(size * size)
    for j in range(ny):
        for i in range(nx):
            u, v = patches[j, i, 0], patches[j, i, 1]
            _fill_patch(I1, i * stride, j * stride, size, u, v, buffer)
            for b in range(size):
                y = j * stride + b
                for a in range(size):
                    x = i * stride + a
                    d = abs(buffer[b * size + a] - I0[y, x])
                    weight = 1.0 / max(1.0, d)
                    total[y, x] += weight
                    acc[y, x, 0] += weight * u
                    acc[y, x, 1] += weight * v
    for y in range(h):
        for x in range(w):
            if total[y, x] > 0:
                out[y, x, 0] = acc[y, x, 0] / total[y, x]
                out[y, x, 1] = acc[y, x, 1] / total[y, x]


# long: one compiled loop (numba, nogil): the variational refinement's SOR sweeps over the pixels, in scalars
@numba.njit(cache=True, fastmath=_FAST, nogil=True)
def _refine(I0, I1, flow, iterations, alpha, omega):  # pragma: no cover - compiled
    """Variational refinement (as OpenCV's, after Brox et al. 2004): minimise
    sum psi(delta (I1(x + w) - I0)^2 / (|grad I|^2 + zeta^2)) + alpha sum psi(|grad w|^2)
    by ``iterations`` fixed-point steps (re-warp, robust weights) of SOR_SWEEPS SOR sweeps.
    What a sweep does not change (the four neighbours' smoothness weights, their sum and the
    flow's own differences to them) is computed once per step."""
    h, w = I0.shape
    warped = np.empty((h, w))
    gx = np.empty((h, w))
    gy = np.empty((h, w))
    smooth = np.empty((h, w))
    du = np.zeros((h, w))
    dv = np.zeros((h, w))
    weights = np.empty((h, w, 4))  # to the neighbours above, below, left, right (0 outside)
    fixed = np.empty((h, w, 3))  # sum of the weights; sum of weight x (neighbour's u - u), (v - v)
    eps2 = CHARBONNIER_EPS * CHARBONNIER_EPS
    for _ in range(iterations):
        for y in range(h):
            for x in range(w):
                u, v = flow[y, x, 0], flow[y, x, 1]
                X, Y = x + u, y + v
                if X >= 1.0 and Y >= 1.0 and X < w - 2.001 and Y < h - 2.001:
                    # the five samples share their bilinear weights: interpolate along the
                    # rows once (columns x0-1..x0+1 of rows y0, y0+1; column x0 above and below)
                    x0, y0 = int(X), int(Y)
                    ax, ay = X - x0, Y - y0
                    bx = 1.0 - ax
                    top, low = I1[y0], I1[y0 + 1]
                    t_left, t_mid, t_right = bx * top[x0 - 1] + ax * top[x0], bx * top[x0] + ax * top[x0 + 1], bx * top[x0 + 1] + ax * top[x0 + 2]
                    l_left, l_mid, l_right = bx * low[x0 - 1] + ax * low[x0], bx * low[x0] + ax * low[x0 + 1], bx * low[x0 + 1] + ax * low[x0 + 2]
                    above = bx * I1[y0 - 1, x0] + ax * I1[y0 - 1, x0 + 1]
                    below = bx * I1[y0 + 2, x0] + ax * I1[y0 + 2, x0 + 1]
                    warped[y, x] = (1.0 - ay) * t_mid + ay * l_mid
                    gx[y, x] = 0.5 * ((1.0 - ay) * (t_right - t_left) + ay * (l_right - l_left))
                    gy[y, x] = 0.5 * ((1.0 - ay) * l_mid + ay * below - (1.0 - ay) * above - ay * t_mid)
                else:
                    warped[y, x] = _sample(I1, X, Y)
                    gx[y, x] = 0.5 * (_sample(I1, X + 1.0, Y) - _sample(I1, X - 1.0, Y))
                    gy[y, x] = 0.5 * (_sample(I1, X, Y + 1.0) - _sample(I1, X, Y - 1.0))
                # robust smoothness weight from the flow's gradient (forward differences)
                ux = flow[y, min(x + 1, w - 1), 0] - flow[y, x, 0]
                uy = flow[min(y + 1, h - 1), x, 0] - flow[y, x, 0]
                vx = flow[y, min(x + 1, w - 1), 1] - flow[y, x, 1]
                vy = flow[min(y + 1, h - 1), x, 1] - flow[y, x, 1]
                smooth[y, x] = alpha / math.sqrt(ux * ux + uy * uy + vx * vx + vy * vy + SMOOTH_EPS2)
                du[y, x] = 0.0
                dv[y, x] = 0.0
        for y in range(h):
            for x in range(w):
                su = sv = wsum = 0.0
                for n in range(4):
                    yy = y - 1 if n == 0 else (y + 1 if n == 1 else y)
                    xx = x - 1 if n == 2 else (x + 1 if n == 3 else x)
                    k = 0.0
                    if 0 <= yy < h and 0 <= xx < w:
                        k = 0.5 * (smooth[y, x] + smooth[yy, xx])
                        su += k * (flow[yy, xx, 0] - flow[y, x, 0])
                        sv += k * (flow[yy, xx, 1] - flow[y, x, 1])
                        wsum += k
                    weights[y, x, n] = k
                fixed[y, x, 0] = wsum
                fixed[y, x, 1] = su
                fixed[y, x, 2] = sv
        # what the sweeps do not change: the temporal difference and the data term's
        # normalisation (warped becomes I1(x + w) - I0, smooth the normalisation)
        for y in range(h):
            for x in range(w):
                warped[y, x] -= I0[y, x]
                smooth[y, x] = DATA_WEIGHT / (gx[y, x] * gx[y, x] + gy[y, x] * gy[y, x] + ZETA2)
        for _ in range(SOR_SWEEPS):
            for y in range(h):
                up, down = max(y - 1, 0), min(y + 1, h - 1)
                for x in range(w):
                    left, right = max(x - 1, 0), min(x + 1, w - 1)
                    it = warped[y, x]
                    ix, iy = gx[y, x], gy[y, x]
                    r = it + ix * du[y, x] + iy * dv[y, x]
                    psi = smooth[y, x] / math.sqrt(r * r + eps2)
                    kn, ks, kw, ke = weights[y, x, 0], weights[y, x, 1], weights[y, x, 2], weights[y, x, 3]
                    wsum = fixed[y, x, 0]
                    su = fixed[y, x, 1] + kn * du[up, x] + ks * du[down, x] + kw * du[y, left] + ke * du[y, right]
                    sv = fixed[y, x, 2] + kn * dv[up, x] + ks * dv[down, x] + kw * dv[y, left] + ke * dv[y, right]
                    pix, piy = psi * ix, psi * iy
                    a11 = pix * ix + wsum
                    a12 = pix * iy
                    a22 = piy * iy + wsum
                    b1 = su - pix * it
                    b2 = sv - piy * it
                    det = a11 * a22 - a12 * a12
                    if det <= 0:
                        continue
                    inverse = omega / det
                    du[y, x] += (a22 * b1 - a12 * b2) * inverse - omega * du[y, x]
                    dv[y, x] += (a11 * b2 - a12 * b1) * inverse - omega * dv[y, x]
        for y in range(h):
            for x in range(w):
                flow[y, x, 0] += du[y, x]
                flow[y, x, 1] += dv[y, x]


def dis_flow(
    image0: np.ndarray,
    image1: np.ndarray,
    *,
    finest_scale: int,
    patch_size: int,
    patch_stride: int,
    iterations: int,
    refine_iterations: int,
    smoothness: float,
) -> np.ndarray:
    """Dense inverse search on gray float32 images in [0, 255]; the settings and their defaults
    are documented once, in :func:`kinetrack.flow.dis`."""
    height, width = image0.shape
    coarsest = max(finest_scale, int(round(math.log2(max(width, height) / (4.0 * patch_size)))))
    pyramid0, pyramid1 = [image0], [image1]
    for _ in range(coarsest):
        pyramid0.append(cv2.pyrDown(pyramid0[-1]))
        pyramid1.append(cv2.pyrDown(pyramid1[-1]))
    flow = np.zeros(pyramid0[coarsest].shape + (2,), np.float32)
    for level in range(coarsest, finest_scale - 1, -1):
        I0, I1 = pyramid0[level].astype(np.float64), pyramid1[level].astype(np.float64)
        h, w = I0.shape
        if flow.shape[:2] != (h, w):
            flow = 2.0 * cv2.resize(flow, (w, h), interpolation=cv2.INTER_LINEAR)
        if h < patch_size or w < patch_size:
            continue
        Ix = cv2.Sobel(I0, cv2.CV_64F, 1, 0, ksize=3) / 8.0
        Iy = cv2.Sobel(I0, cv2.CV_64F, 0, 1, ksize=3) / 8.0
        nx, ny = (w - patch_size) // patch_stride + 1, (h - patch_size) // patch_stride + 1
        patches = np.zeros((ny, nx, 2))
        _inverse_search(I0, I1, Ix, Iy, flow.astype(np.float64), patch_size, patch_stride, iterations, patches)
        dense = flow.astype(np.float64).copy()
        _densify(I0, I1, patches, patch_size, patch_stride, dense)
        if refine_iterations:
            _refine(I0, I1, dense, refine_iterations, smoothness, 1.6)
        flow = dense.astype(np.float32)
    if flow.shape[:2] != (height, width):
        scale_x, scale_y = width / flow.shape[1], height / flow.shape[0]
        flow = cv2.resize(flow, (width, height), interpolation=cv2.INTER_LINEAR)
        flow[..., 0] *= scale_x
        flow[..., 1] *= scale_y
    return flow
