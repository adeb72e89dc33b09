"""Linear-Gaussian motion models (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications
to Tracking and Navigation*, 2001, sec. 6.2-6.3; REFERENCE.md sec. 3)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["LinearGaussianModel", "constant_acceleration", "constant_velocity", "observability_matrix", "random_walk"]


@dataclass(frozen=True, kw_only=True, eq=False)
class LinearGaussianModel:
    """``x_k = F x_{k-1} + w``, ``w ~ N(0, Q)``; ``z_k = H x_k + v``, ``v ~ N(0, R)``.

    Attributes
    ----------
    F : ndarray, shape (n, n)
    Q : ndarray, shape (n, n)
    H : ndarray, shape (m, n)
    R : ndarray, shape (m, m)
    """

    F: np.ndarray
    Q: np.ndarray
    H: np.ndarray
    R: np.ndarray

    def __post_init__(self) -> None:
        n, m = self.F.shape[0], self.H.shape[0]
        for name, shape in (("F", (n, n)), ("Q", (n, n)), ("H", (m, n)), ("R", (m, m))):
            value = getattr(self, name)
            if value.shape != shape:
                raise ValueError(f"{name} must have shape {shape}; got {value.shape}")
            if not np.isfinite(value).all():
                raise ValueError(f"{name} must be finite")
        for name in ("Q", "R"):
            value = getattr(self, name)
            if not np.allclose(value, value.T) or np.linalg.eigvalsh(value).min() < -1e-12 * max(1.0, np.abs(value).max()):
                raise ValueError(f"{name} must be symmetric positive semi-definite")

    @property
    def dim_state(self) -> int:
        return self.F.shape[0]

    @property
    def dim_measurement(self) -> int:
        return self.H.shape[0]

    @property
    def observable(self) -> bool:
        """Whether the state can be estimated from the measurements (rank of the observability
        matrix equals n; Bar-Shalom sec. 3.2)."""
        return bool(np.linalg.matrix_rank(observability_matrix(self.F, self.H)) == self.dim_state)


def observability_matrix(F: np.ndarray, H: np.ndarray) -> np.ndarray:
    """``[H; H F; ...; H F^{n-1}]``, shape (n m, n)."""
    F, H = np.asarray(F, float), np.asarray(H, float)
    blocks, current = [], H
    for _ in range(F.shape[0]):
        blocks.append(current)
        current = current @ F
    return np.vstack(blocks)


def _check(dim: int, dt: float, q: float, r: float) -> None:
    if not (isinstance(dim, int) and dim >= 1):
        raise ValueError(f"dim must be a positive int; got {dim!r}")
    for name, value in (("dt", dt), ("q", q), ("r", r)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number; got {value!r}")


def _kinematic(order: int, dim: int, dt: float, q: float, r: float) -> LinearGaussianModel:
    """Order-``order`` polynomial motion per axis, state ordered by derivative then axis."""
    k = order + 1
    F1 = np.array([[dt ** (j - i) / math.factorial(j - i) if j >= i else 0.0 for j in range(k)] for i in range(k)])
    # discretised continuous white noise in the highest derivative (Bar-Shalom (6.2.2-12), (6.2.3-8))
    Q1 = np.array([[dt ** (2 * order + 1 - i - j) / ((order - i) * 1.0 + (order - j) + 1) / math.factorial(order - i) / math.factorial(order - j) for j in range(k)] for i in range(k)])
    I = np.eye(dim)
    H = np.zeros((dim, k * dim))
    H[:, :dim] = I
    return LinearGaussianModel(F=np.kron(F1, I), Q=q * np.kron(Q1, I), H=H, R=r * I)


def random_walk(dim: int = 2, *, dt: float = 1.0, q: float = 1.0, r: float = 1.0) -> LinearGaussianModel:
    """A drifting point: ``F = I``, ``Q = q dt I``, position measured.

    Examples
    --------
    >>> random_walk(1, q=2.0).Q
    array([[2.]])
    """
    _check(dim, dt, q, r)
    return _kinematic(0, dim, dt, q, r)


def constant_velocity(dim: int = 2, *, dt: float = 1.0, q: float = 1.0, r: float = 1.0) -> LinearGaussianModel:
    """Nearly constant velocity, state ``[positions, velocities]``, position measured.

    ``F = [[I, dt I], [0, I]]``, ``Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]] (x) I``
    (discretised white-noise acceleration of spectral density q).

    Examples
    --------
    >>> model = constant_velocity(1, dt=2.0)
    >>> model.F
    array([[1., 2.],
           [0., 1.]])
    >>> model.Q
    array([[2.66666667, 2.        ],
           [2.        , 2.        ]])
    """
    _check(dim, dt, q, r)
    return _kinematic(1, dim, dt, q, r)


def constant_acceleration(dim: int = 2, *, dt: float = 1.0, q: float = 1.0, r: float = 1.0) -> LinearGaussianModel:
    """Nearly constant acceleration, state ``[positions, velocities, accelerations]``.

    ``F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]] (x) I``; ``Q`` from white-noise jerk of
    spectral density q: ``[[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]``.
    """
    _check(dim, dt, q, r)
    return _kinematic(2, dim, dt, q, r)
