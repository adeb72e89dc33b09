"""Continuous Gaussian-process maps (``docs/REFERENCE.md`` sec. 6)."""

from kinetrack.mapping._covariance import (
    Covariance,
    Matern32,
    Matern52,
    Product,
    Scaled,
    SparseCovariance,
    SquaredExponential,
    Sum,
)
from kinetrack.mapping._gpc import GPClassifier
from kinetrack.mapping._gpr import GPRegressor
from kinetrack.mapping._grid import LogOddsGrid, SemanticGrid
from kinetrack.mapping._maps import MapRaster, OccupancyConfig, OccupancyMap, SemanticConfig, SemanticMap
from kinetrack.mapping._samples import LaserSamples, scans_to_samples
from kinetrack.mapping._sparse import SparseGP, fit_probit_squash, grid_inducing, probit_squash

__all__ = [
    "Covariance",
    "GPClassifier",
    "GPRegressor",
    "LaserSamples",
    "LogOddsGrid",
    "MapRaster",
    "Matern32",
    "Matern52",
    "OccupancyConfig",
    "OccupancyMap",
    "Product",
    "Scaled",
    "SemanticConfig",
    "SemanticGrid",
    "SemanticMap",
    "SparseCovariance",
    "SparseGP",
    "SquaredExponential",
    "Sum",
    "fit_probit_squash",
    "grid_inducing",
    "probit_squash",
    "scans_to_samples",
]
