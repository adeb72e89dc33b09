"""Similarity of histograms (the measure mean-shift tracking maximises, REFERENCE.md sec. 4)."""

from __future__ import annotations

import numpy as np

__all__ = ["bhattacharyya"]


def bhattacharyya(p: np.ndarray, q: np.ndarray) -> float:
    """Bhattacharyya coefficient ``sum_u sqrt(p_u q_u)`` of two normalised histograms.

    Examples
    --------
    >>> bhattacharyya(np.array([0.5, 0.5]), np.array([0.5, 0.5]))
    1.0
    >>> bhattacharyya(np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    0.0
    """
    p, q = np.asarray(p, float), np.asarray(q, float)
    if p.shape != q.shape:
        raise ValueError(f"histograms must have the same shape; got {p.shape} and {q.shape}")
    return float(np.sqrt(p * q).sum())
