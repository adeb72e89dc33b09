"""Compiled mean-shift localisation of :class:`~kinetrack.tracking.MeanShiftTracker`.

Profile (2026-12-18, one 40 px target on 352x288 video, 3 scales): 17 histogram evaluations
per frame, each some 15 numpy calls on arrays of a few thousand pixels, 80 us of which almost
all is per-call overhead; the frame took 3.4 ms (290 frames/s). The loop of
:meth:`MeanShiftTracker._localise` (Comaniciu, Ramesh & Meer 2003, sec. 4.2: histograms,
Bhattacharyya coefficient, mean-shift step with step halving) does the same arithmetic here in
one compiled call per scale (DESIGN.md: numba for hot loops that numpy cannot express,
``cache=True``). Its sums run in pixel order, numpy's pairwise: one call's results agree to
rounding; over a video, a near-tie (a step halving decided by the last bits) can send the two
different ways: on the benchmark's size suite the Epanechnikov boxes of the two differed by up
to 2.4 px after 60 frames, at the same accuracy (Gaussian and biweight: 1e-13).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["KERNEL_IDS", "localise"]

# the kernels compiled here, by name (any other Kernel runs the numpy loop)
KERNEL_IDS = {"epanechnikov": 0, "gaussian": 1, "biweight": 2}
# fastmath without "contract": whether LLVM fuses a*b+c into one FMA depends on what it inlines,
# and so on the order the kernels were first compiled in: with it, the tracks of one video after
# `kinetrack compile` differed from those of a fresh cache (2026-12-24); without it they agree
_FAST = {"reassoc", "arcp", "nsz"}


@numba.njit(cache=True, inline="always")
def _rint(v):  # pragma: no cover - compiled
    """Round half to even, as numpy's ``np.round``."""
    r = math.floor(v)
    d = v - r
    if d > 0.5 or (d == 0.5 and r % 2.0 != 0.0):
        r += 1.0
    return r


@numba.njit(cache=True, fastmath=_FAST)
def _weights(kernel, fx, fy, ux, uy, half_x, half_y, profile, shadow):  # pragma: no cover - compiled
    """``k(r)`` and ``g(r)`` of the pattern's pixels for the centre fraction (fx, fy)."""
    ax, ay = fx / half_x, fy / half_y
    for j in range(ux.shape[0]):
        r = (ux[j] - ax) ** 2 + (uy[j] - ay) ** 2
        if r > 1.0:
            profile[j] = 0.0
            shadow[j] = 0.0
        elif kernel == 0:  # Epanechnikov: k = 1 - r, flat shadow
            profile[j] = 1.0 - r
            shadow[j] = 1.0
        elif kernel == 1:  # Gaussian: k = g = exp(-r / 2)
            profile[j] = math.exp(-0.5 * r)
            shadow[j] = profile[j]
        else:  # biweight: k = (1 - r)^2, g = 1 - r
            shadow[j] = 1.0 - r
            profile[j] = shadow[j] * shadow[j]


@numba.njit(cache=True, fastmath=_FAST)
def _histograms(kernel, image, width, cx, cy, offset, slot, ux, uy, half_x, half_y, parts, columns, hist, index, profile, shadow):  # pragma: no cover - compiled
    """Normalised part histograms (parts, columns) at (cx, cy) into ``hist``, the flat index
    of every template pixel into them into ``index``, the pattern's weights into ``profile``
    and ``shadow``."""
    px, py = _rint(cx), _rint(cy)
    _weights(kernel, cx - px, cy - py, ux, uy, half_x, half_y, profile, shadow)
    m = ux.shape[0]
    base = int(py) * width + int(px)
    hist[:, :] = 0.0
    flat = hist.reshape(parts * columns)
    for p in range(parts):
        for j in range(m):
            k = p * m + j
            i = slot[k] + image[base + offset[k]]
            index[k] = i
            flat[i] += profile[j]
    for p in range(parts):
        hist[p, columns - 1] = 0.0  # pixels outside the frame carry no colour
        total = 0.0
        for c in range(columns):
            total += hist[p, c]
        if total > 0.0:
            for c in range(columns):
                hist[p, c] /= total


@numba.njit(cache=True, fastmath=_FAST)
def _similarity(p, q):  # pragma: no cover - compiled
    s = 0.0
    for i in range(p.shape[0]):
        for c in range(p.shape[1]):
            s += math.sqrt(p[i, c] * q[i, c])
    return s / p.shape[0]


@numba.njit(cache=True, fastmath=_FAST)
def localise(kernel, image, width, x0, y0, offset, slot, ux, uy, vote, half_x, half_y, parts, q, lo_x, lo_y, hi_x, hi_y, epsilon, max_iterations, max_halvings):  # pragma: no cover - compiled
    """Mean-shift steps with step halving from (x0, y0), kept within [lo, hi]; returns
    ``(x, y, rho, iterations)``. Arguments as :meth:`MeanShiftTracker._localise` holds them
    (the template's arrays, the model ``q`` of shape (parts, columns))."""
    columns = q.shape[1]
    m = ux.shape[0]
    x0 = min(max(x0, lo_x), hi_x)
    y0 = min(max(y0, lo_y), hi_y)
    p0 = np.empty((parts, columns))
    p1 = np.empty((parts, columns))
    index0 = np.empty(parts * m, np.int64)
    index1 = np.empty(parts * m, np.int64)
    profile = np.empty(m)
    shadow0 = np.empty(m)
    shadow1 = np.empty(m)
    ratio = np.empty((parts, columns))
    _histograms(kernel, image, width, x0, y0, offset, slot, ux, uy, half_x, half_y, parts, columns, p0, index0, profile, shadow0)
    rho0 = _similarity(p0, q)
    for iteration in range(1, max_iterations + 1):
        for i in range(parts):
            for c in range(columns):
                ratio[i, c] = math.sqrt(q[i, c] / p0[i, c]) if p0[i, c] > 0.0 else 0.0
        flat = ratio.reshape(parts * columns)
        total = 0.0
        sx = 0.0
        sy = 0.0
        for j in range(m):
            w = 0.0
            for i in range(parts):
                w += flat[index0[i * m + j]]
            w *= shadow0[j]
            total += w
            sx += w * vote[j, 0]
            sy += w * vote[j, 1]
        if total <= 0.0:
            return x0, y0, rho0, iteration
        x1 = min(max(_rint(x0) + sx / total, lo_x), hi_x)
        y1 = min(max(_rint(y0) + sy / total, lo_y), hi_y)
        _histograms(kernel, image, width, x1, y1, offset, slot, ux, uy, half_x, half_y, parts, columns, p1, index1, profile, shadow1)
        rho1 = _similarity(p1, q)
        for _ in range(max_halvings):
            if rho1 >= rho0:
                break
            x1 = 0.5 * (x0 + x1)
            y1 = 0.5 * (y0 + y1)
            _histograms(kernel, image, width, x1, y1, offset, slot, ux, uy, half_x, half_y, parts, columns, p1, index1, profile, shadow1)
            rho1 = _similarity(p1, q)
        converged = math.hypot(x1 - x0, y1 - y0) < epsilon
        x0, y0, rho0 = x1, y1, rho1
        p0, p1 = p1, p0
        index0, index1 = index1, index0
        shadow0, shadow1 = shadow1, shadow0
        if converged:
            return x0, y0, rho0, iteration
    return x0, y0, rho0, max_iterations


@numba.njit(cache=True)
def bin_columns(image, lut, bins, columns, out):  # pragma: no cover - compiled
    """``out[y, x] = columns[bin]`` for every pixel of a uint8 image (H, W, C), its bin the
    row-major index of its channels' bins ``lut[value, c]`` (C = 1 or 3) over ``bins``: the
    colour quantisation and the model's column map of :class:`MeanShiftTracker` in one pass
    over the search region (numpy: a lookup table, three passes of index arithmetic and a
    gather)."""
    h, w, c = image.shape
    if c == 3:
        b1, b2 = bins[1], bins[2]
        for y in range(h):
            row, target = image[y], out[y]
            for x in range(w):
                target[x] = columns[(np.int64(lut[row[x, 0], 0]) * b1 + lut[row[x, 1], 1]) * b2 + lut[row[x, 2], 2]]
    else:
        for y in range(h):
            row, target = image[y], out[y]
            for x in range(w):
                target[x] = columns[lut[row[x, 0], 0]]


@numba.njit(cache=True)
def pattern_arrays(half_x, half_y, cx, cy, stride, reach_x, reach_y, width, columns):  # pragma: no cover - compiled
    """The arrays of :func:`kinetrack.tracking._appearance._template`: the pixels (every
    ``stride``-th row and column within ``reach``) that some sub-pixel shift of a part's centre
    can bring inside its ellipse of half-axes ``half``, row after row; their flat offsets for
    every part (centres ``cx`` x ``cy``, rows outer) into a bin image ``width`` wide, each
    part's histogram start, their positions in half-axes ``u`` (2, m) and in pixels ``vote``
    (m, 2). numpy's version: some 15 calls on small arrays, 0.2 ms, three times a frame."""
    limit = (1.0 + 0.75 / min(half_x, half_y)) ** 2
    x_start, y_start = -(reach_x // stride) * stride, -(reach_y // stride) * stride
    nx, ny = (reach_x - x_start) // stride + 1, (reach_y - y_start) // stride + 1
    m = 0
    for i in range(ny):
        uy = (y_start + i * stride) / half_y
        for j in range(nx):
            ux = (x_start + j * stride) / half_x
            if ux * ux + uy * uy <= limit:
                m += 1
    u = np.empty((2, m))
    vote = np.empty((m, 2))
    pattern = np.empty(m, np.int64)
    k = 0
    for i in range(ny):
        dy = y_start + i * stride
        uy = dy / half_y
        for j in range(nx):
            dx = x_start + j * stride
            ux = dx / half_x
            if ux * ux + uy * uy <= limit:
                u[0, k], u[1, k] = ux, uy
                vote[k, 0], vote[k, 1] = dx, dy
                pattern[k] = dy * width + dx
                k += 1
    parts = cx.shape[0] * cy.shape[0]
    offset = np.empty(parts * m, np.int64)
    slot = np.empty(parts * m, np.int64)
    p = 0
    for r in range(cy.shape[0]):
        for c in range(cx.shape[0]):
            shift = cy[r] * width + cx[c]
            for q in range(m):
                offset[p * m + q] = shift + pattern[q]
                slot[p * m + q] = p * columns
            p += 1
    return offset, slot, u, vote
