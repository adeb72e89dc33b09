"""Public robust estimators: homography, affine transform, fundamental matrix."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinetrack.geometry._checks import as_pair
from kinetrack.geometry._models import AffineModel, FundamentalModel, HomographyModel
from kinetrack.geometry._ransac import RansacOutcome, failed_outcome, ransac
from kinetrack.geometry._refine import REFINE_ERRORS, refine_homography

__all__ = ["AffineResult", "FundamentalResult", "HomographyResult", "RobustResult", "find_affine", "find_fundamental", "find_homography"]

DEFAULT_MAX_ITERATIONS = 10_000


@dataclass(frozen=True, kw_only=True)
class RobustResult:
    """Common part of a robust fit; falsy when the fit failed.

    Attributes
    ----------
    inliers : ndarray, shape (N,), bool
    residuals : ndarray, shape (N,)
        Distance of each correspondence to the final model, px (transfer error for H and A,
        Sampson distance for F); inf when the fit failed.
    iterations : int
        Minimal samples drawn.
    ok : bool
    reason : str
        Why it failed ("" when ``ok``).
    """

    inliers: np.ndarray
    residuals: np.ndarray
    iterations: int
    ok: bool
    reason: str

    def __bool__(self) -> bool:
        return self.ok

    @property
    def n_inliers(self) -> int:
        return int(self.inliers.sum())


@dataclass(frozen=True, kw_only=True)
class HomographyResult(RobustResult):
    """:func:`find_homography`'s result; ``H`` (3, 3) maps src to dst, None when failed."""

    H: np.ndarray | None


@dataclass(frozen=True, kw_only=True)
class AffineResult(RobustResult):
    """:func:`find_affine`'s result; ``A`` (3, 3) with last row [0, 0, 1], None when failed."""

    A: np.ndarray | None


@dataclass(frozen=True, kw_only=True)
class FundamentalResult(RobustResult):
    """:func:`find_fundamental`'s result; ``F`` (3, 3), ``x2^T F x1 = 0``, None when failed."""

    F: np.ndarray | None


def _common(outcome: RansacOutcome) -> dict[str, object]:
    return dict(inliers=outcome.inliers, residuals=outcome.residuals, iterations=outcome.iterations, ok=outcome.ok, reason=outcome.reason)


def _fit(model_type: type, a: object, b: object, names: tuple[str, str], **settings: object) -> tuple[np.ndarray | None, RansacOutcome]:
    """Validate the correspondences, run the engine, return (matrix in pixels or None, outcome)."""
    a, b = as_pair(a, b, minimum=0, names=names)
    if len(a) < model_type.sample_size:
        return None, failed_outcome(len(a), 0, f"needs at least {model_type.sample_size} correspondences; got {len(a)}")
    model = model_type(a, b)
    outcome = ransac(model, **settings)
    return (None if outcome.model is None else model.to_matrix(outcome.model)), outcome


def find_homography(
    src: np.ndarray,
    dst: np.ndarray,
    *,
    method: str = "magsac",
    sigma: float = 1.0,
    confidence: float = 0.99,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    scores: np.ndarray | None = None,
    refine: str | None = None,
    rng: np.random.Generator | int | None = None,
) -> HomographyResult:
    """Robust homography ``dst ~ H src`` from correspondences with outliers.

    Parameters
    ----------
    src, dst : ndarray, shape (N, 2)
    method : {"magsac", "lo-ransac", "msac", "ransac"}
        See :func:`kinetrack.geometry.ransac`. "magsac" (sigma-marginalised scoring with IRLS
        local optimisation) is the most accurate; "ransac" is the textbook algorithm.
    sigma : float
        Inlier noise of the transfer residual per coordinate, px. The inlier threshold is
        ``sqrt(chi2_2^-1(0.99)) sigma``, 3.03 px for sigma = 1 (OpenCV's default is 3 px).
    confidence : float
        Adaptive stop: probability that an outlier-free sample was drawn.
    max_iterations : int
    scores : ndarray, shape (N,), optional
        Match qualities, higher is better (e.g. minus the descriptor ratio): PROSAC sampling.
    refine : {"sampson", "symmetric", "reprojection"}, optional
        Finish with :func:`refine_homography` on the inliers.
    rng : Generator, int or None

    Returns
    -------
    HomographyResult
        ``ok=False`` with a ``reason`` for too few points, degenerate data or no consensus.

    Raises
    ------
    ValueError
        Wrong shapes, non-finite coordinates, or bad settings.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> src = rng.uniform(0, 500, (200, 2))
    >>> H = np.array([[1.1, 0.05, 10], [-0.02, 0.95, 5], [1e-4, 2e-5, 1]])
    >>> q = np.c_[src, np.ones(200)] @ H.T
    >>> dst = q[:, :2] / q[:, 2:]
    >>> dst[:60] = rng.uniform(0, 500, (60, 2))  # 30 % outliers
    >>> result = find_homography(src, dst, rng=1)
    >>> result.ok, result.n_inliers, bool(np.allclose(result.H, H))
    (True, 140, True)
    """
    if refine is not None and refine not in REFINE_ERRORS:
        raise ValueError(f"refine must be None or one of {REFINE_ERRORS}; got {refine!r}")
    H, outcome = _fit(HomographyModel, src, dst, ("src", "dst"), method=method, sigma=sigma, confidence=confidence, max_iterations=max_iterations, scores=scores, rng=rng)
    if H is not None and refine is not None:
        src, dst = np.asarray(src, dtype=np.float64), np.asarray(dst, dtype=np.float64)
        H = refine_homography(H, src[outcome.inliers], dst[outcome.inliers], error=refine)
    return HomographyResult(H=H, **_common(outcome))


def find_affine(
    src: np.ndarray,
    dst: np.ndarray,
    *,
    method: str = "magsac",
    sigma: float = 1.0,
    confidence: float = 0.99,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    scores: np.ndarray | None = None,
    rng: np.random.Generator | int | None = None,
) -> AffineResult:
    """Robust affine transform ``dst = A src``; parameters as :func:`find_homography`."""
    A, outcome = _fit(AffineModel, src, dst, ("src", "dst"), method=method, sigma=sigma, confidence=confidence, max_iterations=max_iterations, scores=scores, rng=rng)
    return AffineResult(A=A, **_common(outcome))


def find_fundamental(
    x1: np.ndarray,
    x2: np.ndarray,
    *,
    method: str = "magsac",
    sigma: float = 1.0,
    confidence: float = 0.99,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    scores: np.ndarray | None = None,
    rng: np.random.Generator | int | None = None,
) -> FundamentalResult:
    """Robust fundamental matrix ``x2^T F x1 = 0`` (8-point samples, Sampson distance).

    ``sigma`` is the noise of the Sampson distance (codimension 1: threshold
    ``sqrt(chi2_1^-1(0.99)) sigma`` = 2.58 sigma).
    """
    F, outcome = _fit(FundamentalModel, x1, x2, ("x1", "x2"), method=method, sigma=sigma, confidence=confidence, max_iterations=max_iterations, scores=scores, rng=rng)
    return FundamentalResult(F=F, **_common(outcome))
