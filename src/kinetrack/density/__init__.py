"""Kernel density estimation and mean shift (``docs/REFERENCE.md`` sec. 4).

Kernels are small objects with a profile ``k``, its shadow ``g = -k'`` and the normalisation
``c_d``; :func:`kde` evaluates densities, :func:`mean_shift` climbs them to their modes.
The appearance trackers built on them live in :mod:`kinetrack.tracking`.
"""

from kinetrack.density._kde import estimate_bandwidth, kde, scott_bandwidth, silverman_bandwidth
from kinetrack.density._kernels import (
    KERNELS,
    Biweight,
    Epanechnikov,
    Gaussian,
    Kernel,
    Uniform,
    get_kernel,
)
from kinetrack.density._meanshift import MeanShiftResult, bin_seeds, mean_shift
from kinetrack.density._similarity import bhattacharyya

__all__ = [
    "KERNELS",
    "Biweight",
    "Epanechnikov",
    "Gaussian",
    "Kernel",
    "MeanShiftResult",
    "Uniform",
    "bhattacharyya",
    "bin_seeds",
    "estimate_bandwidth",
    "get_kernel",
    "kde",
    "mean_shift",
    "scott_bandwidth",
    "silverman_bandwidth",
]
