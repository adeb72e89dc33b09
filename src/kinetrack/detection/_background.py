"""The camera's motion from dense flow: a robust homography fitted where the flow is reliable
(REFERENCE.md sec. 5, "background motion")."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from kinetrack.geometry import find_homography

__all__ = ["BackgroundResult", "FocusOfExpansion", "background_field", "estimate_background", "fit_epipole", "focus_of_expansion", "parallax_field"]

GRID_STEP = 8  # px between flow samples
STRUCTURE_WINDOW = 7  # px, window of the structure tensor that rates a sample
MIN_EIGEN_QUANTILE = 0.3  # samples whose smaller eigenvalue is below this quantile are dropped
HOMOGRAPHY_SIGMA = 0.5  # px, noise of good flow vectors
MAX_HYPOTHESES = 1000  # RANSAC's minimal samples at most: the adaptive stop asks 2 700 at the inlier ratio of water (0.22), at 0.14 s per frame
PARALLAX_SIGNIFICANCE = 3.0  # a residual longer than this many noise scales shows parallax (or motion)
PARALLAX_CUT = 3.0  # noise scales: a residual's component across the epipolar line within this is on it
EPIPOLE_HYPOTHESES = 200  # pairs of residual lines tried
EPIPOLE_SAMPLES = 2000  # significant residuals the hypotheses are scored on, at most
MIN_PARALLAX_SHARE = 0.05  # of the samples: fewer significant residuals show no parallax worth a model
MIN_EPIPOLE_SUPPORT = 0.6  # of the significant residuals: an epipole explaining fewer is not the scene's
FOCUS_SECTOR_SHARE = 0.03  # of the parallax on the lines to a focus of expansion: a 45-degree sector around it with this much holds some
FOCUS_MIN_SECTORS = 4  # sectors holding parallax: the scene's surrounds its focus over half a turn or more, an object's does not
FOCUS_MIN_WIDTH = 0.4  # of the view's width: the spread (5-95 %) of that parallax, the scene's, not one object's


@dataclass(frozen=True, kw_only=True)
class BackgroundResult:
    """The background's homography from frame t to t + 1 and how well it explains the flow
    (:func:`estimate_background`; before #20 named ``BackgroundMotion``).

    Attributes
    ----------
    H : ndarray, shape (3, 3)
        Maps frame t into frame t + 1 (the identity when the fit failed).
    inlier_ratio : float
        Fraction of the reliable flow samples the homography explains.
    ok : bool
        Whether the robust fit found a homography.
    reason : str
        Why not ``ok`` (the robust fit's reason; "" when it is).
    """

    H: np.ndarray
    inlier_ratio: float
    ok: bool
    reason: str = ""


def _sample_window_sums(values: np.ndarray, window: int, step: int) -> np.ndarray:
    """The sums of ``values`` (H x W) over the ``window`` x ``window`` square around each
    sample of the grid ``step // 2 + k step`` (rows and columns), the image reflected at its
    border as ``cv2.boxFilter`` does; shape (ceil((H - step // 2) / step), ceil((W - step // 2) /
    step)). Only the samples' windows are summed (three box filters of the whole image and
    their sampling took twice as long, for 1/64 of their values)."""
    if window > step or window % 2 == 0:
        raise ValueError(f"window must be odd and at most step ({step}); got {window!r}")
    h, w = values.shape
    r, o = window // 2, step // 2
    gh, gw = -(-(h - o) // step), -(-(w - o) // step)
    padded = cv2.copyMakeBorder(values, r, r + step, r, r + step, cv2.BORDER_REFLECT_101)  # the extra step only fills the last block
    rows = padded[o : o + gh * step].reshape(gh, step, -1)[:, :window].sum(axis=1)
    return rows[:, o : o + gw * step].reshape(gh, gw, step)[:, :, :window].sum(axis=2)


def estimate_background(gray: np.ndarray, flow: np.ndarray, *, rng: np.random.Generator | int | None = 0) -> BackgroundResult:
    """Fit the background homography to flow sampled on a grid where the image has texture.

    Parameters
    ----------
    gray : ndarray, shape (H, W), float32
        Frame t (any intensity scale).
    flow : ndarray, shape (H, W, 2)
        Flow from t to t + 1.
    rng : Generator, int or None
        For the robust fit.

    Returns
    -------
    BackgroundResult
    """
    h, w = gray.shape
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    ys, xs = np.mgrid[GRID_STEP // 2 : h : GRID_STEP, GRID_STEP // 2 : w : GRID_STEP]
    a, b, c = (_sample_window_sums(v, STRUCTURE_WINDOW, GRID_STEP).ravel() for v in (gx * gx, gx * gy, gy * gy))
    ys, xs = ys.ravel(), xs.ravel()
    strength = 0.5 * (a + c - np.sqrt((a - c) ** 2 + 4 * b * b))  # the smaller eigenvalue, at the samples only
    vectors = flow[ys, xs].astype(np.float64)
    keep = (strength >= np.quantile(strength, MIN_EIGEN_QUANTILE)) & np.isfinite(vectors).all(axis=1)
    src = np.column_stack([xs[keep], ys[keep]]).astype(np.float64)
    dst = src + vectors[keep]
    result = find_homography(src, dst, sigma=HOMOGRAPHY_SIGMA, max_iterations=MAX_HYPOTHESES, rng=rng)
    if not result.ok:
        return BackgroundResult(H=np.eye(3), inlier_ratio=0.0, ok=False, reason=result.reason)
    return BackgroundResult(H=result.H, inlier_ratio=float(result.inliers.mean()), ok=True)



def background_field(vectors: np.ndarray, exclude: np.ndarray, cells: int, shrink: float = 0.0) -> np.ndarray | None:
    """The background's motion that the homography leaves over (H x W x 2, float32, in frame
    t-1's pixels), as a smooth field: the median of the residual ``vectors`` in each of a
    grid of cells (``cells`` along the longer side), then the median over each 3 x 3 block of
    cells, interpolated bilinearly. A compact mover covering less than half of a block is an
    outlier to both medians; what spans the view (water the camera moves past, the parallax of
    a ground plane) is background. ``exclude`` (followed objects) is left out. The field is
    shrunk towards 0 by ``shrink`` px (soft threshold of each cell's vector: below the flow's
    accuracy it is noise, which would only blur a slow object's brightness residual). None
    when ``cells`` is 0 or nothing is left.

    Parameters
    ----------
    vectors : ndarray, shape (H, W, 2)
        The flow's residual after the homography.
    exclude : ndarray, shape (H, W), bool
    cells : int
    shrink : float

    Returns
    -------
    ndarray, shape (H, W, 2), float32, or None
    """
    if not cells:
        return None
    h, w = vectors.shape[:2]
    step = max(w, h) / cells
    gw, gh = max(round(w / step), 1), max(round(h / step), 1)
    keep = ~exclude
    grid = np.zeros((gh, gw, 2), np.float32)
    known = np.zeros((gh, gw), bool)
    ys = np.linspace(0, h, gh + 1).astype(int)
    xs = np.linspace(0, w, gw + 1).astype(int)
    for i in range(gh):
        for j in range(gw):
            cell = vectors[ys[i] : ys[i + 1] : 2, xs[j] : xs[j + 1] : 2]
            ok = keep[ys[i] : ys[i + 1] : 2, xs[j] : xs[j + 1] : 2]
            if ok.sum() >= 0.25 * ok.size:
                grid[i, j] = np.median(cell[ok], axis=0)
                known[i, j] = True
    if not known.any():
        return None
    smooth = np.zeros_like(grid)
    for i in range(gh):
        for j in range(gw):
            block = known[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2]
            if block.any():  # else no cell around it was measured (followed objects cover them): no field there
                smooth[i, j] = np.median(grid[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2][block], axis=0)
    # below the flow's accuracy the field is noise (the medians of a static scene's residual
    # wander by some 0.05 px), and it would only blur a slow object's brightness residual
    size = np.linalg.norm(smooth, axis=2, keepdims=True)
    smooth *= np.maximum(1.0 - shrink / np.maximum(size, 1e-9), 0.0)
    if not smooth.any():
        return None
    return cv2.resize(smooth, (w, h), interpolation=cv2.INTER_LINEAR)


def fit_epipole(points: np.ndarray, residuals: np.ndarray, sigma: float, *, rng: np.random.Generator | int | None = 0) -> np.ndarray | None:
    """The epipole e' of the plane + parallax model from the homography's residuals, or None
    when they show no parallax (Irani & Anandan 1998; REFERENCE.md sec. 5b).

    A static point x maps to ``x' ~ H x + gamma(x) e'``: its residual ``x' - H(x)`` lies on the
    line through ``H(x)`` and the epipole. Each residual longer than PARALLAX_SIGNIFICANCE noise
    scales gives such a line; the epipole is the point (homogeneous: possibly at infinity, a
    camera translating across the view) that most of those lines pass through, found by
    RANSAC over pairs of lines and refined by reweighted least squares of the residuals'
    components across the line to it. None when fewer than MIN_PARALLAX_SHARE of the points
    have a significant residual (a rotating camera, a planar scene: the homography explains
    it) or fewer than MIN_EPIPOLE_SUPPORT of those are on the lines to the best epipole (the
    residuals are something else: water, movers, flow errors).

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        ``H(x)``, in frame t + 1's pixels.
    residuals : ndarray, shape (N, 2)
        ``x' - H(x)``, px.
    sigma : float
        Noise scale of one component of the residual, px.
    rng : Generator, int or None

    Returns
    -------
    ndarray, shape (3,), or None
        The homogeneous epipole in frame t + 1's pixels, unit norm.

    Examples
    --------
    A camera moving towards the scene: every static point's residual points away from the
    focus of expansion, here (100, 60).

    >>> rng = np.random.default_rng(0)
    >>> points = rng.uniform(0, 200, (400, 2))
    >>> residuals = (points - [100.0, 60.0]) * rng.uniform(0.01, 0.05, (400, 1))
    >>> e = fit_epipole(points, residuals + rng.normal(0, 0.05, (400, 2)), 0.05)
    >>> np.round(e[:2] / e[2]).tolist()
    [100.0, 60.0]
    >>> fit_epipole(points, rng.normal(0, 0.05, (400, 2)), 0.05) is None  # no parallax
    True
    """
    points = np.asarray(points, np.float64).reshape(-1, 2)
    residuals = np.asarray(residuals, np.float64).reshape(-1, 2)
    if len(points) != len(residuals):
        raise ValueError(f"points and residuals must have the same length; got {len(points)} and {len(residuals)}")
    length = np.hypot(residuals[:, 0], residuals[:, 1])
    significant = np.flatnonzero(length > PARALLAX_SIGNIFICANCE * sigma)
    if len(significant) < max(MIN_PARALLAX_SHARE * len(points), 8):
        return None
    rng = np.random.default_rng(rng)
    if len(significant) > EPIPOLE_SAMPLES:
        significant = rng.choice(significant, EPIPOLE_SAMPLES, replace=False)
    # normalised coordinates (centred, unit spread) keep the homogeneous algebra conditioned
    centre = points[significant].mean(axis=0)
    scale = max(float(np.abs(points[significant] - centre).max()), 1e-9)
    p = (points[significant] - centre) / scale
    r = residuals[significant]
    n = np.column_stack([-r[:, 1], r[:, 0]]) / length[significant, None]  # unit normals of the residual lines
    lines = np.column_stack([n, -(n * p).sum(axis=1)])  # l . (x, y, 1) = signed distance to the line
    pairs = rng.integers(0, len(p), (EPIPOLE_HYPOTHESES, 2))
    hypotheses = np.cross(lines[pairs[:, 0]], lines[pairs[:, 1]])
    good = np.linalg.norm(hypotheses, axis=1) > 1e-12
    if not good.any():
        return None
    hypotheses = hypotheses[good] / np.linalg.norm(hypotheses[good], axis=1, keepdims=True)
    cut = PARALLAX_CUT * sigma
    scores = np.minimum(_across(hypotheses, p, r) ** 2, cut * cut).sum(axis=1)  # MSAC
    e = hypotheses[int(np.argmin(scores))]
    for _ in range(3):  # reweighted least squares on the inliers: |r| (l . e) / |d| is r's component across
        across = _across(e[None], p, r)[0]
        inliers = np.abs(across) < cut
        if inliers.sum() < 2:
            return None
        d = e[None, :2] - e[2] * p[inliers]
        weights = length[significant][inliers] / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
        e = np.linalg.svd(lines[inliers] * weights[:, None], full_matrices=False)[2][-1]  # (N, 3): its full U would be N x N (23 ms at N = 2000)
    across = _across(e[None], p, r)[0]
    if np.mean(np.abs(across) < cut) < MIN_EPIPOLE_SUPPORT:
        return None
    # back to pixels: x_n = (x - centre) / scale
    T = np.array([[scale, 0.0, centre[0]], [0.0, scale, centre[1]], [0.0, 0.0, 1.0]])
    e = T @ e
    return e / np.linalg.norm(e)


@dataclass(frozen=True)
class FocusOfExpansion:
    """The epipole of a camera moving forwards or backwards, in the view.

    Attributes
    ----------
    point : ndarray, shape (2,)
        Where it is, in the pixels of the frame the residuals end in.
    sign : float
        +1 where most of the static scene's parallax points away from it (points nearer than
        the homography's plane, the camera moving forwards), -1 where most points towards it.
    across : float
        How far (px, a robust standard deviation) the residuals of the static scene stray
        across the lines through it: the flow's error there.
    """

    point: np.ndarray
    sign: float
    across: float


def focus_of_expansion(points: np.ndarray, residuals: np.ndarray, sigma: float, size: tuple[int, int], *, rng: np.random.Generator | int | None = 0) -> FocusOfExpansion | None:
    """The focus of expansion of a camera moving along its axis (a car's, a walker's), from
    the homography's residuals, or None when there is none in view.

    :func:`fit_epipole`'s epipole, kept only when it lies in the view and the parallax on the
    lines through it is the scene's: it surrounds the point over half a turn or more (at least
    FOCUS_MIN_SECTORS of the eight 45-degree sectors around it hold FOCUS_SECTOR_SHARE of it)
    and spreads over FOCUS_MIN_WIDTH of the view's width. A camera that pans, or translates
    sideways, has its epipole far outside the view; the parallel residuals of one large mover
    meet far away, or, for a mover coming nearer, fill a compact disc around it.

    Parameters
    ----------
    points : ndarray, shape (N, 2)
        ``H(x)``, in frame t + 1's pixels.
    residuals : ndarray, shape (N, 2)
        ``x' - H(x)``, px.
    sigma : float
        Noise scale of one component of the residual, px.
    size : (int, int)
        The view's width and height, px.
    rng : Generator, int or None

    Returns
    -------
    FocusOfExpansion or None

    Examples
    --------
    A car's camera moving forwards over a road: the road's points (the lower half of the view)
    move away from the focus, at (160, 100), the more the nearer they are.

    >>> rng = np.random.default_rng(0)
    >>> points = np.column_stack([rng.uniform(0, 320, 600), rng.uniform(110, 240, 600)])
    >>> residuals = (points - [160.0, 100.0]) * (0.002 * (points[:, 1:] - 100.0))
    >>> focus = focus_of_expansion(points, residuals + rng.normal(0, 0.05, (600, 2)), 0.05, (320, 240))
    >>> np.round(focus.point).tolist(), focus.sign
    ([160.0, 100.0], 1.0)
    >>> sideways = np.tile([0.8, 0.0], (600, 1)) * (0.01 * (points[:, 1:] - 100.0))  # a dolly: at infinity
    >>> focus_of_expansion(points, sideways + rng.normal(0, 0.05, (600, 2)), 0.05, (320, 240)) is None
    True
    """
    points = np.asarray(points, np.float64).reshape(-1, 2)
    residuals = np.asarray(residuals, np.float64).reshape(-1, 2)
    e = fit_epipole(points, residuals, sigma, rng=rng)
    width, height = size
    if e is None or abs(e[2]) < 1e-9:
        return None
    point = e[:2] / e[2]
    if not (0.0 <= point[0] <= width and 0.0 <= point[1] <= height):
        return None
    length = np.hypot(residuals[:, 0], residuals[:, 1])
    on_lines = (length > PARALLAX_SIGNIFICANCE * sigma) & (np.abs(_across(e[None], points, residuals)[0]) < PARALLAX_CUT * sigma)
    if on_lines.sum() < 8:
        return None
    d = points[on_lines] - point
    sector = np.floor((np.arctan2(d[:, 1], d[:, 0]) + np.pi) / (np.pi / 4)).astype(np.int64) % 8
    share = np.bincount(sector, minlength=8) / len(sector)
    lo, hi = np.percentile(points[on_lines, 0], [5, 95])
    if (share >= FOCUS_SECTOR_SHARE).sum() < FOCUS_MIN_SECTORS or hi - lo < FOCUS_MIN_WIDTH * width:
        return None
    outwards = float(np.mean((residuals[on_lines] * d).sum(axis=1) > 0))
    across = float(np.median(np.abs(_across(e[None], points[on_lines], residuals[on_lines])[0]))) / 0.6745
    return FocusOfExpansion(point=point, sign=1.0 if outwards >= 0.5 else -1.0, across=across)


def _across(epipoles: np.ndarray, p: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The component (px) of each residual ``r`` (N, 2) at ``p`` (N, 2) across the direction from
    ``p`` to each homogeneous epipole (M, 3): an (M, N) array."""
    dx = epipoles[:, None, 0] - epipoles[:, None, 2] * p[None, :, 0]
    dy = epipoles[:, None, 1] - epipoles[:, None, 2] * p[None, :, 1]
    return (r[None, :, 0] * dy - r[None, :, 1] * dx) / np.maximum(np.hypot(dx, dy), 1e-12)


def parallax_field(field: np.ndarray, epipole: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The part of a smooth background ``field`` (H x W x 2) along the epipolar lines: at each
    pixel its component towards (or away from) the epipole, the rest dropped. A static point's
    residual after the homography is its parallax, along the line to the epipole; what crosses
    the lines is independent motion, which the field must not absorb (REFERENCE.md sec. 5b).

    Parameters
    ----------
    field : ndarray, shape (H, W, 2)
    epipole : ndarray, shape (3,)
        Homogeneous, in the pixels of ``points``.
    points : ndarray, shape (H, W, 2)
        Where each pixel of ``field`` is in the epipole's frame (``H(x)``).

    Returns
    -------
    ndarray, shape (H, W, 2), float32

    Examples
    --------
    >>> field = np.zeros((1, 2, 2), np.float32); field[0, :] = (1.0, 1.0)
    >>> points = np.array([[[0.0, 0.0], [0.0, 5.0]]])
    >>> parallax_field(field, np.array([10.0, 0.0, 1.0]), points).astype(np.float64).round(2).tolist()  # epipole at (10, 0)
    [[[1.0, 0.0], [0.4, -0.2]]]
    """
    dx = epipole[0] - epipole[2] * points[..., 0]
    dy = epipole[1] - epipole[2] * points[..., 1]
    norm2 = np.maximum(dx * dx + dy * dy, 1e-24)
    along = (field[..., 0] * dx + field[..., 1] * dy) / norm2
    return np.stack([along * dx, along * dy], axis=-1).astype(np.float32)

