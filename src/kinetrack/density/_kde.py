"""Kernel density estimation and bandwidth selection (Silverman, *Density Estimation for
Statistics and Data Analysis*, 1986, ch. 4; Scott, *Multivariate Density Estimation*, 1992)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from kinetrack.density._kernels import Kernel, get_kernel

__all__ = ["check_bandwidth", "estimate_bandwidth", "kde", "neighbour_pairs", "scott_bandwidth", "silverman_bandwidth"]

GAUSSIAN_CHUNK = 2_000_000  # query x sample pairs per block for the unbounded kernel


def _samples(samples: object, name: str = "samples") -> np.ndarray:
    array = np.asarray(samples, dtype=np.float64)
    if array.ndim == 1:
        raise ValueError(f"{name} must have shape (N, d); got shape {array.shape} (use x[:, None] for 1-D data)")
    if array.ndim != 2 or len(array) == 0:
        raise ValueError(f"{name} must have shape (N, d) with N >= 1; got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return array


def check_bandwidth(bandwidth: float) -> float:
    if not (np.isscalar(bandwidth) and np.isfinite(bandwidth) and bandwidth > 0):
        raise ValueError(f"bandwidth must be a positive number; got {bandwidth!r}")
    return float(bandwidth)


def _weights(weights: object, n: int) -> np.ndarray:
    if weights is None:
        return np.full(n, 1.0 / n)
    w = np.asarray(weights, dtype=np.float64)
    if w.shape != (n,) or not np.isfinite(w).all() or (w < 0).any() or w.sum() <= 0:
        raise ValueError(f"weights must be {n} finite non-negative values with a positive sum")
    return w / w.sum()


def kde(samples: np.ndarray, query: np.ndarray, *, bandwidth: float, kernel: str | Kernel = "gaussian", weights: np.ndarray | None = None) -> np.ndarray:
    """Kernel density estimate ``p(x) = sum_n w_n h^-d K((x - x_n) / h)`` at ``query``.

    Parameters
    ----------
    samples : ndarray, shape (N, d)
    query : ndarray, shape (M, d)
    bandwidth : float
        h, isotropic.
    kernel : str or Kernel
        "gaussian", "epanechnikov", "uniform", "biweight".
    weights : ndarray, shape (N,), optional
        Normalised to sum to 1.

    Returns
    -------
    ndarray, shape (M,)

    Notes
    -----
    Finite-support kernels visit only the samples within h of each query (``cKDTree``).

    Examples
    --------
    >>> x = np.zeros((1, 1))
    >>> float(kde(x, x, bandwidth=1.0)[0])  # the standard normal density at its mean
    0.3989422804014327
    """
    samples, query = _samples(samples), _samples(query, "query")
    if query.shape[1] != samples.shape[1]:
        raise ValueError(f"query must have {samples.shape[1]} columns like samples; got {query.shape[1]}")
    h = check_bandwidth(bandwidth)
    k = get_kernel(kernel)
    w = _weights(weights, len(samples))
    n, d = samples.shape
    scale = k.normalization(d) / h**d
    out = np.zeros(len(query))
    if np.isfinite(k.support):
        rows, cols, distance = neighbour_pairs(cKDTree(samples), query, h * k.support)
        return scale * np.bincount(rows, weights=k.profile((distance / h) ** 2) * w[cols], minlength=len(query))
    step = max(1, GAUSSIAN_CHUNK // n)
    for start in range(0, len(query), step):
        block = query[start : start + step]
        r = ((block[:, None, :] - samples[None]) ** 2).sum(axis=2) / h**2
        out[start : start + step] = k.profile(r) @ w
    return scale * out


def neighbour_pairs(tree: cKDTree, query: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (query index, sample index, distance) with the sample within ``radius``."""
    pairs = cKDTree(query).sparse_distance_matrix(tree, radius, output_type="ndarray")
    return pairs["i"].astype(np.int64), pairs["j"].astype(np.int64), pairs["v"]


def scott_bandwidth(samples: np.ndarray) -> float:
    """Scott's rule ``h = n^(-1/(d+4)) sigma`` with sigma the mean per-axis deviation."""
    x = _samples(samples)
    n, d = x.shape
    return float(x.std(axis=0, ddof=1).mean() * n ** (-1.0 / (d + 4)))


def silverman_bandwidth(samples: np.ndarray) -> float:
    """Silverman's rule ``h = (n (d + 2) / 4)^(-1/(d+4)) sigma``."""
    x = _samples(samples)
    n, d = x.shape
    return float(x.std(axis=0, ddof=1).mean() * (n * (d + 2) / 4.0) ** (-1.0 / (d + 4)))


def estimate_bandwidth(samples: np.ndarray, *, quantile: float = 0.3, n_samples: int | None = None, rng: np.random.Generator | int | None = None) -> float:
    """Mean distance from each point to its ``quantile * N``-th neighbour (as scikit-learn's
    ``estimate_bandwidth``), optionally on a random subset of ``n_samples`` points."""
    x = _samples(samples)
    if not 0 < quantile <= 1:
        raise ValueError(f"quantile must be in (0, 1]; got {quantile!r}")
    if n_samples is not None and n_samples < len(x):
        x = x[np.random.default_rng(rng).choice(len(x), n_samples, replace=False)]
    k = max(1, int(len(x) * quantile))
    distances, _ = cKDTree(x).query(x, k=k)
    return float(np.atleast_2d(distances.T).T[:, -1].mean()) if k > 1 else float(distances.mean())
