"""Error measures for homographies and fundamental matrices (H&Z 2nd ed., sec. 4.2, 4.5, 11.4).

Every function returns one value per correspondence, **squared** (px^2), the quantity whose sum
H&Z minimise and that chi-square thresholds apply to: ``error < inlier_threshold(...)**2``.
With point covariances the distances are Mahalanobis (H&Z sec. 4.2.7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from kinetrack.geometry._checks import as_homography, as_pair
from kinetrack.geometry._dlt import homography_rows

__all__ = [
    "ReprojectionError",
    "algebraic_error",
    "epipolar_sampson_error",
    "inlier_threshold",
    "reprojection_error",
    "sampson_error",
    "symmetric_transfer_error",
    "transfer_error",
]

GOLD_STANDARD_ITERATIONS = 10
"""Gauss-Newton steps per point for the corrected points (converges in 2-3 for small noise)."""


def inlier_threshold(sigma: float, codimension: int, alpha: float = 0.95) -> float:
    """Distance threshold ``t`` with ``t^2 = F^-1_{chi2_m}(alpha) sigma^2`` (H&Z sec. 4.7.1).

    Parameters
    ----------
    sigma : float
        Standard deviation of the measurement noise per coordinate, px.
    codimension : int
        m, the codimension of the model: 1 for F (a line), 2 for H and P (a point).
    alpha : float
        Probability that an inlier passes.

    Examples
    --------
    >>> round(inlier_threshold(1.0, 2) ** 2, 2)  # H&Z Table 4.2: 5.99 sigma^2
    5.99
    >>> round(inlier_threshold(1.0, 1) ** 2, 2)
    3.84
    """
    if not sigma > 0:
        raise ValueError(f"sigma must be positive; got {sigma!r}")
    if not (isinstance(codimension, int) and codimension >= 1):
        raise ValueError(f"codimension must be a positive int; got {codimension!r}")
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1); got {alpha!r}")
    return float(sigma * np.sqrt(stats.chi2.ppf(alpha, codimension)))


def _inverse_covariance(cov: np.ndarray | None, n: int, name: str) -> np.ndarray | None:
    if cov is None:
        return None
    cov = np.asarray(cov, dtype=np.float64)
    if cov.shape == (2, 2):
        cov = np.broadcast_to(cov, (n, 2, 2))
    if cov.shape != (n, 2, 2):
        raise ValueError(f"{name} must have shape (2, 2) or ({n}, 2, 2); got {cov.shape}")
    if not np.allclose(cov, np.swapaxes(cov, 1, 2)) or (np.linalg.eigvalsh(cov)[:, 0] <= 0).any():
        raise ValueError(f"{name} must hold symmetric positive definite matrices")
    return np.linalg.inv(cov)


def _mahalanobis(r: np.ndarray, inv_cov: np.ndarray | None) -> np.ndarray:
    if inv_cov is None:
        return np.einsum("...i,...i->...", r, r)
    return np.einsum("ni,nij,nj->n", r, inv_cov, r)


def map_with_jacobian(H: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``H`` applied to points (N, 2), and the map's Jacobian at each point, (N, 2, 2)."""
    u = points @ H[0, :2] + H[0, 2]
    v = points @ H[1, :2] + H[1, 2]
    w = points @ H[2, :2] + H[2, 2]
    mapped = np.column_stack([u / w, v / w])
    J = np.empty((len(points), 2, 2))
    J[:, 0, :] = (H[0, :2][None] - mapped[:, :1] * H[2, :2][None]) / w[:, None]
    J[:, 1, :] = (H[1, :2][None] - mapped[:, 1:] * H[2, :2][None]) / w[:, None]
    return mapped, J


def algebraic_error(H: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """``||A_i h||^2`` per correspondence with ``||h|| = 1`` (H&Z sec. 4.2.1).

    Not a geometric distance: it depends on the coordinate frame and the scale of h.
    """
    H = as_homography(H)
    src, dst = as_pair(src, dst, minimum=0)
    h = H.ravel() / np.linalg.norm(H)
    residual = (homography_rows(src, dst) @ h).reshape(-1, 2)
    return np.einsum("ni,ni->n", residual, residual)


def transfer_error(H: np.ndarray, src: np.ndarray, dst: np.ndarray, *, cov_dst: np.ndarray | None = None) -> np.ndarray:
    """``d(x', H x)^2`` per correspondence (H&Z (4.6)); Mahalanobis with ``cov_dst``.

    Parameters
    ----------
    H : ndarray, shape (3, 3)
    src, dst : ndarray, shape (N, 2)
    cov_dst : ndarray, shape (2, 2) or (N, 2, 2), optional
        Covariance of the measured ``dst`` points.

    Returns
    -------
    ndarray, shape (N,)
    """
    H = as_homography(H)
    src, dst = as_pair(src, dst, minimum=0)
    mapped, _ = map_with_jacobian(H, src)
    return _mahalanobis(dst - mapped, _inverse_covariance(cov_dst, len(src), "cov_dst"))


def symmetric_transfer_error(
    H: np.ndarray, src: np.ndarray, dst: np.ndarray, *, cov_src: np.ndarray | None = None, cov_dst: np.ndarray | None = None
) -> np.ndarray:
    """``d(x, H^-1 x')^2 + d(x', H x)^2`` per correspondence (H&Z (4.7))."""
    H = as_homography(H)
    src, dst = as_pair(src, dst, minimum=0)
    forward, _ = map_with_jacobian(H, src)
    backward, _ = map_with_jacobian(np.linalg.inv(H), dst)
    n = len(src)
    return _mahalanobis(src - backward, _inverse_covariance(cov_src, n, "cov_src")) + _mahalanobis(
        dst - forward, _inverse_covariance(cov_dst, n, "cov_dst")
    )


def _sampson_terms(H: np.ndarray, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Algebraic residual eps = A_i h (N, 2) and its Jacobian in (x, y, x', y') (N, 2, 4)."""
    x, y = src[:, 0], src[:, 1]
    u, v = dst[:, 0], dst[:, 1]
    h = H / np.linalg.norm(H)
    a1 = h[0, 0] * x + h[0, 1] * y + h[0, 2]
    a2 = h[1, 0] * x + h[1, 1] * y + h[1, 2]
    a3 = h[2, 0] * x + h[2, 1] * y + h[2, 2]
    eps = np.column_stack([-a2 + v * a3, a1 - u * a3])  # H&Z (4.3), rows of (4.1)
    J = np.zeros((len(x), 2, 4))
    J[:, 0, 0] = -h[1, 0] + v * h[2, 0]
    J[:, 0, 1] = -h[1, 1] + v * h[2, 1]
    J[:, 0, 3] = a3
    J[:, 1, 0] = h[0, 0] - u * h[2, 0]
    J[:, 1, 1] = h[0, 1] - u * h[2, 1]
    J[:, 1, 2] = -a3
    return eps, J


def sampson_error(
    H: np.ndarray, src: np.ndarray, dst: np.ndarray, *, cov_src: np.ndarray | None = None, cov_dst: np.ndarray | None = None
) -> np.ndarray:
    """Sampson error ``eps^T (J S J^T)^-1 eps`` per correspondence (H&Z (4.13)).

    The first-order approximation of the reprojection error; ``S`` is the 4x4 block-diagonal
    covariance of ``(x, y, x', y')`` (identity when no covariance is given).
    """
    H = as_homography(H)
    src, dst = as_pair(src, dst, minimum=0)
    eps, J = _sampson_terms(H, src, dst)
    n = len(src)
    S = np.zeros((n, 4, 4))
    S[:, :2, :2] = np.eye(2) if cov_src is None else np.linalg.inv(_inverse_covariance(cov_src, n, "cov_src"))
    S[:, 2:, 2:] = np.eye(2) if cov_dst is None else np.linalg.inv(_inverse_covariance(cov_dst, n, "cov_dst"))
    M = J @ S @ np.swapaxes(J, 1, 2)
    return np.einsum("ni,nij,nj->n", eps, np.linalg.inv(M), eps)


@dataclass(frozen=True, kw_only=True)
class ReprojectionError:
    """Gold Standard error of each correspondence and the corrected points.

    Attributes
    ----------
    errors : ndarray, shape (N,)
        ``d(x, x^)^2 + d(x', H x^)^2`` at the optimal ``x^`` (H&Z (4.8)).
    src : ndarray, shape (N, 2)
        The corrected points ``x^``.
    dst : ndarray, shape (N, 2)
        ``H x^``, which match exactly.
    """

    errors: np.ndarray
    src: np.ndarray
    dst: np.ndarray


def reprojection_error(
    H: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    *,
    cov_src: np.ndarray | None = None,
    cov_dst: np.ndarray | None = None,
    iterations: int = GOLD_STANDARD_ITERATIONS,
) -> ReprojectionError:
    """Reprojection (Gold Standard) error, minimised over the corrected point of each pair.

    For each correspondence, Gauss-Newton on the two coordinates of ``x^`` minimises
    ``||x - x^||^2 + ||x' - H x^||^2`` (Mahalanobis with covariances), started from ``x``.

    Returns
    -------
    ReprojectionError
    """
    H = as_homography(H)
    src, dst = as_pair(src, dst, minimum=0)
    n = len(src)
    Ws = _inverse_covariance(cov_src, n, "cov_src")
    Wd = _inverse_covariance(cov_dst, n, "cov_dst")
    Ws = np.broadcast_to(np.eye(2), (n, 2, 2)) if Ws is None else Ws
    Wd = np.broadcast_to(np.eye(2), (n, 2, 2)) if Wd is None else Wd
    x_hat = src.copy()
    for _ in range(iterations):
        mapped, J = map_with_jacobian(H, x_hat)
        r_src, r_dst = src - x_hat, dst - mapped
        Jt = np.swapaxes(J, 1, 2)
        normal = Ws + Jt @ Wd @ J  # Gauss-Newton normal equations in x^
        gradient = np.einsum("nij,nj->ni", Ws, r_src) + np.einsum("nij,njk,nk->ni", Jt, Wd, r_dst)
        x_hat = x_hat + np.linalg.solve(normal, gradient[..., None])[..., 0]
    mapped, _ = map_with_jacobian(H, x_hat)
    errors = np.einsum("ni,nij,nj->n", src - x_hat, Ws, src - x_hat) + np.einsum("ni,nij,nj->n", dst - mapped, Wd, dst - mapped)
    return ReprojectionError(errors=errors, src=x_hat, dst=mapped)


def epipolar_sampson_error(F: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Sampson distance to the epipolar constraint per correspondence (H&Z (11.9))::

        (x2^T F x1)^2 / ((F x1)_1^2 + (F x1)_2^2 + (F^T x2)_1^2 + (F^T x2)_2^2)
    """
    F = as_homography(F, "F")
    x1, x2 = as_pair(x1, x2, minimum=0, names=("x1", "x2"))
    h1 = np.column_stack([x1, np.ones(len(x1))])
    h2 = np.column_stack([x2, np.ones(len(x2))])
    Fx1 = h1 @ F.T
    Ftx2 = h2 @ F
    numerator = np.einsum("ni,ni->n", h2, Fx1) ** 2
    return numerator / (Fx1[:, 0] ** 2 + Fx1[:, 1] ** 2 + Ftx2[:, 0] ** 2 + Ftx2[:, 1] ** 2)
