"""Sparse GP regression with the FITC approximation (Snelson & Ghahramani 2006; REFERENCE.md
sec. 6) and the probabilistic least-squares squashing used to turn it into a classifier."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize, special
from scipy.cluster.vq import kmeans2

from kinetrack.mapping._covariance import Covariance, SquaredExponential, _as_points, _log_bounds
from kinetrack.mapping._gpr import cholesky

__all__ = ["FitcFactor", "SparseGP", "fit_probit_squash", "fitc_factor", "grid_inducing", "grid_points", "probit_squash"]


@dataclass(frozen=True)
class FitcFactor:
    """What FITC prediction needs, for m inducing points Z and k outputs.

    ``mean(x*) = K*m beta`` and ``var(x*) = k** - ||Lm⁻¹ K_m*||² + ||La⁻¹ Lm⁻¹ K_m*||²``, with
    ``Lm = chol(K_mm)`` and ``La = chol(I + V Λ⁻¹ Vᵀ)``, ``V = Lm⁻¹ K_mn``.
    """

    Z: np.ndarray  # (m, d)
    Lm: np.ndarray  # (m, m)
    La: np.ndarray  # (m, m)
    beta: np.ndarray  # (m, k)
    loo_mean: np.ndarray  # (n, k) leave-one-out predictive means of y
    loo_var: np.ndarray  # (n,) leave-one-out predictive variances of y
    log_marginal_likelihood: float
    noise: np.ndarray  # (n,) the noise variance of each training point


@dataclass(frozen=True)
class FitcPrior:
    """The part of a FITC factorisation that depends on the inputs only, not on the targets or
    the noise: ``K_mn``, ``Lm = chol(K_mm)``, ``V = Lm⁻¹ K_mn`` and ``diag(K_nn − Q_nn)``. An
    iterative fit (Newton steps of a Laplace approximation) reuses it at every step."""

    Kmn: np.ndarray  # (m, n)
    Lm: np.ndarray  # (m, m)
    V: np.ndarray  # (m, n)
    residual_diag: np.ndarray  # (n,)


def fitc_prior(kernel: Covariance, X: np.ndarray, Z: np.ndarray, *, jitter: float = 1e-8) -> FitcPrior:
    """:class:`FitcPrior` of inputs X (n, d) and inducing inputs Z (m, d); O(n m²)."""
    Kmm = kernel(Z)
    Kmm[np.diag_indices_from(Kmm)] += jitter * max(1.0, float(np.mean(np.diag(Kmm))))
    Lm = cholesky(Kmm, Z, what="K_mm of the inducing points")
    Kmn = kernel(Z, X)
    V = linalg.solve_triangular(Lm, Kmn, lower=True, check_finite=False)  # (m, n)
    return FitcPrior(Kmn, Lm, V, kernel.diag(X) - np.einsum("ij,ij->j", V, V))


def fitc_factor(
    kernel: Covariance,
    X: np.ndarray,
    Y: np.ndarray,
    Z: np.ndarray,
    noise: np.ndarray | float,
    *,
    jitter: float = 1e-8,
    prior: FitcPrior | None = None,
) -> FitcFactor:
    """Factor the FITC posterior for inputs X (n, d), targets Y (n,) or (n, k), inducing Z (m, d)
    and a noise variance per point (n,) or shared; O(n m²). ``prior``: the
    :func:`fitc_prior` of (X, Z), when the caller already has it.

    Notes
    -----
    ``Λ = diag(K_nn − Q_nn) + σ²``; ``Σ = (K_mm + K_mn Λ⁻¹ K_nm)⁻¹`` is never formed: with
    ``V = Lm⁻¹ K_mn``, ``Σ = Lm⁻ᵀ A⁻¹ Lm⁻¹`` and ``A = I + V Λ⁻¹ Vᵀ``. The leave-one-out
    predictions (GPML eq. 5.12) use ``C⁻¹ = Λ⁻¹ − Λ⁻¹ Vᵀ A⁻¹ V Λ⁻¹`` for ``C = Q_nn + Λ``.
    """
    Y2 = Y[:, None] if Y.ndim == 1 else Y
    n, m = len(X), len(Z)
    if prior is None:
        prior = fitc_prior(kernel, X, Z, jitter=jitter)
    Lm, V = prior.Lm, prior.V
    lam = prior.residual_diag + noise
    lam = np.maximum(lam, 1e-12)
    Vl = V / lam
    A = np.eye(m) + Vl @ V.T
    La = cholesky(A, what="the FITC system I + V Λ⁻¹ Vᵀ")
    c = linalg.solve_triangular(La, Vl @ Y2, lower=True, check_finite=False)  # (m, k)
    beta = linalg.solve_triangular(
        Lm.T, linalg.solve_triangular(La.T, c, lower=False, check_finite=False), lower=False, check_finite=False
    )
    # leave-one-out: C⁻¹ Y and diag(C⁻¹)
    G = linalg.solve_triangular(La, Vl, lower=True, check_finite=False)  # La⁻¹ V Λ⁻¹, (m, n)
    cinv_y = Y2 / lam[:, None] - G.T @ c
    cinv_diag = 1.0 / lam - np.einsum("ij,ij->j", G, G)
    cinv_diag = np.maximum(cinv_diag, 1e-12)
    loo_var = 1.0 / cinv_diag
    loo_mean = Y2 - cinv_y * loo_var[:, None]
    # log N(Y | 0, C) per output, summed: log|C| = log|Λ| + log|A|
    quad = np.sum(Y2 * Y2 / lam[:, None]) - np.sum(c * c)
    logdet = np.log(lam).sum() + 2.0 * np.log(np.diag(La)).sum()
    k = Y2.shape[1]
    lml = float(-0.5 * quad - 0.5 * k * logdet - 0.5 * k * n * math.log(2 * math.pi))
    return FitcFactor(Z, Lm, La, beta, loo_mean, loo_var, lml, np.broadcast_to(np.asarray(noise, np.float64), (n,)))


def fitc_predict(kernel: Covariance, factor: FitcFactor, Xs: np.ndarray):
    """FITC predictive mean (q, k) and latent variance (q,) at Xs (q, d)."""
    Ksm = kernel(Xs, factor.Z)
    mean = Ksm @ factor.beta
    w = linalg.solve_triangular(factor.Lm, Ksm.T, lower=True, check_finite=False)
    u = linalg.solve_triangular(factor.La, w, lower=True, check_finite=False)
    var = kernel.diag(Xs) - np.einsum("ij,ij->j", w, w) + np.einsum("ij,ij->j", u, u)
    return mean, np.maximum(var, 1e-12)


def grid_points(bounds, spacing: float) -> tuple[np.ndarray, tuple[int, int]]:
    """Cell centres ``spacing`` apart over ``bounds = (xmin, ymin, xmax, ymax)``: points
    (H*W, 2), row-major from ymin, and the grid shape (H, W)."""
    xmin, ymin, xmax, ymax = (float(b) for b in bounds)
    if not (spacing > 0 and xmax > xmin and ymax > ymin):
        raise ValueError(f"a grid needs spacing > 0 and bounds (xmin, ymin, xmax, ymax) with max > min, got {bounds!r}, {spacing!r}")
    xs = np.arange(xmin + spacing / 2, xmax, spacing)
    ys = np.arange(ymin + spacing / 2, ymax, spacing)
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()]), (len(ys), len(xs))


def grid_inducing(bounds, spacing: float) -> np.ndarray:
    """Inducing points on a regular grid over ``bounds = (xmin, ymin, xmax, ymax)``, cell centres
    ``spacing`` apart, shape (m, 2)."""
    return grid_points(bounds, spacing)[0]


def probit_squash(mean: np.ndarray, var: np.ndarray, a: float, b: float) -> np.ndarray:
    """Probabilistic least-squares classification (GPML sec. 6.5, eq. 6.42):
    ``p(y = +1) = Φ((a μ + b) / √(1 + a² σ²))`` for a GP regression on ±1 labels."""
    return special.ndtr((a * mean + b) / np.sqrt(1.0 + a * a * var))


def fit_probit_squash(mean: np.ndarray, var: np.ndarray, y: np.ndarray, weights=None) -> tuple[float, float]:
    """Fit ``(a, b)`` of :func:`probit_squash` by maximum likelihood of labels y in {-1, +1}
    given leave-one-out predictions (GPML eq. 6.43)."""
    w = np.ones_like(mean) if weights is None else np.asarray(weights, dtype=np.float64)
    w = w / w.sum()  # the mean log loss: well scaled for the optimiser whatever n is

    def nll(p):
        a, b = math.exp(p[0]), p[1]
        z = y * (a * mean + b) / np.sqrt(1.0 + a * a * var)
        return -np.sum(w * special.log_ndtr(z))

    # log a: the link saturates for large a, where a linear parametrisation lets the first
    # line search jump onto a flat, poor plateau
    best = min(
        (optimize.minimize(nll, np.array([u0, 0.0]), method="L-BFGS-B", bounds=[(-7.0, 7.0), (-1e2, 1e2)]) for u0 in (0.0, 2.0)),
        key=lambda r: r.fun,
    )
    return float(math.exp(best.x[0])), float(best.x[1])


class SparseGP:
    """Sparse GP regression by FITC with m inducing points, O(n m²).

    Parameters
    ----------
    kernel : Covariance, optional
    inducing : int or ndarray, shape (m, d)
        The inducing inputs, or how many to place by k-means on the training inputs.
    noise : float
        Noise variance.
    optimize : bool
        Maximise the FITC log marginal likelihood over the log kernel hyperparameters and the
        log noise (L-BFGS-B, finite-difference gradients: the hyperparameters are few). The
        inducing inputs stay where they were placed.
    noise_bounds : (float, float)
    rng : Generator, int or None
        For k-means.

    Notes
    -----
    Classification on top of it is done two ways, each where it wins:

    - :class:`SemanticMap` does what GP occupancy mapping does: regression on ±1 one-vs-rest
      labels, squashed to a probability by :func:`probit_squash` with (a, b) fitted on the
      exact FITC leave-one-out predictions. The posterior is closed-form and one factorisation
      per tile serves every class.
    - :class:`OccupancyMap` uses a sparse Laplace approximation: a binomial likelihood with a
      logistic link on the pooled cells, its mode found by Newton steps (IRLS), each one a FITC
      regression on pseudo-targets ``z = f + W⁻¹ ∇log p`` with noise ``W⁻¹`` (GPML sec. 3.4).
      On the Intel dense split (benchmarks/mapping.py) the regression on ±1 targets gave AUC
      0.9752 and NLL 0.1186, below the k-NN's 0.9762 and 0.1085; the Laplace map gives
      0.9800 and 0.1067: ±1 targets cap the confidence of a cell seen free a hundred times
      at that of a cell seen free once.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.linspace(0, 10, 500)[:, None]
    >>> sgp = SparseGP(SquaredExponential(1.0), inducing=np.linspace(0, 10, 25)[:, None],
    ...                noise=1e-3, optimize=False).fit(X, np.sin(X[:, 0]))
    >>> mean, var = sgp.predict(np.array([[3.0]]))
    >>> bool(abs(mean[0] - np.sin(3.0)) < 1e-2)
    True
    """

    def __init__(
        self,
        kernel: Covariance | None = None,
        *,
        inducing: int | np.ndarray = 100,
        noise: float = 1e-2,
        optimize: bool = False,
        noise_bounds: tuple[float, float] = (1e-6, 1e2),
        jitter: float = 1e-8,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        if not (np.isfinite(noise) and noise > 0):
            raise ValueError(f"noise must be a positive variance, got {noise!r}")
        self.kernel = kernel
        self.inducing = inducing
        self.noise = float(noise)
        self.optimize = bool(optimize)
        self.noise_bounds = noise_bounds
        self.jitter = float(jitter)
        self.rng = rng

    def fit(self, X, y) -> SparseGP:
        """Fit to inputs X (n, d) and targets y (n,).

        Returns
        -------
        SparseGP
            Itself, fitted.
        """
        X = _as_points(X, "X")
        y = np.asarray(y, dtype=np.float64)
        if y.shape != (len(X),) or not np.all(np.isfinite(y)):
            raise ValueError(f"y must be finite with shape ({len(X)},), got shape {y.shape}")
        if isinstance(self.inducing, (int, np.integer)):
            m = int(self.inducing)
            if not 1 <= m <= len(X):
                raise ValueError(f"inducing must be between 1 and the number of points {len(X)}, got {m}")
            Z, _ = kmeans2(X, X[np.random.default_rng(self.rng).choice(len(X), m, replace=False)], minit="matrix", seed=self.rng)
        else:
            Z = _as_points(self.inducing, "inducing")
            if Z.shape[1] != X.shape[1]:
                raise ValueError(f"inducing must have {X.shape[1]} columns like X, got {Z.shape[1]}")
        kernel = self.kernel if self.kernel is not None else SquaredExponential()
        noise = self.noise
        if self.optimize:
            bounds = np.vstack([kernel.bounds, _log_bounds(self.noise_bounds, "noise_bounds")])

            def objective(theta):
                try:
                    f = fitc_factor(kernel.with_theta(theta[:-1]), X, y, Z, math.exp(theta[-1]), jitter=self.jitter)
                except ValueError:
                    return 1e25
                return -f.log_marginal_likelihood

            x0 = np.clip(np.r_[kernel.theta, math.log(noise)], bounds[:, 0], bounds[:, 1])
            res = optimize.minimize(objective, x0, method="L-BFGS-B", bounds=bounds)
            kernel, noise = kernel.with_theta(res.x[:-1]), float(math.exp(res.x[-1]))
        self.kernel_, self.noise_, self.Z_ = kernel, noise, Z
        self.factor_ = fitc_factor(kernel, X, y, Z, noise, jitter=self.jitter)
        self.log_marginal_likelihood_ = self.factor_.log_marginal_likelihood
        return self

    def predict(self, X):
        """Predictive mean (q,) and latent variance (q,) at X (q, d).

        Returns
        -------
        mean : ndarray, shape (q,)
        variance : ndarray, shape (q,)
        """
        if not hasattr(self, "factor_"):
            raise RuntimeError("SparseGP is not fitted yet: call fit(X, y) first")
        mean, var = fitc_predict(self.kernel_, self.factor_, _as_points(X, "X"))
        return mean[:, 0], var
