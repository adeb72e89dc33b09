"""One robust estimation engine: RANSAC, MSAC, LO-RANSAC and sigma-marginalised scoring.

References
----------
Fischler & Bolles, "Random sample consensus", CACM 1981. Torr & Zisserman, "MLESAC", CVIU
2000 (the truncated quadratic, MSAC). Chum, Matas & Kittler, "Locally optimized RANSAC", DAGM
2003. Chum & Matas, "Matching with PROSAC", CVPR 2005. Barath, Noskova, Ivashechkin & Matas,
"MAGSAC++, a fast, reliable and accurate robust estimator", CVPR 2020. Hartley & Zisserman,
2nd ed., sec. 4.7.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import special, stats

from kinetrack.geometry._kernels import (
    MAGSAC_LOSS,
    MSAC_LOSS,
    RANSAC_LOSS,
    point_losses,
    repeated_rows,
)
from kinetrack.geometry._models import RobustModel

__all__ = ["METHODS", "RansacResult", "ransac", "ransac_trials"]

METHODS = ("ransac", "msac", "lo-ransac", "magsac")
INLIER_ALPHA = 0.99  # an inlier's residual passes the threshold with this probability
FINAL_ALPHA = 0.9999  # the same for the support of the final least-squares fit
MAGSAC_SIGMA_RANGE = 2.0  # sigma is marginalised over [0, MAGSAC_SIGMA_RANGE * sigma]
FIRST_BATCH = 16  # hypotheses scored together; batches double up to MAX_BATCH
MAX_BATCH = 128
LO_STEPS = 8  # IRLS iterations of a local optimisation, at most
LO_TOLERANCE = 1e-5  # relative improvement of the score below which IRLS stops
FINAL_STEPS = 5  # least-squares refits on the re-selected consensus set, at most
DEGENERATE_GIVE_UP = 2000  # samples in a row without a usable fit: the data are degenerate
PROSAC_MAX_SAMPLES = 200_000  # T_N of Chum & Matas 2005


def ransac_trials(inlier_ratio: float, sample_size: int, confidence: float = 0.99) -> int:
    """Samples needed to draw one outlier-free sample with probability ``confidence``.

    ``N = log(1 - p) / log(1 - w^s)`` (H&Z (4.18)), rounded up.

    Examples
    --------
    >>> [ransac_trials(1 - e, 4) for e in (0.05, 0.1, 0.2, 0.25, 0.3, 0.4, 0.5)]  # H&Z Table 4.3
    [3, 5, 9, 13, 17, 34, 72]
    """
    if not 0 <= inlier_ratio <= 1:
        raise ValueError(f"inlier_ratio must be in [0, 1]; got {inlier_ratio!r}")
    if not (isinstance(sample_size, int) and sample_size >= 1):
        raise ValueError(f"sample_size must be a positive int; got {sample_size!r}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1); got {confidence!r}")
    good = inlier_ratio**sample_size
    if good >= 1:
        return 1
    if good <= 0:
        return math.inf  # type: ignore[return-value]
    return max(1, math.ceil(math.log(1 - confidence) / math.log1p(-good) - 1e-9))


@functools.lru_cache(maxsize=16)
def _chi2_quantile(alpha: float, dof: int) -> float:
    return float(stats.chi2.ppf(alpha, dof))


def _noise_scale(r2: np.ndarray, t2: float, codimension: int) -> float:
    """Robust sigma of the inliers' residuals: their median over the chi median (chi_m)."""
    inside = r2[r2 < t2]
    if len(inside) == 0:
        return math.sqrt(t2 / _chi2_quantile(INLIER_ALPHA, codimension))
    return math.sqrt(float(np.median(inside)) / _chi2_quantile(0.5, codimension))


class _Scorer:
    """The loss of a squared residual and the matching IRLS weight, per method."""

    def __init__(self, method: str, sigma: float, codimension: int) -> None:
        self.method = method
        self.t2 = _chi2_quantile(INLIER_ALPHA, codimension) * sigma**2
        if method == "magsac":
            # sigma-marginalised inlier likelihood of a residual r (2-D Gaussian residuals,
            # sigma uniform on [0, s_max], each truncated at k sigma): the weight is
            # w(r) = erf(k / sqrt 2) - erf(r / (sqrt 2 s_max)), the loss rho with rho' = r w(r).
            self.k = math.sqrt(_chi2_quantile(INLIER_ALPHA, 2))
            self.s_max = MAGSAC_SIGMA_RANGE * sigma
            self.a = math.sqrt(2.0) * self.s_max
            self.c = math.erf(self.k / math.sqrt(2.0))
            self.r_max = self.k * self.s_max
            a, r = self.a, self.r_max
            self.rho_max = self.c * r * r / 2 - (r * r / 2 - a * a / 4) * math.erf(r / a) - a * r / (2 * math.sqrt(math.pi)) * math.exp(-(r * r) / (a * a))  # _rho(r_max)
            # the loss's code and constants, as the compiled loops (geometry._kernels) take them
            self.params = (MAGSAC_LOSS, self.t2, self.a, self.c, self.r_max**2, self.rho_max)
        else:
            self.params = (RANSAC_LOSS if method == "ransac" else MSAC_LOSS, self.t2, 1.0, 1.0, 1.0, 1.0)

    def _rho(self, r: np.ndarray) -> np.ndarray:
        a, c = self.a, self.c
        return c * r * r / 2 - (r * r / 2 - a * a / 4) * special.erf(r / a) - a * r / (2 * math.sqrt(math.pi)) * np.exp(-(r * r) / (a * a))

    def loss(self, r2: np.ndarray) -> np.ndarray:
        """Per-point loss in [0, 1] (1: outlier)."""
        if self.method == "ransac":
            return (r2 >= self.t2).astype(np.float64)
        if self.method in ("msac", "lo-ransac"):
            return np.minimum(r2, self.t2) / self.t2
        out = np.ones_like(r2)
        near = r2 < self.r_max**2
        out[near] = self._rho(np.sqrt(r2[near])) / self.rho_max
        return out

    def score(self, r2: np.ndarray) -> tuple[float, np.ndarray]:
        """The total loss of one model's squared residuals (N,) and their IRLS weights (N,), in
        one compiled pass (``loss(r2).sum()``, ``weights(r2)``)."""
        weights = np.empty(len(r2))
        total = point_losses(np.ascontiguousarray(r2, dtype=np.float64), *self.params, weights)
        return float(total), weights

    def weights(self, r2: np.ndarray) -> np.ndarray:
        if self.method != "magsac":
            return (r2 < self.t2).astype(np.float64)
        r = np.sqrt(np.minimum(r2, self.r_max**2))
        return np.maximum(self.c - special.erf(r / self.a), 0.0) / self.c


def _distinct_rows(draw, count: int) -> np.ndarray:
    """Samples (count, s) without repeated indices; ``draw(rows)`` (re)draws the given rows."""
    samples = draw(np.arange(count))
    while True:
        bad = repeated_rows(np.ascontiguousarray(samples, dtype=np.int64))
        if len(bad) == 0:
            return samples
        samples[bad] = draw(bad)


class _Sampler:
    """Uniform minimal samples, or PROSAC's progressively growing pool when scores are given."""

    def __init__(self, n: int, s: int, rng: np.random.Generator, scores: np.ndarray | None) -> None:
        self.n, self.s, self.rng = n, s, rng
        self.drawn = 0
        self.order = None
        if scores is not None:
            self.order = np.argsort(-scores, kind="stable")
            # Chum & Matas 2005, eq. 3-4: T_n and T'_n for n = s .. N
            sizes = np.arange(s, n + 1)
            T = np.empty(len(sizes))
            T[0] = PROSAC_MAX_SAMPLES * math.exp(sum(math.log((s - i) / (n - i)) for i in range(s)))
            for i in range(1, len(sizes)):
                T[i] = T[i - 1] * sizes[i] / (sizes[i] - s)
            self.T_prime = np.concatenate([[1.0], 1.0 + np.cumsum(np.ceil(np.diff(T)))])
            self.sizes = sizes

    def trials_needed(self, inliers: np.ndarray, confidence: float) -> float:
        """Samples after which to stop, given the best model's inliers (N,) bool.

        Uniform sampling: H&Z (4.18) with the global inlier ratio. PROSAC: the pools are drawn
        in order, so stop at the cheapest pool n: ``T'_n`` samples to reach it plus (4.18) with
        its own inlier ratio (a simplification of Chum & Matas' maximality criterion).
        """
        if self.order is None:
            return ransac_trials(float(inliers.mean()), self.s, confidence)
        ratio = np.cumsum(inliers[self.order])[self.sizes - 1] / self.sizes
        good = ratio**self.s
        with np.errstate(divide="ignore"):
            trials = np.where(good >= 1, 1.0, np.ceil(math.log(1 - confidence) / np.log1p(-np.minimum(good, 1 - 1e-16))))
        return float(np.min(self.T_prime + trials))

    def draw(self, count: int) -> np.ndarray:
        rng, n, s = self.rng, self.n, self.s
        first = self.drawn + 1
        self.drawn += count
        if self.order is None or self.T_prime[-1] < first:
            return _distinct_rows(lambda rows: rng.integers(0, n, (len(rows), s)), count)
        t = first + np.arange(count)
        # PROSAC: sample t holds the pool's newest point and s - 1 others from the pool
        pool = self.sizes[np.minimum(np.searchsorted(self.T_prime, t), len(self.sizes) - 1)]
        rest = _distinct_rows(lambda rows: np.floor(rng.random((len(rows), s - 1)) * (pool[rows, None] - 1)).astype(np.int64), count)
        return self.order[np.concatenate([rest, (pool - 1)[:, None]], axis=1)]


@dataclass(frozen=True, kw_only=True)
class RansacResult:
    """What the engine found, in the model's own parameterisation.

    Attributes
    ----------
    model : ndarray or None
    inliers : ndarray, shape (N,), bool
        Residual below the chi-square threshold (``INLIER_ALPHA``) for ``sigma``.
    residuals : ndarray, shape (N,)
        Residual distances of the final model, px (not squared).
    iterations : int
        Minimal samples drawn.
    score : float
        Total loss of the final model (lower is better).
    ok : bool
    reason : str
        Why the estimation failed, or "" when it succeeded.
    """

    model: np.ndarray | None
    inliers: np.ndarray
    residuals: np.ndarray
    iterations: int
    score: float
    ok: bool
    reason: str


def failed_outcome(n: int, iterations: int, reason: str) -> RansacResult:
    """The outcome of an estimation that found no model, for n correspondences."""
    return RansacResult(model=None, inliers=np.zeros(n, bool), residuals=np.full(n, np.inf), iterations=iterations, score=math.inf, ok=False, reason=reason)


def _check_arguments(method: str, sigma: float, confidence: float, max_iterations: int, scores: np.ndarray | None, n: int) -> np.ndarray | None:
    """:func:`ransac`'s arguments checked; ``scores`` as float64 (or None)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}; got {method!r}")
    if not sigma > 0:
        raise ValueError(f"sigma must be positive; got {sigma!r}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1); got {confidence!r}")
    if not (isinstance(max_iterations, int) and max_iterations >= 1):
        raise ValueError(f"max_iterations must be a positive int; got {max_iterations!r}")
    if scores is None:
        return None
    scores = np.asarray(scores, dtype=np.float64)
    if scores.shape != (n,) or not np.isfinite(scores).all():
        raise ValueError(f"scores must be {n} finite values, one per correspondence; got shape {scores.shape}")
    return scores


def _hypotheses(model: RobustModel, samples: np.ndarray, minimal: Callable[[np.ndarray], np.ndarray] | None) -> np.ndarray:
    """The finite fits of a batch's usable minimal ``samples``: by the model's compiled
    ``minimal`` (its ``hypotheses``, which leaves out the degenerate and non-finite ones
    itself) where it has one, else by its protocol."""
    if minimal is not None:
        return minimal(samples)
    samples = samples[~model.degenerate(samples)]
    hypotheses = model.fit_minimal(samples) if len(samples) else np.zeros((0,))
    if len(hypotheses):
        hypotheses = hypotheses[np.isfinite(hypotheses.reshape(len(hypotheses), -1)).all(axis=1)]
    return hypotheses


def _improve(model: RobustModel, scorer: _Scorer, params: np.ndarray, score: float, r2: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, bool]:
    """IRLS on the current consensus, kept while the score improves (LO-RANSAC), by the
    model's compiled ``irls_step`` where it has one; also whether it stopped for want of
    improvement (run again, it would change nothing)."""
    step = getattr(model, "irls_step", None)
    weights = scorer.score(r2)[1]
    for _ in range(LO_STEPS):
        if step is not None:
            result = step(weights, scorer.params)
            if result is None:
                return params, score, r2, True
            refit, refit_r2, refit_score, refit_weights = result
        else:
            refit = model.fit_weighted(weights)
            if refit is None:
                return params, score, r2, True
            refit_r2 = model.residuals(refit[None])[0]
            refit_score, refit_weights = scorer.score(refit_r2)
        if not refit_score < score * (1.0 - LO_TOLERANCE):
            return params, score, r2, True
        params, score, r2, weights = refit, refit_score, refit_r2, refit_weights
    return params, score, r2, False


def _final_fit(model: RobustModel, scorer: _Scorer, best: np.ndarray, best_r2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least squares on the consensus set, re-selected while it does not shrink, then the
    model's ``polish`` where it has one; the model and its squared residuals. The set is taken
    wide (FINAL_ALPHA): cutting the inliers' noise distribution at the 99 % quantile biases
    the fit towards itself (measured: 4 % larger error than least squares on the true inliers,
    0 % with the wide set)."""
    t2_final = _chi2_quantile(FINAL_ALPHA, model.codimension) * _noise_scale(best_r2, scorer.t2, model.codimension) ** 2
    for _ in range(FINAL_STEPS):
        support = best_r2 < t2_final
        refit = model.fit_weighted(support.astype(np.float64))
        if refit is None:
            break
        refit_r2 = model.residuals(refit[None])[0]
        refit_support = refit_r2 < t2_final
        if refit_support.sum() < support.sum():
            break
        best, best_r2 = refit, refit_r2
        if np.array_equal(refit_support, support):
            break
    polish = getattr(model, "polish", None)
    if polish is not None:
        best = polish(best, best_r2 < t2_final)
        best_r2 = model.residuals(best[None])[0]
    return best, best_r2


def ransac(
    model: RobustModel,
    *,
    method: str = "magsac",
    sigma: float = 1.0,
    confidence: float = 0.99,
    max_iterations: int = 10_000,
    scores: np.ndarray | None = None,
    local_optimization: bool | None = None,
    rng: np.random.Generator | int | None = None,
) -> RansacResult:
    """Robustly fit ``model`` to its correspondences.

    Parameters
    ----------
    model : RobustModel
        E.g. :class:`HomographyModel` built on the correspondences.
    method : {"ransac", "msac", "lo-ransac", "magsac"}
        Scoring: inlier count; truncated quadratic (MSAC); MSAC with local optimisation;
        sigma-marginalised likelihood with IRLS weights (MAGSAC++-style, the default).
    sigma : float
        Inlier noise per residual coordinate, px. Thresholds derive from it
        (``t^2 = chi2_m^-1(0.99) sigma^2``); "magsac" marginalises the noise over
        ``[0, 2 sigma]`` instead of using one threshold.
    confidence : float
        Probability of having drawn an outlier-free sample when the adaptive stop triggers.
    max_iterations : int
        Upper bound on minimal samples.
    scores : ndarray, shape (N,), optional
        Match qualities (higher is better): samples are drawn PROSAC-style, best first.
    local_optimization : bool, optional
        Run IRLS on the inliers whenever a new best model appears (default: on except for
        "ransac" and "msac").
    rng : Generator, int or None

    Returns
    -------
    RansacResult

    Notes
    -----
    Hypotheses are generated and scored in batches (16, doubling to 128): one call fits every
    minimal sample of a batch and one computes the (batch, N) residuals. A model may offer the
    engine compiled shortcuts, used where present (:class:`HomographyModel` does, from
    ``geometry._kernels``): ``hypotheses(samples)`` (the fits of the usable samples in one
    pass), ``total_losses(models, params, bound)`` (a batch's totals without its residual
    array, a hypothesis abandoned once it cannot win) and ``irls_step(weights, params)`` (a
    local-optimisation step). They return what the protocol's methods would (the engine's
    results agree to rounding: tests/test_geometry.py); at 1000 correspondences and 50 %
    outliers they took ``find_homography`` from 12.7 to about 3.5 ms (2026-12-21, one thread).
    """
    n, s = model.n_points, model.sample_size
    scores = _check_arguments(method, sigma, confidence, max_iterations, scores, n)
    if n < s:
        return failed_outcome(n, 0, f"needs at least {s} correspondences; got {n}")
    rng = np.random.default_rng(rng)
    scorer = _Scorer(method, sigma, model.codimension)
    lo = method in ("lo-ransac", "magsac") if local_optimization is None else local_optimization
    sampler = _Sampler(n, s, rng, scores)
    needed = max_iterations
    best, best_score, best_r2 = None, math.inf, np.zeros(n)
    iterations, batch, futile = 0, FIRST_BATCH, 0
    fused = getattr(model, "total_losses", None)  # a model that scores a batch in one compiled pass
    minimal = getattr(model, "hypotheses", None)  # ... and fits the usable samples of one in another
    converged = False
    while iterations < min(needed, max_iterations):
        count = int(min(batch, min(needed, max_iterations) - iterations))
        batch = min(2 * batch, MAX_BATCH)
        hypotheses = _hypotheses(model, sampler.draw(count), minimal)
        iterations += count
        if len(hypotheses) == 0:
            futile += count
            if futile >= DEGENERATE_GIVE_UP and best is None:
                return failed_outcome(n, iterations, f"no usable sample in {futile} tries: the points are degenerate (collinear or coincident)")
            continue
        futile = 0
        if fused is not None:  # the batch's totals without its residuals, the hopeless abandoned
            totals, residuals = fused(hypotheses, scorer.params, best_score), None
        else:
            residuals = model.residuals(hypotheses)
            totals = scorer.loss(residuals).sum(axis=1)
        j = int(np.argmin(totals))
        if totals[j] < best_score:
            best, best_score = hypotheses[j], float(totals[j])
            best_r2 = model.residuals(hypotheses[j : j + 1])[0] if residuals is None else residuals[j]
            if lo:
                best, best_score, best_r2, converged = _improve(model, scorer, best, best_score, best_r2)
            needed = sampler.trials_needed(best_r2 < scorer.t2, confidence)
    if best is None:
        return failed_outcome(n, iterations, "no usable sample: the points are degenerate (collinear or coincident)")
    # final fit: IRLS (local optimisation), then least squares on the wide consensus set
    if lo and not converged:  # a converged one would not change
        best, best_score, best_r2, _ = _improve(model, scorer, best, best_score, best_r2)
    best, best_r2 = _final_fit(model, scorer, best, best_r2)
    best_score, inliers, minimum = scorer.score(best_r2)[0], best_r2 < scorer.t2, min(n, 2 * s)
    if inliers.sum() < minimum:
        return RansacResult(model=None, inliers=inliers, residuals=np.sqrt(best_r2), iterations=iterations, score=best_score, ok=False, reason=f"no consensus: the best model has {int(inliers.sum())} inliers, fewer than {minimum}")
    return RansacResult(model=best, inliers=inliers, residuals=np.sqrt(best_r2), iterations=iterations, score=best_score, ok=True, reason="")
