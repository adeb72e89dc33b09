"""Compiled inner loops of the robust estimator for homographies: the minimal fits of a batch of
samples, the batch's scores, the per-point loss and IRLS weight of one model, one IRLS step
(the weighted DLT normal matrix and its eigenvector), the Gauss-Newton polish, the point
normalisation and the sampler's repeated-index check.

Profile (1000 correspondences, 50 % outliers, ``find_homography(method="magsac")``, numpy 2.4,
one thread, 2026-12-21): 12.7 ms per call against 6.2 for ``cv2.findHomography(RANSAC)`` and
2.4 for ``USAC_MAGSAC``. Of the engine's time, the batches' (B, N) residual and loss arrays
(the projection, the division, the erf and exp of the marginalised loss, the sum) took about a
third, and the local optimisation's IRLS steps (the weighted (2N, 9) DLT matrix and its normal
equations, the loss and weights of each refit) two fifths: a dozen numpy calls each, mostly
per-call overhead and temporaries at these sizes. These loops do the same arithmetic in one
pass over the points without temporaries (DESIGN.md: numba for hot loops that numpy cannot
express, ``cache=True``). They release the GIL (``nogil=True``): the detector fits the next
frame pair's background on a worker thread (``MinimumDelayDetector.update(upcoming=)``) while
the caller's thread works on this one.

The losses are those of :class:`kinetrack.geometry._ransac._Scorer`: ``code`` 0 is RANSAC's
0/1 loss, 1 the truncated quadratic (MSAC), 2 the sigma-marginalised loss (MAGSAC++).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    "homography_irls_step",
    "homography_minimal",
    "homography_normal_matrix",
    "homography_residuals",
    "homography_totals",
    "normalise_points",
    "point_losses",
    "repeated_rows",
    "smallest_eigenvector",
    "transfer_gauss_newton",
    "transfer_normal_equations",
]

RANSAC_LOSS, MSAC_LOSS, MAGSAC_LOSS = 0, 1, 2
_INV_SQRT_PI = 1.0 / math.sqrt(math.pi)


@numba.njit(cache=True, nogil=True, inline="always")
def _loss(r2, code, t2, a, c, r_max2, rho_max):  # pragma: no cover - compiled
    """The loss in [0, 1] of one squared residual (1: an outlier, or not finite)."""
    if not r2 < math.inf:  # inf and NaN
        return 1.0
    if code == RANSAC_LOSS:
        return 1.0 if r2 >= t2 else 0.0
    if code == MSAC_LOSS:
        return min(r2, t2) / t2
    if r2 >= r_max2:
        return 1.0
    r = math.sqrt(r2)
    rho = c * r2 / 2.0 - (r2 / 2.0 - a * a / 4.0) * math.erf(r / a) - a * r * 0.5 * _INV_SQRT_PI * math.exp(-r2 / (a * a))
    return rho / rho_max


@numba.njit(cache=True, nogil=True)
def homography_totals(H, src, dst, to_px2, bound, code, t2, a, c, r_max2, rho_max):  # pragma: no cover - compiled
    """Total loss of each homography H (B, 3, 3) on normalised points src, dst (N, 2), the
    squared transfer residual scaled to px² by ``to_px2``: (B,) float64. A hypothesis whose
    partial total exceeds ``bound`` or the smallest total of the batch so far is abandoned
    there (the losses are >= 0: it cannot be the batch's best, nor beat ``bound``); its entry
    is that partial total, so the batch's argmin and whether it beats ``bound`` are those of
    the full totals."""
    B, N = H.shape[0], src.shape[0]
    totals = np.empty(B)
    for b in range(B):
        h = H[b]
        total = 0.0
        for i in range(N):
            x, y = src[i, 0], src[i, 1]
            w = h[2, 0] * x + h[2, 1] * y + h[2, 2]
            du = (h[0, 0] * x + h[0, 1] * y + h[0, 2]) / w - dst[i, 0]
            dv = (h[1, 0] * x + h[1, 1] * y + h[1, 2]) / w - dst[i, 1]
            total += _loss((du * du + dv * dv) * to_px2, code, t2, a, c, r_max2, rho_max)
            if total > bound:
                break
        totals[b] = total
        bound = min(bound, total)
    return totals


@numba.njit(cache=True, nogil=True)
def point_losses(r2, code, t2, a, c, r_max2, rho_max, weights):  # pragma: no cover - compiled
    """The total loss of one model's squared residuals r2 (N,), and each point's IRLS weight
    written into ``weights`` (N,): the inlier indicator, or for the marginalised loss
    ``max(c - erf(r / a), 0) / c`` (0 from r_max on, where ``erf(r_max / a) = c``)."""
    total = 0.0
    for i in range(r2.shape[0]):
        v = r2[i]
        if code != MAGSAC_LOSS:
            total += _loss(v, code, t2, a, c, r_max2, rho_max)
            weights[i] = 1.0 if v < t2 else 0.0
        elif not v < r_max2:  # beyond the range, inf and NaN
            total += 1.0
            weights[i] = 0.0
        else:  # the loss and the weight share erf(r / a)
            r = math.sqrt(v)
            e = math.erf(r / a)
            total += (c * v / 2.0 - (v / 2.0 - a * a / 4.0) * e - a * r * 0.5 * _INV_SQRT_PI * math.exp(-v / (a * a))) / rho_max
            weights[i] = max(c - e, 0.0) / c
    return total


@numba.njit(cache=True, nogil=True, inline="always")
def _add_outer(S, k, f, xx, xy, x, yy, y):  # pragma: no cover - compiled
    """Row k of S += f times the entries xx, xy, x, yy, y, 1 of p p^T (scalars: an array of the
    four weights per point, looped over, ran at half the speed)."""
    S[k, 0] += f * xx
    S[k, 1] += f * xy
    S[k, 2] += f * x
    S[k, 3] += f * yy
    S[k, 4] += f * y
    S[k, 5] += f


@numba.njit(cache=True, nogil=True)
def homography_normal_matrix(src, dst, weights):  # pragma: no cover - compiled
    """``A^T W A`` (9, 9) of the DLT rows of H&Z (4.1) (``homography_rows``), each point's
    two rows weighted by its weight (N,).

    With p = (x, y, 1) the rows are (0, -p, v p) and (p, 0, -u p), so the matrix is made of
    four weighted sums of p p^T (weights w, w u, w v, w (u² + v²)): blocks (1, 1) = (2, 2) =
    S_w, (1, 3) = -S_wu, (2, 3) = -S_wv, (3, 3) = S_w(u²+v²), (1, 2) = 0.
    """
    S = np.zeros((4, 6))  # per weighting: the entries xx, xy, x, yy, y, 1 of p p^T
    for i in range(src.shape[0]):
        w = weights[i]
        if w == 0.0:
            continue
        x, y, u, v = src[i, 0], src[i, 1], dst[i, 0], dst[i, 1]
        xx, xy, yy = x * x, x * y, y * y
        _add_outer(S, 0, w, xx, xy, x, yy, y)
        _add_outer(S, 1, w * u, xx, xy, x, yy, y)
        _add_outer(S, 2, w * v, xx, xy, x, yy, y)
        _add_outer(S, 3, w * (u * u + v * v), xx, xy, x, yy, y)
    M = np.zeros((9, 9))
    for k, (bi, bj, sign) in enumerate(((0, 0, 1.0), (0, 2, -1.0), (1, 2, -1.0), (2, 2, 1.0))):
        P = np.empty((3, 3))
        P[0, 0], P[0, 1], P[0, 2] = S[k, 0], S[k, 1], S[k, 2]
        P[1, 0], P[1, 1], P[1, 2] = S[k, 1], S[k, 3], S[k, 4]
        P[2, 0], P[2, 1], P[2, 2] = S[k, 2], S[k, 4], S[k, 5]
        for r in range(3):
            for c in range(3):
                M[3 * bi + r, 3 * bj + c] = sign * P[r, c]
                M[3 * bj + c, 3 * bi + r] = sign * P[r, c]
                if k == 0:
                    M[3 + r, 3 + c] = P[r, c]
    return M


@numba.njit(cache=True, nogil=True)
def homography_residuals(h, src, dst, to_px2):  # pragma: no cover - compiled
    """Squared transfer residuals (N,), px², of one homography h (3, 3) on normalised points
    src, dst (N, 2); inf where not finite."""
    N = src.shape[0]
    r2 = np.empty(N)
    for i in range(N):
        x, y = src[i, 0], src[i, 1]
        w = h[2, 0] * x + h[2, 1] * y + h[2, 2]
        du = (h[0, 0] * x + h[0, 1] * y + h[0, 2]) / w - dst[i, 0]
        dv = (h[1, 0] * x + h[1, 1] * y + h[1, 2]) / w - dst[i, 1]
        v = (du * du + dv * dv) * to_px2
        if not v < math.inf:  # NaN too
            v = math.inf
        r2[i] = v
    return r2


@numba.njit(cache=True, nogil=True)
def transfer_normal_equations(h, x, y):  # pragma: no cover - compiled
    """Gauss-Newton terms of the transfer error ``sum |p(x_i) - y_i|^2`` of the homography
    with parameters h (8,) (``H = [h0 h1 h2; h3 h4 h5; h6 h7 1]``) on points x, y (N, 2): the
    cost, ``J^T J`` (8, 8) and ``J^T r`` (8,)."""
    JtJ = np.zeros((8, 8))
    Jtr = np.zeros(8)
    cost = 0.0
    j0 = np.zeros(8)
    j1 = np.zeros(8)
    for i in range(x.shape[0]):
        a, b = x[i, 0], x[i, 1]
        den = h[6] * a + h[7] * b + 1.0
        p0 = (h[0] * a + h[1] * b + h[2]) / den
        p1 = (h[3] * a + h[4] * b + h[5]) / den
        r0, r1 = p0 - y[i, 0], p1 - y[i, 1]
        cost += r0 * r0 + r1 * r1
        j0[0], j0[1], j0[2], j0[3], j0[4], j0[5], j0[6], j0[7] = a / den, b / den, 1.0 / den, 0.0, 0.0, 0.0, -p0 * a / den, -p0 * b / den
        j1[0], j1[1], j1[2], j1[3], j1[4], j1[5], j1[6], j1[7] = 0.0, 0.0, 0.0, a / den, b / den, 1.0 / den, -p1 * a / den, -p1 * b / den
        for j in range(8):
            Jtr[j] += j0[j] * r0 + j1[j] * r1
            for k in range(j, 8):
                JtJ[j, k] += j0[j] * j0[k] + j1[j] * j1[k]
    for j in range(8):
        for k in range(j):
            JtJ[j, k] = JtJ[k, j]
    return cost, JtJ, Jtr


@numba.njit(cache=True, nogil=True, inline="always")
def _area(p, i, j, k):  # pragma: no cover - compiled
    return (p[j, 0] - p[i, 0]) * (p[k, 1] - p[i, 1]) - (p[j, 1] - p[i, 1]) * (p[k, 0] - p[i, 0])


# long: one compiled loop over the samples (numba): each 4-point DLT solved in scalars, degenerate samples skipped inside it
@numba.njit(cache=True, nogil=True)
def homography_minimal(src, dst, samples, area_eps):  # pragma: no cover - compiled
    """The homographies (M, 3, 3) of the usable 4-point samples (B, 4) of normalised points
    src, dst (N, 2), in order: a sample is left out when three of its points are collinear in
    either image (a triangle's |signed area| < ``area_eps``), when its triangles' orientations
    disagree between the images (:meth:`HomographyModel.degenerate`), or when its 8 x 8 DLT
    system (h33 = 1, H&Z (4.1)) is singular or its solution not finite; solved by Gaussian elimination with partial
    pivoting."""
    B = samples.shape[0]
    out = np.empty((B, 3, 3))
    ps = np.empty((4, 2))
    qs = np.empty((4, 2))
    A = np.empty((8, 9))
    m = 0
    for b in range(B):
        for i in range(4):
            ps[i, 0], ps[i, 1] = src[samples[b, i], 0], src[samples[b, i], 1]
            qs[i, 0], qs[i, 1] = dst[samples[b, i], 0], dst[samples[b, i], 1]
        usable = True
        first = 0.0
        for t in range(4):  # the triangles (0 1 2), (0 1 3), (0 2 3), (1 2 3)
            i, j, k = (0, 0, 0, 1)[t], (1, 1, 2, 2)[t], (2, 3, 3, 3)[t]
            a, c = _area(ps, i, j, k), _area(qs, i, j, k)
            if abs(a) < area_eps or abs(c) < area_eps:
                usable = False
                break
            agree = 1.0 if (a > 0) == (c > 0) else -1.0
            if t == 0:
                first = agree
            elif agree != first:
                usable = False
                break
        if not usable:
            continue
        for i in range(4):
            x, y, u, v = ps[i, 0], ps[i, 1], qs[i, 0], qs[i, 1]
            r = 2 * i
            A[r, 0], A[r, 1], A[r, 2], A[r, 3], A[r, 4], A[r, 5], A[r, 6], A[r, 7], A[r, 8] = 0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, -v
            A[r + 1, 0], A[r + 1, 1], A[r + 1, 2], A[r + 1, 3], A[r + 1, 4], A[r + 1, 5], A[r + 1, 6], A[r + 1, 7], A[r + 1, 8] = x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, u
        # column 8 holds the right-hand side -A[:, 8] of A[:, :8] h = -A[:, 8]
        for col in range(8):
            pivot = col
            for r in range(col + 1, 8):
                if abs(A[r, col]) > abs(A[pivot, col]):
                    pivot = r
            if A[pivot, col] == 0.0:
                usable = False
                break
            if pivot != col:
                for c in range(col, 9):
                    A[col, c], A[pivot, c] = A[pivot, c], A[col, c]
            for r in range(col + 1, 8):
                f = A[r, col] / A[col, col]
                for c in range(col, 9):
                    A[r, c] -= f * A[col, c]
        if not usable:
            continue
        h = out[m].ravel()
        for col in range(7, -1, -1):
            s = A[col, 8]
            for c in range(col + 1, 8):
                s -= A[col, c] * h[c]
            h[col] = s / A[col, col]
            if not abs(h[col]) < math.inf:  # overflow of a near-singular system, NaN
                usable = False
                break
        if not usable:
            continue
        h[8] = 1.0
        m += 1
    return out[:m]


@numba.njit(cache=True, nogil=True)
def smallest_eigenvector(M):  # pragma: no cover - compiled
    """The eigenvector of the smallest eigenvalue of a small symmetric positive semi-definite
    matrix (``np.linalg.eigh``, without numpy's per-call overhead: 65 against 30 us for 9 x 9
    here), and whether it is unique: False where M vanishes or has a 2-D null space."""
    values, vectors = np.linalg.eigh(M)
    ok = values[-1] > 0 and values[1] > 1e-12 * values[-1]
    return ok, vectors[:, 0].copy()


@numba.njit(cache=True, nogil=True)
def transfer_gauss_newton(h, x, y, steps):  # pragma: no cover - compiled
    """Up to ``steps`` Gauss-Newton steps on the transfer error of the homography with
    parameters h (8,) (:func:`transfer_normal_equations`) on points x, y (N, 2), each kept only
    if it lowers the cost: the parameters reached (8,)."""
    h = h.copy()
    cost, JtJ, Jtr = transfer_normal_equations(h, x, y)
    for _ in range(steps):
        try:
            step = np.linalg.solve(JtJ, -Jtr)
        except Exception:  # noqa: BLE001 - numba catches no narrower class; here, singular normal equations
            step = np.linalg.lstsq(JtJ, -Jtr)[0]
        moved = h + step
        new_cost, new_JtJ, new_Jtr = transfer_normal_equations(moved, x, y)
        if not new_cost < cost:
            break
        h, cost, JtJ, Jtr = moved, new_cost, new_JtJ, new_Jtr
    return h


@numba.njit(cache=True, nogil=True)
def homography_irls_step(src, dst, weights, to_px2, code, t2, a, c, r_max2, rho_max, new_weights):  # pragma: no cover - compiled
    """One IRLS step of the local optimisation for a homography: the weighted DLT fit
    (:func:`homography_normal_matrix`, its smallest eigenvector), its squared residuals (N,)
    and their total loss, the next weights written into ``new_weights`` (:func:`point_losses`).
    Returns ``(ok, h (3, 3), r2, total)``; not ok when the normal matrix has a 2-D null space
    (:func:`smallest_eigenvector`)."""
    ok, vector = smallest_eigenvector(homography_normal_matrix(src, dst, weights))
    if not ok:
        return False, np.empty((3, 3)), np.empty(0), math.inf
    h = vector.reshape(3, 3)
    r2 = homography_residuals(h, src, dst, to_px2)
    total = point_losses(r2, code, t2, a, c, r_max2, rho_max, new_weights)
    return True, h, r2, total


@numba.njit(cache=True, nogil=True)
def normalise_points(points):  # pragma: no cover - compiled
    """H&Z Alg. 4.2 for 2-D points (N, 2): the similarity T (3, 3), centroid to the origin and
    mean distance sqrt(2) (identity scale for coincident points), and the points it maps
    (N, 2). Two passes, no temporaries (``similarity_normalization``)."""
    N = points.shape[0]
    cx, cy = 0.0, 0.0
    for i in range(N):
        cx += points[i, 0]
        cy += points[i, 1]
    cx, cy = cx / N, cy / N
    distance = 0.0
    for i in range(N):
        dx, dy = points[i, 0] - cx, points[i, 1] - cy
        distance += math.sqrt(dx * dx + dy * dy)
    distance /= N
    scale = math.sqrt(2.0) / distance if distance > 0 else 1.0
    T = np.eye(3)
    T[0, 0], T[1, 1], T[0, 2], T[1, 2] = scale, scale, -scale * cx, -scale * cy
    out = np.empty((N, 2))
    for i in range(N):
        out[i, 0] = scale * points[i, 0] + T[0, 2]
        out[i, 1] = scale * points[i, 1] + T[1, 2]
    return out, T


@numba.njit(cache=True, nogil=True)
def repeated_rows(samples):  # pragma: no cover - compiled
    """Indices of the rows of samples (B, s) that hold an index twice."""
    B, s = samples.shape
    bad = np.empty(B, np.int64)
    m = 0
    for b in range(B):
        repeated = False
        for i in range(s):
            for j in range(i + 1, s):
                if samples[b, i] == samples[b, j]:
                    repeated = True
        if repeated:
            bad[m] = b
            m += 1
    return bad[:m]
