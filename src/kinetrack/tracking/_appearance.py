"""Appearance trackers: kernel-based mean-shift tracking (Comaniciu, Ramesh & Meer, "Kernel-
based object tracking", PAMI 2003) and CAMShift (Bradski, "Computer vision face tracking for
use in a perceptual user interface", 1998); REFERENCE.md sec. 4."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from kinetrack.density import Kernel, get_kernel
from kinetrack.image import as_uint8, check_image

__all__ = ["CamShiftTracker", "MeanShiftTracker", "TrackState", "bhattacharyya"]

COLOR_SPACES = ("rgb", "hsv", "gray")
EPSILON_PX = 0.5  # the mean-shift localisation stops when the centre moves less than this
MAX_ITERATIONS = 20
MAX_HALVINGS = 4  # step halvings per iteration while the similarity decreases
SCALE_STEP = 0.1  # candidate scales h (1 - step), h, h (1 + step)
SCALE_SMOOTHING = 0.1  # gamma of h <- gamma h_opt + (1 - gamma) h (Comaniciu 2003, eq. 28)
BACKGROUND_AREA = 3.0  # the background ring has this many times the target's area
LOST_SIMILARITY = 0.5  # Bhattacharyya coefficient below which the track is reported lost
MIN_SIDE_PX = 4.0
SEARCH_REACH = 3.0  # half-sizes around the last centre that a frame's search may visit
VELOCITY_SMOOTHING = 0.5  # weight of the newest displacement in the velocity estimate


def bhattacharyya(p: np.ndarray, q: np.ndarray) -> float:
    """Bhattacharyya coefficient ``sum_u sqrt(p_u q_u)`` of two normalised histograms.

    Examples
    --------
    >>> bhattacharyya(np.array([0.5, 0.5]), np.array([0.5, 0.5]))
    1.0
    >>> bhattacharyya(np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    0.0
    """
    p, q = np.asarray(p, float), np.asarray(q, float)
    if p.shape != q.shape:
        raise ValueError(f"histograms must have the same shape; got {p.shape} and {q.shape}")
    return float(np.sqrt(p * q).sum())


@dataclass(frozen=True, kw_only=True)
class TrackState:
    """A single-object tracker's estimate after a frame.

    Attributes
    ----------
    box : ndarray, shape (4,)
        ``(x, y, w, h)``, axis-aligned.
    similarity : float
        Bhattacharyya coefficient between the target model and the candidate (1: identical).
    iterations : int
        Mean-shift iterations used.
    lost : bool
        Similarity below the loss threshold: the estimate should not be trusted.
    angle : float
        Orientation of the target's major axis, radians (CAMShift; 0 for mean shift).
    """

    box: np.ndarray
    similarity: float
    iterations: int
    lost: bool
    angle: float = 0.0


def _check_box(box: object, shape: tuple[int, ...]) -> np.ndarray:
    box = np.asarray(box, dtype=np.float64)
    if box.shape != (4,) or not np.isfinite(box).all():
        raise ValueError(f"box must be 4 finite numbers (x, y, w, h); got {box!r}")
    if box[2] < MIN_SIDE_PX or box[3] < MIN_SIDE_PX:
        raise ValueError(f"box must be at least {MIN_SIDE_PX:g} px wide and high; got {box[2]:g}x{box[3]:g}")
    height, width = shape[:2]
    if box[0] >= width or box[1] >= height or box[0] + box[2] <= 0 or box[1] + box[3] <= 0:
        raise ValueError(f"box {box.tolist()} lies outside the {width}x{height} frame")
    return box


class _ColorBins:
    """Quantisation of pixels into histogram bins."""

    def __init__(self, bins: tuple[int, ...], color_space: str) -> None:
        if color_space not in COLOR_SPACES:
            raise ValueError(f"color_space must be one of {COLOR_SPACES}; got {color_space!r}")
        expected = 1 if color_space == "gray" else 3
        if len(bins) != expected or not all(isinstance(b, int) and 1 <= b <= 256 for b in bins):
            raise ValueError(f"bins must be {expected} ints in [1, 256] for color_space {color_space!r}; got {bins!r}")
        self.bins, self.color_space = tuple(bins), color_space
        self.size = int(np.prod(bins))
        # per-channel lookup tables: value -> bin * stride
        strides = np.cumprod((1,) + tuple(bins[:0:-1]))[::-1]
        ranges = (180, 256, 256) if color_space == "hsv" else (256, 256, 256)
        self._tables = [((np.arange(256) * b // ranges[c]).clip(0, b - 1) * s).astype(np.int32) for c, (b, s) in enumerate(zip(bins, strides))]

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """Bin index of every pixel, int32 array of the image's (H, W)."""
        image = as_uint8(check_image(image, "frame"))
        if self.color_space == "gray":
            gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
            return self._tables[0][gray]
        if image.ndim == 2:
            image = np.repeat(image[..., None], 3, axis=2)
        if self.color_space == "hsv":
            image = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
        return self._tables[0][image[..., 0]] + self._tables[1][image[..., 1]] + self._tables[2][image[..., 2]]


class MeanShiftTracker:
    """Follow one target by the kernel-weighted colour histogram of an ellipse around it.

    Parameters
    ----------
    bins : tuple of int
        Histogram bins per channel.
    color_space : {"rgb", "hsv", "gray"}
    kernel : str or Kernel
        The spatial kernel of the histograms; mean shift weighs pixels by its shadow
        ("epanechnikov": a flat window, Comaniciu 2003's choice).
    adapt_scale : bool
        Try h (1 ± 10 %) each frame, keep the most similar, smooth with gamma = 0.1.
    background_weighting : bool
        Corrected background-weighted histogram (Ning, Zhang, Zhang & Wu, IET Comput. Vis.
        2012): colours frequent around the target are down-weighted in the target model.
    predict_motion : bool
        Start each frame's search where a smoothed constant-velocity model puts the target
        (Comaniciu 2003, sec. 6), not where it was. Off by default: on OTB Car4 it lowered
        the success rate from 0.20 to 0.16.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> frame = np.zeros((120, 160, 3), np.uint8)
    >>> frame[40:60, 50:80] = rng.integers(0, 256, (20, 30, 3))  # a textured target
    >>> tracker = MeanShiftTracker()
    >>> tracker.start(frame, (50, 40, 30, 20))
    >>> moved = np.roll(frame, (6, 9), axis=(0, 1))
    >>> state = tracker.update(moved)
    >>> np.round(state.box[:2]).tolist(), state.lost  # it moved by (9, 6)
    ([59.0, 46.0], False)
    """

    def __init__(
        self,
        *,
        bins: tuple[int, ...] = (16, 16, 16),
        color_space: str = "rgb",
        kernel: str | Kernel = "epanechnikov",
        adapt_scale: bool = True,
        background_weighting: bool = True,
        predict_motion: bool = False,
    ) -> None:
        self._bins = _ColorBins(tuple(bins), color_space)
        self.predict_motion = predict_motion
        self._velocity = np.zeros(2)
        self._start_of_frame = np.zeros(2)
        self.kernel = get_kernel(kernel)
        self.kernel.shadow(np.zeros(1))  # the kernel must have a shadow
        self.adapt_scale = adapt_scale
        self.background_weighting = background_weighting
        self._centre: np.ndarray | None = None
        self._half: np.ndarray | None = None
        self._q: np.ndarray | None = None

    # -- histograms ---------------------------------------------------------------------
    def _window(self, bins: np.ndarray, centre: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Pixels of the ellipse (centre, half-axes): their coordinates, bins and r."""
        h, w = bins.shape
        x0, x1 = max(int(math.floor(centre[0] - half[0])), 0), min(int(math.ceil(centre[0] + half[0])), w - 1)
        y0, y1 = max(int(math.floor(centre[1] - half[1])), 0), min(int(math.ceil(centre[1] + half[1])), h - 1)
        if x1 < x0 or y1 < y0:
            return np.zeros(0), np.zeros(0), np.zeros(0, np.int32), np.zeros(0)
        xs = np.arange(x0, x1 + 1, dtype=np.float64)
        ys = np.arange(y0, y1 + 1, dtype=np.float64)
        r = (((xs - centre[0]) / half[0]) ** 2)[None, :] + (((ys - centre[1]) / half[1]) ** 2)[:, None]
        inside = r <= 1.0
        yy, xx = np.nonzero(inside)
        return xs[xx], ys[yy], bins[y0 : y1 + 1, x0 : x1 + 1][inside], r[inside]

    def _histogram(self, pixel_bins: np.ndarray, r: np.ndarray) -> np.ndarray:
        hist = np.bincount(pixel_bins, weights=self.kernel.profile(r), minlength=self._bins.size)
        total = hist.sum()
        return hist / total if total > 0 else hist

    def _similarity(self, bins: np.ndarray, centre: np.ndarray, half: np.ndarray) -> tuple[float, np.ndarray]:
        _, _, b, r = self._window(bins, centre, half)
        p = self._histogram(b, r)
        return float(np.sqrt(p * self._q).sum()), p

    # -- public -------------------------------------------------------------------------
    def start(self, frame: np.ndarray, box: tuple[float, float, float, float]) -> None:
        """Build the target model from ``box`` ``(x, y, w, h)`` in ``frame``."""
        frame = check_image(frame, "frame")
        box = _check_box(box, frame.shape)
        bins = self._bins(frame)
        self._centre = np.array([box[0] + (box[2] - 1) / 2, box[1] + (box[3] - 1) / 2])
        self._half = np.array([box[2] / 2, box[3] / 2])
        self._velocity = np.zeros(2)
        _, _, b, r = self._window(bins, self._centre, self._half)
        if len(b) == 0:
            raise ValueError(f"box {box.tolist()} holds no pixel of the frame")
        q = self._histogram(b, r)
        if self.background_weighting:
            ring_half = self._half * math.sqrt(1 + BACKGROUND_AREA)  # ring area = 3 x target area
            _, _, ring, _ = self._window(bins, self._centre, ring_half)
            o = np.bincount(ring, minlength=self._bins.size) - np.bincount(b, minlength=self._bins.size)  # ring minus target
            positive = o[o > 0]
            if positive.size:
                v = np.minimum(positive.min() / np.where(o > 0, o, np.inf), 1.0)
                v[o <= 0] = 1.0
                q = q * v
                q /= q.sum()
        self._q = q

    def reposition(self, box: tuple[float, float, float, float]) -> None:
        """Move the target to ``box`` ``(x, y, w, h)``, keeping its colour model: the next
        :meth:`update` searches from there (a Kalman prediction, or a detection that
        measured the target)."""
        if self._q is None:
            raise RuntimeError("call start(frame, box) before reposition(box)")
        box = np.asarray(box, dtype=np.float64)
        if box.shape != (4,) or not np.isfinite(box).all() or box[2] <= 0 or box[3] <= 0:
            raise ValueError(f"box must be finite (x, y, w, h) with positive w and h; got {box.tolist()}")
        self._centre = np.array([box[0] + (box[2] - 1) / 2, box[1] + (box[3] - 1) / 2])
        self._half = np.maximum(np.array([box[2] / 2, box[3] / 2]), MIN_SIDE_PX / 2)

    def update(self, frame: np.ndarray) -> TrackState:
        """Locate the target in the next frame.

        Returns
        -------
        TrackState
            With ``lost=True`` when the best similarity is below 0.5.
        """
        if self._q is None:
            raise RuntimeError("call start(frame, box) before update(frame)")
        frame = check_image(frame, "frame")
        # only the pixels the search can reach are binned: SEARCH_REACH half-sizes around
        x0 = int(max(math.floor(self._centre[0] - SEARCH_REACH * self._half[0]), 0))
        y0 = int(max(math.floor(self._centre[1] - SEARCH_REACH * self._half[1]), 0))
        x1 = int(min(math.ceil(self._centre[0] + SEARCH_REACH * self._half[0]) + 1, frame.shape[1]))
        y1 = int(min(math.ceil(self._centre[1] + SEARCH_REACH * self._half[1]) + 1, frame.shape[0]))
        offset = np.array([x0, y0], dtype=np.float64)
        bins = self._bins(frame[y0:y1, x0:x1])
        scales = (1.0, 1.0 - SCALE_STEP, 1.0 + SCALE_STEP) if self.adapt_scale else (1.0,)  # ties keep h
        best = None
        iterations = 0
        self._start_of_frame = self._centre.copy()
        start = self._centre + (self._velocity if self.predict_motion else 0.0) - offset
        for factor in scales:
            half = np.maximum(self._half * factor, MIN_SIDE_PX / 2)
            centre, rho, used = self._localise(bins, start.copy(), half)
            iterations += used
            if best is None or rho > best[1]:
                best = (centre, rho, half)
        centre, rho, half = best
        centre = centre + offset
        if self.predict_motion:
            self._velocity = VELOCITY_SMOOTHING * (centre - self._start_of_frame) + (1 - VELOCITY_SMOOTHING) * self._velocity
        self._centre = centre
        self._half = SCALE_SMOOTHING * half + (1 - SCALE_SMOOTHING) * self._half
        box = np.array([centre[0] - (2 * self._half[0] - 1) / 2, centre[1] - (2 * self._half[1] - 1) / 2, 2 * self._half[0], 2 * self._half[1]])
        return TrackState(box=box, similarity=rho, iterations=iterations, lost=rho < LOST_SIMILARITY)

    def _localise(self, bins: np.ndarray, y0: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, float, int]:
        """Comaniciu 2003, Alg. sec. 4.2: mean-shift steps with step halving."""
        rho0, p0 = self._similarity(bins, y0, half)
        for iteration in range(1, MAX_ITERATIONS + 1):
            xs, ys, b, r = self._window(bins, y0, half)
            if len(b) == 0:
                return y0, rho0, iteration
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(p0 > 0, np.sqrt(self._q / p0), 0.0)  # w_i = sqrt(q_u / p_u(y0))
            weights = ratio[b] * self.kernel.shadow(r)
            total = weights.sum()
            if total <= 0:
                return y0, rho0, iteration
            y1 = np.array([weights @ xs, weights @ ys]) / total
            rho1, p1 = self._similarity(bins, y1, half)
            for _ in range(MAX_HALVINGS):
                if rho1 >= rho0:
                    break
                y1 = 0.5 * (y0 + y1)
                rho1, p1 = self._similarity(bins, y1, half)
            converged = np.linalg.norm(y1 - y0) < EPSILON_PX
            y0, rho0, p0 = y1, rho1, p1
            if converged:
                return y0, rho0, iteration
        return y0, rho0, MAX_ITERATIONS


class CamShiftTracker:
    """CAMShift: mean shift on the back-projection of the target's colour histogram, with the
    window's size and orientation from the back-projection's moments (Bradski 1998).

    Parameters
    ----------
    bins : tuple of int
    color_space : {"rgb", "hsv", "gray"}
    """

    def __init__(self, *, bins: tuple[int, ...] = (16, 16, 16), color_space: str = "rgb") -> None:
        self._bins = _ColorBins(tuple(bins), color_space)
        self._ratio: np.ndarray | None = None
        self._q: np.ndarray | None = None
        self._window: np.ndarray | None = None

    def start(self, frame: np.ndarray, box: tuple[float, float, float, float]) -> None:
        frame = check_image(frame, "frame")
        box = _check_box(box, frame.shape)
        bins = self._bins(frame)
        x, y, w, h = (int(round(v)) for v in box)
        patch = bins[max(y, 0) : y + h, max(x, 0) : x + w]
        hist = np.bincount(patch.ravel(), minlength=self._bins.size).astype(np.float64)
        self._q = hist / hist.sum()
        self._ratio = hist / hist.max()  # back-projection values in [0, 1]
        self._window = np.array([x, y, w, h], dtype=np.float64)

    def update(self, frame: np.ndarray) -> TrackState:
        if self._ratio is None:
            raise RuntimeError("call start(frame, box) before update(frame)")
        bins = self._bins(check_image(frame, "frame"))
        back = self._ratio[bins]
        H, W = back.shape
        x, y, w, h = self._window
        cx, cy = x + w / 2, y + h / 2
        iterations = 0
        m00 = 0.0
        for iterations in range(1, MAX_ITERATIONS + 1):
            x0, y0 = int(max(round(cx - w / 2), 0)), int(max(round(cy - h / 2), 0))
            x1, y1 = int(min(round(cx + w / 2), W)), int(min(round(cy + h / 2), H))
            region = back[y0:y1, x0:x1]
            m00 = region.sum()
            if m00 <= 0:
                break
            ys, xs = np.mgrid[y0:y1, x0:x1]
            nx, ny = (region * xs).sum() / m00, (region * ys).sum() / m00
            shift = math.hypot(nx - cx, ny - cy)
            cx, cy = nx, ny
            if shift < EPSILON_PX:
                break
        angle = 0.0
        if m00 > 0:
            x0, y0 = int(max(round(cx - w), 0)), int(max(round(cy - h), 0))  # moments on a window twice as large
            x1, y1 = int(min(round(cx + w), W)), int(min(round(cy + h), H))
            region = back[y0:y1, x0:x1]
            ys, xs = np.mgrid[y0:y1, x0:x1]
            m = region.sum()
            if m > 0:
                mx, my = (region * xs).sum() / m, (region * ys).sum() / m
                a = (region * (xs - mx) ** 2).sum() / m
                b = (region * (xs - mx) * (ys - my)).sum() / m
                c = (region * (ys - my) ** 2).sum() / m
                spread = math.sqrt(max(((a - c) / 2) ** 2 + b * b, 0.0))
                major, minor = (a + c) / 2 + spread, max((a + c) / 2 - spread, 0.0)
                angle = 0.5 * math.atan2(2 * b, a - c)
                # sides of the uniform rectangle with these second moments (var = side^2 / 12)
                length, breadth = math.sqrt(12 * major), math.sqrt(12 * minor)
                ca, sa = abs(math.cos(angle)), abs(math.sin(angle))
                w = max(length * ca + breadth * sa, MIN_SIDE_PX)
                h = max(length * sa + breadth * ca, MIN_SIDE_PX)
                cx, cy = mx, my
        self._window = np.array([cx - w / 2, cy - h / 2, w, h])
        patch = bins[int(max(cy - h / 2, 0)) : int(cy + h / 2), int(max(cx - w / 2, 0)) : int(cx + w / 2)]
        p = np.bincount(patch.ravel(), minlength=self._bins.size).astype(np.float64)
        rho = float(np.sqrt(p / p.sum() * self._q).sum()) if p.sum() > 0 else 0.0
        return TrackState(box=self._window.copy(), similarity=rho, iterations=iterations, lost=rho < LOST_SIMILARITY, angle=angle)
