"""Colour refinement of a declared object's mask (REFERENCE.md sec. 5: where the motion is
ambiguous, colour and a boundary prior decide): GrabCut started from the residual's seed,
kept only where the object's colours tell it from its surroundings."""

from __future__ import annotations

import cv2
import numpy as np

from kinetrack.density import bhattacharyya
from kinetrack.detection._regions import extend_to_border

__all__ = ["refine_with_colour"]

REFINE_MARGIN = 0.5  # colour refinement looks this far around a declared region (fraction of its size)
REFINE_MIN_PX = 8  # and at least this far (working px)
REFINE_ITERATIONS = 3  # GrabCut iterations
GMM_COMPONENTS = 5  # the colour mixtures of GrabCut (fixed by OpenCV)
COLOUR_VARIANCE_FLOOR = 1.0  # added to a mixture component's covariance (uint8 levels squared)
REFINE_AREA = (0.5, 2.0)  # a refined mask is kept if its area is within these factors of the seed's hull
REFINE_MAX_OVERLAP = 0.3  # colour is believed only where object and surroundings overlap less (Bhattacharyya)
COLOUR_BINS = 8  # per channel, for the overlap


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
    the ``window``'s pixels ``inside`` the mask and outside it: 1 when the colours are the same."""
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
    inside = _grabcut(image, labels, hull)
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
