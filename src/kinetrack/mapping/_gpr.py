"""Exact Gaussian-process regression (GPML ch. 2 and 5; REFERENCE.md sec. 6)."""

from __future__ import annotations

import math

import numpy as np
from scipy import linalg, optimize

from kinetrack.mapping._covariance import Covariance, SquaredExponential, _as_points, _log_bounds

__all__ = ["GPRegressor", "cholesky"]


def _duplicate_rows(X: np.ndarray) -> tuple[int, int] | None:
    _, first, inverse = np.unique(X, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    dup = np.flatnonzero(first[inverse] != np.arange(len(X)))
    if dup.size == 0:
        return None
    return int(first[inverse[dup[0]]]), int(dup[0])


def cholesky(K: np.ndarray, X: np.ndarray | None = None, *, what: str = "the covariance") -> np.ndarray:
    """Lower Cholesky factor of K, with a message that says how to fix a failure.

    A failure is diagnosed: duplicate rows of X (a singular K without noise) are named, and
    otherwise the advice is to raise the noise or the jitter (scikit-learn does the same).
    """
    try:
        return linalg.cholesky(K, lower=True, check_finite=False)
    except linalg.LinAlgError:
        pass
    if X is not None and (dup := _duplicate_rows(X)) is not None:
        raise ValueError(
            f"X has duplicate points (rows {dup[0]} and {dup[1]}), which makes {what} singular; "
            "average repeated measurements or use noise > 0"
        ) from None
    raise ValueError(
        f"{what} is not positive definite (points too close for the length scale); "
        "increase noise or jitter, or shorten the length scale"
    ) from None


class GPRegressor:
    """Gaussian-process regression with a zero (or empirical) mean and Gaussian noise.

    Parameters
    ----------
    kernel : Covariance, optional
        Prior covariance; ``SquaredExponential()`` by default.
    noise : float
        Noise variance σ_n² added to the diagonal (``> 0`` unless the data are noise-free).
    optimize : bool
        Maximise the log marginal likelihood over ``log`` kernel hyperparameters and
        ``log noise`` (L-BFGS-B with analytic gradients, GPML eq. 5.9) at ``fit``.
    restarts : int
        Extra optimiser starts drawn log-uniformly within the bounds.
    noise_bounds : (float, float)
        Bounds on the noise variance while optimising.
    normalize_y : bool
        Subtract the mean of y and divide by its standard deviation before fitting.
    jitter : float
        Added to the diagonal for numerical stability (not part of the model).
    rng : Generator, int or None
        For the restarts.

    Attributes
    ----------
    kernel_, noise_ : the fitted hyperparameters.
    L_ : ndarray, shape (n, n)
        Lower Cholesky factor of ``K + σ_n² I``.
    alpha_ : ndarray, shape (n,)
        ``(K + σ_n² I)⁻¹ y``.
    log_marginal_likelihood_ : float

    Notes
    -----
    GPML Algorithm 2.1: ``L = chol(K + σ² I)``, ``α = Lᵀ \\ (L \\ y)``, mean ``k*ᵀ α``,
    ``v = L \\ k*``, variance ``k** − vᵀ v``; never an explicit inverse.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.linspace(0, 5, 20)[:, None]
    >>> gp = GPRegressor(SquaredExponential(1.0), noise=1e-4, optimize=False).fit(X, np.sin(X[:, 0]))
    >>> mean, var = gp.predict(np.array([[2.5]]))
    >>> bool(abs(mean[0] - np.sin(2.5)) < 1e-3), bool(var[0] < 1e-3)
    (True, True)
    """

    def __init__(
        self,
        kernel: Covariance | None = None,
        *,
        noise: float = 1e-2,
        optimize: bool = True,
        restarts: int = 0,
        noise_bounds: tuple[float, float] = (1e-8, 1e2),
        normalize_y: bool = False,
        jitter: float = 1e-10,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        if kernel is not None and not isinstance(kernel, Covariance):
            raise TypeError(f"kernel must be a kinetrack.mapping Covariance, got {type(kernel).__name__}")
        if not (np.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise must be a variance >= 0, got {noise!r}")
        if restarts < 0:
            raise ValueError(f"restarts must be >= 0, got {restarts!r}")
        self.kernel = kernel
        self.noise = float(noise)
        self.optimize = bool(optimize)
        self.restarts = int(restarts)
        self.noise_bounds = noise_bounds
        self.normalize_y = bool(normalize_y)
        self.jitter = float(jitter)
        self.rng = rng

    # -- fitting -----------------------------------------------------------------------------
    def fit(self, X, y) -> GPRegressor:
        """Condition on training inputs X (n, d) and targets y (n,).

        Returns
        -------
        GPRegressor
            Itself, fitted.
        """
        X = _as_points(X, "X")
        y = np.asarray(y, dtype=np.float64)
        if y.shape != (len(X),):
            raise ValueError(f"y must have shape ({len(X)},) to match X, got {y.shape}")
        if not np.all(np.isfinite(y)):
            raise ValueError(f"y must be finite; entry {int(np.flatnonzero(~np.isfinite(y))[0])} is not")
        if len(X) == 0:
            raise ValueError("X must hold at least one point")
        self._y_mean, self._y_std = (float(y.mean()), float(y.std()) or 1.0) if self.normalize_y else (0.0, 1.0)
        self.X_train_ = X
        self.y_train_ = (y - self._y_mean) / self._y_std
        kernel = self.kernel if self.kernel is not None else SquaredExponential()
        theta0 = np.r_[kernel.theta, math.log(max(self.noise, 1e-300))]
        if self.optimize:
            theta0 = self._optimize(kernel, theta0)
        self.kernel_ = kernel.with_theta(theta0[:-1])
        self.noise_ = float(np.exp(theta0[-1])) if self.noise > 0 or self.optimize else 0.0
        K = self.kernel_(X)
        K[np.diag_indices_from(K)] += self.noise_ + self.jitter
        self.L_ = cholesky(K, X)
        self.alpha_ = linalg.cho_solve((self.L_, True), self.y_train_, check_finite=False)
        self.log_marginal_likelihood_ = self._lml(self.L_, self.alpha_)
        return self

    def _lml(self, L, alpha) -> float:
        # GPML eq. 2.30 via Alg. 2.1 line 7
        n = len(alpha)
        return float(-0.5 * self.y_train_ @ alpha - np.log(np.diag(L)).sum() - 0.5 * n * math.log(2 * math.pi))

    def log_marginal_likelihood(self, theta=None, *, gradient: bool = False):
        """Log marginal likelihood at ``theta`` = (log kernel hyperparameters, log noise),
        the fitted values by default; with ``gradient=True`` also its gradient (GPML eq. 5.9)."""
        self._check_fitted()
        kernel = self.kernel_ if self.kernel is None else self.kernel
        if theta is None:
            theta = np.r_[self.kernel_.theta, math.log(max(self.noise_, 1e-300))]
        return self._lml_and_grad(kernel, np.asarray(theta, dtype=np.float64), gradient)

    def _lml_and_grad(self, kernel: Covariance, theta: np.ndarray, gradient: bool):
        k = kernel.with_theta(theta[:-1])
        noise = math.exp(theta[-1])
        X, y = self.X_train_, self.y_train_
        K = k(X)
        K[np.diag_indices_from(K)] += noise + self.jitter
        try:
            L = linalg.cholesky(K, lower=True, check_finite=False)
        except linalg.LinAlgError:
            return (-np.inf, np.zeros_like(theta)) if gradient else -np.inf
        alpha = linalg.cho_solve((L, True), y, check_finite=False)
        lml = self._lml(L, alpha)
        if not gradient:
            return lml
        inner = np.outer(alpha, alpha) - linalg.cho_solve((L, True), np.eye(len(y)), check_finite=False)
        dK = k.gradient(X)
        grad_k = 0.5 * np.einsum("ij,jik->k", inner, dK)
        grad_noise = 0.5 * noise * np.trace(inner)
        return lml, np.r_[grad_k, grad_noise]

    def _optimize(self, kernel: Covariance, theta0: np.ndarray) -> np.ndarray:
        bounds = np.vstack([kernel.bounds, _log_bounds(self.noise_bounds, "noise_bounds")])
        theta0 = np.clip(theta0, bounds[:, 0], bounds[:, 1])

        def objective(theta):
            lml, grad = self._lml_and_grad(kernel, theta, True)
            if not np.isfinite(lml):
                return 1e25, np.zeros_like(theta)
            return -lml, -grad

        rng = np.random.default_rng(self.rng)
        starts = [theta0] + [rng.uniform(bounds[:, 0], bounds[:, 1]) for _ in range(self.restarts)]
        best = None
        for start in starts:
            res = optimize.minimize(objective, start, jac=True, method="L-BFGS-B", bounds=bounds)
            if best is None or res.fun < best.fun:
                best = res
        return best.x

    # -- prediction --------------------------------------------------------------------------
    def _check_fitted(self) -> None:
        if not hasattr(self, "L_"):
            raise RuntimeError("GPRegressor is not fitted yet: call fit(X, y) first")

    def predict(self, X, *, return_var: bool = True):
        """Predictive mean (q,) and, by default, the variance (q,) of the latent f at X (q, d);
        add ``noise_`` for the variance of a new observation.

        Returns
        -------
        mean : ndarray, shape (q,)
        var : ndarray, shape (q,)
            Only with ``return_var``.
        """
        self._check_fitted()
        X = _as_points(X, "X")
        Ks = self.kernel_(X, self.X_train_)
        mean = Ks @ self.alpha_ * self._y_std + self._y_mean
        if not return_var:
            return mean
        v = linalg.solve_triangular(self.L_, Ks.T, lower=True, check_finite=False)
        var = self.kernel_.diag(X) - np.einsum("ij,ij->j", v, v)
        return mean, np.maximum(var, 0.0) * self._y_std**2
