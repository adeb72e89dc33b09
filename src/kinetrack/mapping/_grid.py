"""Grid baselines with the maps' ``predict`` / ``render`` interface: the log-odds occupancy
grid (Thrun, Burgard & Fox, *Probabilistic Robotics*, ch. 9, inverse sensor model along each
ray) and a per-cell majority-vote semantic grid."""

from __future__ import annotations

import numpy as np
from scipy import special

from kinetrack.mapping._covariance import _as_points
from kinetrack.mapping._maps import MapRaster
from kinetrack.mapping._sparse import grid_points

__all__ = ["LogOddsGrid", "SemanticGrid"]


class _Grid:
    def __init__(self, resolution: float) -> None:
        if not (np.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be a positive number, got {resolution!r}")
        self.resolution = float(resolution)
        self._origin = None

    def _allocate(self, pts: np.ndarray, depth: int) -> None:
        r = self.resolution
        lo = np.floor(pts.min(0) / r) - 2
        hi = np.floor(pts.max(0) / r) + 3
        self._origin = lo * r
        self._shape = (int(hi[1] - lo[1]), int(hi[0] - lo[0]))
        self._data = np.zeros((*self._shape, depth))

    def _cells(self, pts: np.ndarray):
        ij = np.floor((pts - self._origin) / self.resolution).astype(np.int64)
        inside = (ij[:, 0] >= 0) & (ij[:, 1] >= 0) & (ij[:, 0] < self._shape[1]) & (ij[:, 1] < self._shape[0])
        return ij[:, 1], ij[:, 0], inside

    def _check(self, points):
        if self._origin is None:
            raise RuntimeError(f"{type(self).__name__} is not fitted yet")
        q = _as_points(points, "points")
        if q.shape[1] != 2:
            raise ValueError(f"points must have shape (n, 2), got {q.shape}")
        return q

    @property
    def bounds(self):
        h, w = self._shape
        x0, y0 = self._origin
        return (float(x0), float(y0), float(x0 + w * self.resolution), float(y0 + h * self.resolution))

    def render(self, bounds=None, resolution: float | None = None) -> MapRaster:
        """The grid sampled at cell centres of ``resolution`` (its own by default)."""
        res = self.resolution if resolution is None else float(resolution)
        bounds = tuple(float(b) for b in (self.bounds if bounds is None else bounds))
        pts, shape = grid_points(bounds, res)
        p, v = self.predict(pts)
        return MapRaster(p.reshape(*shape, *p.shape[1:]), v.reshape(shape), bounds, res)


class LogOddsGrid(_Grid):
    """Occupancy grid by log-odds accumulation of an inverse sensor model.

    Parameters
    ----------
    resolution : float
        Cell size (metres).
    l_occupied, l_free : float
        Log-odds added to the endpoint's cell and to each cell a ray passes through.
    l_clamp : float
        Log-odds are clamped to ``[-l_clamp, l_clamp]``.

    Examples
    --------
    >>> import numpy as np
    >>> g = LogOddsGrid(resolution=0.1).integrate(np.zeros((1, 2)), np.array([[1.0, 0.05]]))
    >>> p, _ = g.predict(np.array([[0.5, 0.05], [1.0, 0.05], [3.0, 3.0]]))
    >>> [round(float(x), 2) for x in p]
    [0.4, 0.7, 0.5]
    """

    def __init__(self, *, resolution: float = 0.1, l_occupied: float = 0.85, l_free: float = -0.4, l_clamp: float = 10.0) -> None:
        super().__init__(resolution)
        self.l_occupied, self.l_free, self.l_clamp = float(l_occupied), float(l_free), float(l_clamp)

    def integrate(self, origins, endpoints, *, chunk: int = 20_000) -> LogOddsGrid:
        """Integrate rays from origins (n, 2) to endpoints (n, 2): every cell a ray crosses
        (sampled at a quarter cell) gets ``l_free`` once, the endpoint's cell ``l_occupied``."""
        origins = _as_points(origins, "origins")
        endpoints = _as_points(endpoints, "endpoints")
        if origins.shape != endpoints.shape or origins.shape[1] != 2:
            raise ValueError(f"origins and endpoints must both have shape (n, 2), got {origins.shape} and {endpoints.shape}")
        if self._origin is None:
            self._allocate(np.vstack([origins, endpoints]), 1)
        L = self._data[..., 0]
        step = self.resolution / 4
        h, w = self._shape
        for s in range(0, len(origins), chunk):
            o, e = origins[s : s + chunk], endpoints[s : s + chunk]
            length = np.hypot(*(e - o).T)
            n = np.maximum(np.ceil(length / step).astype(np.int64), 1)
            ray = np.repeat(np.arange(len(o)), n)
            k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
            t = (k / n[ray])[:, None]
            pts = o[ray] + t * (e[ray] - o[ray])
            r, c, inside = self._cells(pts)
            er, ec, _ = self._cells(e)
            free = inside & ~((r == er[ray]) & (c == ec[ray]))
            key = np.unique((ray[free] * h + r[free]) * w + c[free])  # once per ray and cell
            cell = key % (h * w)
            np.add.at(L.reshape(-1), cell, self.l_free)
            er, ec, ok = self._cells(e)
            np.add.at(L, (er[ok], ec[ok]), self.l_occupied)
        np.clip(L, -self.l_clamp, self.l_clamp, out=L)
        return self

    def predict(self, points):
        """Occupancy probability (q,) and its Bernoulli variance p(1 - p) (q,); 0.5 outside.

        Returns
        -------
        probability : ndarray, shape (q,)
        variance : ndarray, shape (q,)
        """
        q = self._check(points)
        r, c, inside = self._cells(q)
        L = np.zeros(len(q))
        L[inside] = self._data[r[inside], c[inside], 0]
        p = special.expit(L)
        return p, p * (1 - p)


class SemanticGrid(_Grid):
    """Per-cell majority vote over ``n_classes`` labels; probabilities are the vote fractions
    (uniform in unseen cells), and the variance is ``1 / (votes + 1)``.

    Examples
    --------
    >>> import numpy as np
    >>> g = SemanticGrid(3, resolution=1.0).fit(np.array([[0.5, 0.5], [0.6, 0.5], [0.7, 0.5]]), np.array([2, 2, 1]))
    >>> p, v = g.predict(np.array([[0.1, 0.1]]))
    >>> p.round(2).tolist(), v.tolist()
    ([[0.0, 0.33, 0.67]], [0.25])
    """

    def __init__(self, n_classes: int, *, resolution: float = 0.1) -> None:
        if not (isinstance(n_classes, (int, np.integer)) and n_classes >= 2):
            raise ValueError(f"n_classes must be an integer >= 2, got {n_classes!r}")
        super().__init__(resolution)
        self.n_classes = int(n_classes)

    def fit(self, points, labels) -> SemanticGrid:
        """Count labels (n,) in [0, n_classes) of points (n, 2) per cell.

        Returns
        -------
        SemanticGrid
            Itself.
        """
        pts = _as_points(points, "points")
        labels = np.asarray(labels)
        if labels.shape != (len(pts),) or labels.min(initial=0) < 0 or labels.max(initial=0) >= self.n_classes:
            raise ValueError(f"labels must be integers in [0, {self.n_classes}) with shape ({len(pts)},)")
        self._allocate(pts, self.n_classes)
        r, c, _ = self._cells(pts)
        np.add.at(self._data, (r, c, labels), 1.0)
        return self

    def predict(self, points):
        """Class probabilities (q, n_classes) and variance (q,).

        Returns
        -------
        probability : ndarray, shape (q, n_classes)
        variance : ndarray, shape (q,)
        """
        q = self._check(points)
        r, c, inside = self._cells(q)
        votes = np.zeros((len(q), self.n_classes))
        votes[inside] = self._data[r[inside], c[inside]]
        total = votes.sum(1)
        p = np.where(total[:, None] > 0, votes / np.maximum(total, 1)[:, None], 1.0 / self.n_classes)
        return p, 1.0 / (total + 1.0)
