"""The per-pixel evidence of the minimum-delay detector (REFERENCE.md sec. 5): the residuals
of the background-only model, flow and brightness, normalised by the variances expected before
a change, which are estimated from the frame itself; and the motion support that tells a
moving region from a flow error. Public in the package, for :mod:`kinetrack.detection`'s
detectors."""

from __future__ import annotations

import math

import cv2
import numpy as np

from kinetrack.image import sample_bilinear

__all__ = ["PreChangeStatistics", "brightness_difference", "exposure_gain", "local_scale", "motion_support", "normal_motion", "photometric_residual", "select_quantiles", "warp_variance_scale"]

GAIN_RANGE = (0.2, 5.0)  # the frame-to-frame exposure gain fitted to the brightness (a fade, an exposure jump)
SATURATED = (2 / 255, 253 / 255)  # intensities at or beyond these are clipped by the sensor
CHI2_1_MEDIAN = 0.4549  # the median of a chi-square with 1 degree of freedom
MAX_LOCAL_SCALE = 4.0  # a place's noise is at most this many times the model's mean; more is a mover
SELECT_MIN_SIZE = 65536  # select_quantiles: smaller arrays are partitioned whole (np.quantile)
SELECT_SAMPLE = 4096  # select_quantiles: the sample whose order statistics bracket the wanted ones


def select_quantiles(values: np.ndarray, quantiles: tuple[float, ...]) -> list[float]:
    """The quantiles of ``values`` exactly as ``np.quantile(values, quantiles)`` (its default
    "linear" method, Hyndman & Fan's definition 7), without partitioning all of them: a strided
    sample of SELECT_SAMPLE values brackets each wanted order statistic, the values outside
    the bracket are counted and the few inside it partitioned. Falls back to
    :func:`numpy.quantile` for arrays of fewer than SELECT_MIN_SIZE values, for NaN or
    infinite values, and where a bracket misses its order statistic (a sample unlike the
    whole). 3x faster than ``np.quantile`` on a 640x480 residual.

    Parameters
    ----------
    values : ndarray, any shape
        Real values (flattened).
    quantiles : tuple of float
        Each in [0, 1].

    Returns
    -------
    list of float
        One per quantile, bit for bit ``np.quantile``'s (float64, as it gives for a tuple).

    Examples
    --------
    >>> x = np.random.default_rng(0).rayleigh(1.0, 100_000).astype(np.float32)
    >>> select_quantiles(x, (0.5, 0.9)) == np.quantile(x, (0.5, 0.9)).tolist()
    True
    """
    if not all(0.0 <= q <= 1.0 for q in quantiles):
        raise ValueError(f"quantiles must each be in [0, 1]; got {quantiles!r}")
    a = np.ravel(values)
    n = a.size
    if n < SELECT_MIN_SIZE or not np.isfinite(a.max()):
        return np.quantile(a, quantiles).astype(np.float64).tolist()
    wanted = []  # (virtual index, floor, ceiling), as numpy's _quantile computes them
    for q in quantiles:
        virtual = (n - 1) * q
        low = n - 1 if virtual >= n - 1 else max(math.floor(virtual), 0)
        wanted.append((virtual, low, min(low + 1, n - 1)))
    needed = sorted({k for _, low, high in wanted for k in (low, high)})
    sample = np.sort(a[:: n // SELECT_SAMPLE])
    m = sample.size
    value: dict[int, np.floating] = {}
    for k in needed:
        if k in value:
            continue
        r = (k + 0.5) / n * m  # its rank in the sample, and a bracket of 4 binomial standard deviations
        spread = 4.0 * math.sqrt(max(r * (1.0 - r / m), 1.0)) + 2.0
        i0, i1 = int(r - spread), int(r + spread) + 1
        inside = np.ones(n, bool) if i0 < 0 else a >= sample[i0]
        below = n - int(np.count_nonzero(inside))
        if i1 < m:
            inside &= a <= sample[i1]
        chosen = a[inside]
        ranks = [j - below for j in needed if 0 <= j - below < chosen.size]
        if k - below not in ranks:
            return np.quantile(a, quantiles).astype(np.float64).tolist()
        part = np.partition(chosen, ranks)
        value.update((j + below, part[j]) for j in ranks)
    out = []
    for virtual, low, high in wanted:
        x, y = value[low], value[high]
        d = float(y - x)  # in the values' dtype, then float64: numpy's _lerp
        t = virtual - low if high > low else 0.0
        out.append(float(y) - d * (1.0 - t) if t >= 0.5 else float(x) + d * t)
    return out


def exposure_gain(gray: np.ndarray, warped: np.ndarray) -> float:
    """The exposure gain a with ``I_t ≈ a I_{t-1}(w⁻¹(x))`` (an exposure change, a fade): the
    ratio of the sums of the two images over the pixels that are not at the sensor's limits in
    either (clipped values say nothing of the gain), refitted once on those within 2.5 robust
    standard deviations, so that moving objects do not pull it. A ratio of sums, not a
    regression: misregistration and noise in the warped image would bias a regression's slope
    towards 0 (with a least-squares slope and offset, a still 160x120 hand-held synthetic scene
    gave a false alarm that the ratio does not), while a shift leaves a sum unchanged. Kept
    within GAIN_RANGE; 1 when too little of the image is usable."""
    x, y = warped.ravel().astype(np.float64), gray.ravel().astype(np.float64)
    keep = (x > SATURATED[0]) & (x < SATURATED[1]) & (y > SATURATED[0]) & (y < SATURATED[1])
    a = 1.0
    for _ in range(2):
        if keep.sum() < 16:
            return 1.0
        a = float(np.clip(y[keep].sum() / x[keep].sum(), *GAIN_RANGE))
        r = y - a * x
        keep &= np.abs(r) <= 2.5 * 1.4826 * np.median(np.abs(r[keep])) + 1e-6
    return a


def brightness_difference(gray: np.ndarray, previous: np.ndarray, H: np.ndarray, min_sigma: float, field: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """``I_t(x) − a I_{t-1}(w⁻¹(x))`` in frame t's pixels for the background warp w and the
    exposure gain a (:func:`exposure_gain`), the squared gradient ``|∇I_t|²`` (per px),
    and the sensor noise scale σ_n of the difference: the robust scale of the flattest quarter
    of the pixels, where a misregistration changes nothing. Without the exposure term an
    exposure jump or a fade is a brightness residual over the whole frame; the prediction is
    clipped to the sensor's range, as the image is (a ×1.5 jump saturated 11 % of a synthetic
    frame, which was declared without the clip)."""
    h, w = gray.shape
    if field is None:
        warped = cv2.warpPerspective(previous, H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    else:  # x in frame t came from H^-1 x - field (the field is smooth: taken at x, not at its source)
        xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        source = cv2.perspectiveTransform(np.stack([xs, ys], axis=-1).reshape(-1, 1, 2), np.linalg.inv(H)).reshape(h, w, 2) - field
        warped = cv2.remap(previous, source[..., 0], source[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    sample = (slice(None, None, 4), slice(None, None, 4))  # a 1/16 sample is plenty for two quantiles and a line
    a = exposure_gain(gray[sample], warped[sample])
    if a != 1.0:  # the brighter frame saturates where the other's light would exceed the sensor's range
        warped = np.clip(warped * np.float32(a), 0.0, 1.0)
    diff = gray - warped
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    g2 = gx * gx + gy * gy
    g2s, ds = g2[sample], np.abs(diff[sample])
    flat = g2s <= np.quantile(g2s, 0.25)
    sigma_n = max(float(np.median(ds[flat])) / 0.6745 if flat.any() else 0.0, min_sigma)
    return diff, g2, sigma_n


def warp_variance_scale(diff: np.ndarray, g2: np.ndarray, sigma_n: float, sigma_w: float) -> float:
    """The factor c >= 1 by which the frame's textured pixels ask the warp's variance σ_w² to
    be scaled for their brightness residual to be noise: ``diff² / (σ_n² + |∇I|² c σ_w²)`` is a
    chi-square with 1 degree of freedom for the background, so its median over the textured
    half of the pixels (where the warp's error shows) should be CHI2_1_MEDIAN. Pixel i is at
    that median for ``c_i = (diff_i² / q − σ_n²) / (|∇I_i|² σ_w²)``, so the median of the
    c_i is the exact solution (the moving objects are a minority): a quantity of the frame,
    not a constant. The flow's residual spread σ_w underestimates the misregistration where
    the flow smooths fine texture, blur or small parallax."""
    sample = (slice(None, None, 4), slice(None, None, 4))
    g2s, ds = g2[sample], diff[sample]
    textured = g2s > np.median(g2s)
    if textured.sum() < 16:
        return 1.0
    c = (ds[textured] ** 2 / CHI2_1_MEDIAN - sigma_n * sigma_n) / (g2s[textured] * sigma_w * sigma_w + 1e-12)
    return max(float(np.median(c)), 1.0)


def local_scale(y: np.ndarray, expected: float, cells: int, exclude: np.ndarray) -> np.ndarray:
    """How many times the background's mean of ``y`` (a normalised squared residual whose mean
    is ``expected`` under the background model) each place in the view shows, never below 1
    (H x W, float32): the mean of ``y`` in each of a grid of cells (``cells`` along the longer
    side; ``exclude``, the followed objects and where the view is new, left out), then the
    median over each 3 x 3 block of cells, interpolated bilinearly. The pre-change density
    of a place, learned from its neighbours in this frame rather than from its own past
    (every DAVIS object moves from the first frame, before a past exists): the near ground of
    a moving camera, fine gravel, water, foliage give a residual heavier than the frame's noise
    scales say, and ``y`` divided by this is back at the model's mean there. A compact mover,
    less than half a block, is an outlier to the block's median; a cell with too little left
    takes the block's others (or 1)."""
    if not (isinstance(cells, int) and cells >= 1):
        raise ValueError(f"cells must be an int >= 1; got {cells!r}")
    h, w = y.shape
    step = max(h, w) / cells
    gh, gw = max(round(h / step), 1), max(round(w / step), 1)
    # each cell's mean over every other row and column from its first
    rows, cols = np.linspace(0, h, gh + 1).astype(int), np.linspace(0, w, gw + 1).astype(int)
    keep = ~exclude
    kept = np.where(keep, y, np.float32(0.0))
    sums, counts = np.zeros((gh, gw)), np.zeros((gh, gw))
    for i in range(gh):
        for j in range(gw):
            block = (slice(rows[i], rows[i + 1], 2), slice(cols[j], cols[j + 1], 2))
            sums[i, j] = kept[block].sum()
            counts[i, j] = np.count_nonzero(keep[block])
    sizes = np.outer((rows[1:] - rows[:-1] + 1) // 2, (cols[1:] - cols[:-1] + 1) // 2)
    grid = np.full((gh, gw), np.nan, np.float64)
    learned = (sizes > 0) & (counts >= 0.25 * sizes)
    grid[learned] = sums[learned] / counts[learned] / expected
    # the median of each 3 x 3 block of cells over those learned (1 where none was)
    padded = np.pad(grid, 1, constant_values=np.nan)
    blocks = np.sort(np.stack([padded[i : i + gh, j : j + gw] for i in range(3) for j in range(3)]), axis=0)  # NaN last
    known = np.isfinite(blocks).sum(axis=0)
    lower = np.take_along_axis(blocks, np.maximum((known - 1) // 2, 0)[None], axis=0)[0]
    upper = np.take_along_axis(blocks, (known // 2)[None], axis=0)[0]
    smooth = np.where(known > 0, 0.5 * (lower + upper), 1.0).astype(np.float32)
    return np.clip(cv2.resize(smooth, (w, h), interpolation=cv2.INTER_LINEAR), np.float32(1.0), np.float32(MAX_LOCAL_SCALE))


def photometric_residual(diff: np.ndarray, g2: np.ndarray, sigma_n: float, warp_variance: float, saturation: float, band: int) -> np.ndarray:
    """``ρ(I_t(x) − I_{t-1}(w⁻¹(x))) / σ²(x)`` (REFERENCE.md sec. 5) from the brightness
    difference ``diff`` and squared gradient ``g2`` of :func:`brightness_difference`, with
    ``ρ(y) = min(y², β)`` and a variance that propagates the warp's own uncertainty:
    ``σ²(x) = σ_n² + |∇I(x)|² σ_w²``, σ_w (px) being the noise scale of the flow residual. A
    pixel of a textured object moving d px then scores about (d / σ_w)², even where the flow
    smoothed the motion away (slow, small objects); a static edge that the warp misplaces by
    σ_w scores about 1. The band along the border, where the warp is not trusted, scores 0."""
    out = np.minimum(diff * diff / (sigma_n * sigma_n + g2 * np.float32(warp_variance)), saturation)
    m = band
    out[:m], out[-m:], out[:, :m], out[:, -m:] = 0, 0, 0, 0
    return out


def normal_motion(mask: np.ndarray, gray: np.ndarray, motion: np.ndarray) -> tuple[float, float]:
    """How one-dimensional the image is under a region, and how much of its motion is normal
    to that structure: the coherence ``(λ1 − λ2) / (λ1 + λ2)`` of the structure tensor summed
    over the region's pixels (0: gradients of every orientation; 1: one straight edge, a pole,
    a painted line) and ``|m · e1| / |m|``, with ``e1`` the tensor's dominant eigenvector (the
    gradient's direction) and ``m`` the region's ``motion`` against the background's.

    The aperture problem (REFERENCE.md sec. 1): at a one-dimensional structure only the
    motion's component along the gradient shows in the brightness. A static edge that the
    background's homography misplaces (depth parallax of a pole or a fence, a line of a second
    plane) leaves a residual of exactly that kind: a coherent structure displaced along its
    gradient. A mover's region holds gradients of many orientations, or, blurred by its own
    motion, edges along that motion.

    Parameters
    ----------
    mask : ndarray, shape (H, W), bool
        The region's pixels in ``gray``'s frame.
    gray : ndarray, shape (H, W), float32
    motion : ndarray, shape (2,)
        Its motion against the background's, px/frame.

    Returns
    -------
    coherence, alignment : float
        Both in [0, 1]; (0, 0) for an empty or flat region or no motion.

    Examples
    --------
    Vertical stripes (a pole, a fence) displaced sideways, and a checkerboard displaced alike:

    >>> stripes = np.tile(np.float32([0, 0, 1, 1]), (16, 4))
    >>> mask = np.ones((16, 16), bool)
    >>> [round(v, 2) for v in normal_motion(mask, stripes, np.array([2.0, 0.0]))]
    [1.0, 1.0]
    >>> [round(v, 2) for v in normal_motion(mask, stripes, np.array([0.0, 2.0]))]
    [1.0, 0.0]
    >>> checks = np.kron(np.float32([[0, 1] * 4, [1, 0] * 4] * 4), np.ones((2, 2), np.float32))
    >>> round(normal_motion(mask, checks, np.array([2.0, 0.0]))[0], 2)
    0.0
    """
    ys, xs = np.nonzero(mask)
    speed = float(np.hypot(motion[0], motion[1]))
    if len(ys) == 0 or speed == 0.0:
        return 0.0, 0.0
    h, w = gray.shape
    y0, y1, x0, x1 = max(int(ys.min()) - 1, 0), min(int(ys.max()) + 2, h), max(int(xs.min()) - 1, 0), min(int(xs.max()) + 2, w)
    window = np.ascontiguousarray(gray[y0:y1, x0:x1], dtype=np.float32)
    inside = mask[y0:y1, x0:x1]
    gx = cv2.Sobel(window, cv2.CV_64F, 1, 0, ksize=3)[inside]
    gy = cv2.Sobel(window, cv2.CV_64F, 0, 1, ksize=3)[inside]
    a, b, c = float(gx @ gx), float(gy @ gy), float(gx @ gy)
    if a + b <= 0.0:
        return 0.0, 0.0
    coherence = float(np.hypot(a - b, 2.0 * c)) / (a + b)
    theta = 0.5 * np.arctan2(2.0 * c, a - b)  # the dominant gradient's direction
    alignment = abs(float(motion[0]) * float(np.cos(theta)) + float(motion[1]) * float(np.sin(theta))) / speed
    return min(coherence, 1.0), min(alignment, 1.0)


def motion_support(now: np.ndarray, shift: np.ndarray, gray: np.ndarray, previous: np.ndarray, difference: np.ndarray, sigma_n: float) -> float:
    """The log-likelihood ratio per pixel of a region's own motion against the background's,
    from this frame's brightness (REFERENCE.md sec. 5: background-only residual minus the
    segmented model's): the mean over the region's pixels ``now`` (frame t) of
    ``(e_w² − e_v²) / σ_n²``, with ``e_w`` the background warp's brightness ``difference`` and
    ``e_v = I_t(x) − I_{t-1}(x − v)`` that of the region moving by its median flow v. A flow
    that departs from the background's without explaining the image any better is a flow error
    (a large displacement over fine texture, which the coarse levels of DIS do not see), not
    a moving object: on DAVIS car-shadow such errors on the asphalt reached the threshold."""
    ys, xs = np.nonzero(now)
    h, w = gray.shape
    moved = sample_bilinear(previous, np.clip(xs - shift[0], 0, w - 1), np.clip(ys - shift[1], 0, h - 1))
    e_v = gray[ys, xs] - moved
    e_w = difference[ys, xs]
    return float(np.mean(e_w * e_w - e_v * e_v)) / (sigma_n * sigma_n)


class PreChangeStatistics:
    """The pre-change density of every scene point, learned online (REFERENCE.md sec. 5: the
    quickest-change test's density before the change): the mean ``m`` of the point's normalised
    squared residual ``y`` (flow and brightness terms together, before the drift), carried
    along the background's warps like the evidence, so that water, foliage and flicker get their
    own residual variance and a static point keeps the model's.

    Under the background model a point's ``y`` is a sum of chi-squares with mean ``expected``
    (2 for the flow term, 1 for the brightness term); a point whose learned mean is larger
    has its ``y`` divided by ``m / expected`` (:meth:`normalise`): the log-likelihood ratio
    under a chi-square scaled by the point's own variance.

    Learning is slow and robust, so that a mover crossing a point does not become its
    background: each frame moves ``m`` towards ``min(y, CLIP * m)`` with weight ``1 / (n + 1)``,
    ``n`` the frames learned so far (at most ``frames``), starting from ``PRIOR_FRAMES`` frames'
    worth of the model's mean. A point stays unlearned while a followed object covers it.

    Parameters
    ----------
    shape : tuple of int
        ``(H, W)``, the working resolution.
    expected : float
        Mean of ``y`` under the background model.
    frames : int
        The memory: frames over which the mean is averaged once learned.
    """

    PRIOR_FRAMES = 5  # pseudo-frames of the model's mean that a point's learning starts from
    CLIP = 3.0  # a frame's y counts at most this many times the point's mean so far

    def __init__(self, shape: tuple[int, int], expected: float, frames: int) -> None:
        if not (isinstance(frames, int) and frames > self.PRIOR_FRAMES):
            raise ValueError(f"frames must be an int > {self.PRIOR_FRAMES}; got {frames!r}")
        self.expected, self.frames = float(expected), frames
        self.mean = np.full(shape, self.expected, np.float32)
        self.count = np.full(shape, self.PRIOR_FRAMES, np.float32)

    def carry(self, H: np.ndarray, seen: np.ndarray) -> None:
        """Carry the statistics into the next frame along the background's homography ``H``
        (frame t-1 to frame t); points new to the view (not ``seen``) start from the prior."""
        h, w = self.mean.shape
        self.mean = cv2.warpPerspective(self.mean, H, (w, h), flags=cv2.INTER_LINEAR, borderValue=self.expected)
        self.count = cv2.warpPerspective(self.count, H, (w, h), flags=cv2.INTER_NEAREST, borderValue=self.PRIOR_FRAMES)
        self.mean[~seen] = self.expected
        self.count[~seen] = self.PRIOR_FRAMES

    def normalise(self, y: np.ndarray) -> np.ndarray:
        """``y`` divided by each point's variance relative to the model's (never below 1)."""
        return y / np.maximum(self.mean / np.float32(self.expected), np.float32(1.0))

    def learn(self, y: np.ndarray, exclude: np.ndarray) -> None:
        """One frame's ``y`` into the statistics, except at ``exclude`` (followed objects)."""
        weight = 1.0 / (self.count + 1.0)
        target = np.minimum(y, np.float32(self.CLIP) * np.maximum(self.mean, np.float32(self.expected)))
        update = self.mean + weight * (target - self.mean)
        keep = ~exclude
        self.mean[keep] = update[keep]
        self.count[keep] = np.minimum(self.count[keep] + 1.0, self.frames)
