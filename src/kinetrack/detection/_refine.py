"""Refinement of a declared object's mask (REFERENCE.md sec. 5): by brightness, the pixels
that the object's own warp explains better than the background's (the paper's segmentation
data term, sharper than dense flow, which blurs an object's motion into a halo around it); and
by colour, where the motion is ambiguous, colour and a boundary prior decide: GrabCut started
from the seed, kept only where the object's colours tell it from its surroundings."""

from __future__ import annotations

import cv2
import numpy as np

from kinetrack.density import bhattacharyya
from kinetrack.detection._regions import FOLLOW_GROWTH_PX, PART_MARGIN, extend_to_border

__all__ = ["refine_window_with_brightness", "refine_with_brightness", "refine_with_colour"]

BRIGHTNESS_WINDOW_PX = 7  # the window (working px, about one DIS patch) over which the two warps' brightness errors are compared
BRIGHTNESS_MARGIN = 1.0  # a pixel is the object's where its warp beats the background's by this much (mean normalised squared error)
PIECE_FRACTION = 0.05  # pieces smaller than this fraction of the largest are left out (glints on water, reflections in a window)

REFINE_MARGIN = 0.5  # colour refinement looks this far around a declared region (fraction of its size)
REFINE_MIN_PX = 8  # and at least this far (working px)
REFINE_ITERATIONS = 3  # GrabCut iterations
REFINE_MAX_PX = 20_000  # a larger window is refined at this many pixels and scaled back (GrabCut's cost grows with the pixels)
GMM_COMPONENTS = 5  # the colour mixtures of GrabCut (fixed by OpenCV)
COLOUR_VARIANCE_FLOOR = 1.0  # added to a mixture component's covariance (uint8 levels squared)
REFINE_AREA = (0.5, 2.0)  # a refined mask is kept if its area is within these factors of the seed's hull
REFINE_MAX_OVERLAP = 0.3  # colour is believed only where object and surroundings overlap less (Bhattacharyya)
COLOUR_BINS = 8  # per channel, for the overlap


def refine_with_brightness(
    seed: np.ndarray,
    shift: np.ndarray,
    gray: np.ndarray,
    previous: np.ndarray,
    difference: np.ndarray,
    gradient2: np.ndarray,
    sigma_n: float,
    warp_variance: float,
    min_area: int,
    band: int = 0,
) -> np.ndarray | None:
    """The object's mask in frame t: the pixels around a declared region that its own motion
    explains better than the background's warp does, by brightness (REFERENCE.md sec. 5, the
    segmentation's data term). Dense flow spreads an object's motion over a halo around it
    (DIS's patches and smoothing: on DAVIS-train the residual's first boxes had IoU 0.24-0.48
    with the annotation for rollerblade, tennis, motocross, motorbike, soccerball, the halo
    two to three times the object's width); the brightness does not blur.

    For x in a window around the region and its image moved by ``shift``, with the object's
    error ``e_v = I_t(x) − I_{t-1}(x − v)`` and the background's ``e_w`` (``difference``), both
    normalised by the variance the detector gives the brightness residual,
    ``σ²(x) = σ_n² + |∇I(x)|² σ_w²``, the log-likelihood ratio ``(e_w² − e_v²) / σ²(x)`` is
    averaged over BRIGHTNESS_WINDOW_PX windows (block matching of the two warps); the object
    is where it exceeds BRIGHTNESS_MARGIN, in the connected pieces that meet the region or its
    moved image and are at least PIECE_FRACTION of the largest of them (glints on water,
    reflections in a shop window and the objects' shadows pass the test in small pieces
    around an object: on DAVIS-train's first boxes, IoU >= 0.5 for 17 of 30 videos with all
    pieces, 22 with this cut), less their pixels whose own 3 x 3 neighbourhood the object's
    warp does not explain better (the fringe of half a window that the average spreads
    outside the object). Flat pixels, which neither warp explains better, are left out:
    colour refinement (:func:`refine_with_colour`) fills them.

    Parameters
    ----------
    seed : ndarray, shape (H, W), bool
        The region's pixels as the residual marks them (where the object was in frame t-1,
        in frame t's coordinates). Not empty.
    shift : ndarray, shape (2,)
        The region's own motion v (px per frame).
    gray, previous : ndarray, shape (H, W), float32
        Frames t and t-1 in [0, 1].
    difference, gradient2 : ndarray, shape (H, W)
        The background warp's brightness residual and the squared gradient of frame t
        (:func:`~kinetrack.detection._evidence.brightness_difference`).
    sigma_n : float
        The brightness noise scale.
    warp_variance : float
        σ_w² (px²), the warp's variance.
    min_area : int
    band : int
        Width (px) of the border band where residuals are not trusted.

    Returns
    -------
    ndarray, shape (H, W), bool, or None
        None when fewer than ``min_area`` pixels are the object's, or when they reach the
        border band (an object entering or leaving the view: part of it is not in the other
        frame, whose brightness the test needs; a plate sliding over the lens at 80 px/frame
        was declared twice, its sharp first mask too small to be followed).

    Examples
    --------
    A textured square (x 33-52, y 20-39 in frame t) moving 3 px right over a still textured
    background, and the halo that a blurred flow would mark around it (x 20-59, y 10-49):

    >>> rng = np.random.default_rng(0)
    >>> previous = cv2.GaussianBlur(rng.random((60, 80)).astype(np.float32), (0, 0), 1.0)
    >>> gray = previous.copy()
    >>> gray[20:40, 33:53] = previous[20:40, 30:50]
    >>> g = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8) ** 2 + cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8) ** 2
    >>> halo = np.zeros((60, 80), bool); halo[10:50, 20:60] = True
    >>> mask = refine_with_brightness(halo, np.array([3.0, 0.0]), gray, previous, gray - previous, g, 0.01, 0.1, 30)
    >>> ys, xs = np.nonzero(mask)
    >>> int(xs.min()), int(xs.max()), int(ys.min()), int(ys.max())
    (33, 52, 19, 40)
    """
    ys, xs = np.nonzero(seed)
    x0, y0 = int(xs.min()), int(ys.min())
    found = refine_window_with_brightness(seed[y0 : int(ys.max()) + 1, x0 : int(xs.max()) + 1], x0, y0, shift, gray, previous, difference, gradient2, sigma_n, warp_variance, min_area, band)
    if found is None:
        return None
    mask, mx, my = found
    out = np.zeros_like(seed)
    out[my : my + mask.shape[0], mx : mx + mask.shape[1]] = mask
    return out


def refine_window_with_brightness(
    seed: np.ndarray,
    x0: int,
    y0: int,
    shift: np.ndarray,
    gray: np.ndarray,
    previous: np.ndarray,
    difference: np.ndarray,
    gradient2: np.ndarray,
    sigma_n: float,
    warp_variance: float,
    min_area: int,
    band: int = 0,
) -> tuple[np.ndarray, int, int] | None:
    """:func:`refine_with_brightness` of a seed given in its window: ``seed`` (h x w, bool) has
    its top-left pixel at column ``x0``, row ``y0`` of the frame; returns the object's mask
    cropped to its pixels and where that crop's top-left pixel is, ``(mask, x, y)``, or None.
    Only windows of the frame are read and written, so that cutting every followed object's
    mask every frame (``DetectorConfig.follow_by_brightness``) costs the objects' area, not the
    frame's times the objects (vtest.avi, 6.5 objects a frame: 35-44 ms a frame before, 7 after,
    measured beside a running benchmark).

    Examples
    --------
    The square of :func:`refine_with_brightness`'s example, its halo given as a window:

    >>> rng = np.random.default_rng(0)
    >>> previous = cv2.GaussianBlur(rng.random((60, 80)).astype(np.float32), (0, 0), 1.0)
    >>> gray = previous.copy()
    >>> gray[20:40, 33:53] = previous[20:40, 30:50]
    >>> g = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8) ** 2 + cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8) ** 2
    >>> mask, x, y = refine_window_with_brightness(np.ones((40, 40), bool), 20, 10, np.array([3.0, 0.0]), gray, previous, gray - previous, g, 0.01, 0.1, 30)
    >>> x, y, x + mask.shape[1] - 1, y + mask.shape[0] - 1
    (33, 19, 52, 40)
    """
    h, w = gray.shape
    sh, sw = seed.shape
    dx, dy = (int(v) for v in np.rint(shift))
    # the seed and its image moved by its shift (in the view): painted in the box of both
    ux0, uy0 = max(min(x0, x0 + dx), 0), max(min(y0, y0 + dy), 0)
    ux1, uy1 = min(max(x0, x0 + dx) + sw, w), min(max(y0, y0 + dy) + sh, h)
    either = np.zeros((uy1 - uy0, ux1 - ux0), bool)
    for ox, oy in ((x0, y0), (x0 + dx, y0 + dy)):
        cx0, cy0, cx1, cy1 = max(ox, ux0), max(oy, uy0), min(ox + sw, ux1), min(oy + sh, uy1)
        if cx1 > cx0 and cy1 > cy0:
            either[cy0 - uy0 : cy1 - uy0, cx0 - ux0 : cx1 - ux0] |= seed[cy0 - oy : cy1 - oy, cx0 - ox : cx1 - ox]
    bx, by, bw, bh = cv2.boundingRect(either.view(np.uint8))  # where they are, tight
    tx0, ty0 = ux0 + bx, uy0 + by
    gx = FOLLOW_GROWTH_PX + int(PART_MARGIN * bw)
    gy = FOLLOW_GROWTH_PX + int(PART_MARGIN * bh)
    x0, y0, x1, y1 = max(tx0 - gx, 0), max(ty0 - gy, 0), min(tx0 + bw + gx, w), min(ty0 + bh + gy, h)
    window = np.zeros((y1 - y0, x1 - x0), bool)
    window[ty0 - y0 : ty0 - y0 + bh, tx0 - x0 : tx0 - x0 + bw] = either[by : by + bh, bx : bx + bw]
    either = window
    # I_{t-1}(x - v) over the window, bilinear, the coordinates clipped to the view
    map_x = np.broadcast_to(np.clip(np.arange(x0, x1, dtype=np.float64) - shift[0], 0, w - 1).astype(np.float32), either.shape)
    map_y = np.broadcast_to(np.clip(np.arange(y0, y1, dtype=np.float64) - shift[1], 0, h - 1).astype(np.float32)[:, None], either.shape)
    moved_image = cv2.remap(previous, np.ascontiguousarray(map_x), np.ascontiguousarray(map_y), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    e_v = gray[y0:y1, x0:x1] - moved_image
    e_w = difference[y0:y1, x0:x1]
    variance = sigma_n * sigma_n + gradient2[y0:y1, x0:x1] * np.float32(warp_variance)
    ratio = ((e_w * e_w - e_v * e_v) / variance).astype(np.float32)
    k = BRIGHTNESS_WINDOW_PX
    own = cv2.boxFilter(ratio, -1, (k, k)) > BRIGHTNESS_MARGIN
    _, labels, stats, _ = cv2.connectedComponentsWithStats(own.astype(np.uint8), connectivity=8)
    hit = np.unique(labels[own & either])
    hit = hit[hit > 0]
    if len(hit) == 0:
        return None
    areas = stats[hit, cv2.CC_STAT_AREA]
    keep = np.isin(labels, hit[areas >= PIECE_FRACTION * areas.max()])
    keep &= cv2.boxFilter(ratio, -1, (3, 3)) > 0  # not the window's fringe outside the object
    if keep.sum() < min_area:
        return None
    kx, ky, kw, kh = cv2.boundingRect(keep.view(np.uint8))
    reach = band + FOLLOW_GROWTH_PX
    if kx + x0 <= reach or ky + y0 <= reach or kx + kw - 1 + x0 >= w - 1 - reach or ky + kh - 1 + y0 >= h - 1 - reach:
        return None  # entering or leaving the view: part of it has no brightness in the other frame
    return keep[ky : ky + kh, kx : kx + kw], x0 + kx, y0 + ky


def _colour_mixture(pixels: np.ndarray) -> np.ndarray:
    """A GMM_COMPONENTS-component colour mixture of ``pixels`` (N, 3) in the layout of
    ``cv2.grabCut``'s models (weights, means, covariances; shape (1, 65)): the pixels sorted by
    brightness and cut into equal parts. Deterministic, where GrabCut's own start (k-means
    from OpenCV's global random state) would make a declaration depend on what ran before."""
    k = GMM_COMPONENTS
    parts = np.array_split(pixels[np.argsort(pixels.sum(axis=1), kind="stable")], k)
    weights = np.array([len(part) / len(pixels) for part in parts])
    means = np.array([part.mean(axis=0) if len(part) else np.zeros(3) for part in parts])
    covariances = np.array([(np.cov(part, rowvar=False) if len(part) > 1 else np.zeros((3, 3))) + COLOUR_VARIANCE_FLOOR * np.eye(3) for part in parts])
    return np.concatenate([weights, means.ravel(), covariances.ravel()])[None]


def _colour_overlap(window: np.ndarray, inside: np.ndarray) -> float:
    """Bhattacharyya coefficient between the colour histograms (COLOUR_BINS per channel) of
    the ``window``'s pixels ``inside`` the mask and outside it: 1 when the colours are the same,
    and when either side is empty (a mask that fills its window tells nothing from anything)."""
    if inside.all() or not inside.any():
        return 1.0
    codes = (window.reshape(-1, 3).astype(np.int64) * COLOUR_BINS // 256) @ np.array([COLOUR_BINS * COLOUR_BINS, COLOUR_BINS, 1])
    n = COLOUR_BINS**3
    p = np.bincount(codes[inside.ravel()], minlength=n).astype(np.float64)
    q = np.bincount(codes[~inside.ravel()], minlength=n).astype(np.float64)
    return bhattacharyya(p / p.sum(), q / q.sum())


def refine_with_colour(colour: np.ndarray, seed: np.ndarray, band: int = 0) -> np.ndarray | None:
    """The object's mask from the ``seed`` (the pixels its residual marks) and the colour
    image: GrabCut (Rother, Kolmogorov & Blake 2004), colour mixtures of object and
    surroundings with a contrast-sensitive boundary-length prior, started from the seed's
    convex hull as probable object and the rest of a window REFINE_MARGIN of its size around
    as probable background (REFERENCE.md sec. 5: where the motion is ambiguous, in textureless
    parts, colour and a boundary prior decide). The residual of a flat-coloured object marks
    little more than its edges. GrabCut's mixtures are started deterministically
    (:func:`_colour_mixture`). None when the result is not believable: its area not within
    REFINE_AREA of the hull's, or its colours overlapping those around it by more than
    REFINE_MAX_OVERLAP (:func:`_colour_overlap`; the synthetic suite's objects 0.01-0.12,
    DAVIS's grey cars 0.55-0.61). Then the seed stands.

    Parameters
    ----------
    colour : ndarray, shape (H, W, 3), uint8
    seed : ndarray, shape (H, W), bool
        Not empty.
    band : int
        Width (px) of the band along the border where residuals are zeroed: a seed that
        reaches it is taken on to the image's edge. On the synthetic suite this declared an
        object entering at the top 9 frames after it appeared, missed before (first box IoU
        0.42).

    Returns
    -------
    ndarray, shape (H, W), bool, or None
    """
    h, w = seed.shape
    window, hull_points = _window(seed, band)
    rx0, ry0, rx1, ry1 = window
    labels = _initial_labels(window, hull_points - [rx0, ry0], (h, w))
    if labels is None:
        return None
    hull = labels == cv2.GC_PR_FGD
    image = np.ascontiguousarray(colour[ry0:ry1, rx0:rx1])
    inside = _grabcut_at_most(image, labels, hull, REFINE_MAX_PX)
    if inside is None:
        return None
    lo, hi = REFINE_AREA
    if not lo * hull.sum() <= inside.sum() <= hi * hull.sum():
        return None
    if _colour_overlap(image, inside) > REFINE_MAX_OVERLAP:
        return None  # the object's colours do not tell it from its surroundings
    out = np.zeros_like(seed)
    out[ry0:ry1, rx0:rx1] = inside
    return out


def _window(seed: np.ndarray, band: int) -> tuple[tuple[int, int, int, int], np.ndarray]:
    """The window ``x0, y0, x1, y1`` that GrabCut looks at (the seed's box grown by
    REFINE_MARGIN of its size, at least REFINE_MIN_PX) and the points (N, 2) whose convex hull
    is the probable object: the seed's pixels and, where the seed reaches the border band, the
    image's edge (an object entering the view: its residual is not trusted in the band, its
    colour is)."""
    h, w = seed.shape
    ys, xs = np.nonzero(seed)
    x0, x1, y0, y1 = int(xs.min()), int(xs.max()) + 1, int(ys.min()), int(ys.max()) + 1
    px = max(int(REFINE_MARGIN * (x1 - x0)), REFINE_MIN_PX)
    py = max(int(REFINE_MARGIN * (y1 - y0)), REFINE_MIN_PX)
    rx0, ry0, rx1, ry1 = max(x0 - px, 0), max(y0 - py, 0), min(x1 + px, w), min(y1 + py, h)
    points = np.stack([xs, ys], axis=1)
    ex, ey, ew, eh = (int(v) for v in extend_to_border(np.array([x0, y0, x1 - x0, y1 - y0], float), (w, h), band))
    ex1, ey1 = ex + ew, ey + eh
    corners = []
    if ex == 0:
        corners += [(0, y0), (0, y1 - 1)]
    if ex1 == w:
        corners += [(w - 1, y0), (w - 1, y1 - 1)]
    if ey == 0:
        corners += [(ex, 0), (ex1 - 1, 0)]
    if ey1 == h:
        corners += [(ex, h - 1), (ex1 - 1, h - 1)]
    if corners:
        points = np.concatenate([points, np.array(corners)])
    return (min(rx0, ex), min(ry0, ey), max(rx1, ex1), max(ry1, ey1)), points


def _initial_labels(window: tuple[int, int, int, int], hull_points: np.ndarray, size: tuple[int, int]) -> np.ndarray | None:
    """GrabCut's starting labels over the window: the points' convex hull probable object,
    the rest probable background, the window's edges inside the image certain background (at
    the image's edge the object may go on). None when the hull fills the window."""
    rx0, ry0, rx1, ry1 = window
    h, w = size
    labels = np.full((ry1 - ry0, rx1 - rx0), cv2.GC_PR_BGD, np.uint8)
    cv2.fillConvexPoly(labels, cv2.convexHull(hull_points.astype(np.int32)), cv2.GC_PR_FGD)
    if (labels == cv2.GC_PR_FGD).all():
        return None
    if ry0 > 0:
        labels[0] = cv2.GC_BGD
    if ry1 < h:
        labels[-1] = cv2.GC_BGD
    if rx0 > 0:
        labels[:, 0] = cv2.GC_BGD
    if rx1 < w:
        labels[:, -1] = cv2.GC_BGD
    return labels


def _grabcut_at_most(image: np.ndarray, labels: np.ndarray, hull: np.ndarray, max_px: int) -> np.ndarray | None:
    """:func:`_grabcut` on a window of more than ``max_px`` pixels scaled down to ``max_px``
    (its cost is about linear in the pixels: 0.54 s for a 420x480 window, DAVIS stroller's
    first declaration), the object scaled back up to the window."""
    h, w = labels.shape
    if h * w <= max_px:
        return _grabcut(image, labels, hull)
    f = float(np.sqrt(max_px / (h * w)))
    size = (max(round(w * f), 2), max(round(h * f), 2))
    small_labels = cv2.resize(labels, size, interpolation=cv2.INTER_NEAREST)
    small_hull = small_labels == cv2.GC_PR_FGD
    if not small_hull.any() or small_hull.all():
        return _grabcut(image, labels, hull)
    inside = _grabcut(cv2.resize(image, size, interpolation=cv2.INTER_AREA), small_labels, small_hull)
    if inside is None:
        return None
    return cv2.resize(inside.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR) >= 0.5


def _grabcut(image: np.ndarray, labels: np.ndarray, hull: np.ndarray) -> np.ndarray | None:
    """GrabCut's object from the starting ``labels`` (mixtures started deterministically,
    :func:`_colour_mixture`): the connected piece of it that holds most of the ``hull``; None
    when it finds no object."""
    pixels = image.reshape(-1, 3).astype(np.float64)
    background = _colour_mixture(pixels[labels.ravel() != cv2.GC_PR_FGD])
    foreground = _colour_mixture(pixels[hull.ravel()])
    cv2.grabCut(image, labels, None, background, foreground, REFINE_ITERATIONS, cv2.GC_EVAL)
    inside = (labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)
    count, components = cv2.connectedComponents(inside.astype(np.uint8), connectivity=8)
    if count < 2:
        return None
    overlap = np.bincount(components[hull], minlength=count)
    overlap[0] = 0
    return components == int(np.argmax(overlap))
