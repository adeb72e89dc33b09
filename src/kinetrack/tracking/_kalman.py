"""Kalman filtering and RTS smoothing as pure functions, vectorised over a leading batch axis
(Kalman 1960; Rauch, Tung & Striebel 1965; REFERENCE.md sec. 3).

Shapes: ``x (..., n)``, ``P (..., n, n)``, ``z (..., m)``; the leading axes are independent
tracks that share one :class:`LinearGaussianModel`. A measurement row that is all NaN is
missing: the update leaves that track's prediction as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinetrack.tracking._kernels import predict_batch, update_batch
from kinetrack.tracking._models import LinearGaussianModel

__all__ = ["FilterResult", "KalmanFilter", "KalmanUpdateResult", "SmootherResult", "kalman_filter", "kalman_predict", "kalman_update", "rts_smoother"]

_LOG_2PI = math.log(2.0 * math.pi)


def _symmetric(P: np.ndarray) -> np.ndarray:
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def _check_state(x: np.ndarray, P: np.ndarray, model: LinearGaussianModel) -> tuple[np.ndarray, np.ndarray]:
    x, P = np.asarray(x, dtype=np.float64), np.asarray(P, dtype=np.float64)
    n = model.dim_state
    if x.shape[-1:] != (n,):
        raise ValueError(f"x must have shape (..., {n}); got {x.shape}")
    if P.shape != x.shape + (n,):
        raise ValueError(f"P must have shape {x.shape + (n,)}; got {P.shape}")
    return x, P


def kalman_predict(x: np.ndarray, P: np.ndarray, model: LinearGaussianModel) -> tuple[np.ndarray, np.ndarray]:
    """Time update: ``x- = F x``, ``P- = F P F^T + Q``.

    Parameters
    ----------
    x : ndarray, shape (..., n)
    P : ndarray, shape (..., n, n)
    model : LinearGaussianModel

    Returns
    -------
    x_pred, P_pred : ndarray
        Same shapes.
    """
    x, P = _check_state(x, P, model)
    flat_x, flat_P = _flat(x, P)
    x_out, P_out = np.empty_like(flat_x), np.empty_like(flat_P)
    predict_batch(flat_x, flat_P, model.F, model.Q, x_out, P_out)
    return x_out.reshape(x.shape), P_out.reshape(P.shape)


def _flat(x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = x.shape[-1]
    return np.ascontiguousarray(x.reshape(-1, n)), np.ascontiguousarray(P.reshape(-1, n, n))


@dataclass(frozen=True, kw_only=True)
class KalmanUpdateResult:
    """Result of :func:`kalman_update` (shapes for a batch of B tracks).

    Attributes
    ----------
    x : ndarray, shape (B, n)
    P : ndarray, shape (B, n, n)
    innovation : ndarray, shape (B, m)
        ``z - H x-`` (NaN for missing measurements).
    S : ndarray, shape (B, m, m)
        Innovation covariance ``H P- H^T + R``.
    log_likelihood : ndarray, shape (B,)
        ``log N(z; H x-, S)`` (0 for missing measurements).
    """

    x: np.ndarray
    P: np.ndarray
    innovation: np.ndarray
    S: np.ndarray
    log_likelihood: np.ndarray


def kalman_update(x: np.ndarray, P: np.ndarray, z: np.ndarray, model: LinearGaussianModel) -> KalmanUpdateResult:
    """Measurement update in Joseph form.

    ``S = H P- H^T + R``, ``K = P- H^T S^-1``, ``x = x- + K (z - H x-)``,
    ``P = (I - K H) P- (I - K H)^T + K R K^T`` (stays symmetric positive definite).

    Parameters
    ----------
    x : ndarray, shape (..., n)
    P : ndarray, shape (..., n, n)
    z : ndarray, shape (..., m)
        All-NaN rows are missing measurements.
    model : LinearGaussianModel

    Returns
    -------
    KalmanUpdateResult
    """
    x, P = _check_state(x, P, model)
    z = np.asarray(z, dtype=np.float64)
    m = model.dim_measurement
    if z.shape != x.shape[:-1] + (m,):
        raise ValueError(f"z must have shape {x.shape[:-1] + (m,)}; got {z.shape}")
    nan = np.isnan(z)
    if (nan.any(axis=-1) & ~nan.all(axis=-1)).any():
        raise ValueError("z has rows with some but not all values NaN; a missing measurement is an all-NaN row")
    flat_x, flat_P = _flat(x, P)
    B, n = flat_x.shape
    x_out, P_out = np.empty_like(flat_x), np.empty_like(flat_P)
    nu, S, ll = np.empty((B, m)), np.empty((B, m, m)), np.empty(B)
    failed = update_batch(flat_x, flat_P, np.ascontiguousarray(z.reshape(-1, m)), model.H, model.R, x_out, P_out, nu, S, ll)
    if failed >= 0:
        raise ValueError(f"the innovation covariance H P H^T + R of track {failed} is not positive definite; check P and R")
    lead = x.shape[:-1]
    return KalmanUpdateResult(x=x_out.reshape(x.shape), P=P_out.reshape(P.shape), innovation=nu.reshape(lead + (m,)), S=S.reshape(lead + (m, m)), log_likelihood=ll.reshape(lead))


@dataclass(frozen=True, kw_only=True)
class FilterResult:
    """Filtered and predicted moments over a sequence of T steps.

    Attributes
    ----------
    x, P : ndarray, shapes (T, ..., n), (T, ..., n, n)
        Filtered (after the update at step k).
    x_pred, P_pred : ndarray
        Predicted (before the update at step k); ``x_pred[0] = x0``.
    log_likelihood : ndarray, shape (...)
        Sum of the measurement log-likelihoods.
    """

    x: np.ndarray
    P: np.ndarray
    x_pred: np.ndarray
    P_pred: np.ndarray
    log_likelihood: np.ndarray


def kalman_filter(measurements: np.ndarray, model: LinearGaussianModel, x0: np.ndarray, P0: np.ndarray) -> FilterResult:
    """Run the filter over a sequence.

    Parameters
    ----------
    measurements : ndarray, shape (T, ..., m)
        NaN rows are missing measurements.
    model : LinearGaussianModel
    x0, P0 : ndarray, shapes (..., n), (..., n, n)
        Prior of the state at the first measurement's time (step 0 updates without predicting).

    Returns
    -------
    FilterResult

    Examples
    --------
    >>> from kinetrack.tracking import constant_velocity
    >>> model = constant_velocity(1, q=1e-6, r=0.01)
    >>> z = np.arange(20.0)[:, None] * 2.0  # moving at 2 per step
    >>> result = kalman_filter(z, model, np.zeros(2), np.eye(2) * 100)
    >>> round(float(result.x[-1, 1]), 2)  # the velocity
    2.0
    """
    measurements = np.asarray(measurements, dtype=np.float64)
    x, P = _check_state(x0, P0, model)
    if measurements.ndim < 2 or measurements.shape[1:] != x.shape[:-1] + (model.dim_measurement,):
        raise ValueError(f"measurements must have shape (T,) + {x.shape[:-1] + (model.dim_measurement,)}; got {measurements.shape}")
    T = len(measurements)
    xs, Ps = np.empty((T,) + x.shape), np.empty((T,) + P.shape)
    xp, Pp = np.empty_like(xs), np.empty_like(Ps)
    total = np.zeros(x.shape[:-1])
    for k in range(T):
        if k > 0:
            x, P = kalman_predict(x, P, model)
        xp[k], Pp[k] = x, P
        update = kalman_update(x, P, measurements[k], model)
        x, P = update.x, update.P
        xs[k], Ps[k] = x, P
        total = total + update.log_likelihood
    return FilterResult(x=xs, P=Ps, x_pred=xp, P_pred=Pp, log_likelihood=total)


@dataclass(frozen=True, kw_only=True)
class SmootherResult:
    """Smoothed moments ``x (T, ..., n)``, ``P (T, ..., n, n)`` and the gains ``C``."""

    x: np.ndarray
    P: np.ndarray
    C: np.ndarray


def rts_smoother(filtered: FilterResult, model: LinearGaussianModel) -> SmootherResult:
    """Rauch-Tung-Striebel smoother (the forward-backward algorithm for linear-Gaussian models).

    ``C_k = P_k F^T (P-_{k+1})^-1``, ``x^s_k = x_k + C_k (x^s_{k+1} - x-_{k+1})``,
    ``P^s_k = P_k + C_k (P^s_{k+1} - P-_{k+1}) C_k^T``.

    Parameters
    ----------
    filtered : FilterResult
        From :func:`kalman_filter` with the same model.
    model : LinearGaussianModel
    """
    xs, Ps = filtered.x.copy(), filtered.P.copy()
    T = len(xs)
    C = np.zeros_like(Ps)
    if T < 2:
        return SmootherResult(x=xs, P=Ps, C=C)
    F = model.F
    # The predictions P-_{k+1} = F P_k F^T + Q are the filter's (``P_pred[k + 1]``), and the
    # gains depend on the filtered moments only: all T - 1 of them in one batched solve
    # (P- symmetric: C_k = (P-^-1 F P_k)^T), so that the backward pass is two small products
    # and a sum per step.
    P_pred, x_pred = filtered.P_pred[1:], filtered.x_pred[1:]
    C[:-1] = np.swapaxes(np.linalg.solve(P_pred, F @ filtered.P[:-1]), -1, -2)
    Ct = np.swapaxes(C, -1, -2)
    dx = np.empty_like(xs[0])
    for k in range(T - 2, -1, -1):
        np.subtract(xs[k + 1], x_pred[k], out=dx)
        xs[k] += (C[k] @ dx[..., None])[..., 0]
        Ps[k] += C[k] @ (Ps[k + 1] - P_pred[k]) @ Ct[k]
        Ps[k] = _symmetric(Ps[k])
    return SmootherResult(x=xs, P=Ps, C=C)


class KalmanFilter:
    """One track's state over time: ``predict()`` then ``update(z)`` (or ``update(None)``).

    Parameters
    ----------
    model : LinearGaussianModel
    x0 : ndarray, shape (n,)
    P0 : ndarray, shape (n, n)

    Attributes
    ----------
    x, P : ndarray
        The current state and covariance.
    log_likelihood : float
        Of the last update.

    Examples
    --------
    >>> from kinetrack.tracking import random_walk
    >>> kf = KalmanFilter(random_walk(1, r=1.0), x0=np.zeros(1), P0=np.eye(1))
    >>> kf.update(np.array([2.0])).x
    array([1.])
    """

    def __init__(self, model: LinearGaussianModel, x0: np.ndarray, P0: np.ndarray) -> None:
        self.model = model
        self.x, self.P = _check_state(np.array(x0, dtype=np.float64), np.array(P0, dtype=np.float64), model)
        if self.x.ndim != 1:
            raise ValueError(f"x0 must have shape ({model.dim_state},) for one track; use kalman_predict/update for batches")
        self.log_likelihood = 0.0

    def predict(self) -> KalmanFilter:
        """Advance the state one step: ``x <- F x``, ``P <- F P F^T + Q``.

        Returns
        -------
        KalmanFilter
            Itself (``x`` (n,), ``P`` (n, n) updated), so that ``kf.predict().update(z)`` chains.
        """
        self.x, self.P = kalman_predict(self.x, self.P, self.model)
        return self

    def update(self, z: np.ndarray | None) -> KalmanFilter:
        """Incorporate a measurement (None or NaN: missing).

        Returns
        -------
        KalmanFilter
            Itself (``x`` (n,), ``P`` (n, n), ``log_likelihood`` updated).
        """
        if z is None:
            z = np.full(self.model.dim_measurement, np.nan)
        result = kalman_update(self.x, self.P, z, self.model)
        self.x, self.P, self.log_likelihood = result.x, result.P, float(result.log_likelihood)
        return self
