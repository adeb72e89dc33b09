"""Continuous occupancy and semantic maps from local sparse GPs fused by a Bayesian committee
machine (REFERENCE.md sec. 6; Ghaffari, "Dense continuous robotic mapping"; O'Callaghan &
Ramos, "Gaussian process occupancy maps", IJRR 2012; Tresp, "A Bayesian committee machine",
Neural Computation 2000), the robust one with smooth tile weights (Deisenroth & Ng,
"Distributed Gaussian processes", ICML 2015)."""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import linalg, optimize, special
from scipy.spatial import cKDTree

from kinetrack._deprecation import config_from_settings
from kinetrack._files import atomic_path
from kinetrack.mapping._covariance import (
    Covariance,
    Matern32,
    Matern52,
    SparseCovariance,
    SquaredExponential,
    _as_points,
)
from kinetrack.mapping._gpr import cholesky
from kinetrack.mapping._sparse import (
    FitcFactor,
    FitcPrior,
    fit_probit_squash,
    fitc_factor,
    fitc_predict,
    fitc_prior,
    grid_inducing,
    grid_points,
    probit_squash,
)

__all__ = ["MapRaster", "OccupancyConfig", "OccupancyMap", "SemanticConfig", "SemanticMap"]

_KERNELS = {k.name: k for k in (SquaredExponential, Matern32, Matern52, SparseCovariance)}
_FORMAT = "kinetrack-gp-map/2"  # 2: the occupancy map became a Laplace classifier
_OFFSET = 1 << 30  # cell/tile indices in (-2^30, 2^30): keys fit in int64


def _tile_weight(u: np.ndarray, start: np.ndarray, size: float, blend: float) -> np.ndarray:
    """A tile's weight along one axis at coordinates ``u``, the tile covering ``[start, start +
    size)``: 1 inside it farther than ``blend`` from its ends, 0 farther than ``blend`` outside,
    a smoothstep ``3t² - 2t³`` across each end's band, so that the weights of adjacent tiles sum
    to 1 everywhere (a partition of unity, C1); the indicator of the tile when ``blend`` is 0.

    Examples
    --------
    >>> u = np.array([-0.2, -0.1, 0.0, 0.5, 1.0, 1.1])
    >>> [round(float(v), 3) for v in _tile_weight(u, np.zeros(6), 1.0, 0.1)]
    [0.0, 0.0, 0.5, 1.0, 0.5, 0.0]
    >>> float((_tile_weight(u, np.zeros(6), 1.0, 0.1) + _tile_weight(u, np.ones(6), 1.0, 0.1)
    ...        + _tile_weight(u, -np.ones(6), 1.0, 0.1)).min())
    1.0
    """
    if blend <= 0:
        return ((u >= start) & (u < start + size)).astype(np.float64)
    rise = np.clip((u - (start - blend)) / (2.0 * blend), 0.0, 1.0)
    fall = np.clip((start + size + blend - u) / (2.0 * blend), 0.0, 1.0)
    return rise * rise * (3.0 - 2.0 * rise) * fall * fall * (3.0 - 2.0 * fall)


def _keys(ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
    return (ix.astype(np.int64) + _OFFSET) * (1 << 31) + (iy.astype(np.int64) + _OFFSET)


def _unkey(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return key // (1 << 31) - _OFFSET, key % (1 << 31) - _OFFSET


@dataclass(frozen=True, eq=False)
class MapRaster:
    """A map rendered on a regular grid.

    Attributes
    ----------
    probability : ndarray, shape (H, W) or (H, W, K)
        Occupancy probability, or class probabilities (summing to 1 over the last axis).
    variance : ndarray, shape (H, W)
        Latent predictive variance (large where the map has no data).
    bounds : tuple (xmin, ymin, xmax, ymax)
        World extent; row 0 is ``ymin`` (flip vertically to draw north up).
    resolution : float
        Cell size in world units.
    """

    probability: np.ndarray
    variance: np.ndarray
    bounds: tuple[float, float, float, float]
    resolution: float


@dataclass(frozen=True, kw_only=True)
class _TilingConfig:
    """The settings both tiled maps have (documented in :class:`OccupancyConfig`), checked
    when a config is built, naming the setting."""

    kernel: Covariance | None = None
    tile_size: float = 1.0
    margin: float = 0.3
    inducing_spacing: float | None = None
    cell_size: float = 0.1
    optimize: bool = False

    def __post_init__(self) -> None:
        if self.kernel is not None and type(self.kernel).__name__ not in {c.__name__ for c in _KERNELS.values()}:
            raise TypeError(f"kernel must be one of {sorted(_KERNELS)} (a base covariance), got {self.kernel!r}")
        if self.inducing_spacing is not None and not (np.isfinite(self.inducing_spacing) and self.inducing_spacing > 0):
            raise ValueError(f"inducing_spacing must be a positive number or None, got {self.inducing_spacing!r}")
        for name in ("tile_size", "cell_size"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not 0 <= self.margin < self.tile_size:
            raise ValueError(f"margin must be in [0, tile_size), got {self.margin!r}")


@dataclass(frozen=True, kw_only=True)
class OccupancyConfig(_TilingConfig):
    """The settings of an :class:`OccupancyMap`.

    Parameters
    ----------
    kernel : Covariance, optional
        One of the base covariances of the latent log-odds; None:
        ``Matern52(length_scale=0.2, variance=6.0)`` (metres; chosen on the Intel benchmark's
        dense and sparse splits, see benchmarks/RESULTS.md).
    tile_size : float
        Side of the square tiles, each a local sparse GP (metres).
    margin : float
        Each tile also trains on the cells within this distance outside it, and predictions are
        fused across tiles within ``margin / 2`` of their borders. In ``[0, tile_size)``.
    inducing_spacing : float, optional
        Inducing points on a grid of this spacing, kept where there are data; None: a tile's
        cells are its inducing points (the exact GP of the tile).
    cell_size : float
        Samples within one cell of this size are pooled (mean position, label counts), which is
        what makes the cost grow with the mapped area rather than the number of samples.
    optimize : bool
        Choose the kernel's hyperparameters by the Laplace approximate marginal likelihood of
        the most populated tiles (L-BFGS-B) before fitting.
    tol : float
        The Newton iteration of each tile stops when no latent value moves by more than this...
    max_newton : int
        ... or after this many steps.

    Examples
    --------
    >>> OccupancyConfig(tile_size=2.0).margin
    0.3
    """

    tol: float = 1e-3
    max_newton: int = 30

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"tol must be a positive number, got {self.tol!r}")
        if not (isinstance(self.max_newton, (int, np.integer)) and not isinstance(self.max_newton, bool) and self.max_newton >= 1):
            raise ValueError(f"max_newton must be an integer >= 1, got {self.max_newton!r}")


@dataclass(frozen=True, kw_only=True)
class SemanticConfig(_TilingConfig):
    """The settings of a :class:`SemanticMap`.

    Parameters
    ----------
    kernel : Covariance, optional
        None: ``SquaredExponential(length_scale=0.2, variance=1.0)`` (metres).
    noise : float
        Noise variance of one ±1 sample; a cell pooling c samples gets ``noise / c``.
    tile_size, margin, inducing_spacing, cell_size
        As in :class:`OccupancyConfig`.
    optimize : bool
        Choose the kernel's hyperparameters and the noise by the marginal likelihood of the most
        populated tiles before fitting.

    Examples
    --------
    >>> SemanticConfig(noise=0.5).tile_size
    1.0
    """

    noise: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (np.isfinite(self.noise) and self.noise > 0):
            raise ValueError(f"noise must be a positive number, got {self.noise!r}")


class _TiledGPMap:
    """Shared engine: samples are pooled into cells (position mean, label counts), space is cut
    into square tiles, each tile is a FITC sparse GP (inducing points on a grid) over its cells
    plus a margin, and predictions of overlapping tiles are fused by the robust Bayesian
    committee machine, each tile weighted by a smooth partition of unity (:meth:`_latent`).
    Here the regression targets are ±1 one-vs-rest labels (a cell's mean label, with noise
    variance ``noise / count``), squashed to probabilities by the probabilistic least-squares
    link fitted on the FITC leave-one-out predictions; :class:`OccupancyMap` replaces the
    regression by a Laplace approximation (:meth:`_tile_factor`).
    """

    def __init__(
        self,
        *,
        n_labels: int,
        kernel: Covariance | None,
        noise: float,
        tile_size: float,
        margin: float,
        inducing_spacing: float,
        cell_size: float,
        optimize: bool = False,
        optimize_tiles: int = 8,
        jitter: float = 1e-6,
    ) -> None:
        self.kernel = kernel  # the settings come checked, from an OccupancyConfig or a SemanticConfig
        self.noise = None if noise is None else float(noise)
        self.tile_size = float(tile_size)
        self.margin = float(margin)
        self.inducing_spacing = None if inducing_spacing is None else float(inducing_spacing)
        self.cell_size = float(cell_size)
        self.jitter = float(jitter)
        self.optimize = bool(optimize)
        self.optimize_tiles = int(optimize_tiles)
        self._n_labels = n_labels
        self._reset()

    def _reset(self) -> None:
        self._cell_key = np.zeros(0, np.int64)
        self._cell_sum = np.zeros((0, 2))
        self._cell_counts = np.zeros((0, self._n_labels))
        self._reset_fit()

    def _reset_fit(self) -> None:
        """Forget what was fitted (tiles, squashing, prior, the hyperparameters: ``kernel_`` and
        ``noise_`` are the constructor's until ``fit`` optimises them), keeping the pooled cells."""
        self.kernel_, self.noise_ = self.kernel, self.noise
        self._tiles: dict[int, FitcFactor] = {}
        self.squash_ = np.tile([1.0, 0.0], (self._n_outputs, 1))
        self.prior_mean_ = np.zeros(self._n_outputs)
        self.timings_: dict[str, float] = {}

    # -- label conventions (overridden by the two maps) ------------------------------------
    @property
    def _n_outputs(self) -> int:
        return 1 if self._n_labels == 2 else self._n_labels

    def _targets(self, counts: np.ndarray) -> np.ndarray:
        frac = counts / counts.sum(1, keepdims=True)
        if self._n_labels == 2:
            return 2.0 * frac[:, 1:2] - 1.0
        return 2.0 * frac - 1.0

    def _prior_mean(self, total: np.ndarray) -> np.ndarray:
        """Constant prior mean (n_outputs,) from the label counts of all samples (n_labels,)."""
        return self._targets(total[None, :])[0]

    def _label_counts(self, labels: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    # -- data ----------------------------------------------------------------------------------
    def _merge(self, points, labels) -> np.ndarray:
        """Pool samples into cells; returns the keys of the cells that changed."""
        points = _as_points(points, "points")
        if points.shape[1] != 2:
            raise ValueError(f"points must have shape (n, 2), got {points.shape}")
        counts = self._label_counts(np.asarray(labels), len(points))
        c = self.cell_size
        key = _keys(np.floor(points[:, 0] / c), np.floor(points[:, 1] / c))
        keys = np.concatenate([self._cell_key, key])
        sums = np.concatenate([self._cell_sum, points])
        cnts = np.concatenate([self._cell_counts, counts])
        ukey, inverse = np.unique(keys, return_inverse=True)
        inverse = inverse.ravel()
        self._cell_sum = np.stack([np.bincount(inverse, sums[:, j], len(ukey)) for j in range(2)], 1)
        self._cell_counts = np.stack([np.bincount(inverse, cnts[:, j], len(ukey)) for j in range(cnts.shape[1])], 1)
        self._cell_key = ukey
        return np.unique(key)

    def _cells(self):
        n = self._cell_counts.sum(1)
        return self._cell_sum / n[:, None], n

    def _tiles_of_cells(self, xy: np.ndarray):
        """(cell index, tile key) pairs: each cell belongs to every tile whose core + margin
        holds it."""
        T, m = self.tile_size, self.margin
        lo = np.floor((xy - m) / T).astype(np.int64)
        hi = np.floor((xy + m) / T).astype(np.int64)
        cells, tiles = [], []
        for dx in (0, 1):
            for dy in (0, 1):
                tx, ty = lo[:, 0] + dx, lo[:, 1] + dy
                ok = (tx <= hi[:, 0]) & (ty <= hi[:, 1])
                cells.append(np.flatnonzero(ok))
                tiles.append(_keys(tx[ok], ty[ok]))
        return np.concatenate(cells), np.concatenate(tiles)

    def _tile_groups(self):
        """Pooled cells (centroids, sample counts) and, per tile key, the indices of the cells
        it trains on (its core plus the margin)."""
        xy, n = self._cells()
        cell_idx, tile_key = self._tiles_of_cells(xy)
        order = np.argsort(tile_key, kind="stable")
        cell_idx, tile_key = cell_idx[order], tile_key[order]
        ukeys, starts = np.unique(tile_key, return_index=True)
        groups = [(int(k), cell_idx[a:b]) for k, a, b in zip(ukeys, starts, np.r_[starts[1:], len(tile_key)])]
        return xy, n, groups

    def _fit_tiles(self, which: np.ndarray | None, *, warm: bool = False) -> None:
        """(Re)fit the tiles with keys in ``which`` (all when None); ``warm`` starts an iterative
        fit from the tile's previous solution."""
        xy, _, groups = self._tile_groups()
        wanted = None if which is None else set(np.asarray(which).tolist())
        for key, idx in groups:
            if wanted is None or key in wanted:
                old = self._tiles.get(key) if warm else None
                start = None if old is None else self.kernel_(xy[idx], old.Z) @ old.beta + self.prior_mean_  # its mean
                self._tiles[key] = self._tile_factor(self.kernel_, self.noise_, key, xy[idx], self._cell_counts[idx], start)[0]

    def _inducing(self, key: int, xy: np.ndarray) -> np.ndarray:
        """Inducing inputs of tile ``key`` with cells at xy: the cells themselves (FITC is then
        the exact GP of the pooled data) or the grid points near them."""
        s = self.inducing_spacing
        if s is None:
            return xy
        tx, ty = _unkey(np.array([key]))
        T, m = self.tile_size, self.margin
        Z = grid_inducing((tx[0] * T - m, ty[0] * T - m, (tx[0] + 1) * T + m, (ty[0] + 1) * T + m), s)
        near = cKDTree(xy).query(Z, distance_upper_bound=1.5 * s)[0] < np.inf
        return Z[near] if near.any() else Z[:1]

    def _tile_factor(self, kernel, noise, key: int, xy, counts, start=None) -> tuple[FitcFactor, float]:
        """The local GP of tile ``key`` over its cells (centroids xy, label counts) and its log
        marginal likelihood. Here: regression on the ±1 targets with noise ``noise / count``;
        ``start`` (a previous solution: the latent mean at xy, prior mean included) is for
        iterative fits and unused."""
        y = self._targets(counts) - self.prior_mean_
        factor = fitc_factor(kernel, xy, y, self._inducing(key, xy), noise / counts.sum(1), jitter=self.jitter)
        return factor, factor.log_marginal_likelihood

    def _optimize_hyperparameters(self) -> None:
        """Maximise the summed log marginal likelihood of the tiles holding the most cells over
        the log length scale, log variance (and log noise where the map has one): L-BFGS-B,
        finite differences, from the constructor's ``kernel`` and ``noise``; the result goes to
        ``kernel_`` and ``noise_`` (the constructor's arguments are never overwritten)."""
        xy, _, groups = self._tile_groups()
        groups = sorted(groups, key=lambda g: len(g[1]), reverse=True)[: self.optimize_tiles]
        total_cells = max(1, sum(len(idx) for _, idx in groups))
        kernel0, has_noise = self.kernel, self.noise is not None
        nk = len(kernel0.theta)

        def objective(theta):
            kernel = kernel0.with_theta(theta[:nk])
            noise = math.exp(theta[nk]) if has_noise else None
            total = 0.0
            for key, idx in groups:
                try:
                    total += self._tile_factor(kernel, noise, key, xy[idx], self._cell_counts[idx])[1]
                except ValueError:
                    return 1e25
            return -total / total_cells

        bounds = np.vstack([kernel0.bounds, [math.log(1e-3), math.log(1e2)]])[: nk + has_noise]
        bounds[: nk - 1] = np.clip(bounds[: nk - 1], math.log(0.2 * self.cell_size), math.log(self.tile_size))
        x0 = np.r_[kernel0.theta, math.log(self.noise)] if has_noise else np.asarray(kernel0.theta, float)
        x0 = np.clip(x0, bounds[:, 0], bounds[:, 1])
        res = optimize.minimize(objective, x0, method="L-BFGS-B", bounds=bounds, options={"maxiter": 50})
        self.kernel_ = kernel0.with_theta(res.x[:nk])
        if has_noise:
            self.noise_ = float(math.exp(res.x[nk]))

    def _calibrate(self, max_cells: int = 200_000, rng=0) -> None:
        """Fit the squashing (a, b) per output on leave-one-out predictions of each tile's core
        cells (GPML sec. 6.5)."""
        T = self.tile_size
        means, vars_, counts = [], [], []
        xy, _, groups = self._tile_groups()
        cell_tile = _keys(np.floor(xy[:, 0] / T), np.floor(xy[:, 1] / T))
        for key, idx in groups:
            core = cell_tile[idx] == key
            f = self._tiles[key]
            means.append(f.loo_mean[core] + self.prior_mean_)
            vars_.append(f.loo_var[core] - f.noise[core])  # LOO variance of the latent
            counts.append(self._cell_counts[idx[core]])
        mean, var, cnt = np.concatenate(means), np.concatenate(vars_), np.concatenate(counts)
        if len(mean) > max_cells:
            pick = np.random.default_rng(rng).choice(len(mean), max_cells, replace=False)
            mean, var, cnt = mean[pick], var[pick], cnt[pick]
        squash = []
        for k in range(self._n_outputs):
            pos = cnt[:, 1] if self._n_labels == 2 else cnt[:, k]
            neg = cnt.sum(1) - pos
            mk = np.r_[mean[:, k], mean[:, k]]
            vk = np.r_[var, var]
            squash.append(
                fit_probit_squash(mk, np.maximum(vk, 0.0), np.r_[np.ones(len(pos)), -np.ones(len(neg))], np.r_[pos, neg])
            )
        self.squash_ = np.array(squash)

    # -- public API ------------------------------------------------------------------------
    def fit(self, points=None, labels=None):
        """Build the map from points (n, 2) and labels (n,): bool (True = occupied) for an
        occupancy map, integers in ``[0, n_classes)`` for a semantic map.

        Without arguments, fit the samples pooled so far by :meth:`add` (a stream that
        gathers samples for a long time keeps only its cells: memory grows with the area).

        Returns
        -------
        map
            Itself, fitted (``kernel_``, ``noise_``, ``squash_``, ``prior_mean_`` set).
        """
        t0 = time.perf_counter()
        if (points is None) != (labels is None):
            raise ValueError("give both points and labels, or neither (to fit what add() pooled)")
        if points is not None:
            self._reset()
            self._merge(points, labels)
        else:
            self._reset_fit()
        if len(self._cell_key) == 0:
            raise ValueError("points must hold at least one sample")
        # constant prior mean: the sample-weighted mean label, so that unexplored space reverts
        # to the base rate (mostly free) rather than to "unknown" at p = 1/2
        self.prior_mean_ = self._prior_mean(self._cell_counts.sum(0))
        t1 = time.perf_counter()
        if self.optimize:
            self._optimize_hyperparameters()
        t15 = time.perf_counter()
        self._fit_tiles(None)
        t2 = time.perf_counter()
        self._calibrate()
        self.timings_ = {"pool": t1 - t0, "optimize": t15 - t1, "tiles": t2 - t15, "calibrate": time.perf_counter() - t2}
        return self

    def add(self, points, labels) -> None:
        """Pool samples (as for :meth:`fit`) into the map's cells without fitting anything;
        :meth:`fit` with no arguments then fits them."""
        self._merge(points, labels)

    def update(self, points, labels):
        """Add samples (as for :meth:`fit`), refitting only the tiles they touch.

        Returns
        -------
        map
            Itself, with the tiles the samples touch refitted.
        """
        if not self._tiles:
            return self.fit(points, labels)
        changed = self._merge(points, labels)
        cx, cy = _unkey(changed)
        c = self.cell_size
        centres = np.column_stack([(cx + 0.5) * c, (cy + 0.5) * c])
        _, tiles = self._tiles_of_cells(centres)
        self._fit_tiles(np.unique(tiles), warm=True)
        return self

    @property
    def n_tiles(self) -> int:
        """How many local GPs the map holds."""
        return len(self._tiles)

    @property
    def n_cells(self) -> int:
        """How many pooled sample cells the map holds."""
        return len(self._cell_key)

    def _latent(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Fused latent mean (q, k) and variance (q,): the robust Bayesian committee machine
        (Deisenroth & Ng, "Distributed Gaussian processes", ICML 2015) of the tiles around each
        point, ``1/σ² = Σ β_k/σ_k² + (1 - Σ β_k)/σ₀²`` and ``μ = σ² Σ β_k μ_k/σ_k²`` (σ₀² the
        prior's variance, μ about the prior mean), with ``β_k`` a smooth partition of unity over
        the tiles (:func:`_tile_weight`): 1 in a tile's core, falling to 0 across the band of
        ``margin / 2`` either side of its border while its neighbour's rises; a tile with no
        data leaves its share to the prior. Inside a core this is the tile's own prediction.
        The plain committee (Tresp 2000, before 2026-12-25) summed the precisions of the two or
        four tiles in a band less the prior's counted once too often: the tiles share the band's
        cells (each trains on its margin), so it counted them twice, and the number of experts
        jumped at the band's edges. Its variance showed the tile grid: on the Intel benchmark
        the log variance's step across a band's edge was 3.55x (dense split) and 4.26x (sparse)
        its step elsewhere, 0.97x with these weights (benchmarks/mapping.py, ``_tile_seams``),
        and AUC / NLL went from 0.9800 / 0.1067 to 0.9802 / 0.1066 (dense), from 0.9374 /
        0.1849 to 0.9394 / 0.1773 (sparse); the semantic map's NLL from 0.5802 to 0.5809."""
        if not self._tiles:
            raise RuntimeError(f"{type(self).__name__} is not fitted yet: call fit(points, labels) first")
        q = _as_points(points, "points")
        if q.shape[1] != 2:
            raise ValueError(f"points must have shape (n, 2), got {q.shape}")
        T, blend = self.tile_size, 0.5 * self.margin
        prior = float(self.kernel_.diag(np.zeros((1, 2)))[0])
        prec = np.zeros(len(q))
        wmean = np.zeros((len(q), self._n_outputs))
        share = np.zeros(len(q))  # the tiles' weights that have data
        base = np.floor(q / T).astype(np.int64)
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                tx, ty = base[:, 0] + dx, base[:, 1] + dy
                beta = _tile_weight(q[:, 0], tx * T, T, blend) * _tile_weight(q[:, 1], ty * T, T, blend)
                inside = beta > 0
                if not inside.any():
                    continue
                keys = _keys(tx[inside], ty[inside])
                rows = np.flatnonzero(inside)
                order = np.argsort(keys, kind="stable")
                keys, rows = keys[order], rows[order]
                ukeys, starts = np.unique(keys, return_index=True)
                ends = np.r_[starts[1:], len(keys)]
                for key, a, b in zip(ukeys, starts, ends):
                    factor = self._tiles.get(int(key))
                    if factor is None:
                        continue
                    r = rows[a:b]
                    mean, var = fitc_predict(self.kernel_, factor, q[r])
                    w = beta[r]
                    prec[r] += w / var
                    wmean[r] += mean * (w / var)[:, None]
                    share[r] += w
        prec = np.maximum(prec + np.clip(1.0 - share, 0.0, 1.0) / prior, 1.0 / prior)
        var = 1.0 / prec
        mean = wmean * var[:, None] + self.prior_mean_
        return mean, var

    def _squashed(self, mean, var):
        a, b = self.squash_[:, 0], self.squash_[:, 1]
        return probit_squash(mean, var[:, None], a[None, :], b[None, :])

    def render(self, bounds=None, resolution: float = 0.05) -> MapRaster:
        """The map on a grid of cell size ``resolution`` over ``bounds`` (the data's by default):
        probability (H, W) for occupancy or (H, W, n_classes), variance (H, W)."""
        bounds = tuple(float(b) for b in (self.bounds if bounds is None else bounds))
        pts, shape = grid_points(bounds, resolution)
        p, v = self.predict(pts)
        return MapRaster(p.reshape(*shape, *p.shape[1:]), v.reshape(shape), bounds, float(resolution))

    def predict(self, points):  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Extent of the mapped samples (xmin, ymin, xmax, ymax)."""
        xy, _ = self._cells()
        if len(xy) == 0:
            raise RuntimeError("the map holds no data")
        lo, hi = xy.min(0), xy.max(0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    # -- persistence -----------------------------------------------------------------------
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the map to ``.npz`` (no pickle): settings, the fitted hyperparameters
        (``kernel_``, ``noise_``: the loaded map's ``kernel`` and ``noise``), pooled cells and
        the squashing; the local GPs are refitted from the cells by :meth:`load`."""
        path = Path(path)
        meta = {
            **{k: getattr(self, k) for k in ("tol", "max_newton") if hasattr(self, k)},
            "format": _FORMAT,
            "kind": type(self).__name__,
            "kernel": self.kernel.name,
            "n_labels": self._n_labels,
            "noise": self.noise_,
            "tile_size": self.tile_size,
            "margin": self.margin,
            "inducing_spacing": self.inducing_spacing,
            "cell_size": self.cell_size,
            "jitter": self.jitter,
        }
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                meta=np.array(json.dumps(meta)),
                kernel_theta=self.kernel_.theta,
                cell_key=self._cell_key,
                cell_sum=self._cell_sum,
                cell_counts=self._cell_counts,
                squash=self.squash_,
                prior_mean=self.prior_mean_,
            )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]):
        """Read a map written by :meth:`save` and refit its local GPs."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"map file not found: {path}")
        with np.load(path, allow_pickle=False) as data:
            try:
                meta = json.loads(str(data["meta"]))
            except KeyError:
                raise ValueError(f"{path} is not a Kinetrack map (no 'meta' entry)") from None
            if meta.get("format") != _FORMAT or meta.get("kind") != cls.__name__:
                raise ValueError(f"{path} holds a {meta.get('kind')!r} ({meta.get('format')}), not a {cls.__name__} ({_FORMAT})")
            theta = np.asarray(data["kernel_theta"], dtype=np.float64)
            ls = np.exp(theta[:-1])
            kernel = _KERNELS[meta["kernel"]](ls if ls.size > 1 else float(ls[0]), float(np.exp(theta[-1])))
            arrays = {k: data[k] for k in ("cell_key", "cell_sum", "cell_counts", "squash", "prior_mean")}
        obj = cls._from_meta(meta, kernel)
        obj._cell_key, obj._cell_sum, obj._cell_counts = arrays["cell_key"], arrays["cell_sum"], arrays["cell_counts"]
        obj.prior_mean_ = arrays["prior_mean"]
        obj._fit_tiles(None)
        obj.squash_ = arrays["squash"]
        return obj


def _exact_mode_step(prior: FitcPrior, jitter: float):
    """The Newton step of a tile whose inducing inputs are its cells (FITC is then the exact
    GP): ``f = K (K + Λ)⁻¹ z`` for pseudo-targets z with noise variances Λ = 1/W, in GPML
    Alg. 3.1's form ``B = I + W½ K W½``: one Cholesky of B per step, O(n³/3), where the FITC
    factor costs some 2 n³ (the system ``I + V Λ⁻¹ Vᵀ``, its Cholesky and the leave-one-out
    solve). K carries the prior's jitter, so the steps are the FITC
    regression's to the jitter; only the last step's FITC factor is formed
    (:meth:`OccupancyMap._tile_factor`)."""
    K = prior.Kmn.copy()  # K(X, X): the inducing inputs are X
    K[np.diag_indices_from(K)] += jitter * max(1.0, float(np.mean(np.diag(K))))  # as fitc_prior's K_mm

    def step(z: np.ndarray, noise: np.ndarray) -> np.ndarray:
        s = 1.0 / np.sqrt(noise)
        B = s[:, None] * K * s[None, :]
        B[np.diag_indices_from(B)] += 1.0
        L = cholesky(B, what="the Laplace system I + W½ K W½")
        alpha = s * linalg.cho_solve((L, True), s * z, check_finite=False)
        return K @ alpha

    return step


class OccupancyMap(_TiledGPMap):
    """A continuous occupancy map: ``p(occupied | x)`` anywhere, with its uncertainty.

    A GP classifier by the Laplace approximation (GPML sec. 3.4), made local and sparse: each
    tile's latent log-odds ``f`` has a GP prior (constant mean: the log-odds of all samples) and
    each pooled cell a binomial likelihood ``σ(f)^occupied σ(-f)^free`` with its sample counts.
    The mode is found by Newton steps (IRLS), each a FITC regression on the pseudo-targets
    ``z = f + W⁻¹ ∇log p`` with noise ``W⁻¹``, ``W = n σ(f) σ(-f)``, started from each cell's
    empirical log-odds and stopped when ``f`` moves by less than ``tol``; at the mode that
    regression's posterior *is* the Laplace posterior, so tiles fuse by the committee machine
    as any GP regression does. ``p = Φ((a μ + b) / √(1 + a² σ²))`` with (a, b) fitted on the
    leave-one-out predictions of the cells (``a = √(π/8), b = 0`` is the usual probit
    approximation of the averaged logistic).

    Parameters
    ----------
    config : OccupancyConfig, optional
        Its settings (the defaults when None). The flat keywords of before
        (``OccupancyMap(tile_size=2.0)``) still work for one release, with a
        ``DeprecationWarning``.

    Attributes
    ----------
    kernel_ : Covariance
        The covariance the tiles were fitted with: ``kernel``, or with ``optimize`` the one
        ``fit`` chose (``kernel`` itself is never overwritten).
    noise_ : float or None
        Likewise for ``noise``.
    squash_ : ndarray, shape (outputs, 2)
        The (a, b) of the probability link, per output.
    prior_mean_ : ndarray, shape (outputs,)

    Notes
    -----
    ``fit`` costs O(A) in the mapped area A: at most ``((tile + 2 margin) / cell)²`` cells and
    ``((tile + 2 margin) / spacing)²`` inducing points per tile, a few Newton steps each, and
    one tile per ``tile²`` of mapped area. ``update`` pools the new samples and refits only the
    tiles they touch, each Newton iteration started from the tile's previous mode. The
    squashing (a, b) is fitted at ``fit`` and kept by ``update``.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> pts = rng.uniform(0, 4, (2000, 2))
    >>> occ = pts[:, 0] > 3.0                      # a thick wall beyond x = 3
    >>> m = OccupancyMap(OccupancyConfig(tile_size=2.0)).fit(pts, occ)
    >>> p, v = m.predict(np.array([[1.0, 2.0], [3.5, 2.0], [20.0, 20.0]]))
    >>> bool(p[0] < 0.2), bool(p[1] > 0.8), bool(v[2] > v[0])
    (True, True, True)
    """

    def __init__(self, config: OccupancyConfig | None = None, **settings: Any) -> None:
        config = self.config = config_from_settings(OccupancyConfig, config, settings, "OccupancyMap")
        self.tol = float(config.tol)
        self.max_newton = int(config.max_newton)
        super().__init__(
            n_labels=2,
            kernel=config.kernel if config.kernel is not None else Matern52(length_scale=0.2, variance=6.0),
            noise=None,
            tile_size=config.tile_size,
            margin=config.margin,
            inducing_spacing=config.inducing_spacing,
            cell_size=config.cell_size,
            optimize=config.optimize,
        )

    def _reset_fit(self) -> None:
        super()._reset_fit()
        self.squash_ = np.array([[math.sqrt(math.pi / 8.0), 0.0]])

    @classmethod
    def _from_meta(cls, meta, kernel):
        return cls(
            OccupancyConfig(
                kernel=kernel,
                tile_size=meta["tile_size"],
                margin=meta["margin"],
                inducing_spacing=meta["inducing_spacing"],
                cell_size=meta["cell_size"],
                tol=meta.get("tol", 1e-3),
                max_newton=meta.get("max_newton", 30),
            )
        )

    def _prior_mean(self, total):
        # the log-odds of all samples (half a pseudo-count each way: defined with one label only)
        return np.array([math.log((total[1] + 0.5) / (total[0] + 0.5))])

    def _tile_factor(self, kernel, noise, key, xy, counts, start=None):
        """Laplace approximation of the tile's binomial GP classifier by IRLS; returns the FITC
        factor of the final pseudo-regression and the approximate log marginal likelihood
        (GPML eq. 3.32, written through that regression's Gaussian evidence)."""
        occ, n = counts[:, 1], counts.sum(1)
        Z = self._inducing(key, xy)
        prior = fitc_prior(kernel, xy, Z, jitter=self.jitter)  # the same at every Newton step
        m0 = float(self.prior_mean_[0])

        def regression(z, noise):
            factor = fitc_factor(kernel, xy, z, Z, noise, jitter=self.jitter, prior=prior)
            return factor, (prior.Kmn.T @ factor.beta)[:, 0]

        step_mode = (lambda z, noise: regression(z, noise)[1]) if Z is not xy else _exact_mode_step(prior, self.jitter)
        if start is None:
            # first step: each cell's empirical log-odds with its delta-method variance
            f = step_mode(np.log((occ + 0.5) / (n - occ + 0.5)) - m0, 1.0 / (occ + 0.5) + 1.0 / (n - occ + 0.5))
        else:
            f = np.asarray(start, np.float64).reshape(len(xy)) - m0
        for _ in range(self.max_newton):
            p = special.expit(f + m0)
            W = np.maximum(n * p * (1.0 - p), 1e-6)
            z = f + (occ - n * p) / W
            f_new = step_mode(z, 1.0 / W)
            step = float(np.max(np.abs(f_new - f), initial=0.0))
            f = f_new
            if step < self.tol:
                break
        factor, f = regression(z, 1.0 / W)  # the FITC factor (what prediction needs) of the last step
        log_lik = float(np.sum(occ * special.log_expit(f + m0) + (n - occ) * special.log_expit(-(f + m0))))
        lml = factor.log_marginal_likelihood + log_lik + 0.5 * float(np.sum(W * (z - f) ** 2 + np.log(2.0 * math.pi / W)))
        return factor, lml

    def _label_counts(self, labels, n):
        if labels.shape != (n,):
            raise ValueError(f"labels must have shape ({n},) to match points, got {labels.shape}")
        if labels.dtype != bool:
            values = np.unique(labels)
            if not set(values.tolist()) <= {0, 1}:
                raise ValueError(f"labels must be bool or 0/1 (occupied), got values {values[:5].tolist()}")
        occ = labels.astype(bool)
        return np.column_stack([~occ, occ]).astype(np.float64)

    def predict(self, points):
        """Occupancy probability (q,) and latent variance (q,) at points (q, 2).

        Returns
        -------
        probability : ndarray, shape (q,)
        variance : ndarray, shape (q,)
        """
        mean, var = self._latent(points)
        return self._squashed(mean, var)[:, 0], var


class SemanticMap(_TiledGPMap):
    """A continuous semantic map over ``n_classes`` classes: one-vs-rest GP regressions on ±1
    labels sharing one factorisation per tile, squashed and normalised to class probabilities.

    The regression (not a Laplace approximation as in :class:`OccupancyMap`) lets one
    factorisation per tile serve every class: the noise of a cell is ``noise / count`` whatever
    the class.

    Parameters
    ----------
    n_classes : int
    config : SemanticConfig, optional
        Its settings (the defaults when None). The flat keywords of before
        (``SemanticMap(3, noise=0.5)``) still work for one release, with a
        ``DeprecationWarning``.

    Labels are integers in ``[0, n_classes)``.

    Attributes
    ----------
    kernel_ : Covariance
        The covariance the tiles were fitted with: ``kernel``, or with ``optimize`` the one
        ``fit`` chose (``kernel`` itself is never overwritten).
    noise_ : float or None
        Likewise for ``noise``.
    squash_ : ndarray, shape (outputs, 2)
        The (a, b) of the probability link, per output.
    prior_mean_ : ndarray, shape (outputs,)

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> pts = rng.uniform(0, 3, (1500, 2))
    >>> m = SemanticMap(3).fit(pts, np.digitize(pts[:, 0], [1.0, 2.0]))
    >>> p, v = m.predict(np.array([[0.5, 1.5], [2.5, 1.5]]))
    >>> p.argmax(1).tolist(), bool(np.allclose(p.sum(1), 1))
    ([0, 2], True)
    """

    def __init__(self, n_classes: int, config: SemanticConfig | None = None, **settings: Any) -> None:
        if not (isinstance(n_classes, (int, np.integer)) and n_classes >= 2):
            raise ValueError(f"n_classes must be an integer >= 2, got {n_classes!r}")
        config = self.config = config_from_settings(SemanticConfig, config, settings, "SemanticMap")
        self.n_classes = int(n_classes)
        super().__init__(
            n_labels=self.n_classes,
            kernel=config.kernel if config.kernel is not None else SquaredExponential(length_scale=0.2, variance=1.0),
            noise=config.noise,
            tile_size=config.tile_size,
            margin=config.margin,
            inducing_spacing=config.inducing_spacing,
            cell_size=config.cell_size,
            optimize=config.optimize,
        )

    @property
    def _n_outputs(self) -> int:
        return self.n_classes

    @classmethod
    def _from_meta(cls, meta, kernel):
        return cls(
            int(meta["n_labels"]),
            SemanticConfig(
                kernel=kernel,
                noise=meta["noise"],
                tile_size=meta["tile_size"],
                margin=meta["margin"],
                inducing_spacing=meta["inducing_spacing"],
                cell_size=meta["cell_size"],
            ),
        )

    def _label_counts(self, labels, n):
        if labels.shape != (n,):
            raise ValueError(f"labels must have shape ({n},) to match points, got {labels.shape}")
        if not np.issubdtype(labels.dtype, np.integer) or labels.min(initial=0) < 0 or labels.max(initial=0) >= self.n_classes:
            raise ValueError(f"labels must be integers in [0, {self.n_classes}), got {np.unique(labels)[:8].tolist()}")
        return np.eye(self.n_classes)[labels]

    def predict(self, points):
        """Class probabilities (q, n_classes), rows summing to 1, and latent variance (q,).

        Returns
        -------
        probability : ndarray, shape (q, n_classes)
        variance : ndarray, shape (q,)
        """
        mean, var = self._latent(points)
        p = self._squashed(mean, var)
        return p / p.sum(1, keepdims=True), var
