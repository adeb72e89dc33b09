"""Calibrated two-view geometry: the essential matrix, its four poses, triangulation, cheirality.

Conventions: ``K`` is a (3, 3) camera matrix; a pose ``(R, t)`` is that of view 2 relative to
view 1, ``X2 = R X1 + t`` for a scene point's coordinates in the two cameras' frames, so that
the cameras are ``P1 = K [I | 0]`` and ``P2 = K [R | t]`` and ``E = [t]_x R``
(Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., sec. 9.6; ``x2^T E x1 = 0`` for
calibrated points ``x = K^-1 (u, v, 1)``).
"""

from __future__ import annotations

import numpy as np

from kinetrack.geometry._checks import as_pair

__all__ = ["as_camera_matrix", "calibrated", "cheirality", "decompose_essential", "essential_from_pose", "project_essential", "triangulate_points"]

_W = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # H&Z (9.13)


def as_camera_matrix(K: object, name: str = "K") -> np.ndarray:
    """``K`` as a (3, 3) float64 invertible upper-triangular camera matrix, or a ValueError
    that names it."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all():
        raise ValueError(f"{name} must be a finite (3, 3) camera matrix; got shape {K.shape}")
    if abs(K[2, 2]) < 1e-12 or np.any(np.abs(np.tril(K, -1)) > 1e-9 * np.abs(K).max()) or abs(np.linalg.det(K)) < 1e-12:
        raise ValueError(f"{name} must be an invertible upper-triangular camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]]; got {K.tolist()}")
    return K / K[2, 2]


def calibrated(points: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixels ``(N, 2)`` to calibrated image coordinates ``K^-1 (u, v, 1)``, ``(N, 2)``."""
    fx, s, cx, fy, cy = K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]
    y = (points[:, 1] - cy) / fy
    x = (points[:, 0] - cx - s * y) / fx
    return np.column_stack([x, y])


def project_essential(M: np.ndarray) -> np.ndarray:
    """The essential matrix nearest ``M`` in Frobenius norm, up to scale: singular values
    forced to ``(1, 1, 0)`` (H&Z Result 9.17's characterisation; batches ``(..., 3, 3)`` too).
    """
    u, _, vt = np.linalg.svd(M)
    return (u * np.array([1.0, 1.0, 0.0])) @ vt


def essential_from_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``E = [t]_x R`` (H&Z (9.12)), for the pose ``X2 = R X1 + t``."""
    tx, ty, tz = np.asarray(t, dtype=np.float64).reshape(3)
    skew = np.array([[0.0, -tz, ty], [tz, 0.0, -tx], [-ty, tx, 0.0]])
    return skew @ np.asarray(R, dtype=np.float64)


def decompose_essential(E: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The four poses an essential matrix allows (H&Z Result 9.19).

    Parameters
    ----------
    E : ndarray, shape (3, 3)
        An essential matrix (any scale; it is projected on the essential space first).

    Returns
    -------
    list of four (R, t)
        ``R`` (3, 3) rotations (det +1) and ``t`` (3,) unit vectors, the pose of view 2
        (``X2 = R X1 + t``): ``(U W V^T, u3)``, ``(U W V^T, -u3)``, ``(U W^T V^T, u3)``,
        ``(U W^T V^T, -u3)``. One puts the scene in front of both cameras
        (:func:`cheirality`).

    Examples
    --------
    >>> R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    >>> t = np.array([1.0, 0.0, 0.0])
    >>> poses = decompose_essential(essential_from_pose(R, t))
    >>> any(np.allclose(r, R) and np.allclose(s, t) for r, s in poses)
    True
    """
    E = np.asarray(E, dtype=np.float64)
    if E.shape != (3, 3) or not np.isfinite(E).all():
        raise ValueError(f"E must be a finite (3, 3) matrix; got shape {E.shape}")
    u, s, vt = np.linalg.svd(E)
    if s[1] <= 1e-12 * max(s[0], 1e-300):
        raise ValueError(f"E must have two equal non-zero singular values (rank 2); got singular values {s.tolist()}")
    if np.linalg.det(u) < 0:
        u = -u  # E's sign is free; U and V are made rotations so that R = U W V^T is one
    if np.linalg.det(vt) < 0:
        vt = -vt
    t = u[:, 2]
    Ra, Rb = u @ _W @ vt, u @ _W.T @ vt
    return [(Ra, t.copy()), (Ra, -t), (Rb, t.copy()), (Rb, -t)]


def triangulate_points(x1: np.ndarray, x2: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Scene points from calibrated correspondences and a pose: the linear (DLT) triangulation
    of H&Z sec. 12.2 with ``P1 = [I | 0]``, ``P2 = [R | t]``.

    Parameters
    ----------
    x1, x2 : ndarray, shape (N, 2)
        Calibrated image coordinates (:func:`calibrated`).
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,)

    Returns
    -------
    ndarray, shape (N, 4)
        Homogeneous points in view 1's frame, scaled to a last coordinate of 1 where it is not
        0 (a point at infinity keeps its direction).
    """
    x1, x2 = as_pair(x1, x2, minimum=0, names=("x1", "x2"))
    P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
    P2 = np.hstack([np.asarray(R, dtype=np.float64), np.asarray(t, dtype=np.float64).reshape(3, 1)])
    A = np.stack(
        [
            x1[:, 0:1] * P1[2] - P1[0],
            x1[:, 1:2] * P1[2] - P1[1],
            x2[:, 0:1] * P2[2] - P2[0],
            x2[:, 1:2] * P2[2] - P2[1],
        ],
        axis=1,
    )  # (N, 4, 4), H&Z (12.1)
    X = np.linalg.svd(A)[2][:, -1]
    w = X[:, 3:4]
    return np.where(np.abs(w) > 1e-12, X / np.where(w == 0, 1.0, w), X)


def cheirality(x1: np.ndarray, x2: np.ndarray, poses: list[tuple[np.ndarray, np.ndarray]]) -> tuple[int, np.ndarray, np.ndarray]:
    """Which pose puts the most triangulated points in front of both cameras (H&Z sec. 9.6.3).

    Parameters
    ----------
    x1, x2 : ndarray, shape (N, 2)
        Calibrated coordinates of correspondences (the inliers).
    poses : list of (R, t)
        Candidates, e.g. :func:`decompose_essential`'s four.

    Returns
    -------
    best : int
        Index of the chosen pose.
    counts : ndarray, shape (len(poses),)
        Points in front of both cameras for each pose.
    in_front : ndarray, shape (N,), bool
        Which are, for the chosen pose.
    """
    fronts = []
    for R, t in poses:
        X = triangulate_points(x1, x2, R, t)
        finite = np.abs(X[:, 3]) > 1e-12
        fronts.append(finite & (X[:, 2] > 0) & (X[:, :3] @ R[2] + t[2] > 0))
    counts = np.array([int(f.sum()) for f in fronts])
    best = int(np.argmax(counts))
    return best, counts, fronts[best]
