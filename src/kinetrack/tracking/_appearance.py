"""Appearance trackers: kernel-based mean-shift tracking (Comaniciu, Ramesh & Meer, "Kernel-
based object tracking", PAMI 2003) and CAMShift (Bradski, "Computer vision face tracking for
use in a perceptual user interface", 1998); REFERENCE.md sec. 4."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from kinetrack._deprecation import config_from_settings
from kinetrack.density import KERNELS, Kernel, get_kernel
from kinetrack.image import as_uint8, check_image
from kinetrack.tracking._shift import KERNEL_IDS, bin_columns, localise, pattern_arrays

__all__ = ["CamShiftConfig", "CamShiftTracker", "MeanShiftConfig", "MeanShiftTracker", "TrackState"]

COLOR_SPACES = ("rgb", "hsv", "gray")
EPSILON_PX = 0.5  # the mean-shift localisation stops when the centre moves less than this
MAX_ITERATIONS = 20
MAX_HALVINGS = 4  # step halvings per iteration while the similarity decreases
SCALE_STEP = 0.1  # candidate scales h (1 - step), h, h (1 + step)
SCALE_SMOOTHING = 0.1  # gamma of h <- gamma h_opt + (1 - gamma) h (Comaniciu 2003, eq. 28)
BACKGROUND_AREA = 3.0  # the background ring has this many times the target's area
LOST_SIMILARITY = 0.5  # Bhattacharyya coefficient below which the track is reported lost
MIN_SIDE_PX = 4.0
MAX_GAIN = 4.0  # gain compensation scales brightness by at most this factor, or 1 / it
MIN_PART_SIDE_PX = 12  # the kernel grid is coarsened until each part is at least this big
PART_PIXELS = 512  # a part's ellipse larger than this (px) is sampled on a coarser grid (stride 2 from 1152 px)
SEARCH_REACH = 2.0  # half-sizes around the last centre that a frame's search may visit
VELOCITY_SMOOTHING = 0.5  # weight of the newest displacement in the velocity estimate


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


def _check_bins(bins: tuple[int, ...], color_space: str) -> None:
    """Refuse a colour space we do not know, or bins that do not fit it."""
    if color_space not in COLOR_SPACES:
        raise ValueError(f"colour_space must be one of {COLOR_SPACES}; got {color_space!r}")
    expected = 1 if color_space == "gray" else 3
    if len(bins) != expected or not all(isinstance(b, int) and 1 <= b <= 256 for b in bins):
        raise ValueError(f"bins must be {expected} ints in [1, 256] for colour_space {color_space!r}; got {bins!r}")


class _ColorBins:
    """Quantisation of pixels into histogram bins."""

    def __init__(self, bins: tuple[int, ...], color_space: str) -> None:
        _check_bins(bins, color_space)
        self.bins, self.color_space = tuple(bins), color_space
        self._bins_array = np.array(bins, np.int64)
        self.size = int(np.prod(bins))
        self._identity = np.arange(self.size, dtype=np.int32)  # bin -> itself, for __call__
        ranges = (180, 256, 256) if color_space == "hsv" else (256, 256, 256)
        # per-channel lookup table: value -> the channel's bin (all bins fit a byte)
        self._lut = np.stack([(np.arange(256) * b // ranges[c]).clip(0, b - 1) for c, b in enumerate(bins)], axis=-1).astype(np.uint8)[None]

    def _gained(self, gain: float) -> np.ndarray:
        """The lookup table (1, 256, channels) after scaling brightness by ``gain``."""
        lut = self._lut
        if gain != 1.0:
            scaled = np.clip(np.rint(np.arange(256) * gain), 0, 255).astype(np.intp)
            lut = lut.copy()
            brightness = [2] if self.color_space == "hsv" else list(range(lut.shape[-1]))
            lut[0, :, brightness] = self._lut[0, scaled][:, brightness].T
        return lut

    def columns_into(self, image: np.ndarray, gain: float, columns: np.ndarray, out: np.ndarray) -> None:
        """``out = columns[self(image, gain)]`` (int32, the image's (H, W)) in one compiled
        pass (:func:`kinetrack.tracking._shift.bin_columns`)."""
        image = as_uint8(check_image(image, "frame"))
        if self.color_space == "gray":
            image = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
            lut = self._gained(gain)[0, :, :1]
        else:
            if image.ndim == 2:
                image = np.repeat(image[..., None], 3, axis=2)
            if self.color_space == "hsv":
                image = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
            lut = self._gained(gain)[0]
        pixels = image.reshape(image.shape[0], image.shape[1], -1)
        bin_columns(pixels, np.ascontiguousarray(lut), self._bins_array, columns, out)

    def __call__(self, image: np.ndarray, gain: float = 1.0) -> np.ndarray:
        """Bin index of every pixel, int32 array of the image's (H, W), after scaling its
        brightness by ``gain`` (RGB and gray values; HSV's value channel): :meth:`columns_into`
        with every bin its own column."""
        out = np.empty(np.shape(image)[:2], np.int32)
        self.columns_into(image, gain, self._identity, out)
        return out


@dataclass(frozen=True)
class _Template:
    """The pixels that a target's kernels may cover around its centre pixel, as flat offsets
    into a padded bin image. Every part has the same ellipse, centred on a whole-pixel offset
    from the target's centre, so one pattern of pixels serves all parts; which of them a
    kernel covers, and with what weight, depends on the centre's sub-pixel fraction
    (:meth:`weights`)."""

    offset: np.ndarray  # (parts * m,) int: flat offset from the centre pixel, part after part
    slot: np.ndarray  # (parts * m,) int: the start of the pixel's part histogram
    u: np.ndarray  # (2, m) the pattern's pixels from their part's centre pixel, in half-axes
    vote: np.ndarray  # (m, 2) the same in pixels: where a pixel puts the target's centre
    part_half: np.ndarray  # (2,) half-axes of every part's ellipse
    parts: int
    columns: int  # bins of each part's histogram
    kernel: Kernel

    def weights(self, fraction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``k(r)`` and ``g(r)`` of the pattern's pixels, shape (m,), for the centre
        ``pixel + fraction``; 0 outside the ellipse."""
        a = fraction / self.part_half
        r = (self.u[0] - a[0]) ** 2 + (self.u[1] - a[1]) ** 2
        inside = r <= 1.0
        return self.kernel.profile(r) * inside, self.kernel.shadow(r) * inside


def _template(half: np.ndarray, parts: tuple[int, int], kernel: Kernel, width: int, columns: int, *, sampled: bool = True) -> _Template:
    """Kernels of a ``parts = (rows, cols)`` grid of ellipses inscribed in the target's box of
    half-sides ``half``, for a bin image ``width`` pixels wide and histograms of ``columns``
    bins; ``sampled``: a part's ellipse larger than PART_PIXELS on a coarser grid."""
    rows, cols = parts
    part_half = np.maximum(np.asarray(half, dtype=np.float64) / (cols, rows), 0.5)
    # part centres, to the nearest pixel from the target's centre
    cx = np.round((2 * np.arange(cols) - (cols - 1)) * part_half[0]).astype(np.int64)
    cy = np.round((2 * np.arange(rows) - (rows - 1)) * part_half[1]).astype(np.int64)
    reach = np.ceil(part_half).astype(int) + 1
    # a large part's histogram is as well estimated from every other pixel (each row and
    # column): its ellipse is sampled so that it holds about PART_PIXELS pixels or more
    stride = max(1, round(math.sqrt(math.pi * part_half[0] * part_half[1] / PART_PIXELS))) if sampled else 1
    offset, slot, u, vote = pattern_arrays(float(part_half[0]), float(part_half[1]), cx, cy, stride, int(reach[0]), int(reach[1]), int(width), int(columns))
    return _Template(
        offset=offset,
        slot=slot,
        u=u,
        vote=vote,
        part_half=part_half,
        parts=rows * cols,
        columns=columns,
        kernel=kernel,
    )


@dataclass(frozen=True, kw_only=True)
class MeanShiftConfig:
    """The settings of a :class:`MeanShiftTracker`.

    Parameters
    ----------
    bins : tuple of int
        Histogram bins per channel.
    colour_space : {"rgb", "hsv", "gray"}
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
        (Comaniciu 2003, sec. 6), not where it was. Off by default: on OTB Car4 with one
        kernel and no gain compensation it lowered the success rate from 0.20 to 0.16.
    parts : tuple of int
        ``(rows, cols)`` of the kernel grid. A part needs enough pixels for its histogram: a
        target is cut into at most one row (column) per 12 px of its height (width) at
        :meth:`start`, so a target under 24 px is followed with one kernel along that side.
        A part whose ellipse holds more than about 1.5 x PART_PIXELS pixels is sampled on
        every second (third...) row and column, so that each holds some PART_PIXELS: a
        150 px target ran at 160 frames/s unsampled, 950 sampled, at the same accuracy
        (``benchmarks/meanshift.py``, by target size).
    gain_compensation : bool
        Scale each frame's brightness (RGB and gray values, HSV's value) by the ratio of the
        model frame's mean brightness to this frame's, within [1/4, 4].

    Examples
    --------
    >>> MeanShiftConfig(parts=(1, 1), adapt_scale=False).parts
    (1, 1)
    """

    bins: tuple[int, ...] = (16, 16, 16)
    colour_space: str = "rgb"
    kernel: str | Kernel = "epanechnikov"
    adapt_scale: bool = True
    background_weighting: bool = True
    predict_motion: bool = False
    parts: tuple[int, int] = (3, 3)
    gain_compensation: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "bins", tuple(self.bins))
        object.__setattr__(self, "parts", tuple(self.parts))
        _check_bins(self.bins, self.colour_space)
        if len(self.parts) != 2 or not all(isinstance(n, int) and 1 <= n <= 8 for n in self.parts):
            raise ValueError(f"parts must be (rows, cols), two ints in [1, 8]; got {self.parts!r}")


@dataclass(frozen=True, kw_only=True)
class CamShiftConfig:
    """The settings of a :class:`CamShiftTracker`.

    Parameters
    ----------
    bins : tuple of int
        Histogram bins per channel.
    colour_space : {"rgb", "hsv", "gray"}
    """

    bins: tuple[int, ...] = (16, 16, 16)
    colour_space: str = "rgb"

    def __post_init__(self) -> None:
        object.__setattr__(self, "bins", tuple(self.bins))
        _check_bins(self.bins, self.colour_space)


_RENAMED = {"color_space": "colour_space"}  # the flat keywords of old, spelt as the configs spell them


class MeanShiftTracker:
    """Follow one target by the kernel-weighted colour histograms of ellipses over it.

    The target is a ``parts = (rows, cols)`` grid of kernels, each with its own colour
    histogram; the similarity is the mean of the parts' Bhattacharyya coefficients, and one
    mean-shift step moves all kernels together (multiple-kernel tracking: Hager, Dewan &
    Stewart, "Multiple kernel tracking with SSD", CVPR 2004; Fan, Yang & Wu, "Multiple
    collaborative kernel tracking", PAMI 2007). ``parts=(1, 1)`` is Comaniciu, Ramesh & Meer's
    single kernel (PAMI 2003). Parts give the model a layout that one histogram lacks: on OTB
    Car4, a dark car on a gray road, one kernel drifts onto the car's shadow.

    Each frame's brightness is first scaled to that of the frame the model was built from
    (``gain_compensation``): one gain for the whole frame, the ratio of the two frames' mean
    brightness, so that an exposure change or a shadow over the scene (Car4's bridge) does not
    move every colour to another bin.

    Parameters
    ----------
    config : MeanShiftConfig, optional
    **settings
        Deprecated: the settings as keywords (``bins=...``), for one release.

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

    def __init__(self, config: MeanShiftConfig | None = None, **settings: Any) -> None:
        config = self.config = config_from_settings(MeanShiftConfig, config, settings, "MeanShiftTracker", _RENAMED)
        self._bins = _ColorBins(config.bins, config.colour_space)
        self.parts = config.parts
        self._grid = config.parts  # the grid used for the current target (coarser for small ones)
        self.predict_motion = config.predict_motion
        self._velocity = np.zeros(2)
        self.kernel = get_kernel(config.kernel)
        self.kernel.shadow(np.zeros(1))  # the kernel must have a shadow
        self.adapt_scale = config.adapt_scale
        self.background_weighting = config.background_weighting
        self._centre: np.ndarray | None = None
        self._half: np.ndarray | None = None
        self._q: np.ndarray | None = None  # (parts, columns), see _bin_image
        self._columns: np.ndarray | None = None
        self.gain_compensation = config.gain_compensation
        self._reference = 1.0  # mean brightness of the frame the model was built from

    # -- histograms ---------------------------------------------------------------------
    # A bin image holds, per pixel, a column of the histograms. After start() the columns are
    # compact: one per colour of the target model, then one for every other colour (q_u = 0:
    # such pixels count in p's normalisation, never in a similarity or a weight), then one for
    # "outside the frame", which counts nowhere. Sums over them equal those over all colours.
    @staticmethod
    def _search_region(centre: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """``(lo, hi, margin)`` of a search from ``centre``: the centre may go SEARCH_REACH
        half-sizes, and the largest window (1 + SCALE_STEP) half-sizes beyond."""
        lo = np.floor(centre - SEARCH_REACH * half)
        hi = np.ceil(centre + SEARCH_REACH * half) + 1
        return lo, hi, math.ceil((1 + SCALE_STEP) * half.max()) + 3

    @staticmethod
    def _brightness(frame: np.ndarray) -> float:
        """Mean brightness of a frame, in uint8 units: of every pixel for a uint8 frame
        (OpenCV's sum: 15 us at 640x480, where numpy's mean of a quarter of them took 400),
        else of about 65 000 of its pixels."""
        if frame.dtype == np.uint8:
            return max(sum(cv2.sumElems(frame)) / frame.size, 1.0)
        step = max(1, round(math.sqrt(frame.shape[0] * frame.shape[1] / 65536)))
        sample = as_uint8(frame[::step, ::step], "frame")
        return max(float(sample.mean()), 1.0)

    def _bin_image(self, frame: np.ndarray, lo: np.ndarray, hi: np.ndarray, margin: int, columns: np.ndarray, gain: float = 1.0) -> tuple[np.ndarray, np.ndarray, int]:
        """Columns of the pixels in ``[lo - margin, hi + margin)`` (x, y), the outside
        column where that leaves the frame, after scaling their brightness by ``gain``: the
        flat image, the (x, y) of its first pixel, its width. ``columns`` maps a colour bin
        (and ``bins.size``, outside) to a column."""
        height, width = frame.shape[:2]
        ox, oy = int(lo[0]) - margin, int(lo[1]) - margin
        ex, ey = int(hi[0]) + margin, int(hi[1]) + margin
        x0, y0, x1, y1 = max(ox, 0), max(oy, 0), min(ex, width), min(ey, height)
        padded = np.full((ey - oy, ex - ox), columns[-1], np.int32)
        if x1 > x0 and y1 > y0:
            self._bins.columns_into(frame[y0:y1, x0:x1], gain, columns, padded[y0 - oy : y1 - oy, x0 - ox : x1 - ox])
        return padded.ravel(), np.array([ox, oy], dtype=np.float64), padded.shape[1]

    @staticmethod
    def _histograms(image: np.ndarray, width: int, centre: np.ndarray, template: _Template) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Normalised part histograms ``(parts, columns)`` at ``centre`` (bin-image pixels),
        the flat index of each template pixel into them, and the pattern's shadow weights."""
        pixel = np.round(centre)
        profile, shadow = template.weights(centre - pixel)
        index = template.slot + image[int(pixel[1]) * width + int(pixel[0]) + template.offset]
        hist = np.bincount(index, weights=np.tile(profile, template.parts), minlength=template.parts * template.columns).reshape(template.parts, template.columns)
        hist[:, -1] = 0.0  # pixels outside the frame carry no colour
        total = hist.sum(axis=1, keepdims=True)
        return np.divide(hist, total, out=np.zeros_like(hist), where=total > 0), index, shadow

    def _similarity(self, p: np.ndarray) -> float:
        """Mean of the parts' Bhattacharyya coefficients with the target model."""
        return float(np.sqrt(p * self._q).sum() / len(p))

    # -- public -------------------------------------------------------------------------
    def start(self, frame: np.ndarray, box: tuple[float, float, float, float]) -> None:
        """Build the target model from ``box`` ``(x, y, w, h)`` in ``frame``.

        Returns
        -------
        None
        """
        frame = check_image(frame, "frame")
        box = _check_box(box, frame.shape)
        centre = np.array([box[0] + (box[2] - 1) / 2, box[1] + (box[3] - 1) / 2])
        half = np.array([box[2] / 2, box[3] / 2])
        ring_half = half * math.sqrt(1 + BACKGROUND_AREA)  # ring area = 3 x target area
        n = self._bins.size + 1  # every colour, then outside
        identity = np.arange(n, dtype=np.int32)
        image, origin, width = self._bin_image(frame, np.floor(centre), np.floor(centre) + 1, math.ceil(ring_half.max()) + 3, identity)
        local = centre - origin
        # a part needs MIN_PART_SIDE_PX of the target per side for a histogram worth comparing
        self._grid = tuple(int(min(n_parts, max(side // MIN_PART_SIDE_PX, 1))) for n_parts, side in zip(self.parts, (box[3], box[2])))
        q, _, _ = self._histograms(image, width, local, _template(half, self._grid, self.kernel, width, n))
        if not q[:, :-1].sum() > 0:
            raise ValueError(f"box {box.tolist()} holds no pixel of the frame")
        if self.background_weighting:
            # the background: the ring's pixels outside the target's box (its corners, outside
            # the kernels, are the target's too)
            ring = _template(ring_half, (1, 1), self.kernel, width, n, sampled=False)  # built once: every pixel
            _, around, in_ring = self._histograms(image, width, local, ring)
            offset = ring.vote - (local - np.round(local))
            background = (in_ring > 0) & ((np.abs(offset) >= half).any(axis=1))
            o = np.bincount(around[background], minlength=n)[:-1]
            positive = o[o > 0]
            if positive.size:
                v = np.ones(n)
                v[:-1] = np.where(o > 0, positive.min() / np.where(o > 0, o, 1), 1.0)
                q = q * v
                total = q.sum(axis=1, keepdims=True)
                q = np.divide(q, total, out=np.zeros_like(q), where=total > 0)
        used = np.flatnonzero(q[:, :-1].sum(axis=0) > 0)
        self._columns = np.full(n, len(used), np.int32)  # the model's colours, then the others
        self._columns[used] = np.arange(len(used))
        self._columns[-1] = len(used) + 1  # outside
        self._q = np.concatenate([q[:, used], np.zeros((len(q), 2))], axis=1)
        self._centre, self._half = centre, half
        self._velocity = np.zeros(2)
        self._reference = self._brightness(frame)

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
        scales = (1.0, 1.0 - SCALE_STEP, 1.0 + SCALE_STEP) if self.adapt_scale else (1.0,)  # ties keep h
        halves = [np.maximum(self._half * factor, MIN_SIDE_PX / 2) for factor in scales]
        start = self._centre + (self._velocity if self.predict_motion else 0.0)
        # only the pixels the search can reach are binned: SEARCH_REACH half-sizes around the
        # start, and a margin for the largest window around the farthest centre
        lo, hi, margin = self._search_region(start, self._half)
        gain = 1.0
        if self.gain_compensation:  # the frame's brightness brought back to the model's frame's
            gain = float(np.clip(self._reference / self._brightness(frame), 1 / MAX_GAIN, MAX_GAIN))
        image, origin, width = self._bin_image(frame, lo, hi, margin, self._columns, gain)
        bounds = (lo - origin, hi - 1 - origin)
        columns = self._q.shape[1]
        best = None
        iterations = 0
        for half in halves:
            template = _template(half, self._grid, self.kernel, width, columns)
            centre, rho, used = self._localise(image, width, start - origin, template, bounds)
            iterations += used
            if best is None or rho > best[1]:
                best = (centre, rho, half)
        centre, rho, half = best
        centre = centre + origin
        if self.predict_motion:
            self._velocity = VELOCITY_SMOOTHING * (centre - self._centre) + (1 - VELOCITY_SMOOTHING) * self._velocity
        self._centre = centre
        self._half = SCALE_SMOOTHING * half + (1 - SCALE_SMOOTHING) * self._half
        box = np.array([centre[0] - (2 * self._half[0] - 1) / 2, centre[1] - (2 * self._half[1] - 1) / 2, 2 * self._half[0], 2 * self._half[1]])
        return TrackState(box=box, similarity=rho, iterations=iterations, lost=rho < LOST_SIMILARITY)

    def _localise(self, image: np.ndarray, width: int, y0: np.ndarray, template: _Template, bounds: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, float, int]:
        """Comaniciu 2003, Alg. sec. 4.2, on the sum of the parts' similarities: mean-shift
        steps with step halving, the centre kept within ``bounds``. Compiled
        (:func:`kinetrack.tracking._shift.localise`) for the built-in kernels; the numpy loop
        below for any other :class:`~kinetrack.density.Kernel`."""
        kernel_id = KERNEL_IDS.get(self.kernel.name, -1)
        if kernel_id >= 0 and type(self.kernel) is type(KERNELS[self.kernel.name]):
            (lo_x, lo_y), (hi_x, hi_y) = bounds
            u = template.u
            x, y, rho, used = localise(
                kernel_id, image, width, float(y0[0]), float(y0[1]), template.offset, template.slot, np.ascontiguousarray(u[0]), np.ascontiguousarray(u[1]),
                template.vote, float(template.part_half[0]), float(template.part_half[1]), template.parts, self._q,
                float(lo_x), float(lo_y), float(hi_x), float(hi_y), EPSILON_PX, MAX_ITERATIONS, MAX_HALVINGS,
            )
            return np.array([x, y]), float(rho), int(used)
        y0 = np.clip(y0, *bounds)
        p0, index, shadow = self._histograms(image, width, y0, template)
        rho0 = self._similarity(p0)
        for iteration in range(1, MAX_ITERATIONS + 1):
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(p0 > 0, np.sqrt(self._q / p0), 0.0)  # w_i = sqrt(q_u / p_u(y0))
            weights = ratio.ravel()[index].reshape(template.parts, -1).sum(axis=0) * shadow  # per pattern pixel, over parts
            total = weights.sum()
            if total <= 0:
                return y0, rho0, iteration
            y1 = np.clip(np.round(y0) + weights @ template.vote / total, *bounds)
            p1, index1, shadow1 = self._histograms(image, width, y1, template)
            rho1 = self._similarity(p1)
            for _ in range(MAX_HALVINGS):
                if rho1 >= rho0:
                    break
                y1 = 0.5 * (y0 + y1)
                p1, index1, shadow1 = self._histograms(image, width, y1, template)
                rho1 = self._similarity(p1)
            converged = np.linalg.norm(y1 - y0) < EPSILON_PX
            y0, rho0, p0, index, shadow = y1, rho1, p1, index1, shadow1
            if converged:
                return y0, rho0, iteration
        return y0, rho0, MAX_ITERATIONS


class CamShiftTracker:
    """CAMShift: mean shift on the back-projection of the target's colour histogram, with the
    window's size and orientation from the back-projection's moments (Bradski 1998).

    Parameters
    ----------
    config : CamShiftConfig, optional
    **settings
        Deprecated: the settings as keywords (``bins=...``), for one release.
    """

    def __init__(self, config: CamShiftConfig | None = None, **settings: Any) -> None:
        config = self.config = config_from_settings(CamShiftConfig, config, settings, "CamShiftTracker", _RENAMED)
        self._bins = _ColorBins(config.bins, config.colour_space)
        self._ratio: np.ndarray | None = None
        self._q: np.ndarray | None = None
        self._window: np.ndarray | None = None

    def start(self, frame: np.ndarray, box: tuple[float, float, float, float]) -> None:
        """Build the target's colour histogram from ``box`` ``(x, y, w, h)`` in ``frame``.

        Returns
        -------
        None
        """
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
        """Locate the target in the next frame (mean shift on the back-projection, then the
        window's size and orientation from its moments).

        Returns
        -------
        TrackState
            Box ``(x, y, w, h)`` (4,), ``angle``, and ``lost=True`` when the back-projection under
            the window is empty.
        """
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
                angle = 0.5 * math.atan2(2 * b, a - c)
                # the window: the axis-aligned uniform rectangle with these variances along x
                # and y (var = side^2 / 12). Not the box around the rotated rectangle of the
                # principal moments: for a near-isotropic blob (a square target) the angle is
                # the noise's, and at 45 degrees that box is sqrt(2) too wide and high
                w = max(math.sqrt(12 * a), MIN_SIDE_PX)
                h = max(math.sqrt(12 * c), MIN_SIDE_PX)
                cx, cy = mx, my
        self._window = np.array([cx - w / 2, cy - h / 2, w, h])
        patch = bins[int(max(cy - h / 2, 0)) : int(cy + h / 2), int(max(cx - w / 2, 0)) : int(cx + w / 2)]
        p = np.bincount(patch.ravel(), minlength=self._bins.size).astype(np.float64)
        rho = float(np.sqrt(p / p.sum() * self._q).sum()) if p.sum() > 0 else 0.0
        return TrackState(box=self._window.copy(), similarity=rho, iterations=iterations, lost=rho < LOST_SIMILARITY, angle=angle)
