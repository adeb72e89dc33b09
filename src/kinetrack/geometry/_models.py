"""Models for the robust estimator: homography, affine transform, fundamental and essential matrix.

A model owns its correspondences (normalised once, H&Z Alg. 4.2) and answers the engine's
questions for many hypotheses at once: is a sample degenerate, the minimal fits of a batch of
samples, the squared residuals (px^2) of a batch of models on every point, and a weighted
non-minimal fit. See :class:`kinetrack.geometry.RobustModel`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from kinetrack.geometry._dlt import (
    enforce_rank2,
    fundamental_rows,
    homography_rows,
    similarity_normalization,
)
from kinetrack.geometry._epipolar import (
    calibrated,
    decompose_essential,
    essential_from_pose,
    project_essential,
)
from kinetrack.geometry._kernels import (
    homography_irls_step,
    homography_minimal,
    homography_normal_matrix,
    homography_residuals,
    homography_totals,
    normalise_points,
    smallest_eigenvector,
    transfer_gauss_newton,
)

__all__ = ["AffineModel", "EssentialModel", "FundamentalModel", "HomographyModel", "RobustModel"]

AREA_EPS = 1e-6  # |signed area| of a normalised sample triangle below this: collinear
POLISH_STEPS = 3  # Gauss-Newton steps of HomographyModel.polish
POLISH_LM_STEPS = 20  # Levenberg-Marquardt steps of EssentialModel.polish
POLISH_ROUNDS = 4  # ... re-selecting its points between rounds
POLISH_CUT = 2.58  # ... those within this many robust standard deviations of the Sampson distance
LM_STEP = 1e-7  # forward-difference step of its Jacobian (radians; unit-sphere tangent)
DISTINCT_EPS = 1e-9  # normalised distance below which two sample points coincide


@runtime_checkable
class RobustModel(Protocol):
    """What :func:`kinetrack.geometry.ransac` needs from a model.

    Attributes
    ----------
    sample_size : int
        Points in a minimal sample.
    n_points : int
        Correspondences the model was built on.
    codimension : int
        Codimension of the model's variety, for chi-square thresholds (2 for a point-to-point
        map, 1 for an epipolar constraint).
    """

    sample_size: int
    n_points: int
    codimension: int

    def degenerate(self, samples: np.ndarray) -> np.ndarray:
        """(B,) bool: True for samples (B, s) of point indices that cannot give a good model."""
        ...

    def fit_minimal(self, samples: np.ndarray) -> np.ndarray:
        """Models (B, ...) from samples (B, s); a failed fit is all-NaN."""
        ...

    def fit_weighted(self, weights: np.ndarray) -> np.ndarray | None:
        """One model from all points with weights (N,) >= 0; None if they are degenerate."""
        ...

    def residuals(self, models: np.ndarray) -> np.ndarray:
        """(B, N) squared residuals, px^2, of models (B, ...) on every point."""
        ...


def _normalised(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if points.ndim == 2 and points.shape[1] == 2 and len(points):  # 2-D points: one compiled pass
        return normalise_points(np.ascontiguousarray(points, dtype=np.float64))
    T = similarity_normalization(points)
    return points @ T[:2, :2].T + T[:2, 2], T


def _signed_areas(p: np.ndarray) -> np.ndarray:
    """Signed areas of the triangles of each sample (B, s, 2) -> (B, C(s, 3))."""
    s = p.shape[1]
    triples = [(i, j, k) for i in range(s) for j in range(i + 1, s) for k in range(j + 1, s)]
    i, j, k = (np.array(v) for v in zip(*triples))
    a, b, c = p[:, i], p[:, j], p[:, k]
    return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])


def _null_vectors(A: np.ndarray) -> np.ndarray:
    """Right singular vectors of the smallest singular value, batched (B, m, 9) -> (B, 9)."""
    return np.linalg.svd(A, full_matrices=A.shape[-2] < A.shape[-1])[2][:, -1]  # the whole V only for fewer rows than columns


def _smallest_eigenvector(M: np.ndarray) -> np.ndarray | None:
    ok, vector = smallest_eigenvector(np.ascontiguousarray(M, dtype=np.float64))
    return vector if ok else None  # not ok: a 2-D null space, no unique solution


def _sampson(F: np.ndarray, h1: np.ndarray, h2: np.ndarray) -> np.ndarray:
    """(B, N) squared Sampson distances (H&Z (11.9)) of fundamental matrices (B, 3, 3) in
    pixels on homogeneous pixel correspondences h1, h2 (N, 3); inf where undefined."""
    Fx1 = h1 @ np.swapaxes(F, -1, -2)  # (B, N, 3); matmul, not einsum: 10x faster here
    Ftx2 = h2 @ F
    numerator = (Fx1 * h2).sum(axis=-1) ** 2
    denominator = Fx1[..., 0] ** 2 + Fx1[..., 1] ** 2 + Ftx2[..., 0] ** 2 + Ftx2[..., 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        r2 = numerator / denominator
    return np.where(np.isfinite(r2), r2, np.inf)


class HomographyModel:
    """Homographies ``dst ~ H src`` (sample of 4, forward transfer error ``d(x', Hx)^2``).

    Samples are degenerate when three of their points are collinear in either image, or when
    the orientations of their triangles disagree between the images (no homography of a plane
    seen from in front of the camera flips some triangles and not others).
    """

    sample_size = 4
    codimension = 2

    def __init__(self, src: np.ndarray, dst: np.ndarray) -> None:
        self.n_points = len(src)
        self._src, self.T_src = _normalised(src)
        self._dst, self.T_dst = _normalised(dst)
        self._src_h = np.column_stack([self._src, np.ones(self.n_points)]).T  # (3, N)
        self._to_px2 = 1.0 / self.T_dst[0, 0] ** 2

    def degenerate(self, samples: np.ndarray) -> np.ndarray:
        a_src = _signed_areas(self._src[samples])
        a_dst = _signed_areas(self._dst[samples])
        collinear = (np.abs(a_src) < AREA_EPS).any(axis=1) | (np.abs(a_dst) < AREA_EPS).any(axis=1)
        agree = np.sign(a_src) * np.sign(a_dst)
        return collinear | (agree != agree[:, :1]).any(axis=1)

    def fit_minimal(self, samples: np.ndarray) -> np.ndarray:
        A = homography_rows(self._src[samples], self._dst[samples])  # (B, 8, 9)
        try:  # h33 = 1 in centred coordinates: an 8x8 solve, much cheaper than an SVD
            h = np.linalg.solve(A[:, :, :8], -A[:, :, 8:])[..., 0]
            h = np.concatenate([h, np.ones((len(h), 1))], axis=1)
        except np.linalg.LinAlgError:
            h = _null_vectors(A)
        return h.reshape(-1, 3, 3)

    def hypotheses(self, samples: np.ndarray) -> np.ndarray:
        """The models (M, 3, 3) of the usable samples (B, 4), in order: those :meth:`degenerate`
        calls degenerate and those whose minimal fit fails left out; one compiled pass
        (:func:`homography_minimal`) for ``fit_minimal(samples[~degenerate(samples)])``."""
        return homography_minimal(self._src, self._dst, np.ascontiguousarray(samples, dtype=np.int64), AREA_EPS)

    def residuals(self, models: np.ndarray) -> np.ndarray:
        if len(models) == 1:  # one model (the local optimisation's refits): one compiled pass
            return homography_residuals(np.ascontiguousarray(models[0], dtype=np.float64), self._src, self._dst, self._to_px2)[None]
        mapped = models @ self._src_h  # (B, 3, N)
        with np.errstate(divide="ignore", invalid="ignore"):
            du = mapped[:, 0] / mapped[:, 2] - self._dst[:, 0]
            dv = mapped[:, 1] / mapped[:, 2] - self._dst[:, 1]
            r2 = (du * du + dv * dv) * self._to_px2
        return np.where(np.isfinite(r2), r2, np.inf)

    def total_losses(self, models: np.ndarray, params: tuple, bound: float = np.inf) -> np.ndarray:
        """(B,) total loss of models (B, 3, 3) on every point, for the engine's loss ``params``
        (its scorer's): the residuals and their loss in one compiled pass, no (B, N) array.
        Those that cannot be the batch's best or beat ``bound`` are abandoned on the way (their
        entry is then a partial total, already above: :func:`homography_totals`)."""
        return homography_totals(np.ascontiguousarray(models, dtype=np.float64), self._src, self._dst, self._to_px2, float(bound), *params)

    def irls_step(self, weights: np.ndarray, params: tuple) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
        """One IRLS step of the engine's local optimisation in one compiled pass: the weighted
        fit (:meth:`fit_weighted`), its squared residuals (N,), their total loss and the next
        weights for the engine's loss ``params``; None where the fit fails."""
        if np.count_nonzero(weights) < self.sample_size:
            return None
        new_weights = np.empty(self.n_points)
        ok, h, r2, total = homography_irls_step(self._src, self._dst, np.ascontiguousarray(weights, dtype=np.float64), self._to_px2, *params, new_weights)
        return (h, r2, float(total), new_weights) if ok else None

    def fit_weighted(self, weights: np.ndarray) -> np.ndarray | None:
        if np.count_nonzero(weights) < self.sample_size:
            return None
        M = homography_normal_matrix(self._src, self._dst, np.ascontiguousarray(weights, dtype=np.float64))  # weighted DLT normal equations
        h = _smallest_eigenvector(M)
        return None if h is None else h.reshape(3, 3)

    def polish(self, model: np.ndarray, inliers: np.ndarray) -> np.ndarray:
        """Gauss-Newton on the transfer error of the inliers (optional part of the protocol).

        A few steps from the linear fit: the maximum-likelihood H for Gaussian noise in ``dst``
        (the cost OpenCV's final Levenberg-Marquardt step minimises too). Kept only if the
        inliers' sum of squared errors decreases.
        """
        if inliers.sum() < 2 * self.sample_size or not abs(model[2, 2]) > 1e-12:
            return model
        x, y = self._src[inliers], self._dst[inliers]
        h = (model / model[2, 2]).ravel()[:8].copy()

        h = transfer_gauss_newton(h, x, y, POLISH_STEPS)  # the 2N x 8 Jacobian's normal equations, in one compiled loop
        return np.append(h, 1.0).reshape(3, 3)

    def to_matrix(self, model: np.ndarray) -> np.ndarray:
        """The model in pixel coordinates, ``H[2, 2] = 1``."""
        H = np.linalg.inv(self.T_dst) @ model @ self.T_src
        return H / H[2, 2] if abs(H[2, 2]) > 1e-12 else H


class AffineModel:
    """Affine transforms ``dst = A src`` (sample of 3, transfer error)."""

    sample_size = 3
    codimension = 2

    def __init__(self, src: np.ndarray, dst: np.ndarray) -> None:
        self.n_points = len(src)
        self._src, self.T_src = _normalised(src)
        self._dst, self.T_dst = _normalised(dst)
        self._src_h = np.column_stack([self._src, np.ones(self.n_points)])
        self._to_px2 = 1.0 / self.T_dst[0, 0] ** 2

    def degenerate(self, samples: np.ndarray) -> np.ndarray:
        small = lambda p: (np.abs(_signed_areas(p)) < AREA_EPS).any(axis=1)  # noqa: E731
        return small(self._src[samples]) | small(self._dst[samples])

    def fit_minimal(self, samples: np.ndarray) -> np.ndarray:
        M = self._src_h[samples]  # (B, 3, 3)
        try:
            X = np.linalg.solve(M, self._dst[samples])  # (B, 3, 2)
        except np.linalg.LinAlgError:
            X = np.stack([np.linalg.lstsq(m, d, rcond=None)[0] for m, d in zip(M, self._dst[samples])])
        out = np.zeros((len(samples), 3, 3))
        out[:, :2] = np.swapaxes(X, 1, 2)
        out[:, 2, 2] = 1.0
        return out

    def residuals(self, models: np.ndarray) -> np.ndarray:
        mapped = np.einsum("bij,nj->bni", models[:, :2], self._src_h)
        return ((mapped - self._dst) ** 2).sum(axis=2) * self._to_px2

    def fit_weighted(self, weights: np.ndarray) -> np.ndarray | None:
        keep = weights > 0
        if keep.sum() < self.sample_size:
            return None
        w = np.sqrt(weights[keep])[:, None]
        sol, _, rank, _ = np.linalg.lstsq(self._src_h[keep] * w, self._dst[keep] * w, rcond=None)
        if rank < 3:
            return None
        out = np.eye(3)
        out[:2] = sol.T
        return out

    def to_matrix(self, model: np.ndarray) -> np.ndarray:
        A = np.linalg.inv(self.T_dst) @ model @ self.T_src
        A[2] = (0.0, 0.0, 1.0)
        return A


class FundamentalModel:
    """Fundamental matrices ``x2^T F x1 = 0`` (normalised 8-point sample, Sampson distance)."""

    sample_size = 8
    codimension = 1

    def __init__(self, x1: np.ndarray, x2: np.ndarray) -> None:
        self.n_points = len(x1)
        self._x1, self.T1 = _normalised(x1)
        self._x2, self.T2 = _normalised(x2)
        self._h1 = np.column_stack([x1, np.ones(self.n_points)])  # pixels, for residuals
        self._h2 = np.column_stack([x2, np.ones(self.n_points)])
        self._rows = fundamental_rows(self._x1, self._x2)  # (N, 9), for weighted fits

    def degenerate(self, samples: np.ndarray) -> np.ndarray:
        out = np.zeros(len(samples), bool)
        for points in (self._x1[samples], self._x2[samples]):
            gaps = np.linalg.norm(points[:, :, None] - points[:, None], axis=-1)
            gaps[:, np.arange(self.sample_size), np.arange(self.sample_size)] = np.inf
            out |= gaps.min(axis=(1, 2)) < DISTINCT_EPS
        return out

    def fit_minimal(self, samples: np.ndarray) -> np.ndarray:
        A = fundamental_rows(self._x1[samples], self._x2[samples])  # (B, 8, 9)
        return enforce_rank2(_null_vectors(A).reshape(-1, 3, 3))

    def residuals(self, models: np.ndarray) -> np.ndarray:
        return _sampson(self.T2.T @ models @ self.T1, self._h1, self._h2)  # F in pixels

    def fit_weighted(self, weights: np.ndarray) -> np.ndarray | None:
        if np.count_nonzero(weights) < self.sample_size:
            return None
        A = self._rows
        f = _smallest_eigenvector((A * weights[:, None]).T @ A)
        return None if f is None else enforce_rank2(f.reshape(3, 3))

    def to_matrix(self, model: np.ndarray) -> np.ndarray:
        F = self.T2.T @ model @ self.T1
        return F / np.linalg.norm(F)


class EssentialModel(FundamentalModel):
    """Essential matrices ``x2^T E x1 = 0`` of calibrated points ``x = K^-1 (u, v, 1)``
    (normalised 8-point samples whose result is projected on the essential space, singular
    values ``(1, 1, 0)``, H&Z sec. 9.6 and 11.1), scored by the Sampson distance in pixels of
    the fundamental matrix ``K2^-T E K1^-1`` they imply, so that ``sigma`` means what it means
    for :class:`FundamentalModel`.

    Models (for the engine) are essential matrices of the calibrated points, projected.
    """

    def __init__(self, x1: np.ndarray, x2: np.ndarray, K1: np.ndarray, K2: np.ndarray | None = None) -> None:
        K2 = K1 if K2 is None else K2
        self.K1_inv, self.K2_inv = np.linalg.inv(K1), np.linalg.inv(K2)
        self.c1, self.c2 = calibrated(x1, K1), calibrated(x2, K2)
        super().__init__(self.c1, self.c2)
        self._h1 = np.column_stack([x1, np.ones(self.n_points)])  # pixels, for residuals
        self._h2 = np.column_stack([x2, np.ones(self.n_points)])

    def _essential(self, F_normalised: np.ndarray) -> np.ndarray:
        return project_essential(self.T2.T @ F_normalised @ self.T1)

    def fit_minimal(self, samples: np.ndarray) -> np.ndarray:
        A = fundamental_rows(self._x1[samples], self._x2[samples])  # (B, 8, 9)
        return self._essential(_null_vectors(A).reshape(-1, 3, 3))

    def fit_weighted(self, weights: np.ndarray) -> np.ndarray | None:
        if np.count_nonzero(weights) < self.sample_size:
            return None
        A = self._rows
        f = _smallest_eigenvector((A * weights[:, None]).T @ A)
        return None if f is None else self._essential(f.reshape(3, 3))

    def residuals(self, models: np.ndarray) -> np.ndarray:
        F = self.K2_inv.T @ models @ self.K1_inv  # pixels
        return _sampson(F, self._h1, self._h2)

    def polish(self, model: np.ndarray, inliers: np.ndarray) -> np.ndarray:
        """Levenberg-Marquardt on the inliers' Sampson distances in pixels over the essential
        manifold (5 degrees of freedom: ``R <- R exp([w]_x)``, ``t`` on the unit sphere; H&Z
        sec. 11.4's parameterisation by a pose), from the linear fit, repeated on the points
        within POLISH_CUT robust standard deviations of the result while that set changes (the
        engine's wide consensus set of a linear fit holds outliers that pull a least-squares
        fit). The linear 8-point fit minimises an algebraic error of the calibrated points: on
        the tests' scenes (0.5 px noise, 30 % outliers) its poses were off by 0.3-3 degrees in
        rotation and 2-14 in the translation's direction."""
        support = np.asarray(inliers, bool)
        for _ in range(POLISH_ROUNDS):
            if support.sum() < 2 * self.sample_size:
                break
            model = self._least_squares(model, support)
            F = self.K2_inv.T @ model @ self.K1_inv
            r = np.sqrt(_sampson(F[None], self._h1, self._h2)[0])
            scale = 1.4826 * np.median(r[support])
            kept = r < POLISH_CUT * max(scale, 1e-12)
            if np.array_equal(kept, support):
                break
            support = kept
        return model

    def _least_squares(self, model: np.ndarray, support: np.ndarray) -> np.ndarray:
        """The essential matrix, from ``model``, of the least sum of squared Sampson distances
        of the ``support`` (Levenberg-Marquardt over a pose, forward-difference Jacobian)."""
        R0, t0 = decompose_essential(model)[0]
        h1, h2 = self._h1[support], self._h2[support]
        basis = np.linalg.svd(t0[None])[2][1:].T  # (3, 2): the tangent plane of the sphere at t0

        def pose(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            t = t0 + basis @ p[3:]
            return R0 @ rotation_vector_matrix(p[:3]), t / np.linalg.norm(t)

        def signed(p: np.ndarray) -> np.ndarray:
            F = self.K2_inv.T @ essential_from_pose(*pose(p)) @ self.K1_inv
            Fx1, Ftx2 = h1 @ F.T, h2 @ F
            return np.einsum("ni,ni->n", h2, Fx1) / np.sqrt(Fx1[:, 0] ** 2 + Fx1[:, 1] ** 2 + Ftx2[:, 0] ** 2 + Ftx2[:, 1] ** 2)

        p, r = np.zeros(5), signed(np.zeros(5))
        cost, damping = float(r @ r), 1e-3
        for _ in range(POLISH_LM_STEPS):
            J = np.column_stack([(signed(p + step) - r) / LM_STEP for step in np.eye(5) * LM_STEP])
            JtJ, g = J.T @ J, J.T @ r
            while damping < 1e8:
                candidate = p - np.linalg.solve(JtJ + damping * np.diag(np.diag(JtJ) + 1e-12), g)
                new_r = signed(candidate)
                new_cost = float(new_r @ new_r)
                if np.isfinite(new_cost) and new_cost < cost:
                    break
                damping *= 10.0
            else:
                break
            converged = cost - new_cost < 1e-10 * cost
            p, r, cost, damping = candidate, new_r, new_cost, max(damping / 10.0, 1e-9)
            if converged:
                break
        return essential_from_pose(*pose(p))

    def to_matrix(self, model: np.ndarray) -> np.ndarray:
        return project_essential(model)


def rotation_vector_matrix(w: np.ndarray) -> np.ndarray:
    """The rotation ``exp([w]_x)`` of a rotation vector ``w`` (3,) (Rodrigues' formula)."""
    angle = float(np.linalg.norm(w))
    skew = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if angle < 1e-12:
        return np.eye(3) + skew
    return np.eye(3) + np.sin(angle) / angle * skew + (1.0 - np.cos(angle)) / angle**2 * (skew @ skew)
