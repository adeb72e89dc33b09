"""Gating and data association (Bar-Shalom, Daum & Huang, "The probabilistic data association
filter", IEEE Control Systems 2009; Bar-Shalom & Fortmann 1988; REFERENCE.md sec. 3)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats

from kinetrack.tracking._models import LinearGaussianModel

__all__ = [
    "Assignment",
    "ClusterTooLargeError",
    "PDAUpdateResult",
    "combine_associations",
    "gate_threshold",
    "gnn_assignment",
    "greedy_assignment",
    "jpda_weights",
    "mahalanobis_gate",
    "pda_update",
]

MAX_JPDA_TARGETS = 10  # targets in one cluster whose joint events are enumerated exactly


class ClusterTooLargeError(ValueError):
    """A JPDA cluster has more targets than exact enumeration allows."""


@functools.lru_cache(maxsize=32)
def gate_threshold(probability: float, dim: int) -> float:
    """``chi2_{dim}^-1(probability)``: the squared Mahalanobis gate.

    Examples
    --------
    >>> round(gate_threshold(0.95, 2), 2), round(gate_threshold(0.99, 2), 2)
    (5.99, 9.21)
    """
    if not 0 < probability < 1:
        raise ValueError(f"probability must be in (0, 1); got {probability!r}")
    return float(stats.chi2.ppf(probability, dim))


def mahalanobis_gate(
    predicted: np.ndarray, S: np.ndarray, measurements: np.ndarray, *, probability: float = 0.99
) -> tuple[np.ndarray, np.ndarray]:
    """Squared Mahalanobis distances of measurements to predictions, and which pass the gate.

    Parameters
    ----------
    predicted : ndarray, shape (T, m)
        Predicted measurements ``H x-`` of T tracks.
    S : ndarray, shape (T, m, m)
        Their innovation covariances.
    measurements : ndarray, shape (K, m)
    probability : float
        P_G, the probability that the true measurement passes.

    Returns
    -------
    distances : ndarray, shape (T, K)
        ``nu^T S^-1 nu``.
    inside : ndarray, shape (T, K), bool
        ``distances <= gate_threshold(probability, m)``.
    """
    predicted, S, measurements = (np.asarray(a, dtype=np.float64) for a in (predicted, S, measurements))
    if predicted.ndim != 2 or S.shape != predicted.shape + (predicted.shape[1],) or measurements.ndim != 2 or measurements.shape[1] != predicted.shape[1]:
        raise ValueError(f"expected predicted (T, m), S (T, m, m), measurements (K, m); got {predicted.shape}, {S.shape}, {measurements.shape}")
    nu = measurements[None, :, :] - predicted[:, None, :]  # (T, K, m)
    solved = np.linalg.solve(S[:, None], nu[..., None])[..., 0]
    distances = np.einsum("tki,tki->tk", nu, solved)
    return distances, distances <= gate_threshold(probability, predicted.shape[1])


@dataclass(frozen=True, kw_only=True)
class Assignment:
    """Pairs of (row, column) of a cost matrix, and what stayed unassigned.

    Attributes
    ----------
    matches : ndarray, shape (k, 2), int
    unmatched_rows : ndarray, int
    unmatched_columns : ndarray, int
    """

    matches: np.ndarray
    unmatched_rows: np.ndarray
    unmatched_columns: np.ndarray


def _assignment(cost: np.ndarray, rows: list[int], cols: list[int]) -> Assignment:
    r, c = cost.shape
    matches = np.array(sorted(zip(rows, cols)), dtype=np.int64).reshape(-1, 2)
    return Assignment(
        matches=matches,
        unmatched_rows=np.setdiff1d(np.arange(r), matches[:, 0]),
        unmatched_columns=np.setdiff1d(np.arange(c), matches[:, 1]),
    )


def _check_cost(cost: np.ndarray) -> np.ndarray:
    cost = np.asarray(cost, dtype=np.float64)
    if cost.ndim != 2:
        raise ValueError(f"cost must be a 2-D matrix; got shape {cost.shape}")
    if np.isnan(cost).any():
        raise ValueError("cost must not contain NaN (use inf for forbidden pairs)")
    return cost


def greedy_assignment(cost: np.ndarray, *, max_cost: float = np.inf) -> Assignment:
    """Nearest neighbour: repeatedly take the cheapest remaining pair (cost <= max_cost).

    Fast, but a locally cheap pair can force bad ones elsewhere; prefer :func:`gnn_assignment`.
    """
    cost = _check_cost(cost)
    order = np.argsort(cost, axis=None, kind="stable")
    used_r, used_c, rows, cols = set(), set(), [], []
    for flat in order:
        i, j = divmod(int(flat), cost.shape[1])
        if cost[i, j] > max_cost:
            break
        if i not in used_r and j not in used_c:
            used_r.add(i)
            used_c.add(j)
            rows.append(i)
            cols.append(j)
    return _assignment(cost, rows, cols)


def gnn_assignment(cost: np.ndarray, *, max_cost: float = np.inf) -> Assignment:
    """Global nearest neighbour: the assignment of least total cost (Hungarian algorithm,
    ``scipy.optimize.linear_sum_assignment``); pairs with cost above ``max_cost`` are forbidden.
    """
    cost = _check_cost(cost)
    if cost.size == 0:
        return _assignment(cost, [], [])
    allowed = cost <= max_cost
    finite = cost[allowed]
    big = (np.abs(finite).max() + 1.0) * (min(cost.shape) + 1) if finite.size else 1.0
    rows, cols = optimize.linear_sum_assignment(np.where(allowed, cost, big))
    keep = allowed[rows, cols]
    return _assignment(cost, list(rows[keep]), list(cols[keep]))


@dataclass(frozen=True, kw_only=True)
class PDAUpdateResult:
    """Result of :func:`pda_update`: state, covariance, and association probabilities.

    Attributes
    ----------
    x : ndarray, shape (n,)
    P : ndarray, shape (n, n)
    betas : ndarray, shape (K + 1,)
        ``betas[0]``: none of the measurements is the target's; ``betas[i]``: measurement i-1.
    """

    x: np.ndarray
    P: np.ndarray
    betas: np.ndarray


def _likelihoods(nu: np.ndarray, S: np.ndarray) -> np.ndarray:
    m = S.shape[-1]
    d2 = np.einsum("...i,...i->...", nu, np.linalg.solve(S, nu[..., None])[..., 0])
    return np.exp(-0.5 * d2) / np.sqrt((2 * np.pi) ** m * np.linalg.det(S))


def pda_update(
    x: np.ndarray,
    P: np.ndarray,
    measurements: np.ndarray,
    model: LinearGaussianModel,
    *,
    detection_probability: float = 0.9,
    gate_probability: float = 1.0,
    clutter_density: float = 1e-6,
) -> PDAUpdateResult:
    """Probabilistic data association update of one target (Bar-Shalom et al. 2009, eq. 28-41).

    Parameters
    ----------
    x, P : ndarray, shapes (n,), (n, n)
        The predicted state.
    measurements : ndarray, shape (K, m)
        The validated measurements (already gated), possibly none.
    detection_probability : float
        P_D.
    gate_probability : float
        P_G of the gate that validated the measurements (1: no gate).
    clutter_density : float
        lambda, false measurements per unit measurement volume (0: no clutter).

    Returns
    -------
    PDAUpdateResult

    Notes
    -----
    ``beta_i ∝ P_D N(z_i; z^, S)`` and ``beta_0 ∝ lambda (1 - P_D P_G)`` (the REFERENCE.md
    form multiplied through by lambda, so that lambda = 0 is allowed);
    ``P = beta_0 P- + (1 - beta_0)(P- - K S K^T) + K (sum beta_i nu_i nu_i^T - nu nu^T) K^T``.
    """
    x, P = np.asarray(x, float), np.asarray(P, float)
    measurements = np.asarray(measurements, float).reshape(-1, model.dim_measurement)
    for name, value in (("detection_probability", detection_probability), ("gate_probability", gate_probability)):
        if not 0 < value <= 1:
            raise ValueError(f"{name} must be in (0, 1]; got {value!r}")
    if not clutter_density >= 0:
        raise ValueError(f"clutter_density must be >= 0; got {clutter_density!r}")
    H, R = model.H, model.R
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    nu = measurements - H @ x  # (K, m)
    weights = detection_probability * _likelihoods(nu, S[None]) if len(nu) else np.zeros(0)
    none = clutter_density * (1 - detection_probability * gate_probability)
    total = none + weights.sum()
    if total <= 0:
        betas = np.concatenate([[1.0], np.zeros(len(nu))])
    else:
        betas = np.concatenate([[none], weights]) / total
    x_new, P_new = combine_associations(x, P, nu, K, S, betas)
    return PDAUpdateResult(x=x_new, P=P_new, betas=betas)


def combine_associations(x: np.ndarray, P: np.ndarray, nu: np.ndarray, K: np.ndarray, S: np.ndarray, betas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The PDA state and covariance from innovations (K, m) and their probabilities (K + 1,)."""
    combined = betas[1:] @ nu if len(nu) else np.zeros(S.shape[0])
    spread = (nu * betas[1:, None]).T @ nu - np.outer(combined, combined) if len(nu) else 0.0
    P_new = betas[0] * P + (1 - betas[0]) * (P - K @ S @ K.T) + K @ spread @ K.T
    return x + K @ combined, 0.5 * (P_new + P_new.T)


def jpda_weights(
    likelihoods: np.ndarray, gated: np.ndarray, *, detection_probability: float = 0.9, gate_probability: float = 1.0, clutter_density: float = 1e-6
) -> np.ndarray:
    """Marginal association probabilities of joint probabilistic data association.

    Exact enumeration of the feasible joint events (each measurement from at most one target,
    each target with at most one measurement), cluster by cluster of the gating graph.

    Parameters
    ----------
    likelihoods : ndarray, shape (T, K)
        ``N(z_k; z^_t, S_t)``.
    gated : ndarray, shape (T, K), bool
        Which measurement may come from which target.

    Returns
    -------
    ndarray, shape (T, K + 1)
        Column 0: probability that target t was not detected; column k + 1: that measurement k
        is target t's. Rows sum to 1.

    Notes
    -----
    An event's weight is ``prod over assigned (t, k) of P_D N_tk / lambda`` times
    ``prod over missed targets of (1 - P_D P_G)`` (Bar-Shalom & Fortmann 1988, sec. 9.3).
    Computed with every weight multiplied by lambda^K: an assigned pair weighs ``P_D N_tk``,
    a missed target ``1 - P_D P_G``, a measurement left to clutter ``lambda``; so lambda = 0
    (no clutter) is allowed.
    """
    L = np.asarray(likelihoods, float)
    gated = np.asarray(gated, bool) & (L > 0)
    T, K = L.shape
    out = np.zeros((T, K + 1))
    miss = 1.0 - detection_probability * gate_probability
    # clusters: connected components of targets through shared measurements
    labels = -np.ones(T, int)
    for start in range(T):
        if labels[start] >= 0:
            continue
        stack, labels[start] = [start], start
        while stack:
            t = stack.pop()
            for k in np.flatnonzero(gated[t]):
                for u in np.flatnonzero(gated[:, k]):
                    if labels[u] < 0:
                        labels[u] = start
                        stack.append(u)
    for label in np.unique(labels):
        targets = np.flatnonzero(labels == label)
        if len(targets) > MAX_JPDA_TARGETS:
            raise ClusterTooLargeError(f"a JPDA cluster has {len(targets)} targets; exact enumeration is limited to {MAX_JPDA_TARGETS}")
        measures = np.flatnonzero(gated[targets].any(axis=0))
        accumulated = np.zeros((len(targets), K + 1))
        total = 0.0

        def visit(i: int, used: frozenset, weight: float, chosen: tuple) -> None:
            nonlocal total
            if i == len(targets):
                clutter = len(measures) - len(used)
                w = weight * clutter_density**clutter if clutter else weight
                total += w
                for row, column in enumerate(chosen):
                    accumulated[row, column] += w
                return
            t = targets[i]
            visit(i + 1, used, weight * miss, chosen + (0,))
            for k in measures:
                if gated[t, k] and k not in used:
                    visit(i + 1, used | {k}, weight * detection_probability * L[t, k], chosen + (k + 1,))

        visit(0, frozenset(), 1.0, ())
        if total > 0:
            out[targets] = accumulated / total
        else:
            out[targets, 0] = 1.0
    return out
