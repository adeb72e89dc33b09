"""Mean-shift mode seeking and clustering (Fukunaga & Hostetler 1975; Comaniciu & Meer,
PAMI 2002, sec. 2.2-4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from kinetrack.density._kde import _samples, _weights, check_bandwidth, neighbour_pairs
from kinetrack.density._kernels import Kernel, get_kernel

__all__ = ["MeanShiftResult", "bin_seeds", "mean_shift"]

GAUSSIAN_REACH = 3.0  # the Gaussian shadow is cut at 3 bandwidths for the neighbour search


@dataclass(frozen=True, kw_only=True)
class MeanShiftResult:
    """Modes found by mean shift.

    Attributes
    ----------
    modes : ndarray, shape (K, d)
        Distinct modes, strongest first (most points within one bandwidth).
    labels : ndarray, shape (N,), int
        Index of the nearest mode for each sample.
    iterations : int
        Mean-shift iterations until the last seed converged.
    """

    modes: np.ndarray
    labels: np.ndarray
    iterations: int


def bin_seeds(samples: np.ndarray, bin_size: float, *, min_bin_freq: int = 1) -> np.ndarray:
    """Seeds at the centres of the grid cells (side ``bin_size``) holding >= ``min_bin_freq``
    samples: far fewer starting points than samples (as scikit-learn's ``get_bin_seeds``)."""
    x = _samples(samples)
    cells, counts = np.unique(np.round(x / check_bandwidth(bin_size)), axis=0, return_counts=True)
    return cells[counts >= min_bin_freq] * bin_size


def mean_shift(
    samples: np.ndarray,
    *,
    bandwidth: float,
    kernel: str | Kernel = "epanechnikov",
    weights: np.ndarray | None = None,
    seeds: np.ndarray | None = None,
    bin_seeding: bool = False,
    max_iter: int = 300,
    tol: float = 1e-3,
) -> MeanShiftResult:
    """Find the modes of the kernel density of ``samples`` and cluster the samples by them.

    Parameters
    ----------
    samples : ndarray, shape (N, d)
    bandwidth : float
        h.
    kernel : str or Kernel
        The kernel K whose density is climbed; the iteration weights samples by its shadow g
        (Epanechnikov: a flat window, as scikit-learn's ``MeanShift``).
    weights : ndarray, shape (N,), optional
    seeds : ndarray, shape (S, d), optional
        Starting points (default: every sample, or the bin seeds).
    bin_seeding : bool
        Start from :func:`bin_seeds` with bin size h.
    max_iter : int
    tol : float
        A seed has converged when it moves less than ``tol * bandwidth``.

    Returns
    -------
    MeanShiftResult

    Notes
    -----
    ``m(x) = sum_n x_n w_n g(||(x - x_n)/h||^2) / sum_n w_n g(...)`` for all seeds at once
    (neighbours from a ``cKDTree``). Converged seeds are merged as scikit-learn does: sorted by
    the number of samples within h, a seed within h of a stronger one is dropped.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> x = np.concatenate([rng.normal(0, 0.3, (200, 2)), rng.normal(5, 0.3, (200, 2))])
    >>> result = mean_shift(x, bandwidth=1.0, bin_seeding=True)
    >>> np.round(np.sort(result.modes[:, 0]), 1) + 0.0
    array([0., 5.])
    """
    x = _samples(samples)
    h = check_bandwidth(bandwidth)
    k = get_kernel(kernel)
    k.shadow(np.zeros(1))  # raises for kernels without a shadow
    w = _weights(weights, len(x))
    if not (isinstance(max_iter, int) and max_iter >= 1):
        raise ValueError(f"max_iter must be a positive int; got {max_iter!r}")
    if seeds is None:
        seeds = bin_seeds(x, h) if bin_seeding else x
    current = _samples(seeds, "seeds").copy()
    if current.shape[1] != x.shape[1]:
        raise ValueError(f"seeds must have {x.shape[1]} columns like samples; got {current.shape[1]}")
    tree = cKDTree(x)
    reach = h * (k.support if np.isfinite(k.support) else GAUSSIAN_REACH)
    active = np.arange(len(current))
    alive = np.ones(len(current), bool)
    iterations = 0
    while len(active) and iterations < max_iter:
        rows, cols, distance = neighbour_pairs(tree, current[active], reach)
        g = k.shadow((distance / h) ** 2) * w[cols]
        total = np.bincount(rows, weights=g, minlength=len(active))
        empty = total <= 0
        alive[active[empty]] = False
        moved = np.zeros_like(current[active])
        for j in range(x.shape[1]):
            moved[:, j] = np.bincount(rows, weights=g * x[cols, j], minlength=len(active))
        new = np.where(empty[:, None], current[active], moved / np.where(empty, 1.0, total)[:, None])
        shift = np.linalg.norm(new - current[active], axis=1)
        current[active] = new
        iterations += 1
        active = active[(shift > tol * h) & ~empty]
    modes = current[alive]
    if len(modes) == 0:
        raise ValueError("no seed has samples within one bandwidth; increase bandwidth")
    # merge (scikit-learn's rule): strongest first, drop modes within h of a kept one
    strength = np.fromiter((len(v) for v in tree.query_ball_point(modes, h)), dtype=np.int64, count=len(modes))
    order = np.lexsort(tuple(modes[:, j] for j in range(modes.shape[1] - 1, -1, -1)) + (strength,))[::-1]
    modes = modes[order]
    keep = np.ones(len(modes), bool)
    mode_tree = cKDTree(modes)
    for i in range(len(modes)):
        if keep[i]:
            close = mode_tree.query_ball_point(modes[i], h)
            keep[close] = False
            keep[i] = True
    modes = modes[keep]
    labels = cKDTree(modes).query(x)[1]
    return MeanShiftResult(modes=modes, labels=labels.astype(np.int64), iterations=iterations)
