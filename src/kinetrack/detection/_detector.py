"""The minimum-delay moving-object detector (after Lao & Sundaramoorthi, CVPR 2017;
REFERENCE.md sec. 5).

Per frame: dense flow; the background homography; the residual of the background-only model
(the flow that the camera's motion does not explain, robustly normalised by its own spread);
per-pixel evidence accumulated CUSUM-style along the composed background warps, so that each
scene point keeps its own evidence and the run's start estimates its change time; candidate
regions as connected components of positive evidence; a region's log-likelihood ratio is the
sum of its pixels' evidence; an object is declared when it reaches the threshold b and its own
motion explains the frame's brightness better than the background does. Declared objects are
followed (their masks carried by the warps) so they are declared once.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np

from kinetrack.density import bhattacharyya
from kinetrack.detection._background import BackgroundMotion, estimate_background
from kinetrack.flow import dense
from kinetrack.image import as_uint8, check_image, sample_bilinear, to_gray

__all__ = ["Declaration", "DetectorConfig", "DetectorState", "MinimumDelayDetector"]

BORDER_MARGIN_PX = 8  # full-resolution px along the border where residuals are not trusted (one DIS patch)
FOLLOW_GROWTH_PX = 3  # a followed object's mask may grow this much per frame
ADJACENT_FRACTION = 0.5  # a region more than this much touching a declared object is its fringe
MERGE_OVERLAP = 0.5  # followed objects sharing this much of the smaller one's mask are one object
LEAVING_PX = 1.0  # a new region at the border moving out faster than this (px/frame) is leaving the view
LEAVING_FRAMES = 3  # if it will be wholly in the border band within this many frames
DENSITY_WINDOW = 5  # px: a followed object grows only where most of this window has strong residual
PART_MARGIN = 0.25  # evidence this close to a followed object (fraction of its size) is a part of it
REFINE_MARGIN = 0.5  # colour refinement looks this far around a declared region (fraction of its size)
REFINE_MIN_PX = 8  # and at least this far (working px)
REFINE_ITERATIONS = 3  # GrabCut iterations
GMM_COMPONENTS = 5  # the colour mixtures of GrabCut (fixed by OpenCV)
COLOUR_VARIANCE_FLOOR = 1.0  # added to a mixture component's covariance (uint8 levels squared)
REFINE_AREA = (0.5, 2.0)  # a refined mask is kept if its area is within these factors of the seed's hull
REFINE_MAX_OVERLAP = 0.3  # colour is believed only where object and surroundings overlap less (Bhattacharyya)
COLOUR_BINS = 8  # per channel, for the overlap
NOISE_HISTORY = 10  # frames of the brightness noise scale that a scene change is measured against
SETTLE_FRAMES = 3  # after a scene change, frames whose evidence is not kept (the change may still be under way)
GAIN_RANGE = (0.2, 5.0)  # the frame-to-frame exposure gain fitted to the brightness (a fade, an exposure jump)
SATURATED = (2 / 255, 253 / 255)  # intensities at or beyond these are clipped by the sensor


@dataclass(frozen=True, kw_only=True)
class DetectorConfig:
    """Settings of :class:`MinimumDelayDetector`.

    Parameters
    ----------
    threshold : float
        b: a region is declared when the sum of its pixels' log-likelihood ratios reaches it.
        Larger: fewer false alarms, longer delay.
    drift : float
        kappa, subtracted from each pixel's normalised squared residual every frame; the
        residual of a background pixel (chi-square with 2 degrees of freedom, mean 2) must
        fall below it on average for its evidence to stay near 0.
    saturation : float
        beta, the largest normalised squared residual a pixel contributes per frame
        (rho(y) = min(y^2, beta), robust to flow outliers).
    min_area : int
        Regions smaller than this (px) are not candidates.
    flow_method : str
        Method of :func:`kinetrack.flow.dense`.
    downscale : int
        Work at 1/downscale of the resolution (flow, residuals, evidence).
    min_sigma : float
        Floor of the residual's noise scale, px at the working resolution: dense flow is not
        more accurate than this, so smaller residuals are noise however still the frame is.
    accumulate : bool
        Carry the evidence over frames (the method). False gives the single-frame residual
        thresholding baseline with the same residual, regions and threshold.
    photometric : bool
        Add the brightness residual of the background-only warp to the flow residual (the
        method's data term; :func:`_photometric_residual`). On the benchmark's synthetic suite
        it took the detection rate from 0.75 to 0.86 and the mean delay from 15.6 to 9.0
        frames at b = 2500: dense flow underestimates slow, small objects.
    photometric_drift : float
        Subtracted from each pixel's normalised brightness residual (chi-square with 1 degree
        of freedom, mean 1, for a background pixel) every frame.
    min_intensity_sigma : float
        Floor of the brightness noise scale (intensities in [0, 1]).
    min_motion_support : float
        A region that reaches the threshold is declared only if its own motion (the median flow
        of its pixels) explains the brightness better than the background warp does, by this
        much per pixel (normalised squared residuals, :func:`_motion_support`). What it
        rejects: flow errors (DIS on the bare asphalt of DAVIS car-shadow at 15 px/frame: 8 of
        the 13 false alarms of the two DAVIS sequences, support below 0) and regions that move
        like the background (CDnet highway's leaves in the wind: false alarms 69 -> 7 from
        0.5 to 5, their support 0 to 2). The objects of the synthetic suite score 8.8 or
        more. ``-inf``: no check.
    scene_change_ratio : float
        A frame is a scene change (a cut, a flash, the return from a fade to black, something
        covering the lens), not a moving object, when the brightness noise scale σ_n of the
        background warp's residual (measured in the flattest quarter of the pixels, where
        no motion shows) exceeds this many times its median over the last NOISE_HISTORY
        frames: the evidence, the followed objects and their run starts are reset, and
        :attr:`DetectorState.scene_change` says so. The per-frame noise scales themselves
        adapt to a cut (the flow's residual spread and σ_n both grow), so the residuals
        alone do not show one. The SETTLE_FRAMES frames after a scene change keep no evidence
        either: what caused it may still be under way (a fade, a cover sliding off the lens
        leaves a trail of uncovered scene that the previous frame did not show: 4 ghost
        declarations without it). Measured jumps: a synthetic cut 25.6, the return from a
        fade 16.6; the 5 DAVIS-train videos probed (bear, breakdance-flare, drift-turn,
        mallard-water, motocross-bumps) at most 4.4.
    scene_change_fraction : float
        Also a scene change when the background model fails to explain (per-pixel
        log-likelihood ratio above 0) more than this fraction of the view. A background
        pixel exceeds 0 with probability about 0.1 (noise); on 4 DAVIS-train videos probed
        (bear, dog-agility, drift-turn, mallard-water) the fraction was 0.09-0.13 in the
        median frame and 0.19 at most.
    colour_refinement : bool
        Refine a declared object's mask with colour (:func:`_refine_with_colour`, GrabCut),
        where the object's colours tell it from its surroundings. The residual of a
        flat-coloured object marks little more than its edges: on the synthetic suite at
        b = 2500 the first boxes of such objects went from IoU 0.42-0.72 to 0.80-0.98, the
        detection rate from 0.88 to 0.90 and the false-alarm rate from 0.08 to 0.04 (with the
        16 px border band of the time). The cars of DAVIS are grey on a grey road: they are
        left as their residual marks them. It runs at declarations only.
    """

    threshold: float = 2500.0
    drift: float = 4.0
    saturation: float = 50.0
    min_area: int = 30
    flow_method: str = "fast"
    downscale: int = 1
    min_sigma: float = 0.3
    accumulate: bool = True
    photometric: bool = True
    photometric_drift: float = 2.0
    min_intensity_sigma: float = 1.0 / 255.0
    min_motion_support: float = 5.0
    scene_change_ratio: float = 8.0
    scene_change_fraction: float = 0.6
    colour_refinement: bool = True

    def __post_init__(self) -> None:
        for name in ("threshold", "drift", "saturation", "min_sigma", "photometric_drift", "min_intensity_sigma"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive; got {getattr(self, name)!r}")
        if not isinstance(self.min_motion_support, (int, float)) or np.isnan(self.min_motion_support):
            raise ValueError(f"min_motion_support must be a number (-inf: no check); got {self.min_motion_support!r}")
        if not (isinstance(self.scene_change_ratio, (int, float)) and self.scene_change_ratio > 1):
            raise ValueError(f"scene_change_ratio must be a number > 1 (inf: never); got {self.scene_change_ratio!r}")
        if not (isinstance(self.scene_change_fraction, (int, float)) and 0 < self.scene_change_fraction <= 1):
            raise ValueError(f"scene_change_fraction must be in (0, 1] (1: never); got {self.scene_change_fraction!r}")
        if not (isinstance(self.min_area, int) and self.min_area >= 1):
            raise ValueError(f"min_area must be a positive int; got {self.min_area!r}")
        if not (isinstance(self.downscale, int) and self.downscale >= 1):
            raise ValueError(f"downscale must be a positive int; got {self.downscale!r}")


@dataclass(frozen=True, kw_only=True)
class Declaration:
    """A moving object declared by the detector.

    Attributes
    ----------
    frame : int
        Declaration frame: the evidence up to this frame (flow into it included) reached the
        threshold; the mask and box are in this frame.
    change_frame : int
        Estimated frame at which the object started to move.
    box : ndarray, shape (4,)
        ``(x, y, w, h)`` in full-resolution pixels.
    mask : ndarray, shape (H, W), bool
        Full resolution.
    log_likelihood_ratio : float
        The region's log Lambda at declaration.
    """

    frame: int
    change_frame: int
    box: np.ndarray
    mask: np.ndarray
    log_likelihood_ratio: float


@dataclass(frozen=True, kw_only=True)
class DetectorState:
    """What :meth:`MinimumDelayDetector.update` reports after a frame.

    Attributes
    ----------
    frame : int
        Index of the frame just given.
    background : BackgroundMotion or None
        From the previous frame to this one (None for the first frame).
    candidates : int
        Candidate regions.
    max_log_likelihood_ratio : float
        Largest candidate log Lambda (0 when none).
    declarations : list of Declaration
        Objects declared at this frame.
    objects : ndarray, shape (K, 4)
        Boxes ``(x, y, w, h)`` (full resolution) of the declared objects the detector still
        follows in this frame by their residual, those declared now included: the
        measurements a tracker associates to its tracks. Those declared in this frame come
        last, in the order of ``declarations``.
    unexplained : float
        Fraction of the view (the pixels also seen in the previous frame) whose per-pixel
        log-likelihood ratio is above 0: what the background model does not explain.
    scene_change : bool
        The frame is a scene change (``DetectorConfig.scene_change_ratio`` and
        ``scene_change_fraction``): the evidence and the followed objects were reset,
        nothing is declared at this frame nor in the SETTLE_FRAMES frames after it.
    """

    frame: int
    background: BackgroundMotion | None
    candidates: int
    max_log_likelihood_ratio: float
    declarations: list[Declaration] = field(default_factory=list)
    objects: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    unexplained: float = 0.0
    scene_change: bool = False


class _Object:
    """A followed object: its mask in its bounding box at the working resolution, and the
    median flow of its pixels (where it was headed)."""

    __slots__ = ("mask", "shift", "x0", "y0")

    def __init__(self, mask: np.ndarray, x0: int, y0: int, shift: np.ndarray | None = None) -> None:
        self.mask, self.x0, self.y0 = mask, x0, y0
        self.shift = np.zeros(2) if shift is None else shift

    @classmethod
    def tight(cls, mask: np.ndarray, x0: int, y0: int) -> _Object:
        ys, xs = np.nonzero(mask)
        return cls(mask[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1], x0 + int(xs.min()), y0 + int(ys.min()))

    @property
    def bounds(self) -> tuple[int, int, int, int]:
        return self.x0, self.y0, self.x0 + self.mask.shape[1], self.y0 + self.mask.shape[0]

    def paste(self, canvas: np.ndarray) -> None:
        x0, y0, x1, y1 = self.bounds
        canvas[y0:y1, x0:x1] |= self.mask

    def box(self, scale: int) -> np.ndarray:
        """``(x, y, w, h)`` at full resolution, carried into the current frame by its flow."""
        x0, y0, x1, y1 = self.bounds
        return np.array([x0 + self.shift[0], y0 + self.shift[1], x1 - x0, y1 - y0], np.float64) * scale


def _extend_to_border(box: np.ndarray, size: tuple[int, int], band: int = BORDER_MARGIN_PX) -> np.ndarray:
    """A box that reaches the band (``band`` px) along the border where residuals are not
    trusted goes on to the image edge: the object continues into the band (an object entering
    the view), it is not cut by it."""
    x, y, w, h = box
    width, height = size
    reach = band + FOLLOW_GROWTH_PX
    x0, y0, x1, y1 = x, y, x + w, y + h
    x0 = 0.0 if x0 <= reach else min(x0, width - 1.0)
    y0 = 0.0 if y0 <= reach else min(y0, height - 1.0)
    x1 = float(width) if x1 >= width - reach else max(x1, x0 + 1.0)  # at least 1 px, in the frame
    y1 = float(height) if y1 >= height - reach else max(y1, y0 + 1.0)
    return np.array([x0, y0, x1 - x0, y1 - y0])


def _follow_objects(objects: list[_Object], flow: np.ndarray, strong: np.ndarray, min_area: int) -> tuple[list[_Object], np.ndarray, np.ndarray]:
    """Follow every declared object into this frame and merge those that became one; returns
    the objects, the union of their masks, and where their boxes are (:func:`_inside_objects`)."""
    dense = cv2.boxFilter(strong.astype(np.float32), -1, (DENSITY_WINDOW, DENSITY_WINDOW)) > 0.5
    followed = _merge_overlapping([o for o in (_follow(o, flow, strong, dense, min_area) for o in objects) if o is not None])
    declared = np.zeros(strong.shape, bool)
    for o in followed:
        o.paste(declared)
    return followed, declared, _inside_objects(followed, strong.shape)


def _candidate_regions(mask: np.ndarray, declared: np.ndarray, inside: np.ndarray, min_area: int, evidence: np.ndarray) -> Iterator[tuple[int, int, int, int, np.ndarray]]:
    """The connected components of ``mask`` that may be new objects, each as its box (grown by
    FOLLOW_GROWTH_PX) ``x0, y0, x1, y1`` and its pixels in that box. Skipped: regions smaller
    than ``min_area``, fringes of declared objects (mostly touching their masks), and parts of
    declared objects (mostly inside their grown boxes), whose ``evidence`` is spent (set to 0)."""
    h, w = mask.shape
    count, labels, stats, _ = cv2.connectedComponentsWithStats((mask & ~declared).astype(np.uint8), connectivity=8)
    g = FOLLOW_GROWTH_PX
    for label in range(1, count):
        if stats[label, cv2.CC_STAT_AREA] < min_area:
            continue
        x, y, bw, bh = (int(v) for v in stats[label, :4])
        x0, y0, x1, y1 = max(x - g, 0), max(y - g, 0), min(x + bw + g, w), min(y + bh + g, h)
        region = labels[y0:y1, x0:x1] == label
        ring = cv2.dilate(region.astype(np.uint8), np.ones((2 * g + 1, 2 * g + 1), np.uint8)).astype(bool)
        if (ring & declared[y0:y1, x0:x1]).sum() > ADJACENT_FRACTION * region.sum():
            continue  # a fringe of a declared object's evidence
        if inside[y0:y1, x0:x1][region].mean() > ADJACENT_FRACTION:
            evidence[y0:y1, x0:x1][region] = 0  # a part of a declared object
            continue
        yield x0, y0, x1, y1, region


def _inside_objects(objects: list[_Object], shape: tuple[int, int]) -> np.ndarray:
    """Where the followed objects' boxes are, grown by FOLLOW_GROWTH_PX plus PART_MARGIN of
    their size: evidence mostly in there belongs to a declared object (a part its mask did not
    keep, the leading edge of an object whose flow lags behind it), not to a new one. On the
    benchmark's suite the margin took false alarms at b = 2500 from 13 to 8 (fragments of fast,
    large objects)."""
    inside = np.zeros(shape, bool)
    for o in objects:
        x0, y0, x1, y1 = _part_zone(o.bounds)
        inside[max(y0, 0) : y1, max(x0, 0) : x1] = True
    return inside


def _part_zone(bounds) -> tuple[int, int, int, int]:
    """A box ``x0, y0, x1, y1`` grown by FOLLOW_GROWTH_PX plus PART_MARGIN of its size: where
    evidence is a part of the object in it."""
    x0, y0, x1, y1 = bounds
    gx = FOLLOW_GROWTH_PX + int(PART_MARGIN * (x1 - x0))
    gy = FOLLOW_GROWTH_PX + int(PART_MARGIN * (y1 - y0))
    return x0 - gx, y0 - gy, x1 + gx, y1 + gy


def _follow(obj: _Object, flow: np.ndarray, strong: np.ndarray, dense: np.ndarray, min_area: int) -> _Object | None:
    """Move an object by the median flow of its pixels and keep the pixels whose residual is
    still ``strong``; it may grow by FOLLOW_GROWTH_PX, over pixels where the strong residual is
    also ``dense`` (most of a DENSITY_WINDOW around). Strong residual alone holds at some 10 %
    of the background's pixels (noise), through which a mask grown unchecked spreads without
    bound: on CDnet highway one took the whole road within 100 frames, and every car after it
    counted as its part. None when too little is left."""
    h, w = strong.shape
    ys, xs = np.nonzero(obj.mask)
    ys, xs = ys + obj.y0, xs + obj.x0
    shift = np.median(flow[ys, xs], axis=0)
    nx = np.clip(np.rint(xs + shift[0]).astype(np.int64), 0, w - 1)
    ny = np.clip(np.rint(ys + shift[1]).astype(np.int64), 0, h - 1)
    g = FOLLOW_GROWTH_PX
    x0, y0 = max(int(nx.min()) - g, 0), max(int(ny.min()) - g, 0)
    x1, y1 = min(int(nx.max()) + g + 1, w), min(int(ny.max()) + g + 1, h)
    moved = np.zeros((y1 - y0, x1 - x0), np.uint8)
    moved[ny - y0, nx - x0] = 1
    near = cv2.dilate(moved, np.ones((3, 3), np.uint8)).astype(bool)  # where it was, give or take a pixel
    reach = cv2.dilate(moved, np.ones((2 * g + 1, 2 * g + 1), np.uint8)).astype(bool)
    moved = reach & strong[y0:y1, x0:x1] & (near | dense[y0:y1, x0:x1])
    if moved.sum() < min_area:
        return None
    followed = _Object.tight(moved, x0, y0)
    followed.shift = shift
    return followed


def _merge_overlapping(objects: list[_Object]) -> list[_Object]:
    """Objects whose masks overlap by more than MERGE_OVERLAP of the smaller one have become
    one (their followed masks grew into each other): keep their union, once."""
    merged = True
    while merged:
        merged = False
        for i in range(len(objects)):
            a = objects[i]
            ax0, ay0, ax1, ay1 = a.bounds
            for j in range(i + 1, len(objects)):
                b = objects[j]
                bx0, by0, bx1, by1 = b.bounds
                x0, y0, x1, y1 = max(ax0, bx0), max(ay0, by0), min(ax1, bx1), min(ay1, by1)
                if x1 <= x0 or y1 <= y0:
                    continue
                inter = (a.mask[y0 - ay0 : y1 - ay0, x0 - ax0 : x1 - ax0] & b.mask[y0 - by0 : y1 - by0, x0 - bx0 : x1 - bx0]).sum()
                if inter <= MERGE_OVERLAP * min(a.mask.sum(), b.mask.sum()):
                    continue
                ux0, uy0, ux1, uy1 = min(ax0, bx0), min(ay0, by0), max(ax1, bx1), max(ay1, by1)
                union = np.zeros((uy1 - uy0, ux1 - ux0), bool)
                union[ay0 - uy0 : ay1 - uy0, ax0 - ux0 : ax1 - ux0] |= a.mask
                union[by0 - uy0 : by1 - uy0, bx0 - ux0 : bx1 - ux0] |= b.mask
                weight = a.mask.sum() / (a.mask.sum() + b.mask.sum())
                objects[i] = _Object(union, ux0, uy0, weight * a.shift + (1 - weight) * b.shift)
                del objects[j]
                merged = True
                break
            if merged:
                break
    return objects


def _group_parts(regions: list, shape: tuple[int, int]) -> list[list]:
    """Regions that reach the threshold in the same frame, strongest first, grouped into
    objects: a region mostly within PART_MARGIN of a group's box is a part of that object (a
    large object whose residual broke into pieces), as it would be one frame later
    (:func:`_inside_objects`). A group grows from its strongest region until no other region
    lies in its zone, so a part is found however the pieces are ordered by strength."""
    remaining = list(regions)
    groups: list[list] = []
    while remaining:
        seed = remaining.pop(0)
        group, box = [seed], list(seed[1:5])
        grown = True
        while grown:
            grown = False
            for item in list(remaining):
                _, x0, y0, x1, y1, region = item
                ys, xs = np.nonzero(region)
                zx0, zy0, zx1, zy1 = _part_zone(box)
                px, py = xs + x0, ys + y0
                if ((px >= zx0) & (px < zx1) & (py >= zy0) & (py < zy1)).mean() > ADJACENT_FRACTION:
                    group.append(item)
                    remaining.remove(item)
                    box = [min(box[0], x0), min(box[1], y0), max(box[2], x1), max(box[3], y1)]
                    grown = True
        groups.append(group)
    return groups


def _leaving_view(now: np.ndarray, shift: np.ndarray, band: int) -> bool:
    """Whether a region moving by ``shift`` (px per frame, faster than LEAVING_PX) out of the
    view on some side will be wholly in the border band within LEAVING_FRAMES frames: it is
    leaving, and would be gone before it could be followed. On DAVIS car-roundabout such
    regions were parked cars, whose parallax (they are nearer than the buildings the homography
    follows) made them stand out as they slid out at the left edge at 14-27 px/frame. An
    object leaving slowly is still declared: it stays in view long enough to matter (with
    "its near side in the band next frame", this missed a flat object leaving at 1.2 px/frame
    on the synthetic suite)."""
    ys, xs = np.nonzero(now)
    h, w = now.shape
    reach = band + FOLLOW_GROWTH_PX
    vx, vy = shift
    k = LEAVING_FRAMES
    return bool(
        (vx < -LEAVING_PX and xs.max() + k * vx <= reach)
        or (vx > LEAVING_PX and xs.min() + k * vx >= w - 1 - reach)
        or (vy < -LEAVING_PX and ys.max() + k * vy <= reach)
        or (vy > LEAVING_PX and ys.min() + k * vy >= h - 1 - reach)
    )


def _exposure(gray: np.ndarray, warped: np.ndarray) -> float:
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


def _brightness_difference(gray: np.ndarray, previous: np.ndarray, H: np.ndarray, config: DetectorConfig) -> tuple[np.ndarray, np.ndarray, float]:
    """``I_t(x) − a I_{t-1}(w⁻¹(x))`` in frame t's pixels for the background warp w and the
    exposure gain a (:func:`_exposure`), the squared gradient ``|∇I_t|²`` (per px),
    and the sensor noise scale σ_n of the difference: the robust scale of the flattest quarter
    of the pixels, where a misregistration changes nothing. Without the exposure term an
    exposure jump or a fade is a brightness residual over the whole frame; the prediction is
    clipped to the sensor's range, as the image is (a ×1.5 jump saturated 11 % of a synthetic
    frame, which was declared without the clip)."""
    h, w = gray.shape
    warped = cv2.warpPerspective(previous, H, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    sample = (slice(None, None, 4), slice(None, None, 4))  # a 1/16 sample is plenty for two quantiles and a line
    a = _exposure(gray[sample], warped[sample])
    if a != 1.0:  # the brighter frame saturates where the other's light would exceed the sensor's range
        warped = np.clip(warped * np.float32(a), 0.0, 1.0)
    diff = gray - warped
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8)
    g2 = gx * gx + gy * gy
    g2s, ds = g2[sample], np.abs(diff[sample])
    flat = g2s <= np.quantile(g2s, 0.25)
    sigma_n = max(float(np.median(ds[flat])) / 0.6745 if flat.any() else 0.0, config.min_intensity_sigma)
    return diff, g2, sigma_n


def _photometric_residual(diff: np.ndarray, g2: np.ndarray, sigma_n: float, sigma_warp: float, config: DetectorConfig) -> np.ndarray:
    """``ρ(I_t(x) − I_{t-1}(w⁻¹(x))) / σ²(x)`` (REFERENCE.md sec. 5) from the brightness
    difference ``diff`` and squared gradient ``g2`` of :func:`_brightness_difference`, with
    ``ρ(y) = min(y², β)`` and a variance that propagates the warp's own uncertainty:
    ``σ²(x) = σ_n² + |∇I(x)|² σ_w²``, σ_w (px) being the noise scale of the flow residual. A
    pixel of a textured object moving d px then scores about (d / σ_w)², even where the flow
    smoothed the motion away (slow, small objects); a static edge that the warp misplaces by
    σ_w scores about 1. The band along the border, where the warp is not trusted, scores 0."""
    out = np.minimum(diff * diff / (sigma_n * sigma_n + g2 * np.float32(sigma_warp * sigma_warp)), config.saturation)
    m = BORDER_MARGIN_PX // config.downscale
    out[:m], out[-m:], out[:, :m], out[:, -m:] = 0, 0, 0, 0
    return out


def _motion_support(now: np.ndarray, shift: np.ndarray, gray: np.ndarray, previous: np.ndarray, difference: np.ndarray, sigma_n: float) -> float:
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


def _shifted(mask: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """``mask`` moved by ``shift`` (px, rounded to the nearest pixel)."""
    dx, dy = (int(v) for v in np.rint(shift))
    out = np.zeros_like(mask)
    h, w = mask.shape
    out[max(dy, 0) : h + min(dy, 0), max(dx, 0) : w + min(dx, 0)] = mask[max(-dy, 0) : h + min(-dy, 0), max(-dx, 0) : w + min(-dx, 0)]
    return out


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


def _refine_with_colour(colour: np.ndarray, seed: np.ndarray, band: int = 0) -> np.ndarray | None:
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
    ys, xs = np.nonzero(seed)
    x0, x1, y0, y1 = int(xs.min()), int(xs.max()) + 1, int(ys.min()), int(ys.max()) + 1
    px = max(int(REFINE_MARGIN * (x1 - x0)), REFINE_MIN_PX)
    py = max(int(REFINE_MARGIN * (y1 - y0)), REFINE_MIN_PX)
    rx0, ry0, rx1, ry1 = max(x0 - px, 0), max(y0 - py, 0), min(x1 + px, w), min(y1 + py, h)
    points = np.stack([xs, ys], axis=1)
    # a seed that reaches the band along the border goes on to the image's edge (an object
    # entering the view: its residual is not trusted in the band, its colour is)
    ex, ey, ew, eh = (int(v) for v in _extend_to_border(np.array([x0, y0, x1 - x0, y1 - y0], float), (w, h), band))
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
    rx0, ry0 = min(rx0, ex), min(ry0, ey)
    rx1, ry1 = max(rx1, ex1), max(ry1, ey1)
    points = (points - [rx0, ry0]).astype(np.int32)
    labels = np.full((ry1 - ry0, rx1 - rx0), cv2.GC_PR_BGD, np.uint8)
    cv2.fillConvexPoly(labels, cv2.convexHull(points), cv2.GC_PR_FGD)
    hull = labels == cv2.GC_PR_FGD
    if hull.all():
        return None
    # the window's edges inside the image are background; at the image's edge the object may go on
    if ry0 > 0:
        labels[0] = cv2.GC_BGD
    if ry1 < h:
        labels[-1] = cv2.GC_BGD
    if rx0 > 0:
        labels[:, 0] = cv2.GC_BGD
    if rx1 < w:
        labels[:, -1] = cv2.GC_BGD
    window = np.ascontiguousarray(colour[ry0:ry1, rx0:rx1])
    pixels = window.reshape(-1, 3).astype(np.float64)
    background = _colour_mixture(pixels[labels.ravel() != cv2.GC_PR_FGD])
    foreground = _colour_mixture(pixels[hull.ravel()])
    cv2.grabCut(window, labels, None, background, foreground, REFINE_ITERATIONS, cv2.GC_EVAL)
    inside = (labels == cv2.GC_FGD) | (labels == cv2.GC_PR_FGD)
    count, components = cv2.connectedComponents(inside.astype(np.uint8), connectivity=8)
    if count < 2:
        return None
    overlap = np.bincount(components[hull], minlength=count)
    overlap[0] = 0
    inside = components == int(np.argmax(overlap))
    lo, hi = REFINE_AREA
    if not lo * hull.sum() <= inside.sum() <= hi * hull.sum():
        return None
    if _colour_overlap(window, inside) > REFINE_MAX_OVERLAP:
        return None  # the object's colours do not tell it from its surroundings
    out = np.zeros_like(seed)
    out[ry0:ry1, rx0:rx1] = inside
    return out


class MinimumDelayDetector:
    """Declare each independently moving object as soon as the evidence reaches the threshold.

    Streaming: ``update(frame)`` per frame; memory holds the previous frame, the evidence map,
    its run-start map and the declared objects' masks, whatever the video's length.

    Parameters
    ----------
    config : DetectorConfig, optional
    """

    def __init__(self, config: DetectorConfig | None = None) -> None:
        self.config = DetectorConfig() if config is None else config
        self._frame = -1
        self._previous: np.ndarray | None = None
        self._evidence: np.ndarray | None = None
        self._start: np.ndarray | None = None
        self._declared: np.ndarray | None = None  # union of the declared objects' masks
        self._objects: list[_Object] = []  # each declared object, followed
        self._full_size: tuple[int, int] | None = None
        self._noise: deque[float] = deque(maxlen=NOISE_HISTORY)  # σ_n of the last frames of this scene
        self._settling = 0  # frames left after a scene change in which no evidence is kept
        self.timings: dict[str, float] = {"flow": 0.0, "background": 0.0, "evidence": 0.0}
        """Seconds spent so far in each step of :meth:`update`."""

    def _prepare(self, frame: np.ndarray) -> np.ndarray:
        gray = to_gray(check_image(frame, "frame"))
        if self._full_size is None:
            self._full_size = (gray.shape[1], gray.shape[0])
        elif (gray.shape[1], gray.shape[0]) != self._full_size:
            raise ValueError(f"frame must be {self._full_size[0]}x{self._full_size[1]} like the first; got {gray.shape[1]}x{gray.shape[0]}")
        d = self.config.downscale
        if d > 1:
            gray = cv2.resize(gray, (gray.shape[1] // d, gray.shape[0] // d), interpolation=cv2.INTER_AREA)
        return gray

    def _colour(self, frame: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """``frame`` as uint8 RGB at the working resolution ``shape`` (gray is repeated)."""
        colour = as_uint8(frame)
        if colour.ndim == 2:
            colour = np.repeat(colour[:, :, None], 3, axis=2)
        if colour.shape[:2] != shape:
            colour = cv2.resize(colour, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)
        return colour

    def update(self, frame: np.ndarray) -> DetectorState:
        """Process the next frame."""
        gray = self._prepare(frame)
        self._frame += 1
        if self._previous is None:
            self._previous = gray
            self._evidence = np.zeros(gray.shape, np.float32)
            self._start = np.zeros(gray.shape, np.int32)
            self._declared = np.zeros(gray.shape, bool)
            return DetectorState(frame=self._frame, background=None, candidates=0, max_log_likelihood_ratio=0.0)
        config = self.config
        previous = self._previous
        t0 = time.perf_counter()
        flow = dense(previous, gray, method=config.flow_method)
        t1 = time.perf_counter()
        background = estimate_background(previous, flow)
        t2 = time.perf_counter()
        self.timings["flow"] += t1 - t0
        self.timings["background"] += t2 - t1
        h, w = gray.shape
        xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        points = np.stack([xs, ys], axis=-1).reshape(-1, 1, 2)
        predicted = cv2.perspectiveTransform(points, background.H).reshape(h, w, 2) - np.stack([xs, ys], axis=-1)
        residual = np.linalg.norm(flow - predicted, axis=2)
        # noise scale of the background-only residual: a Rayleigh's median is 1.1774 sigma and
        # its 90 % quantile 2.146 sigma; the larger of the two, so that a background whose
        # residual has a heavy tail (parallax, flow errors at edges) is not scored as motion
        q50, q90 = np.quantile(residual, (0.5, 0.9))
        sigma = max(float(q50) / 1.1774, float(q90) / 2.146, config.min_sigma)
        difference, gradient2, sigma_n = _brightness_difference(gray, previous, background.H, config)
        normalised = np.minimum((residual / sigma) ** 2, config.saturation)
        # near the border, flow patches see past the image and points enter or leave the view
        m = BORDER_MARGIN_PX // config.downscale
        normalised[:m], normalised[-m:], normalised[:, :m], normalised[:, -m:] = 0, 0, 0, 0
        # carry the evidence of frame t-1 into frame t along the background warp (inverse map)
        carried = cv2.warpPerspective(self._evidence, background.H, (w, h), flags=cv2.INTER_LINEAR)
        start = cv2.warpPerspective(self._start.astype(np.float32), background.H, (w, h), flags=cv2.INTER_NEAREST).astype(np.int32)
        # the residual of flow t-1 -> t lives in frame t-1's pixels: move it to frame t too
        normalised_t = cv2.warpPerspective(normalised.astype(np.float32), background.H, (w, h), flags=cv2.INTER_LINEAR, borderValue=0)
        seen = cv2.warpPerspective(np.ones((h, w), np.uint8), background.H, (w, h), flags=cv2.INTER_NEAREST, borderValue=0)
        seen = cv2.erode(seen, np.ones((2 * m + 1, 2 * m + 1), np.uint8)).astype(bool)  # pixels also seen, well inside, in t-1
        if not config.accumulate:
            carried = np.zeros_like(carried)  # the single-frame baseline: no memory
        # per-pixel log-likelihood ratio of "moving" against "background": the flow residual's,
        # plus the brightness residual's of the background-only warp
        llr = normalised_t - config.drift
        if config.photometric:
            llr += _photometric_residual(difference, gradient2, sigma_n, sigma, config) - config.photometric_drift
        evidence = carried + llr  # CUSUM: W = max(0, W + llr)
        evidence[~seen] = 0.0
        # nor is evidence kept in the border band: there it could only have been carried in, by
        # scene points (or an object) leaving the view
        evidence[:m], evidence[-m:], evidence[:, :m], evidence[:, -m:] = 0, 0, 0, 0
        restart = evidence <= 0
        evidence[restart] = 0.0
        start[restart] = self._frame
        self._evidence, self._start = evidence, start
        strong = llr > 0
        unexplained = float(strong[seen].mean()) if seen.any() else 1.0
        jump = len(self._noise) >= 3 and sigma_n > config.scene_change_ratio * float(np.median(self._noise))
        changed = jump or unexplained > config.scene_change_fraction
        if changed:
            self._noise.clear()
            self._settling = SETTLE_FRAMES
        elif self._settling:
            self._settling -= 1
            self._noise.append(sigma_n)
        if changed or self._settling:
            # a cut, a flash, the lens covered: the background model explains nothing, and
            # nothing of the evidence so far is about this scene; nor of the next few frames,
            # while what caused it ends (a fade, a cover sliding away) and the new scene's
            # noise is learned
            self._evidence = np.zeros_like(evidence)
            self._start = np.full(start.shape, self._frame, np.int32)
            self._objects, self._declared = [], np.zeros(gray.shape, bool)
            self._previous = gray
            self.timings["evidence"] += time.perf_counter() - t2
            return DetectorState(frame=self._frame, background=background, candidates=0, max_log_likelihood_ratio=0.0, unexplained=unexplained, scene_change=changed)
        self._noise.append(sigma_n)
        # follow each declared object by the median flow of its pixels; its evidence is not a
        # new candidate (an object next to it still is). Objects live in their bounding boxes,
        # so following costs their area, not the frame's.
        self._objects, declared, inside = _follow_objects(self._objects, flow, strong, config.min_area)
        self._declared = declared
        evidence[declared] = 0.0  # a declared object's pixels are explained: no new evidence
        self._previous = gray
        d = config.downscale
        found = [(float(evidence[y0:y1, x0:x1][region].sum()), x0, y0, x1, y1, region) for x0, y0, x1, y1, region in _candidate_regions(evidence > 0, declared, inside, config.min_area, evidence)]
        candidates, best = len(found), max((f[0] for f in found), default=0.0)
        declarations, colour = [], None
        for group in _group_parts(sorted((f for f in found if f[0] >= config.threshold), key=lambda f: -f[0]), (h, w)):
            # the evidence regions also hold the trail of scene points the object crossed;
            # where it is now is where the residual of this frame is high
            now = np.zeros((h, w), bool)
            trail = np.zeros((h, w), bool)
            for _, x0, y0, x1, y1, region in group:
                current = region & strong[y0:y1, x0:x1]
                now[y0:y1, x0:x1] |= current if current.sum() >= config.min_area else region
                trail[y0:y1, x0:x1] |= region
                evidence[y0:y1, x0:x1][region] = 0.0  # the evidence is spent on this declaration, trail included
            shift = np.median(flow[now], axis=0)
            support = _motion_support(now, shift, gray, previous, difference, sigma_n)
            if support < config.min_motion_support:
                continue  # a flow error, not a moving object: its evidence is spent all the same
            if _leaving_view(now, shift, BORDER_MARGIN_PX // d):
                continue  # on its way out of the view at the band: there is nothing left to follow
            here = _shifted(now, shift)
            if config.colour_refinement and here.any():
                # the residual of flow t-1 -> t marks where the object was in t-1: its own
                # median flow carries the mask into frame t, where colour refines it
                if colour is None:
                    colour = self._colour(frame, (h, w))
                refined = _refine_with_colour(colour, here, BORDER_MARGIN_PX // d)
                if refined is not None and _shifted(refined, -shift).any():
                    now, here = _shifted(refined, -shift), refined
            obj = _Object.tight(now, 0, 0)
            obj.shift = shift
            full = cv2.resize(here.astype(np.uint8), self._full_size, interpolation=cv2.INTER_NEAREST).astype(bool)
            change = int(np.median(start[trail]))
            score = float(sum(f[0] for f in group))
            declarations.append(Declaration(frame=self._frame, change_frame=change, box=_extend_to_border(obj.box(d), self._full_size), mask=full, log_likelihood_ratio=score))
            self._objects.append(obj)
            obj.paste(self._declared)
        objects = np.array([_extend_to_border(o.box(d), self._full_size) for o in self._objects]).reshape(-1, 4)
        self.timings["evidence"] += time.perf_counter() - t2
        return DetectorState(frame=self._frame, background=background, candidates=candidates, max_log_likelihood_ratio=best, declarations=declarations, objects=objects, unexplained=unexplained)

