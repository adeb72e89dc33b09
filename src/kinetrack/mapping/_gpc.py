"""Binary Gaussian-process classification by the Laplace approximation (GPML ch. 3 and 5)."""

from __future__ import annotations

import math

import numpy as np
from scipy import linalg, optimize, special

from kinetrack.mapping._covariance import Covariance, SquaredExponential, _as_points
from kinetrack.mapping._gpr import cholesky

__all__ = ["GPClassifier"]

_LIKELIHOODS = ("logistic", "probit")
# Gauss-Hermite nodes for the averaged logistic probability  ∫ σ(u) N(u | m, v) du
_GH_X, _GH_W = np.polynomial.hermite.hermgauss(64)


def _derivatives(f: np.ndarray, y: np.ndarray, likelihood: str):
    """log p(y|f), its first three derivatives in f (y in {-1, +1}); GPML eqs. 3.15-3.16."""
    if likelihood == "logistic":
        t = (y + 1) / 2
        pi = special.expit(f)
        logp = -np.logaddexp(0.0, -y * f)
        d1 = t - pi
        W = pi * (1 - pi)
        d3 = -W * (1 - 2 * pi)
        return logp, d1, -W, d3
    z = y * f
    logp = special.log_ndtr(z)
    r = np.exp(-0.5 * z * z - 0.5 * math.log(2 * math.pi) - logp)  # N(z) / Φ(z)
    dr = -z * r - r * r
    d1 = y * r
    d2 = dr
    d3 = y * (-r - z * dr - 2 * r * dr)
    return logp, d1, d2, d3


class GPClassifier:
    """Binary GP classifier: latent f ~ GP(0, k), ``p(y = +1 | f) = σ(f)`` (logistic) or Φ(f).

    Parameters
    ----------
    kernel : Covariance, optional
        Prior covariance of f; ``SquaredExponential()`` by default.
    likelihood : {"logistic", "probit"}
    optimize : bool
        Maximise the Laplace approximation to the log marginal likelihood over the log
        hyperparameters (GPML Alg. 5.1 gradients, L-BFGS-B) at ``fit``.
    restarts : int
        Extra optimiser starts, log-uniform within the kernel's bounds.
    max_iter, tol : Newton iterations and tolerance on the objective for the mode.
    rng : Generator, int or None

    Attributes
    ----------
    kernel_ : the fitted covariance.
    f_ : ndarray, shape (n,)
        The posterior mode of the latent function at the training points.
    log_marginal_likelihood_ : float
        Laplace approximation ``log q(y | X)`` (GPML eq. 3.32).

    Notes
    -----
    Mode finding is GPML Algorithm 3.1 (Newton with ``B = I + W½ K W½``), prediction Algorithm
    3.2. The averaged predictive probability ``∫ p(y=1|u) N(u | E[f*], V[f*]) du`` is exact for
    the probit, ``Φ(E / √(1 + V))``, and by 64-point Gauss–Hermite quadrature for the logistic.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.linspace(-3, 3, 40)[:, None]
    >>> gpc = GPClassifier(SquaredExponential(1.0, 4.0), optimize=False).fit(X, X[:, 0] > 0)
    >>> p = gpc.predict_proba(np.array([[-2.0], [2.0]]))
    >>> bool(p[0] < 0.2 and p[1] > 0.8)
    True
    """

    def __init__(
        self,
        kernel: Covariance | None = None,
        *,
        likelihood: str = "logistic",
        optimize: bool = True,
        restarts: int = 0,
        max_iter: int = 100,
        tol: float = 1e-10,
        rng: np.random.Generator | int | None = None,
    ) -> None:
        if likelihood not in _LIKELIHOODS:
            raise ValueError(f"likelihood must be one of {_LIKELIHOODS}, got {likelihood!r}")
        if kernel is not None and not isinstance(kernel, Covariance):
            raise TypeError(f"kernel must be a kinetrack.mapping Covariance, got {type(kernel).__name__}")
        self.kernel = kernel
        self.likelihood = likelihood
        self.optimize = bool(optimize)
        self.restarts = int(restarts)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.rng = rng

    def fit(self, X, y) -> GPClassifier:
        """Fit to inputs X (n, d) and binary labels y (n,): booleans, {0, 1} or {-1, +1}.

        Returns
        -------
        GPClassifier
            Itself, fitted.
        """
        X = _as_points(X, "X")
        y = np.asarray(y)
        if y.shape != (len(X),):
            raise ValueError(f"y must have shape ({len(X)},) to match X, got {y.shape}")
        values = np.unique(y)
        if values.size > 2 or not (set(values.tolist()) <= {0, 1} or set(values.tolist()) <= {-1, 1}):
            raise ValueError(f"y must be binary (bool, 0/1 or -1/+1), got values {values[:5].tolist()}")
        self.X_train_ = X
        self.y_train_ = np.where(y.astype(np.float64) > 0, 1.0, -1.0)
        kernel = self.kernel if self.kernel is not None else SquaredExponential()
        theta = kernel.theta
        if self.optimize and kernel.n_params:
            theta = self._optimize(kernel)
        self.kernel_ = kernel.with_theta(theta)
        K = self.kernel_(X)
        self.f_, self._W, self._L, self.log_marginal_likelihood_, _ = self._laplace(K)
        _, self._d1, _, _ = _derivatives(self.f_, self.y_train_, self.likelihood)
        return self

    def _laplace(self, K: np.ndarray, f0: np.ndarray | None = None):
        """GPML Algorithm 3.1: the mode f̂, W, L = chol(B), log q(y|X), and a = K⁻¹ f̂."""
        y, n = self.y_train_, len(self.y_train_)
        f = np.zeros(n) if f0 is None else f0.copy()
        objective = -np.inf
        for _ in range(self.max_iter):
            logp, d1, d2, _ = _derivatives(f, y, self.likelihood)
            W = -d2
            sW = np.sqrt(W)
            L = cholesky(np.eye(n) + sW[:, None] * K * sW[None, :], self.X_train_, what="B = I + W½KW½")
            b = W * f + d1
            a = b - sW * linalg.cho_solve((L, True), sW * (K @ b), check_finite=False)
            f_new = K @ a
            logp_new = _derivatives(f_new, y, self.likelihood)[0]
            new_objective = -0.5 * a @ f_new + logp_new.sum()
            f = f_new
            if abs(new_objective - objective) < self.tol:
                objective = new_objective
                break
            objective = new_objective
        logp, d1, d2, _ = _derivatives(f, y, self.likelihood)
        W = -d2
        sW = np.sqrt(W)
        L = cholesky(np.eye(n) + sW[:, None] * K * sW[None, :], self.X_train_, what="B = I + W½KW½")
        a = d1  # at the mode K⁻¹ f̂ = ∇ log p(y | f̂)  (GPML eq. 3.17)
        lml = float(-0.5 * a @ f + logp.sum() - np.log(np.diag(L)).sum())  # GPML eq. 3.32
        return f, W, L, lml, a

    def _lml_and_grad(self, kernel: Covariance, theta: np.ndarray):
        """GPML Algorithm 5.1: the Laplace log marginal likelihood and its gradient."""
        k = kernel.with_theta(theta)
        X, y = self.X_train_, self.y_train_
        K = k(X)
        f, W, L, lml, a = self._laplace(K, getattr(self, "_f_warm", None))
        self._f_warm = f
        sW = np.sqrt(W)
        _, _, _, d3 = _derivatives(f, y, self.likelihood)
        R = sW[:, None] * linalg.cho_solve((L, True), np.diag(sW), check_finite=False)
        C = linalg.solve_triangular(L, sW[:, None] * K, lower=True, check_finite=False)
        # d log q / d f̂ = -½ diag((K⁻¹ + W)⁻¹) dW/df̂ = +½ diag(...) ∇³ log p  (GPML eq. 5.23;
        # the sign in print is for dW/df, as in scikit-learn's implementation)
        s2 = 0.5 * (np.diag(K) - np.einsum("ij,ij->j", C, C)) * d3
        dK = k.gradient(X)
        grad = np.empty(len(theta))
        for j in range(len(theta)):
            Cj = dK[:, :, j]
            s1 = 0.5 * a @ Cj @ a - 0.5 * np.einsum("ij,ji->", R, Cj)
            b = Cj @ a
            s3 = b - K @ (R @ b)
            grad[j] = s1 + s2 @ s3
        return lml, grad

    def _optimize(self, kernel: Covariance) -> np.ndarray:
        bounds = kernel.bounds

        def objective(theta):
            try:
                lml, grad = self._lml_and_grad(kernel, theta)
            except ValueError:
                return 1e25, np.zeros_like(theta)
            return -lml, -grad

        rng = np.random.default_rng(self.rng)
        starts = [np.clip(kernel.theta, bounds[:, 0], bounds[:, 1])]
        starts += [rng.uniform(bounds[:, 0], bounds[:, 1]) for _ in range(self.restarts)]
        best = None
        for start in starts:
            self._f_warm = None
            res = optimize.minimize(objective, start, jac=True, method="L-BFGS-B", bounds=bounds)
            if best is None or res.fun < best.fun:
                best = res
        self._f_warm = None
        return best.x

    def log_marginal_likelihood(self, theta=None, *, gradient: bool = False):
        """Laplace log marginal likelihood at ``theta`` (log hyperparameters; fitted by default)."""
        if not hasattr(self, "f_"):
            raise RuntimeError("GPClassifier is not fitted yet: call fit(X, y) first")
        kernel = self.kernel_
        theta = kernel.theta if theta is None else np.asarray(theta, dtype=np.float64)
        self._f_warm = None
        lml, grad = self._lml_and_grad(kernel, theta)
        return (lml, grad) if gradient else lml

    def latent(self, X):
        """Predictive mean and variance of the latent f at X (GPML Alg. 3.2 lines 4-6)."""
        if not hasattr(self, "f_"):
            raise RuntimeError("GPClassifier is not fitted yet: call fit(X, y) first")
        X = _as_points(X, "X")
        Ks = self.kernel_(self.X_train_, X)
        mean = Ks.T @ self._d1
        v = linalg.solve_triangular(self._L, np.sqrt(self._W)[:, None] * Ks, lower=True, check_finite=False)
        var = np.maximum(self.kernel_.diag(X) - np.einsum("ij,ij->j", v, v), 0.0)
        return mean, var

    def predict_proba(self, X) -> np.ndarray:
        """Averaged predictive probability ``p(y = +1 | x)`` at X (q, d), shape (q,)."""
        mean, var = self.latent(X)
        if self.likelihood == "probit":
            return special.ndtr(mean / np.sqrt(1.0 + var))
        u = mean[:, None] + np.sqrt(2.0 * var)[:, None] * _GH_X[None, :]
        return special.expit(u) @ _GH_W / math.sqrt(math.pi)

    def predict(self, X) -> np.ndarray:
        """Most probable label (bool, shape (q,)).

        Returns
        -------
        ndarray, shape (q,), bool
        """
        return self.predict_proba(X) > 0.5
