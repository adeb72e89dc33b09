"""Radially symmetric kernels ``K(x) = c_d k(||x||^2)`` and their shadows ``g = -k'``
(Comaniciu & Meer, "Mean shift: a robust approach toward feature space analysis", PAMI 2002,
sec. 2; REFERENCE.md sec. 4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["KERNELS", "Biweight", "Epanechnikov", "Gaussian", "Kernel", "Uniform", "get_kernel"]


def _unit_ball_volume(d: int) -> float:
    return math.pi ** (d / 2) / math.gamma(d / 2 + 1)


@dataclass(frozen=True)
class Kernel:
    """A kernel by its profile ``k(r)``, ``r = ||x||^2`` (x in bandwidth units).

    Subclasses define :meth:`profile`, :meth:`shadow` (``g(r) = -k'(r)``, up to a constant
    factor, which mean shift ignores) and :meth:`normalization` (``c_d`` with ``int K = 1`` in
    d dimensions). ``support`` is the radius beyond which k is 0 (inf for the Gaussian).
    """

    name = "kernel"
    support = 1.0

    def profile(self, r: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def shadow(self, r: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def normalization(self, d: int) -> float:
        raise NotImplementedError

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``K(x)`` for points x (..., d) in bandwidth units."""
        x = np.asarray(x, dtype=np.float64)
        return self.normalization(x.shape[-1]) * self.profile(np.einsum("...i,...i->...", x, x))


class Epanechnikov(Kernel):
    """``k(r) = 1 - r`` on ``r <= 1``; its shadow is the uniform kernel; ``c_d = (d + 2) / (2 V_d)``."""

    name = "epanechnikov"

    def profile(self, r):
        return np.where(r <= 1.0, 1.0 - r, 0.0)

    def shadow(self, r):
        return (r <= 1.0).astype(np.float64)

    def normalization(self, d):
        return (d + 2) / (2 * _unit_ball_volume(d))


class Uniform(Kernel):
    """``k(r) = 1`` on ``r <= 1``; ``c_d = 1 / V_d``. Its derivative is 0 inside: it has no
    shadow to climb with (mean shift with a uniform *shadow* is the Epanechnikov kernel)."""

    name = "uniform"

    def profile(self, r):
        return (r <= 1.0).astype(np.float64)

    def shadow(self, r):
        raise ValueError("the uniform kernel has no shadow (k' = 0 inside); for mean shift use 'epanechnikov', whose shadow is uniform")

    def normalization(self, d):
        return 1.0 / _unit_ball_volume(d)


class Gaussian(Kernel):
    """``k(r) = exp(-r / 2)``; shadow ∝ k; ``c_d = (2 pi)^(-d/2)``; unbounded support."""

    name = "gaussian"
    support = math.inf

    def profile(self, r):
        return np.exp(-0.5 * r)

    def shadow(self, r):
        return np.exp(-0.5 * r)

    def normalization(self, d):
        return (2 * math.pi) ** (-d / 2)


class Biweight(Kernel):
    """``k(r) = (1 - r)^2`` on ``r <= 1``; shadow ∝ ``1 - r``; ``c_d = (d + 2)(d + 4) / (8 V_d)``."""

    name = "biweight"

    def profile(self, r):
        return np.where(r <= 1.0, (1.0 - r) ** 2, 0.0)

    def shadow(self, r):
        return np.where(r <= 1.0, 1.0 - r, 0.0)

    def normalization(self, d):
        return (d + 2) * (d + 4) / (8 * _unit_ball_volume(d))


KERNELS: dict[str, Kernel] = {k.name: k for k in (Epanechnikov(), Uniform(), Gaussian(), Biweight())}


def get_kernel(kernel: str | Kernel) -> Kernel:
    """The kernel named ``kernel`` (or ``kernel`` itself); unknown names list the valid ones."""
    if isinstance(kernel, Kernel):
        return kernel
    try:
        return KERNELS[kernel]
    except (KeyError, TypeError):
        raise ValueError(f"kernel must be one of {sorted(KERNELS)} or a Kernel; got {kernel!r}") from None
