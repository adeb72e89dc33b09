"""Linear estimation: the DLT family (Hartley & Zisserman, 2nd ed., ch. 4, 7 and 11)."""

from __future__ import annotations

import numpy as np

from kinetrack.geometry._checks import as_pair
from kinetrack.geometry._transforms import normalize_homography

__all__ = [
    "affine_transform",
    "camera_matrix_dlt",
    "enforce_rank2",
    "fundamental_matrix",
    "fundamental_rows",
    "homography_rows",
    "homography_dlt",
    "homography_inhomogeneous",
    "similarity_normalization",
]

DEGENERATE_RATIO = 1e-9  # second-smallest / largest singular value below this: no unique solution


def similarity_normalization(points: np.ndarray) -> np.ndarray:
    """The similarity T of H&Z Alg. 4.2: centroid to the origin, mean distance sqrt(d).

    Parameters
    ----------
    points : ndarray, shape (N, d)

    Returns
    -------
    ndarray, shape (d + 1, d + 1)
        Applied to homogeneous points. Coincident points give the identity scale.
    """
    points = np.asarray(points, dtype=np.float64)
    d = points.shape[-1]
    centroid = points.mean(axis=0)
    centred = points - centroid
    mean_distance = np.sqrt((centred * centred).sum(axis=1)).mean()
    scale = np.sqrt(d) / mean_distance if mean_distance > 0 else 1.0
    T = np.eye(d + 1)
    T[:d, :d] *= scale
    T[:d, d] = -scale * centroid
    return T


def _apply_affine(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    d = points.shape[-1]
    return points @ T[:d, :d].T + T[:d, d]


def homography_rows(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The DLT matrix A of ``A h = 0``, H&Z (4.1) with w = w' = 1.

    Works on batches: ``src``, ``dst`` of shape (..., N, 2) give A of shape (..., 2N, 9).
    """
    x, y = src[..., 0], src[..., 1]
    u, v = dst[..., 0], dst[..., 1]
    zero, one = np.zeros_like(x), np.ones_like(x)
    row1 = np.stack([zero, zero, zero, -x, -y, -one, v * x, v * y, v], axis=-1)
    row2 = np.stack([x, y, one, zero, zero, zero, -u * x, -u * y, -u], axis=-1)
    rows = np.stack([row1, row2], axis=-2)  # (..., N, 2, 9)
    return rows.reshape(*rows.shape[:-3], -1, 9)


def _null_vector(A: np.ndarray, what: str) -> np.ndarray:
    """Unit vector minimising ||A h||; ValueError when it is not unique (degenerate data)."""
    # the whole of V only where A has fewer rows than columns (a minimal sample); a tall A's
    # full U is (rows x rows): 58 ms for 1000 correspondences against 0.3, the same V
    _, s, vt = np.linalg.svd(A, full_matrices=A.shape[0] < A.shape[1])
    n = vt.shape[0]
    if len(s) < n - 1 or s[n - 2] <= DEGENERATE_RATIO * s[0]:
        raise ValueError(f"the points do not determine {what}: they are degenerate (collinear, coincident or too few distinct)")
    return vt[-1]


def _weights(weights: object, n: int) -> np.ndarray:
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n,):
        raise ValueError(f"weights must have shape ({n},); got {w.shape}")
    if not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("weights must be finite and non-negative")
    return w


def homography_dlt(src: np.ndarray, dst: np.ndarray, *, normalize: bool = True, weights: np.ndarray | None = None) -> np.ndarray:
    """Homography from >= 4 correspondences by the (normalised) DLT.

    Parameters
    ----------
    src, dst : ndarray, shape (N, 2)
        Corresponding points, ``dst ~ H src``.
    normalize : bool
        Condition the problem first (H&Z Alg. 4.2). Without it the result depends on the
        coordinate frame; keep it on except to demonstrate that.
    weights : ndarray, shape (N,), optional
        Non-negative weights; each correspondence's two rows are scaled by sqrt(w).

    Returns
    -------
    ndarray, shape (3, 3)
        ``H`` with ``H[2, 2] = 1`` (when finite).

    Raises
    ------
    ValueError
        Wrong shapes, non-finite values, fewer than 4 points, or degenerate points.

    Notes
    -----
    H&Z Alg. 4.1 (DLT) inside Alg. 4.2: ``H = T'^-1 H~ T``.

    Examples
    --------
    >>> src = np.array([[0, 0], [1, 0], [1, 1], [0, 1.0]])
    >>> np.round(homography_dlt(src, 2 * src + 3), 12) + 0.0
    array([[2., 0., 3.],
           [0., 2., 3.],
           [0., 0., 1.]])
    """
    src, dst = as_pair(src, dst, minimum=4)
    T_src = similarity_normalization(src) if normalize else np.eye(3)
    T_dst = similarity_normalization(dst) if normalize else np.eye(3)
    A = homography_rows(_apply_affine(T_src, src), _apply_affine(T_dst, dst))
    if weights is not None:
        A = A * np.repeat(np.sqrt(_weights(weights, len(src))), 2)[:, None]
    H = _null_vector(A, "a homography").reshape(3, 3)
    return normalize_homography(np.linalg.inv(T_dst) @ H @ T_src)  # H&Z Alg. 4.2 (iii)


def homography_inhomogeneous(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Homography by least squares with ``h33 = 1`` fixed (H&Z sec. 4.1.2).

    Fails (ValueError) when the true ``h33`` is near 0, i.e. when the origin of ``src`` maps to
    infinity; the DLT has no such blind spot. Not normalised: it is the textbook baseline.
    """
    src, dst = as_pair(src, dst, minimum=4)
    A = homography_rows(src, dst)
    M, b = A[:, :8], -A[:, 8]
    h, _, rank, s = np.linalg.lstsq(M, b, rcond=None)
    if rank < 8:
        raise ValueError("the points do not determine a homography with h33 = 1 (degenerate, or h33 = 0)")
    return np.append(h, 1.0).reshape(3, 3)


def affine_transform(src: np.ndarray, dst: np.ndarray, *, weights: np.ndarray | None = None) -> np.ndarray:
    """Affine transform from >= 3 correspondences by (weighted) least squares (H&Z sec. 4.8).

    Returns
    -------
    ndarray, shape (3, 3)
        Last row ``[0, 0, 1]``.

    Examples
    --------
    >>> src = np.array([[0, 0], [1, 0], [0, 1.0]])
    >>> np.round(affine_transform(src, src @ [[0, -1], [1, 0]] + [5, 0])[:2], 12) + 0.0
    array([[ 0.,  1.,  5.],
           [-1.,  0.,  0.]])
    """
    src, dst = as_pair(src, dst, minimum=3)
    T_src, T_dst = similarity_normalization(src), similarity_normalization(dst)
    a, b = _apply_affine(T_src, src), _apply_affine(T_dst, dst)
    M = np.column_stack([a, np.ones(len(a))])
    if weights is not None:
        w = np.sqrt(_weights(weights, len(src)))
        M, b = M * w[:, None], b * w[:, None]
    sol, _, rank, _ = np.linalg.lstsq(M, b, rcond=None)
    if rank < 3:
        raise ValueError("the points do not determine an affine transform: they are collinear or coincident")
    A = np.eye(3)
    A[:2] = sol.T
    out = np.linalg.inv(T_dst) @ A @ T_src
    out[2] = (0.0, 0.0, 1.0)
    return out


def camera_matrix_dlt(points3d: np.ndarray, points2d: np.ndarray) -> np.ndarray:
    """Camera matrix P (3x4) from >= 6 world-to-image correspondences (H&Z Alg. 7.1).

    Both point sets are normalised (H&Z sec. 7.1: mean distance sqrt(3) in space, sqrt(2)
    in the image) before the DLT.

    Returns
    -------
    ndarray, shape (3, 4)
        ``x ~ P X``, scaled to unit Frobenius norm with ``P[2, :3]`` pointing so that the
        points lie in front of the camera (positive depth).
    """
    X, x = as_pair(points3d, points2d, minimum=6, dims=(3, 2), names=("points3d", "points2d"))
    T3, T2 = similarity_normalization(X), similarity_normalization(x)
    Xn, xn = _apply_affine(T3, X), _apply_affine(T2, x)
    Xh = np.column_stack([Xn, np.ones(len(Xn))])
    zero = np.zeros_like(Xh)
    rows1 = np.hstack([zero, -Xh, xn[:, 1:2] * Xh])  # H&Z (7.2)
    rows2 = np.hstack([Xh, zero, -xn[:, 0:1] * Xh])
    A = np.stack([rows1, rows2], axis=1).reshape(-1, 12)
    P = np.linalg.inv(T2) @ _null_vector(A, "a camera matrix").reshape(3, 4) @ T3
    P /= np.linalg.norm(P)
    depth = np.column_stack([X, np.ones(len(X))]) @ P[2]
    return -P if np.median(depth) < 0 else P


def fundamental_matrix(x1: np.ndarray, x2: np.ndarray, *, weights: np.ndarray | None = None) -> np.ndarray:
    """Fundamental matrix from >= 8 correspondences: normalised 8-point algorithm.

    Parameters
    ----------
    x1, x2 : ndarray, shape (N, 2)
        Points in the first and second image; the result satisfies ``x2^T F x1 = 0``.
    weights : ndarray, shape (N,), optional

    Returns
    -------
    ndarray, shape (3, 3)
        Rank 2 (the smallest singular value zeroed, H&Z Alg. 11.1 (ii)), unit Frobenius norm.
    """
    x1, x2 = as_pair(x1, x2, minimum=8, names=("x1", "x2"))
    T1, T2 = similarity_normalization(x1), similarity_normalization(x2)
    A = fundamental_rows(_apply_affine(T1, x1), _apply_affine(T2, x2))
    if weights is not None:
        A = A * np.sqrt(_weights(weights, len(x1)))[:, None]
    F = enforce_rank2(_null_vector(A, "a fundamental matrix").reshape(3, 3))
    F = T2.T @ F @ T1  # H&Z Alg. 11.1 (iii)
    return F / np.linalg.norm(F)


def fundamental_rows(x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Rows of ``A f = 0`` for ``x2^T F x1 = 0`` (H&Z (11.3)); batches (..., N, 2) -> (..., N, 9)."""
    x, y = x1[..., 0], x1[..., 1]
    u, v = x2[..., 0], x2[..., 1]
    return np.stack([u * x, u * y, u, v * x, v * y, v, x, y, np.ones_like(x)], axis=-1)


def enforce_rank2(F: np.ndarray) -> np.ndarray:
    """The closest rank-2 matrix in Frobenius norm (batches of (..., 3, 3) too)."""
    u, s, vt = np.linalg.svd(F)
    s = s.copy()
    s[..., 2] = 0.0
    return (u * s[..., None, :]) @ vt

