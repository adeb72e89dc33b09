"""Iterative minimisation of geometric error (H&Z 2nd ed., sec. 4.5 and Alg. 4.3)."""

from __future__ import annotations

import numpy as np
from scipy import optimize, sparse

from kinetrack.geometry._checks import as_homography, as_pair
from kinetrack.geometry._dlt import similarity_normalization
from kinetrack.geometry._errors import _sampson_terms, map_with_jacobian, reprojection_error
from kinetrack.geometry._transforms import normalize_homography

__all__ = ["REFINE_ERRORS", "refine_homography"]

REFINE_ERRORS = ("sampson", "symmetric", "reprojection")


def _whitened_sampson(H: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """2-vectors whose squared norms are the Sampson errors, for least squares."""
    eps, J = _sampson_terms(H, src, dst)
    M = J @ np.swapaxes(J, 1, 2)
    L = np.linalg.cholesky(np.linalg.inv(M))  # L L^T = M^-1
    return np.einsum("nji,nj->ni", L, eps).ravel()


def refine_homography(
    H: np.ndarray,
    src: np.ndarray,
    dst: np.ndarray,
    *,
    error: str = "sampson",
    max_evaluations: int | None = None,
) -> np.ndarray:
    """Minimise a geometric error over H by Levenberg-Marquardt, starting from ``H``.

    Parameters
    ----------
    H : ndarray, shape (3, 3)
        Starting point, usually the normalised DLT (``homography_dlt``).
    src, dst : ndarray, shape (N, 2)
        Inlier correspondences, N >= 4.
    error : {"sampson", "symmetric", "reprojection"}
        The cost: Sampson error (first-order geometric, 8 parameters); symmetric transfer error;
        or the Gold Standard reprojection error (H&Z Alg. 4.3), jointly over H and the 2N
        coordinates of the corrected points (sparse Jacobian, trust-region solver).
    max_evaluations : int, optional
        Cap on cost evaluations (scipy's default otherwise).

    Returns
    -------
    ndarray, shape (3, 3)
        The refined H, ``H[2, 2] = 1``.

    Notes
    -----
    Works in normalised coordinates (H&Z Alg. 4.2) with ``h33 = 1``, which the centring of
    both point sets keeps away from 0.
    """
    H = as_homography(H)
    src, dst = as_pair(src, dst, minimum=4)
    if error not in REFINE_ERRORS:
        raise ValueError(f"error must be one of {REFINE_ERRORS}; got {error!r}")
    T_src, T_dst = similarity_normalization(src), similarity_normalization(dst)
    s = src @ T_src[:2, :2].T + T_src[:2, 2]
    d = dst @ T_dst[:2, :2].T + T_dst[:2, 2]
    Hn = normalize_homography(T_dst @ H @ np.linalg.inv(T_src))
    n = len(src)

    def matrix(p: np.ndarray) -> np.ndarray:
        return np.append(p[:8], 1.0).reshape(3, 3)

    if error == "sampson":
        fun = lambda p: _whitened_sampson(matrix(p), s, d)  # noqa: E731
        result = optimize.least_squares(fun, Hn.ravel()[:8], method="lm", max_nfev=max_evaluations)
    elif error == "symmetric":

        def fun(p: np.ndarray) -> np.ndarray:
            Hp = matrix(p)
            forward, _ = map_with_jacobian(Hp, s)
            backward, _ = map_with_jacobian(np.linalg.inv(Hp), d)
            return np.concatenate([(d - forward).ravel(), (s - backward).ravel()])

        result = optimize.least_squares(fun, Hn.ravel()[:8], method="lm", max_nfev=max_evaluations)
    else:
        corrected = reprojection_error(Hn, s, d).src

        def fun(p: np.ndarray) -> np.ndarray:
            x_hat = p[8:].reshape(n, 2)
            mapped, _ = map_with_jacobian(matrix(p), x_hat)
            return np.concatenate([(s - x_hat).ravel(), (d - mapped).ravel()])

        # residuals of point i depend on H (8) and on x^_i (2): a sparse Jacobian
        rows = np.arange(4 * n)
        point = np.concatenate([np.arange(2 * n) // 2, np.arange(2 * n) // 2])
        pattern = sparse.lil_matrix((4 * n, 8 + 2 * n), dtype=int)
        pattern[2 * n :, :8] = 1
        pattern[rows, 8 + 2 * point] = 1
        pattern[rows, 9 + 2 * point] = 1
        x0 = np.concatenate([Hn.ravel()[:8], corrected.ravel()])
        result = optimize.least_squares(fun, x0, method="trf", jac_sparsity=pattern, x_scale="jac", max_nfev=max_evaluations)
    return normalize_homography(np.linalg.inv(T_dst) @ matrix(result.x) @ T_src)
