"""Covariance functions as small composable objects (REFERENCE.md sec. 6).

A covariance holds its hyperparameters as positive numbers and exposes them to optimisers as
``theta``, their natural logarithms, with log-space ``bounds`` (the scikit-learn convention).
``gradient(X)`` returns ``dK/dtheta``: derivatives with respect to the *log* hyperparameters.
Covariances combine with ``+`` and ``*`` and scale by positive constants (``2.0 * k``).

References: Rasmussen & Williams, *Gaussian Processes for Machine Learning* (GPML), ch. 4;
Melkumyan & Ramos, "A sparse covariance function for exact Gaussian process inference in large
datasets", IJCAI 2009.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "Covariance",
    "Matern32",
    "Matern52",
    "Product",
    "Scaled",
    "SparseCovariance",
    "SquaredExponential",
    "Sum",
]

_BOUNDS = (1e-5, 1e5)


def _as_points(X, name: str) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1:
        X = X[:, None]
    if X.ndim != 2:
        raise ValueError(f"{name} must be an array of shape (n, d), got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        bad = int(np.flatnonzero(~np.isfinite(X).all(axis=1))[0])
        raise ValueError(f"{name} must be finite; row {bad} is {X[bad].tolist()}")
    return X


def _log_bounds(bounds, name: str) -> tuple[float, float]:
    lo, hi = (float(b) for b in bounds)
    if not 0 < lo <= hi:
        raise ValueError(f"{name} must be (low, high) with 0 < low <= high, got {bounds!r}")
    return math.log(lo), math.log(hi)


class Covariance:
    """Base class: a positive semi-definite covariance ``k(x, y)``.

    Subclasses implement ``__call__``, ``diag``, ``gradient``, ``theta`` / ``with_theta`` and
    ``bounds``. ``support`` is the distance (in input units, isotropic kernels only) beyond which
    ``k`` is exactly zero, ``inf`` for kernels of unbounded support.
    """

    support = math.inf

    def __call__(self, X, Y=None) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def diag(self, X) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def gradient(self, X) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def theta(self) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def bounds(self) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def with_theta(self, theta) -> Covariance:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def n_params(self) -> int:
        return len(self.theta)

    def __add__(self, other: Covariance) -> Covariance:
        if not isinstance(other, Covariance):
            return NotImplemented
        return Sum(self, other)

    def __mul__(self, other) -> Covariance:
        if isinstance(other, Covariance):
            return Product(self, other)
        if np.isscalar(other):
            return Scaled(self, float(other))
        return NotImplemented

    __rmul__ = __mul__


class _Stationary(Covariance):
    """``variance * f(r)`` with ``r = ||(x - y) / length_scale||``; ARD when length_scale is a
    vector (one length per input dimension)."""

    name = "stationary"

    def __init__(
        self,
        length_scale: float | Sequence[float] = 1.0,
        variance: float = 1.0,
        *,
        length_scale_bounds: tuple[float, float] = _BOUNDS,
        variance_bounds: tuple[float, float] = _BOUNDS,
    ) -> None:
        ls = np.atleast_1d(np.asarray(length_scale, dtype=np.float64))
        if ls.ndim != 1 or not np.all(np.isfinite(ls)) or np.any(ls <= 0):
            raise ValueError(f"length_scale must be positive (a number or one per dimension), got {length_scale!r}")
        if not (np.isfinite(variance) and variance > 0):
            raise ValueError(f"variance must be a positive number, got {variance!r}")
        self.length_scale = ls if ls.size > 1 else float(ls[0])
        self.variance = float(variance)
        self.length_scale_bounds = tuple(length_scale_bounds)
        self.variance_bounds = tuple(variance_bounds)
        self._lsb = _log_bounds(length_scale_bounds, "length_scale_bounds")
        self._vb = _log_bounds(variance_bounds, "variance_bounds")

    # -- profile: subclasses give f(r) and h(r) = -f'(r) / r (finite at r = 0) --------------
    def _f(self, r: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def _h(self, r: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def ard(self) -> bool:
        return np.ndim(self.length_scale) == 1

    def _scaled(self, X, name):
        X = _as_points(X, name)
        if self.ard and X.shape[1] != np.size(self.length_scale):
            raise ValueError(
                f"{name} has {X.shape[1]} dimensions but length_scale has {np.size(self.length_scale)}"
            )
        return X / self.length_scale

    def _distance(self, X, Y=None) -> np.ndarray:
        A = self._scaled(X, "X")
        B = A if Y is None else self._scaled(Y, "Y")
        d2 = (A * A).sum(1)[:, None] + (B * B).sum(1)[None, :] - 2.0 * A @ B.T
        np.maximum(d2, 0.0, out=d2)
        if Y is None:
            np.fill_diagonal(d2, 0.0)
        return np.sqrt(d2)

    def __call__(self, X, Y=None) -> np.ndarray:
        """Covariance matrix ``K[i, j] = k(X[i], Y[j])``, shape (n, m); ``Y=None`` means X."""
        return self.variance * self._f(self._distance(X, Y))

    def diag(self, X) -> np.ndarray:
        """``k(X[i], X[i])``, shape (n,), without forming the matrix."""
        X = _as_points(X, "X")
        return np.full(len(X), self.variance * float(self._f(np.zeros(1))[0]))

    def gradient(self, X) -> np.ndarray:
        """``dK/dtheta``, shape (n, n, n_params): log length scale(s), then log variance."""
        A = self._scaled(X, "X")
        r = self._distance(X)
        K = self.variance * self._f(r)
        h = self.variance * self._h(r)
        if self.ard:
            diff2 = (A[:, None, :] - A[None, :, :]) ** 2  # (Δ_d / l_d)^2
            dls = h[..., None] * diff2  # dK/dlog l_d = -f'(r) (Δ_d/l_d)^2 / r
        else:
            dls = (h * r * r)[..., None]
        return np.concatenate([dls, K[..., None]], axis=2)

    @property
    def theta(self) -> np.ndarray:
        return np.log(np.r_[np.atleast_1d(self.length_scale), self.variance])

    @property
    def bounds(self) -> np.ndarray:
        n = np.size(self.length_scale)
        return np.array([self._lsb] * n + [self._vb])

    def with_theta(self, theta) -> _Stationary:
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self.n_params,):
            raise ValueError(f"theta must have shape ({self.n_params},), got {theta.shape}")
        ls = np.exp(theta[:-1])
        return type(self)(
            ls if self.ard else float(ls[0]),
            float(np.exp(theta[-1])),
            length_scale_bounds=self.length_scale_bounds,
            variance_bounds=self.variance_bounds,
        )

    def __repr__(self) -> str:
        ls = np.round(self.length_scale, 4).tolist() if self.ard else f"{self.length_scale:.4g}"
        return f"{type(self).__name__}(length_scale={ls}, variance={self.variance:.4g})"


class SquaredExponential(_Stationary):
    """Squared exponential ``k = s² exp(-r²/2)`` (GPML eq. 4.9).

    Examples
    --------
    >>> import numpy as np
    >>> k = SquaredExponential(length_scale=2.0, variance=3.0)
    >>> float(k(np.zeros((1, 2)), np.array([[2.0, 0.0]]))[0, 0])  # 3 exp(-1/2)
    1.8195919791379003
    """

    name = "squared_exponential"

    def _f(self, r):
        return np.exp(-0.5 * r * r)

    def _h(self, r):
        return np.exp(-0.5 * r * r)


class Matern32(_Stationary):
    """Matérn ν = 3/2: ``k = s² (1 + √3 r) exp(-√3 r)`` (GPML eq. 4.17)."""

    name = "matern32"

    def _f(self, r):
        a = math.sqrt(3.0) * r
        return (1.0 + a) * np.exp(-a)

    def _h(self, r):
        return 3.0 * np.exp(-math.sqrt(3.0) * r)


class Matern52(_Stationary):
    """Matérn ν = 5/2: ``k = s² (1 + √5 r + 5r²/3) exp(-√5 r)`` (GPML eq. 4.17)."""

    name = "matern52"

    def _f(self, r):
        a = math.sqrt(5.0) * r
        return (1.0 + a + a * a / 3.0) * np.exp(-a)

    def _h(self, r):
        a = math.sqrt(5.0) * r
        return (5.0 / 3.0) * (1.0 + a) * np.exp(-a)


class SparseCovariance(_Stationary):
    """The compactly supported covariance of Melkumyan & Ramos (2009, eq. 13):

    ``k = s² [ (2 + cos 2πr)/3 (1 - r) + sin(2πr) / (2π) ]`` for ``r < 1``, exactly 0 beyond,
    so ``length_scale`` is the support radius and K is sparse for large data. Positive
    semi-definite in up to three dimensions.
    """

    name = "sparse"

    @property
    def support(self) -> float:  # type: ignore[override]
        return float(np.max(self.length_scale))

    def _f(self, r):
        inside = r < 1.0
        rr = np.where(inside, r, 1.0)
        t = 2.0 * math.pi * rr
        val = (2.0 + np.cos(t)) / 3.0 * (1.0 - rr) + np.sin(t) / (2.0 * math.pi)
        return np.where(inside, val, 0.0)

    def _h(self, r):
        # -f'(r) / r with f'(r) = -(2π/3) sin(2πr)(1 - r) + (2/3)(cos 2πr - 1); limit 4π²/3 at 0
        inside = r < 1.0
        rr = np.where(inside, r, 1.0)
        t = 2.0 * math.pi * rr
        small = rr < 1e-4
        safe = np.where(small, 1.0, rr)
        fp = -(2.0 * math.pi / 3.0) * np.sin(t) * (1.0 - rr) + (2.0 / 3.0) * (np.cos(t) - 1.0)
        val = np.where(small, 4.0 * math.pi**2 / 3.0, -fp / safe)
        return np.where(inside, val, 0.0)


class Sum(Covariance):
    """``k1 + k2``; hyperparameters are k1's followed by k2's."""

    def __init__(self, k1: Covariance, k2: Covariance) -> None:
        self.k1, self.k2 = k1, k2

    @property
    def support(self) -> float:  # type: ignore[override]
        return max(self.k1.support, self.k2.support)

    def __call__(self, X, Y=None):
        return self.k1(X, Y) + self.k2(X, Y)

    def diag(self, X):
        return self.k1.diag(X) + self.k2.diag(X)

    def gradient(self, X):
        return np.concatenate([self.k1.gradient(X), self.k2.gradient(X)], axis=2)

    @property
    def theta(self):
        return np.r_[self.k1.theta, self.k2.theta]

    @property
    def bounds(self):
        return np.vstack([self.k1.bounds, self.k2.bounds])

    def with_theta(self, theta):
        theta = np.asarray(theta, dtype=np.float64)
        n1 = self.k1.n_params
        return type(self)(self.k1.with_theta(theta[:n1]), self.k2.with_theta(theta[n1:]))

    def __repr__(self):
        return f"({self.k1!r} + {self.k2!r})"


class Product(Sum):
    """``k1 * k2`` (elementwise); hyperparameters are k1's followed by k2's."""

    @property
    def support(self) -> float:  # type: ignore[override]
        return min(self.k1.support, self.k2.support)

    def __call__(self, X, Y=None):
        return self.k1(X, Y) * self.k2(X, Y)

    def diag(self, X):
        return self.k1.diag(X) * self.k2.diag(X)

    def gradient(self, X):
        K1, K2 = self.k1(X), self.k2(X)
        return np.concatenate(
            [self.k1.gradient(X) * K2[..., None], K1[..., None] * self.k2.gradient(X)], axis=2
        )

    def __repr__(self):
        return f"({self.k1!r} * {self.k2!r})"


class Scaled(Covariance):
    """``c * k`` for a fixed positive constant c (not a hyperparameter: use a kernel's own
    ``variance`` for a learned amplitude)."""

    def __init__(self, kernel: Covariance, factor: float) -> None:
        if not (np.isfinite(factor) and factor > 0):
            raise ValueError(f"a covariance can only be scaled by a positive number, got {factor!r}")
        self.kernel, self.factor = kernel, float(factor)

    @property
    def support(self) -> float:  # type: ignore[override]
        return self.kernel.support

    def __call__(self, X, Y=None):
        return self.factor * self.kernel(X, Y)

    def diag(self, X):
        return self.factor * self.kernel.diag(X)

    def gradient(self, X):
        return self.factor * self.kernel.gradient(X)

    @property
    def theta(self):
        return self.kernel.theta

    @property
    def bounds(self):
        return self.kernel.bounds

    def with_theta(self, theta):
        return Scaled(self.kernel.with_theta(theta), self.factor)

    def __repr__(self):
        return f"{self.factor:.4g} * {self.kernel!r}"
