"""Public robust estimators: homography, affine transform, fundamental and essential matrix."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinetrack.geometry._checks import as_pair
from kinetrack.geometry._epipolar import as_camera_matrix, cheirality, decompose_essential
from kinetrack.geometry._models import (
    AffineModel,
    EssentialModel,
    FundamentalModel,
    HomographyModel,
)
from kinetrack.geometry._ransac import RansacResult, failed_outcome, ransac
from kinetrack.geometry._refine import REFINE_ERRORS, refine_homography

__all__ = ["AffineResult", "EssentialResult", "FundamentalResult", "HomographyResult", "RobustResult", "find_affine", "find_essential", "find_fundamental", "find_homography"]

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


@dataclass(frozen=True, kw_only=True)
class EssentialResult(RobustResult):
    """:func:`find_essential`'s result.

    Attributes
    ----------
    E : ndarray, shape (3, 3) or None
        ``x2^T E x1 = 0`` for calibrated points, singular values ``(1, 1, 0)``; None when
        failed.
    R : ndarray, shape (3, 3) or None
        Rotation of view 2 relative to view 1 (``X2 = R X1 + t``).
    t : ndarray, shape (3,) or None
        Unit translation (the scale is not observable from two views).
    in_front : int
        Inliers triangulated in front of both cameras by the chosen pose (cheirality); the
        ``inliers`` mask keeps the epipolar inliers, behind or not.
    """

    E: np.ndarray | None
    R: np.ndarray | None
    t: np.ndarray | None
    in_front: int


def _common(outcome: RansacResult) -> dict[str, object]:
    return dict(inliers=outcome.inliers, residuals=outcome.residuals, iterations=outcome.iterations, ok=outcome.ok, reason=outcome.reason)


def _fit(model_type: type, a: object, b: object, names: tuple[str, str], *, build=None, **settings: object) -> tuple[np.ndarray | None, RansacResult, object]:
    """Validate the correspondences, run the engine; return (matrix in pixels or None,
    outcome, the model or None). ``build(a, b)`` makes the model (default ``model_type``)."""
    a, b = as_pair(a, b, minimum=0, names=names)
    if len(a) < model_type.sample_size:
        return None, failed_outcome(len(a), 0, f"needs at least {model_type.sample_size} correspondences; got {len(a)}"), None
    model = (build or model_type)(a, b)
    outcome = ransac(model, **settings)
    return (None if outcome.model is None else model.to_matrix(outcome.model)), outcome, model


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
    H, outcome, _ = _fit(HomographyModel, src, dst, ("src", "dst"), method=method, sigma=sigma, confidence=confidence, max_iterations=max_iterations, scores=scores, rng=rng)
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
    A, outcome, _ = _fit(AffineModel, src, dst, ("src", "dst"), method=method, sigma=sigma, confidence=confidence, max_iterations=max_iterations, scores=scores, rng=rng)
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
    F, outcome, _ = _fit(FundamentalModel, x1, x2, ("x1", "x2"), method=method, sigma=sigma, confidence=confidence, max_iterations=max_iterations, scores=scores, rng=rng)
    return FundamentalResult(F=F, **_common(outcome))


def find_essential(
    x1: np.ndarray,
    x2: np.ndarray,
    K: np.ndarray,
    *,
    K2: np.ndarray | None = None,
    method: str = "magsac",
    sigma: float = 1.0,
    confidence: float = 0.99,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    scores: np.ndarray | None = None,
    rng: np.random.Generator | int | None = None,
) -> EssentialResult:
    """Robust essential matrix and relative pose of two calibrated views.

    Normalised 8-point samples of the calibrated points, each fit projected on the essential
    space (singular values ``(1, 1, 0)``), scored by the Sampson distance in pixels, through the
    engine of :func:`kinetrack.geometry.ransac`; then the four poses of
    :func:`decompose_essential` and the one that puts the most inliers in front of both cameras
    (Hartley & Zisserman, 2nd ed., sec. 9.6 and 11.1; ``docs/REFERENCE.md`` sec. 2).

    Parameters
    ----------
    x1, x2 : ndarray, shape (N, 2)
        Pixel coordinates of correspondences in view 1 and view 2, N >= 8.
    K : ndarray, shape (3, 3)
        Camera matrix of view 1 (and of view 2 unless ``K2`` is given).
    K2 : ndarray, shape (3, 3), optional
    method, sigma, confidence, max_iterations, scores, rng
        As in :func:`find_fundamental`: ``sigma`` is the noise of the Sampson distance, px
        (threshold 2.58 sigma).

    Returns
    -------
    EssentialResult
        ``E``, the pose ``R``, ``t`` of view 2 (``X2 = R X1 + t``, ``|t| = 1``), ``inliers``;
        ``ok=False`` with a ``reason`` for too few points, no consensus, or no pose with the
        inliers in front of both cameras.

    Raises
    ------
    ValueError
        Wrong shapes, non-finite coordinates, a ``K`` that is not a camera matrix, or bad
        settings.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> K = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    >>> X = rng.uniform([-2, -2, 4], [2, 2, 8], (100, 3))  # in view 1's frame
    >>> a = np.deg2rad(5.0)
    >>> R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    >>> t = np.array([1.0, 0.1, 0.0]) / np.linalg.norm([1.0, 0.1, 0.0])
    >>> def image(P): return (P[:, :2] / P[:, 2:]) * 500 + [320, 240]
    >>> result = find_essential(image(X), image(X @ R.T + t), K, rng=0)
    >>> result.ok, bool(np.allclose(result.R, R, atol=1e-6)), bool(np.allclose(result.t, t, atol=1e-6))
    (True, True, True)
    """
    K1 = as_camera_matrix(K, "K")
    K2 = K1 if K2 is None else as_camera_matrix(K2, "K2")
    E, outcome, model = _fit(
        EssentialModel, x1, x2, ("x1", "x2"), build=lambda a, b: EssentialModel(a, b, K1, K2),
        method=method, sigma=sigma, confidence=confidence, max_iterations=max_iterations, scores=scores, rng=rng,
    )
    if E is None:
        return EssentialResult(E=None, R=None, t=None, in_front=0, **_common(outcome))
    inliers = outcome.inliers
    best, counts, front = cheirality(model.c1[inliers], model.c2[inliers], decompose_essential(E))
    common = _common(outcome)
    if counts[best] == 0:
        common.update(ok=False, reason="no pose puts the inliers in front of both cameras")
        return EssentialResult(E=E, R=None, t=None, in_front=0, **common)
    if not front.all() and counts[best] >= 2 * EssentialModel.sample_size:
        # an outlier near its epipolar line passes the distance test, not cheirality: the
        # model again without the inliers behind a camera
        ahead = inliers.copy()
        ahead[np.flatnonzero(inliers)[~front]] = False
        E = model.to_matrix(model.polish(E, ahead))
        residuals = np.sqrt(model.residuals(E[None])[0])
        best, counts, front = cheirality(model.c1[inliers], model.c2[inliers], decompose_essential(E))
        common.update(residuals=residuals)
    R, t = decompose_essential(E)[best]
    return EssentialResult(E=E, R=R, t=t, in_front=int(counts[best]), **common)
