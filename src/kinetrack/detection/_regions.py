"""Regions and objects of the detectors (REFERENCE.md sec. 5): candidate regions of evidence,
the declared objects followed from frame to frame by their own motion, their parts, and the
view's border. Public in the package: the minimum-delay detector and the baselines share it."""

from __future__ import annotations

from collections.abc import Iterator

import cv2
import numpy as np

from kinetrack.image import sample_bilinear

__all__ = [
    "BORDER_MARGIN_PX",
    "FollowedObject",
    "candidate_regions",
    "drop_departed",
    "extend_to_border",
    "follow_objects",
    "group_parts",
    "joined",
    "large_components",
    "leaving_view",
    "matched_shift",
    "mostly_within",
    "reported_boxes",
    "same_motion",
    "segment_by_motion",
    "share_contested",
    "shifted",
    "split_movers",
    "union",
]

BORDER_MARGIN_PX = 8  # full-resolution px along the border where residuals are not trusted (one DIS patch)
FOLLOW_GROWTH_PX = 3  # a followed object's mask may grow this much per frame
NEAR_MARGIN = 1.0  # a region this close to a followed object (fraction of its size), moving with it, is its part
CLEAR_MOTION = 1.0  # noise scales of the flow: a motion farther from the background's is the flow's to tell (as in :func:`joined`)
AGREE_FRACTION = 0.5  # two motions agree when they differ by less than this fraction of the larger (against the background)
JOIN_FRACTION = 0.5  # a region and an object are one when this much of the gap between them moves with them
TELL_SIGMAS = 3.0  # brightness noise scales: a pixel tells two motions apart when their predictions of it differ by more
TELL_MIN_PX = 10  # pixels of a bridge that must tell the motions apart for its brightness to decide
REVIVE_FRACTION = 0.5  # a lost object is taken up again when residual marks this much of its mask
LOST_FRAMES = 25  # frames a followed object without residual is kept (carried by its flow) before it is forgotten
ADJACENT_FRACTION = 0.5  # a region more than this much touching a declared object is its fringe
MERGE_SLACK_PX = 1.0  # followed objects' motions agree within this much beyond AGREE_FRACTION (px/frame; the flow's accuracy)
MERGE_OVERLAP = 0.5  # followed objects sharing this much of the smaller one's mask are one object
DEPART_GAP = 0.5  # a piece of a followed mask this far from its main piece (fraction of the main piece's size) ...
DEPART_FRACTION = 0.2  # ... holding this much of the mask ...
DEPART_AGREE = 0.25  # ... whose motion differs from the main piece's by more than this fraction of the larger ...
DEPART_SLACK_PX = 0.5  # ... plus this much (px/frame), has left the object (:func:`drop_departed`)
LEAVING_PX = 1.0  # a new region at the border moving out faster than this (px/frame) is leaving the view
LEAVING_FRAMES = 3  # if it will be wholly in the border band within this many frames
DENSITY_WINDOW = 5  # px: a followed object grows only where most of this window has strong residual
PART_MARGIN = 0.25  # evidence this close to a followed object (fraction of its size) is a part of it
MATCH_MARGIN_PX = 4  # the brightness search of a followed object's shift reaches this far beyond its guesses
MATCH_GAIN = 1.0  # the matched shift replaces the median flow when it explains the brightness this much better (per pixel, / sigma_n^2)
MATCH_SLACK_PX = 2.0  # ... and is this far from it (nearer, the two agree within the flow's accuracy)
MIN_MARKED_PX = 10  # an object's motion is its marked pixels' when it has this many (FollowedObject.marked)


class FollowedObject:
    """A followed object: its mask in its bounding box at the working resolution, and the
    median flow of its pixels (where it was headed).

    ``quiet`` (the mask's shape, or None for all 0) counts, per pixel of the mask, the frames
    since its residual last marked it (:func:`follow_objects` with ``memory``): a part of the
    object that pauses, or whose flat inside leaves no residual, stays in its mask for a while.
    ``kin`` (0: none) is shared by the objects declared apart from one region (movers side by
    side that a gap of background separated): :func:`merge_overlapping` keeps them apart.
    """

    __slots__ = ("kin", "lost", "mask", "moved", "pending", "quiet", "shift", "x0", "y0", "zones")

    def __init__(self, mask: np.ndarray, x0: int, y0: int, shift: np.ndarray | None = None, lost: int = 0, quiet: np.ndarray | None = None) -> None:
        self.mask, self.x0, self.y0 = mask, x0, y0
        self.shift = np.zeros(2) if shift is None else shift
        self.moved = np.zeros(2)  # the displacement that carried its mask into this frame (px, working resolution)
        self.lost = lost  # frames since its own residual last marked it
        self.pending = None  # found but not yet declared (DetectorConfig.confirm), or never to be: opaque here but for its ``declares``
        self.quiet = quiet
        self.zones: list[np.ndarray] | None = None  # its part zones of the last frames, carried with it (follow_objects' ``part_memory``)
        self.kin = 0

    @classmethod
    def tight(cls, mask: np.ndarray, x0: int, y0: int, quiet: np.ndarray | None = None) -> FollowedObject:
        ys, xs = np.nonzero(mask)
        window = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
        return cls(mask[window], x0 + int(xs.min()), y0 + int(ys.min()), quiet=None if quiet is None else quiet[window])

    def marked(self) -> FollowedObject:
        """The object as its residual marked it in the last frame: its pixels that are not
        quiet (itself when none is, or when fewer than MIN_MARKED_PX are not)."""
        if self.quiet is None:
            return self
        mask = self.mask & (self.quiet == 0)
        if mask.sum() < MIN_MARKED_PX:
            return self
        return FollowedObject(mask, self.x0, self.y0, self.shift, self.lost)

    def restrict(self, keep: np.ndarray) -> None:
        """Keep only the pixels of its mask where ``keep`` (the mask's shape, bool; at least
        one) is True, cropped to them; its motion and history stay."""
        ys, xs = np.nonzero(keep)
        window = (slice(ys.min(), ys.max() + 1), slice(xs.min(), xs.max() + 1))
        self.mask = keep[window]
        if self.quiet is not None:
            self.quiet = self.quiet[window]
        self.x0, self.y0 = self.x0 + int(xs.min()), self.y0 + int(ys.min())

    @property
    def bounds(self) -> tuple[int, int, int, int]:
        return self.x0, self.y0, self.x0 + self.mask.shape[1], self.y0 + self.mask.shape[0]

    def paste(self, canvas: np.ndarray) -> None:
        x0, y0, x1, y1 = self.bounds
        canvas[y0:y1, x0:x1] |= self.mask

    def box(self, scale: float) -> np.ndarray:
        """``(x, y, w, h)`` at full resolution, carried into the current frame by its flow."""
        x0, y0, x1, y1 = self.bounds
        return np.array([x0 + self.shift[0], y0 + self.shift[1], x1 - x0, y1 - y0], np.float64) * scale


def extend_to_border(box: np.ndarray, size: tuple[int, int], band: int = BORDER_MARGIN_PX) -> np.ndarray:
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


def follow_objects(
    objects: list[FollowedObject],
    flow: np.ndarray,
    strong: np.ndarray,
    min_area: int,
    predicted: np.ndarray | None = None,
    brightness: tuple[np.ndarray, np.ndarray, float] | None = None,
    memory: int = 0,
    part_memory: int = 0,
) -> tuple[list[FollowedObject], np.ndarray, np.ndarray]:
    """Follow every declared object into this frame and merge those that became one; returns
    the objects, the union of their masks, and where their boxes are (:func:`inside_objects`).
    With ``predicted`` (the background's flow, H x W x 2), overlapping objects merge only if
    they move alike (:func:`merge_overlapping`); those that still overlap share the pixels by
    motion (:func:`share_contested`), and a piece that moves off from its object is dropped
    from it (:func:`drop_departed`, with ``predicted``). With ``brightness`` (the frame the masks are in,
    the next one and the brightness noise scale σ_n), each object moves by its own last motion
    as its pixels' brightness confirms or corrects it (:func:`matched_shift`), not by the median
    flow of the frame after. With ``memory`` > 0 (and ``predicted``), a pixel of an object's mask
    that its residual no longer marks is carried with the object for up to ``memory`` frames
    (:func:`_follow`). With ``part_memory`` > 0, each object remembers its part zones of that
    many frames, carried with it (:func:`inside_objects` marks them too)."""
    dense = cv2.boxFilter(strong.astype(np.float32), -1, (DENSITY_WINDOW, DENSITY_WINDOW)) > 0.5
    followed = merge_overlapping([o for o in (_follow(o, flow, strong, dense, min_area, brightness, memory, predicted, part_memory) for o in objects) if o is not None], predicted)
    followed = share_contested(followed, flow, min_area)
    if predicted is not None:
        for o in followed:
            drop_departed(o, flow, predicted, min_area)
    declared = np.zeros(strong.shape, bool)
    for o in followed:
        o.paste(declared)
    return followed, declared, inside_objects(followed, strong.shape)


def share_contested(objects: list[FollowedObject], flow: np.ndarray, min_area: int) -> list[FollowedObject]:
    """Give each pixel that two or more followed masks hold to one of them, the one whose
    motion (the median ``flow`` under its mask) the pixel's flow is nearest: objects that still
    overlap after :func:`merge_overlapping` move apart, and a pixel moves with one of them.
    Without it each mask keeps what it grew over of the other, and a box over one walker
    spreads over its neighbours (``vtest.avi``: the 90th percentile of the followed boxes'
    area 84 600 px, 37 600 with it). Lost objects take no part (no residual marks them); an
    object that would keep fewer than ``min_area`` px keeps its mask. Changes the objects in
    place; returns them."""
    live = [o for o in objects if not o.lost]
    bounds = [o.bounds for o in live]
    touching = [any(i != j and a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3] for j, b in enumerate(bounds)) for i, a in enumerate(bounds)]
    live = [o for o, t in zip(live, touching) if t]  # only objects whose boxes meet another's can share pixels
    if len(live) < 2:
        return objects
    wx0, wy0 = min(o.bounds[0] for o in live), min(o.bounds[1] for o in live)  # the window they are in
    wx1, wy1 = max(o.bounds[2] for o in live), max(o.bounds[3] for o in live)
    held = np.zeros((wy1 - wy0, wx1 - wx0), np.int16)
    for o in live:
        x0, y0, x1, y1 = o.bounds
        held[y0 - wy0 : y1 - wy0, x0 - wx0 : x1 - wx0] += o.mask
    if held.max() < 2:
        return objects
    nearest = np.full(held.shape, np.inf, np.float32)
    owner = np.full(held.shape, -1, np.int32)
    motions = [_median_under(o, flow) for o in live]
    for k, (o, v) in enumerate(zip(live, motions)):
        x0, y0, x1, y1 = o.bounds
        f = flow[y0:y1, x0:x1]
        window = (slice(y0 - wy0, y1 - wy0), slice(x0 - wx0, x1 - wx0))
        distance = np.where(o.mask, np.hypot(f[..., 0] - v[0], f[..., 1] - v[1]), np.inf)
        better = distance < nearest[window]
        nearest[window][better] = distance[better]
        owner[window][better] = k
    for k, o in enumerate(live):
        x0, y0, x1, y1 = o.bounds
        keep = o.mask & (owner[y0 - wy0 : y1 - wy0, x0 - wx0 : x1 - wx0] == k)
        n = int(keep.sum())
        if n < int(o.mask.sum()) and n >= min_area:
            o.restrict(keep)
    return objects


def drop_departed(obj: FollowedObject, flow: np.ndarray, predicted: np.ndarray, min_area: int) -> None:
    """Drop from a followed object's mask the pieces that have left it: a piece (a connected
    component, gaps of up to 4 px bridged) that holds DEPART_FRACTION or more of the mask, is
    farther than DEPART_GAP of the main piece's size from it along x or y, and moves otherwise
    than the main piece (:func:`agree` with DEPART_AGREE and DEPART_SLACK_PX, against the
    background's flow ``predicted``). Two movers whose masks overlapped and agreed within the
    flow's accuracy were merged (:func:`merge_overlapping`); once they walk apart, the union
    would hold both for as long as it is followed, one box over two walkers and the ground
    between (``vtest.avi``). What is dropped is free evidence again: the mover that left is
    declared as itself. Small pieces stay, and so do pieces that move with the main one (a
    bus's ends, its flat sides leaving no residual). Lost objects are left as they are; so is
    one that would keep fewer than ``min_area`` px. Changes ``obj`` in place."""
    if obj.lost:
        return
    n, labels, stats, _ = cv2.connectedComponentsWithStats(cv2.dilate(obj.mask.astype(np.uint8), np.ones((5, 5), np.uint8)), connectivity=8)
    if n <= 2:
        return
    labels = np.where(obj.mask, labels, 0)
    counts = np.bincount(labels.ravel(), minlength=n)
    counts[0] = 0
    main, total = int(np.argmax(counts)), int(counts.sum())
    mx, my, mw, mh = (int(v) for v in stats[main, :4])

    def motion(k: int) -> tuple[np.ndarray, np.ndarray]:  # a piece's flow and the background's under it
        piece = FollowedObject(labels == k, obj.x0, obj.y0)
        return _median_under(piece, flow), _median_under(piece, predicted)

    main_motion = None
    keep = np.ones(n, bool)
    for k in range(1, n):
        if k == main or counts[k] < DEPART_FRACTION * total:
            continue
        x, y, bw, bh = (int(v) for v in stats[k, :4])
        gap_x, gap_y = max(x - (mx + mw), mx - (x + bw), 0), max(y - (my + mh), my - (y + bh), 0)
        if gap_x <= DEPART_GAP * mw and gap_y <= DEPART_GAP * mh:
            continue
        main_motion = motion(main) if main_motion is None else main_motion
        keep[k] = agree(*main_motion, *motion(k), DEPART_SLACK_PX, DEPART_AGREE)
    kept = keep[labels] & obj.mask
    if not keep.all() and kept.sum() >= min_area:
        obj.restrict(kept)


def large_components(mask: np.ndarray, min_area: int) -> tuple[np.ndarray, list[tuple[int, tuple[int, int, int, int]]]]:
    """The 8-connected components of ``mask`` and the box ``(x, y, w, h)`` of each of at least
    ``min_area`` px, in label order: what ``cv2.connectedComponentsWithStats`` gives for them,
    at a third of its time where, as in a frame's evidence, most of the components are specks
    (its statistics cost 2 ms a 640x480 frame, the labels 0.3: here the areas and boxes come
    from the labelled pixels alone).

    Parameters
    ----------
    mask : ndarray, shape (H, W), bool

    Returns
    -------
    labels : ndarray, shape (H, W), int32
        0 for the background, 1... for the components (OpenCV's labelling).
    large : list of (int, (int, int, int, int))
        The label and box of each component of ``min_area`` px or more, by label.
    """
    mask = np.ascontiguousarray(mask, dtype=bool)
    _, labels = cv2.connectedComponents(mask.view(np.uint8), connectivity=8)
    where = np.flatnonzero(mask)  # the labelled pixels (10x faster to find in the mask than in the labels)
    owner = labels.ravel()[where]
    areas = np.bincount(owner)
    large = []
    for label in np.flatnonzero(areas >= min_area).tolist():
        if label == 0:
            continue
        ys, xs = np.divmod(where[owner == label], labels.shape[1])
        x, y = int(xs.min()), int(ys.min())
        large.append((label, (x, y, int(xs.max()) - x + 1, int(ys.max()) - y + 1)))
    return labels, large


def candidate_regions(mask: np.ndarray, declared: np.ndarray, inside: np.ndarray, min_area: int, evidence: np.ndarray) -> Iterator[tuple[int, int, int, int, np.ndarray]]:
    """The connected components of ``mask`` that may be new objects, each as its box (grown by
    FOLLOW_GROWTH_PX) ``x0, y0, x1, y1`` and its pixels in that box. Skipped: regions smaller
    than ``min_area``, fringes of declared objects (mostly touching their masks), and parts of
    declared objects (mostly inside their grown boxes), whose ``evidence`` is spent (set to 0)."""
    h, w = mask.shape
    labels, large = large_components(mask & ~declared, min_area)
    g = FOLLOW_GROWTH_PX
    for label, (x, y, bw, bh) in large:
        x0, y0, x1, y1 = max(x - g, 0), max(y - g, 0), min(x + bw + g, w), min(y + bh + g, h)
        region = labels[y0:y1, x0:x1] == label
        ring = cv2.dilate(region.astype(np.uint8), np.ones((2 * g + 1, 2 * g + 1), np.uint8)).astype(bool)
        if (ring & declared[y0:y1, x0:x1]).sum() > ADJACENT_FRACTION * region.sum():
            continue  # a fringe of a declared object's evidence
        if inside[y0:y1, x0:x1][region].mean() > ADJACENT_FRACTION:
            evidence[y0:y1, x0:x1][region] = 0  # a part of a declared object
            continue
        yield x0, y0, x1, y1, region


def inside_objects(objects: list[FollowedObject], shape: tuple[int, int]) -> np.ndarray:
    """Where the followed objects' boxes are, grown by FOLLOW_GROWTH_PX plus PART_MARGIN of
    their size: evidence mostly in there belongs to a declared object (a part its mask did not
    keep, the leading edge of an object whose flow lags behind it), not to a new one. On the
    benchmark's suite the margin took false alarms at b = 2500 from 13 to 8 (fragments of fast,
    large objects). Also where its remembered zones are (:func:`follow_objects`'
    ``part_memory``)."""
    inside = np.zeros(shape, bool)
    for o in objects:
        if o.lost:
            continue  # no residual marks it: a new mover over there is not its part
        x0, y0, x1, y1 = part_zone(o.bounds)
        inside[max(y0, 0) : y1, max(x0, 0) : x1] = True
        for zx0, zy0, zx1, zy1 in o.zones or []:  # where its parts reached in the last frames
            inside[max(int(zy0), 0) : max(int(np.ceil(zy1)), 0), max(int(zx0), 0) : max(int(np.ceil(zx1)), 0)] = True
    return inside


def mostly_within(xs: np.ndarray, ys: np.ndarray, zone: tuple[int, int, int, int]) -> bool:
    """Whether more than ADJACENT_FRACTION of the points ``(xs, ys)`` (not empty) lie in the
    box ``zone`` = ``x0, y0, x1, y1`` (a part zone: :func:`part_zone`)."""
    x0, y0, x1, y1 = zone
    return bool(((xs >= x0) & (xs < x1) & (ys >= y0) & (ys < y1)).mean() > ADJACENT_FRACTION)


def part_zone(bounds) -> tuple[int, int, int, int]:
    """A box ``x0, y0, x1, y1`` grown by FOLLOW_GROWTH_PX plus PART_MARGIN of its size: where
    evidence is a part of the object in it."""
    x0, y0, x1, y1 = bounds
    gx = FOLLOW_GROWTH_PX + int(PART_MARGIN * (x1 - x0))
    gy = FOLLOW_GROWTH_PX + int(PART_MARGIN * (y1 - y0))
    return x0 - gx, y0 - gy, x1 + gx, y1 + gy


def _follow(
    obj: FollowedObject,
    flow: np.ndarray,
    strong: np.ndarray,
    dense: np.ndarray,
    min_area: int,
    brightness: tuple[np.ndarray, np.ndarray, float] | None = None,
    memory: int = 0,
    predicted: np.ndarray | None = None,
    part_memory: int = 0,
) -> FollowedObject | None:
    """Move an object by the median flow of its pixels (or, with ``brightness``, by the shift
    that explains their brightness best, :func:`matched_shift`) and keep the pixels whose
    residual is still ``strong``; it may grow by FOLLOW_GROWTH_PX, over pixels where the strong
    residual is also ``dense`` (most of a DENSITY_WINDOW around). Strong residual alone holds
    at some 10 % of the background's pixels (noise), through which a mask grown unchecked
    spreads without bound: on CDnet highway one took the whole road within 100 frames, and
    every car after it counted as its part. None when too little is left.

    With ``memory`` > 0 and the background's flow ``predicted``, a pixel the residual no longer
    marks is not dropped at once: it is carried by the object's motion, quiet, for up to
    ``memory`` frames, and marked again where strong residual returns under it with a flow
    nearer the object's motion than the background's (the part has moved again; another mover
    crossing it with another motion does not renew it). The object's motion, and where it may
    grow, are those of its marked pixels (:meth:`FollowedObject.marked`): a mask followed by its
    residual alone shrinks to where the residual is (a dancer's pausing leg, a flat side, the
    interior of a slow object) and the rest of the object, outside its zone, is declared again
    (DAVIS breakdance-flare, 12 times)."""
    h, w = strong.shape
    ys, xs = np.nonzero(obj.mask)
    quiet = obj.quiet[ys, xs].astype(np.int32) if obj.quiet is not None else np.zeros(len(ys), np.int32)
    ys, xs = ys + obj.y0, xs + obj.x0
    marked = obj.marked()
    mys, mxs = np.nonzero(marked.mask)
    shift = np.median(flow[mys + marked.y0, mxs + marked.x0], axis=0)
    if brightness is not None:
        # the mask is where the object was in the frame before the flow's first one: it moves
        # by the object's motion from there (``obj.shift``, its flow then), which its
        # brightness confirms or corrects, not by the flow of the frame after
        before, previous, sigma_n = brightness
        shift = matched_shift(marked, (obj.shift, shift), before, previous, sigma_n)
    nx = np.clip(np.rint(xs + shift[0]).astype(np.int64), 0, w - 1)
    ny = np.clip(np.rint(ys + shift[1]).astype(np.int64), 0, h - 1)
    g = FOLLOW_GROWTH_PX
    x0, y0 = max(int(nx.min()) - g, 0), max(int(ny.min()) - g, 0)
    x1, y1 = min(int(nx.max()) + g + 1, w), min(int(ny.max()) + g + 1, h)
    anchor = slice(None) if obj.quiet is None else quiet == 0  # the marked pixels: where the object may grow from
    moved = np.zeros((y1 - y0, x1 - x0), np.uint8)
    moved[ny[anchor] - y0, nx[anchor] - x0] = 1
    near = cv2.dilate(moved, np.ones((3, 3), np.uint8)).astype(bool)  # where it was, give or take a pixel
    reach = cv2.dilate(moved, np.ones((2 * g + 1, 2 * g + 1), np.uint8)).astype(bool)
    window = strong[y0:y1, x0:x1]
    now = reach & window & (near | dense[y0:y1, x0:x1])
    if now.sum() < min_area or (obj.lost and now.sum() < REVIVE_FRACTION * obj.mask.sum()):
        return _carry_lost(obj, shift, flow, brightness is not None, part_memory)
    quiet_now = None
    if memory > 0 and predicted is not None:
        # each carried pixel is quiet one frame longer, unless strong residual moving with the
        # object (nearer its motion than the background's) marks it again
        marks = cv2.dilate(window.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)[ny - y0, nx - x0]
        f = flow[ny, nx]
        with_it = np.hypot(*(f - shift).T) < np.hypot(*(f - predicted[ny, nx]).T)
        quiet = np.where(marks & with_it, 0, quiet + 1)
        kept = quiet <= memory
        quiet_now = np.full((y1 - y0, x1 - x0), np.iinfo(np.int32).max, np.int32)
        np.minimum.at(quiet_now, (ny[kept] - y0, nx[kept] - x0), quiet[kept])
        quiet_now[now] = 0
        now = quiet_now <= memory
    followed = FollowedObject.tight(now, x0, y0, quiet_now)
    followed.shift = shift if brightness is None else _median_under(followed.marked(), flow)
    followed.pending, followed.moved, followed.kin = obj.pending, np.asarray(shift, np.float64), obj.kin
    followed.zones = _carried_zones(obj, followed.moved, part_memory)
    return followed


def _carry_lost(obj: FollowedObject, shift: np.ndarray, flow: np.ndarray, by_brightness: bool, part_memory: int) -> FollowedObject | None:
    """An object that no residual marks now (it stopped, or it moves like the background
    here), carried by its pixels' motion ``shift``, unreported, for LOST_FRAMES, to be taken
    up again where its residual returns over most of it (not where a passer-by crosses it), not
    declared again; None once it is forgotten or has left the view. ``by_brightness``: its
    motion on is the median ``flow`` under its marked pixels (as :func:`_follow`'s)."""
    if obj.lost >= LOST_FRAMES:
        return None
    h, w = flow.shape[:2]
    dx, dy = (int(v) for v in np.rint(shift))
    bx0, by0, bx1, by1 = obj.bounds
    if bx1 + dx <= 0 or by1 + dy <= 0 or bx0 + dx >= w or by0 + dy >= h:
        return None  # it left the view
    cx0, cy0 = max(bx0 + dx, 0), max(by0 + dy, 0)
    cx1, cy1 = min(bx1 + dx, w), min(by1 + dy, h)
    window = (slice(cy0 - by0 - dy, cy1 - by0 - dy), slice(cx0 - bx0 - dx, cx1 - bx0 - dx))
    mask = obj.mask[window]
    if not mask.any():
        return None
    carried = FollowedObject(mask, cx0, cy0, shift, obj.lost + 1, None if obj.quiet is None else obj.quiet[window])
    carried.pending, carried.moved, carried.kin = obj.pending, np.array([dx, dy], np.float64), obj.kin
    carried.zones = _carried_zones(obj, carried.moved, part_memory)
    if by_brightness:
        carried.shift = _median_under(carried.marked(), flow)
    return carried


def _carried_zones(obj: FollowedObject, moved: np.ndarray, part_memory: int) -> list[np.ndarray] | None:
    """The part zones of ``obj`` over its last ``part_memory`` frames, its zone in the frame it
    was in included, moved with it by ``moved`` into this frame (None: no memory)."""
    if part_memory <= 0:
        return None
    step = np.array([moved[0], moved[1], moved[0], moved[1]], np.float64)
    zones = (obj.zones or [])[-(part_memory - 1) :] if part_memory > 1 else []
    return [z + step for z in zones] + [np.array(part_zone(obj.bounds), np.float64) + step]


def matched_shift(obj: FollowedObject, guesses: tuple[np.ndarray, ...], previous: np.ndarray, gray: np.ndarray, sigma_n: float) -> np.ndarray:
    """The object's own motion by brightness: the whole-pixel shift ``s`` that minimises the
    mean of ``(I_t(x + s) - I_{t-1}(x))^2`` over its mask (in frame t-1), searched over the
    box of the ``guesses`` (the first is its flow) grown by MATCH_MARGIN_PX; the first
    guess unless the best shift explains the brightness better by MATCH_GAIN sigma_n^2 per
    pixel (a flat object matches anywhere). The REFERENCE.md sec. 5 warp of a region, for the
    one thing that the median flow gets wrong: a mask that holds its object's trail or the
    flow's halo around it moves with the background there (dense flow smooths a small
    object's motion into its surroundings), falls behind its object, and the object is
    declared again (DAVIS paragliding: the pilot under his wing, 6 times).

    Parameters
    ----------
    obj : FollowedObject
        Its mask, in frame t-1.
    guesses : tuple of ndarray, shape (2,)
        Candidate shifts ``(dx, dy)``, px; the first is returned when nothing does better.
    previous, gray : ndarray, shape (H, W), float32
        Frames t-1 and t.
    sigma_n : float
        Brightness noise scale.

    Returns
    -------
    ndarray, shape (2,)
        ``(dx, dy)``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> previous = rng.random((60, 80)).astype(np.float32)
    >>> gray = np.roll(previous, (2, 5), axis=(0, 1))  # moved 5 px right, 2 down
    >>> obj = FollowedObject(np.ones((10, 12), bool), 30, 20)
    >>> matched_shift(obj, (np.array([1.0, 0.0]), np.array([3.0, 1.0])), previous, gray, 0.01).tolist()
    [5.0, 2.0]
    """
    h, w = gray.shape
    x0, y0, x1, y1 = obj.bounds
    first = np.asarray(guesses[0], np.float64)
    g = np.array(guesses, np.float64)
    lo = np.floor(g.min(axis=0)).astype(int) - MATCH_MARGIN_PX
    hi = np.ceil(g.max(axis=0)).astype(int) + MATCH_MARGIN_PX
    # the search stays where the whole box lands in frame t
    lo = np.maximum(lo, (-x0, -y0))
    hi = np.minimum(hi, (w - x1, h - y1))
    if (hi < lo).any() or obj.mask.sum() < 1:
        return first
    window = np.ascontiguousarray(gray[y0 + lo[1] : y1 + hi[1], x0 + lo[0] : x1 + hi[0]], np.float32)
    template = np.ascontiguousarray(previous[y0:y1, x0:x1], np.float32)
    cost = cv2.matchTemplate(window, template, cv2.TM_SQDIFF, mask=obj.mask.astype(np.float32)) / (obj.mask.sum() * sigma_n * sigma_n)
    j, i = np.unravel_index(int(np.argmin(cost)), cost.shape)
    fx, fy = (int(v) for v in np.rint(first) - lo)
    at_first = cost[fy, fx] if 0 <= fy < cost.shape[0] and 0 <= fx < cost.shape[1] else np.inf
    best = np.array([lo[0] + i, lo[1] + j], np.float64)
    if at_first - cost[j, i] <= MATCH_GAIN or np.abs(best - first).max() < MATCH_SLACK_PX:
        return first
    return best


def merge_overlapping(objects: list[FollowedObject], predicted: np.ndarray | None = None) -> list[FollowedObject]:
    """Objects whose masks overlap by more than MERGE_OVERLAP of the smaller one have become
    one (their followed masks grew into each other): keep their union, once. With
    ``predicted`` (the background's flow), only if their motions also agree
    (:func:`agree`): two movers crossing are two, before, while and after one hides the
    other."""
    merged = True
    while merged:
        merged = False
        for i in range(len(objects)):
            a = objects[i]
            ax0, ay0, ax1, ay1 = a.bounds
            for j in range(i + 1, len(objects)):
                b = objects[j]
                if a.lost or b.lost:
                    continue  # a lost object is where it stopped: what passes over it is not it
                if a.kin and a.kin == b.kin:
                    continue  # declared apart, a gap of background between them: they move alike side by side
                bx0, by0, bx1, by1 = b.bounds
                x0, y0, x1, y1 = max(ax0, bx0), max(ay0, by0), min(ax1, bx1), min(ay1, by1)
                if x1 <= x0 or y1 <= y0:
                    continue
                inter = (a.mask[y0 - ay0 : y1 - ay0, x0 - ax0 : x1 - ax0] & b.mask[y0 - by0 : y1 - by0, x0 - bx0 : x1 - bx0]).sum()
                if inter <= MERGE_OVERLAP * min(a.mask.sum(), b.mask.sum()):
                    continue
                if predicted is not None and not agree(a.shift, _median_under(a, predicted), b.shift, _median_under(b, predicted), MERGE_SLACK_PX):
                    continue
                objects[i] = union(a, b)
                del objects[j]
                merged = True
                break
            if merged:
                break
    return objects


def _median_under(obj: FollowedObject, field: np.ndarray) -> np.ndarray:
    """The median of a motion ``field`` (H x W x 2) under an object's mask: with the flow, its
    motion into the next frame; with the background's flow, the background's motion there."""
    h, w = field.shape[:2]
    ys, xs = np.nonzero(obj.mask)
    return np.median(field[np.clip(ys + obj.y0, 0, h - 1), np.clip(xs + obj.x0, 0, w - 1)], axis=0)


def agree(v: np.ndarray, p: np.ndarray, u: np.ndarray, q: np.ndarray, sigma: float, fraction: float = AGREE_FRACTION) -> bool:
    """Whether motions ``v`` and ``u`` (px/frame; the background's there: ``p`` and ``q``) are
    one object's: they differ by less than ``fraction`` (AGREE_FRACTION) of the larger of the
    two against the background, plus the flow's noise ``sigma``."""
    return float(np.linalg.norm(v - u)) <= fraction * max(float(np.linalg.norm(v - p)), float(np.linalg.norm(u - q))) + sigma


def union(a: FollowedObject, b: FollowedObject) -> FollowedObject:
    """One object of two: the union of their masks, moving by their area-weighted motion."""
    ax0, ay0, ax1, ay1 = a.bounds
    bx0, by0, bx1, by1 = b.bounds
    ux0, uy0, ux1, uy1 = min(ax0, bx0), min(ay0, by0), max(ax1, bx1), max(ay1, by1)
    union = np.zeros((uy1 - uy0, ux1 - ux0), bool)
    union[ay0 - uy0 : ay1 - uy0, ax0 - ux0 : ax1 - ux0] |= a.mask
    union[by0 - uy0 : by1 - uy0, bx0 - ux0 : bx1 - ux0] |= b.mask
    weight = a.mask.sum() / (a.mask.sum() + b.mask.sum())
    quiet = None
    if a.quiet is not None or b.quiet is not None:
        quiet = np.full(union.shape, np.iinfo(np.int32).max, np.int32)
        for o in (a, b):
            window = (slice(o.y0 - uy0, o.y0 - uy0 + o.mask.shape[0]), slice(o.x0 - ux0, o.x0 - ux0 + o.mask.shape[1]))
            own = np.where(o.mask, 0 if o.quiet is None else o.quiet, np.iinfo(np.int32).max)
            quiet[window] = np.minimum(quiet[window], own)
    joint = FollowedObject(union, ux0, uy0, weight * a.shift + (1 - weight) * b.shift, min(a.lost, b.lost), quiet)
    # pending only if both are: a found object that merges with a declared one is its part;
    # of two pending ones, one that will declare (``declares``) rather than one that never does
    joint.pending = None
    if a.pending is not None and b.pending is not None:
        joint.pending = b.pending if b.pending.declares and not a.pending.declares else a.pending
    joint.moved = weight * a.moved + (1 - weight) * b.moved
    joint.kin = a.kin or b.kin
    if a.zones is not None or b.zones is not None:
        joint.zones = (a.zones or []) + (b.zones or [])
    return joint


def segment_by_motion(now: np.ndarray, flow: np.ndarray, predicted: np.ndarray, sigma: float, min_area: int) -> tuple[np.ndarray, np.ndarray]:
    """A declared region's mask and motion by two-motion segmentation (REFERENCE.md sec. 5: each
    region with its own warp): its motion v is the median flow of its pixels that move against
    the background (flow residual above 2 sigma); its mask, the pixels around it (its box grown
    by PART_MARGIN) whose flow v explains better than the background's ``predicted`` flow and
    that move, in the connected pieces that meet the region. The evidence of a region also
    holds the uncovered background behind a moving object and a blur of flow errors around it:
    on DAVIS-train the first boxes of motorbike, tennis, soccerball and stroller were too large
    (IoU 0.18-0.48 with the annotation). Returns ``now`` and its median flow where too few pixels move.

    Parameters
    ----------
    now : ndarray, shape (H, W), bool
    flow, predicted : ndarray, shape (H, W, 2)
    sigma : float
        Noise scale of the flow residual (px).
    min_area : int

    Returns
    -------
    mask : ndarray, shape (H, W), bool
    shift : ndarray, shape (2,)
    """
    h, w = now.shape
    ys, xs = np.nonzero(now)
    x0, y0, x1, y1 = int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1
    gx = FOLLOW_GROWTH_PX + int(PART_MARGIN * (x1 - x0))
    gy = FOLLOW_GROWTH_PX + int(PART_MARGIN * (y1 - y0))
    x0, y0, x1, y1 = max(x0 - gx, 0), max(y0 - gy, 0), min(x1 + gx, w), min(y1 + gy, h)
    f, p = flow[y0:y1, x0:x1], predicted[y0:y1, x0:x1]
    against = np.linalg.norm(f - p, axis=2)
    moving = against > 2 * sigma
    seed = now[y0:y1, x0:x1] & moving
    if seed.sum() < min_area:
        return now, np.median(flow[now], axis=0)
    shift = np.median(f[seed], axis=0)
    support = moving & (np.linalg.norm(f - shift, axis=2) < against)
    _, labels = cv2.connectedComponents(support.astype(np.uint8), connectivity=8)
    hit = np.unique(labels[seed & support])
    keep = np.isin(labels, hit[hit > 0])
    if keep.sum() < min_area:
        return now, np.median(flow[now], axis=0)
    mask = np.zeros_like(now)
    mask[y0:y1, x0:x1] = keep
    return mask, np.median(f[keep], axis=0)


def same_motion(
    now: np.ndarray, shift: np.ndarray, objects: list[FollowedObject], flow: np.ndarray, predicted: np.ndarray, sigma: float, brightness: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None
) -> int | None:
    """The followed object that a region ``now`` moving by ``shift`` (its median flow) is a part
    of, if any: one whose box, grown by NEAR_MARGIN of its size, holds most of the region, whose
    motion agrees with the region's (they differ by less than AGREE_FRACTION of the larger of
    their motions against the background, ``predicted``, plus the flow's noise ``sigma``), and
    that the region is joined to through pixels moving with them (:func:`joined`). The paper's
    motion segmentation: regions whose warps agree and touch are one object (a rider and his
    bike, a swan's neck and body, whose residual broke where the texture is flat: the flat
    pixels still move with the object); a mover beside it with its own motion is another, and
    so is one with the same motion behind a gap of background (a car following another in its
    lane). Nearness alone, without the join: CDnet highway recall 23/49 -> 12/49 (17/49 with
    it); touching alone ("within 8 px of its mask"): on 8 dev-set videos (boat,
    motocross-bumps, bmx-bumps, dog-agility, breakdance-flare, train, hike, kite-walk) 58 false
    alarms and 13.2 others per video, against 30 and 7.2 within its size. ``brightness``
    (frames t and t-1, the background warp's brightness residual and its noise scale) lets the
    image judge the join where it can (:func:`joined`)."""
    ys, xs = np.nonzero(now)
    own = np.median(predicted[ys, xs], axis=0)  # the background's motion under the region
    for i, o in enumerate(objects):
        x0, y0, x1, y1 = o.bounds
        mx, my = int(NEAR_MARGIN * (x1 - x0)) + FOLLOW_GROWTH_PX, int(NEAR_MARGIN * (y1 - y0)) + FOLLOW_GROWTH_PX
        if ((xs >= x0 - mx) & (xs < x1 + mx) & (ys >= y0 - my) & (ys < y1 + my)).mean() <= ADJACENT_FRACTION:
            continue
        if not agree(shift, own, o.shift, _median_under(o, predicted), sigma):
            continue
        if joined(now, o, 0.5 * (shift + o.shift), flow, predicted, sigma, brightness):
            return i
    return None


def joined(
    now: np.ndarray,
    obj: FollowedObject,
    shift: np.ndarray,
    flow: np.ndarray,
    predicted: np.ndarray,
    sigma: float,
    brightness: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None,
    growth: int = FOLLOW_GROWTH_PX,
    exclude: np.ndarray | None = None,
    fraction: float = JOIN_FRACTION,
) -> bool:
    """Whether region ``now`` and a followed object are joined by pixels moving with them: the
    bridge between them (the convex hull of both, less both grown by ``growth`` px,
    FOLLOW_GROWTH_PX: how far a followed mask may be off) is empty (they touch), or more than
    ``fraction`` (JOIN_FRACTION) of its pixels have a flow nearer ``shift`` (their motion)
    than the background's ``predicted`` one (one object whose residual broke
    where it is flat), not the background's (two objects with a gap of background between
    them). Where their motion differs from the background's by no more than the flow's noise
    ``sigma`` the flow cannot tell, and nearness decides (True): dense flow underestimates slow
    objects, whose residual is mostly photometric (and vtest.avi's walkers, at 0.5-1.5
    px/frame, are merged so).

    With ``brightness``, the bridge's pixels vote by what they show, where they can: a pixel
    whose brightness the two motions predict differently (by more than TELL_SIGMAS noise
    scales) moves with the pair when ``I_t(x) - I_{t-1}(x - shift)`` is the smaller of the two
    residuals, the background warp's being the other; the flow decides only where fewer than
    TELL_MIN_PX pixels can tell. Dense flow spreads a mover's motion over the flat ground
    around it (its halo), so by the flow the asphalt between two cars of adjacent lanes moves
    with them; its texture does not (CDnet highway, 2026-12-18: object recall 15/49 -> 19/49).

    Parameters
    ----------
    now : ndarray, shape (H, W), bool
        The region (working resolution).
    obj : FollowedObject
    shift : ndarray, shape (2,)
        Their motion, px/frame.
    flow, predicted : ndarray, shape (H, W, 2)
        The flow and the background's flow.
    sigma : float
        The flow residual's noise scale, px.
    brightness : tuple, optional
        ``(gray, previous, difference, sigma_n)``: frames t and t-1 (H x W, float), the
        background warp's brightness residual ``I_t(x) - I_{t-1}(H^-1 x)`` in frame t and its
        noise scale.
    growth : int
        How far (px) the masks may be off the objects: the bridge leaves out what lies this
        close to either.
    exclude : ndarray, shape (H, W), bool, optional
        Pixels the bridge leaves out: other movers between the two, which move with them
        whatever the gap is (not joined when nothing else lies between them).
    fraction : float
        They are joined when more than this fraction of the bridge's pixels (of those that
        tell, by brightness) move with them: JOIN_FRACTION, a majority.

    Returns
    -------
    bool

    Examples
    --------
    A static, textured gap between a region and an object that the flow's halo makes move
    with them: the flow joins them, their brightness does not.

    >>> rng = np.random.default_rng(1)
    >>> previous = rng.random((40, 60)).astype(np.float32)
    >>> gray = previous.copy()
    >>> gray[10:30, 5:15] = previous[10:30, 3:13]  # both move 2 px to the right
    >>> gray[10:30, 45:55] = previous[10:30, 43:53]
    >>> flow = np.zeros((40, 60, 2)); flow[5:35, 3:57, 0] = 2.0  # the halo fills the gap
    >>> now = np.zeros((40, 60), bool); now[10:30, 5:15] = True
    >>> obj = FollowedObject(np.ones((20, 10), bool), 45, 10)
    >>> shift, predicted = np.array([2.0, 0.0]), np.zeros((40, 60, 2))
    >>> joined(now, obj, shift, flow, predicted, 0.3)
    True
    >>> joined(now, obj, shift, flow, predicted, 0.3, (gray, previous, gray - previous, 0.01))
    False
    """
    h, w = now.shape
    ys, xs = np.nonzero(now)
    ox0, oy0, ox1, oy1 = obj.bounds
    x0, y0 = max(min(int(xs.min()), ox0), 0), max(min(int(ys.min()), oy0), 0)
    x1, y1 = min(max(int(xs.max()) + 1, ox1), w), min(max(int(ys.max()) + 1, oy1), h)
    both = now[y0:y1, x0:x1].copy()
    both[max(oy0, 0) - y0 : min(oy1, h) - y0, max(ox0, 0) - x0 : min(ox1, w) - x0] |= obj.mask[max(-oy0, 0) : min(oy1, h) - oy0, max(-ox0, 0) : min(ox1, w) - ox0]
    points = cv2.findNonZero(both.astype(np.uint8))
    hull = np.zeros(both.shape, np.uint8)
    cv2.fillConvexPoly(hull, cv2.convexHull(points), 1)
    g = growth
    grown = cv2.dilate(both.astype(np.uint8), np.ones((2 * g + 1, 2 * g + 1), np.uint8))
    bridge = (hull > 0) & (grown == 0)
    if bridge.sum() < max(g * g, 1):
        return True  # they touch
    if exclude is not None:
        bridge &= ~exclude[y0:y1, x0:x1]
        if not bridge.any():
            return False  # only other movers lie between them: those decide
    f, p = flow[y0:y1, x0:x1][bridge], predicted[y0:y1, x0:x1][bridge]
    if float(np.linalg.norm(shift - np.median(p, axis=0))) <= sigma:
        return True
    if brightness is not None:
        gray, previous, difference, sigma_n = brightness
        by, bx = np.nonzero(bridge)
        by, bx = by + y0, bx + x0
        seen = gray[by, bx]
        background = seen - difference[by, bx]  # I_{t-1}(H^-1 x): the background's prediction
        own = sample_bilinear(previous, np.clip(bx - shift[0], 0, w - 1), np.clip(by - shift[1], 0, h - 1))
        tell = np.abs(own - background) > TELL_SIGMAS * sigma_n
        if tell.sum() >= TELL_MIN_PX:
            return bool((np.abs(seen[tell] - own[tell]) < np.abs(seen[tell] - background[tell])).mean() > fraction)
    return bool((np.linalg.norm(f - shift, axis=1) < np.linalg.norm(f - p, axis=1)).mean() > fraction)


def split_movers(
    now: np.ndarray,
    flow: np.ndarray,
    predicted: np.ndarray,
    sigma: float,
    min_area: int,
    brightness: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None,
    growth: int = FOLLOW_GROWTH_PX,
    neck: int = 0,
    fraction: float = JOIN_FRACTION,
    min_share: float = 0.0,
) -> list[np.ndarray]:
    """The movers in a declared region's mask ``now``: its connected pieces (of ``min_area``
    px or more) grouped into objects, two pieces being one object when their motions agree
    (:func:`agree`) and they are joined by pixels moving with them (:func:`joined`). Smaller
    pieces go with the object whose piece is nearest. An evidence region also holds the
    trails of the scene points its movers crossed, and the trails of movers passing each other
    join into one region: on vtest.avi one declaration took four walkers crossing the square,
    and its box half the view. One mask (``now``) when there is one object.

    Parameters
    ----------
    now : ndarray, shape (H, W), bool
        The declared region's mask (working resolution).
    flow, predicted : ndarray, shape (H, W, 2)
        The flow and the background's flow.
    sigma : float
        The flow residual's noise scale, px.
    min_area : int
        Pieces smaller than this (px) are specks.
    brightness : tuple, optional
        ``(gray, previous, difference, sigma_n)`` of :func:`joined`: the gap between two pieces
        judged by its brightness where its texture can tell.
    growth : int
        How far (px) the pieces may be off their movers (:func:`joined`): a gap narrower than
        twice this is no gap. A mask cut by brightness is off by less than a followed one.
    neck : int
        The pieces are those of the mask eroded by this many px (0: of the mask itself), so
        that movers whose masks touch through a neck narrower than twice this are pieces too,
        judged by the gap between them; every pixel the erosion took goes with the mover of
        the nearest piece.
    fraction : float
        Of :func:`joined`: two pieces are one mover when more than this fraction of the gap
        between them moves with them.
    min_share : float
        Pieces smaller than this share of the largest are specks too (fragments of one object
        that a cut broke off).

    Returns
    -------
    list of ndarray, shape (H, W), bool
        One mask per mover; together they are ``now``.
    """
    cores = now
    if neck > 0:
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * neck + 1, 2 * neck + 1))
        cores = cv2.erode(now.astype(np.uint8), disc).astype(bool)
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(cores.astype(np.uint8), connectivity=8)
    largest = int(stats[1:, cv2.CC_STAT_AREA].max()) if count > 1 else 0
    big = [k for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= max(min_area, min_share * largest)]
    if len(big) < 2:
        return [now]
    pieces = {k: labels == k for k in big}
    motion = {k: (np.median(flow[pieces[k]], axis=0), np.median(predicted[pieces[k]], axis=0)) for k in big}
    owner = {k: k for k in big}

    def root(k: int) -> int:
        while owner[k] != k:
            k = owner[k]
        return k

    for i, a in enumerate(big):
        for b in big[i + 1 :]:
            if root(a) == root(b) or not agree(*motion[a], *motion[b], sigma):
                continue
            others = cores & ~pieces[a] & ~pieces[b]  # the pieces between them move with them, whatever the gap is
            if neck > 0:
                others = cv2.dilate(others.astype(np.uint8), disc).astype(bool) & now  # with what the erosion took of them
            if joined(pieces[a], FollowedObject.tight(pieces[b], 0, 0), 0.5 * (motion[a][0] + motion[b][0]), flow, predicted, sigma, brightness, growth, others, fraction):
                owner[root(b)] = root(a)
    roots = sorted({root(k) for k in big})
    if len(roots) == 1:
        return [now]
    masks = {r: np.zeros_like(now) for r in roots}
    for k in big:
        masks[root(k)] |= pieces[k]
    for k in range(1, count):
        if k not in owner:  # a small piece: with the object of the nearest big one
            nearest = min(big, key=lambda j: float(np.hypot(*(centroids[j] - centroids[k]))))
            masks[root(nearest)] |= labels == k
    if neck > 0:  # what the erosion took: with the nearest piece's mover
        left = (now & ~cores).astype(np.uint8)
        n_left, left_labels, _, left_centroids = cv2.connectedComponentsWithStats(left, connectivity=8)
        for k in range(1, n_left):
            nearest = min(big, key=lambda j: float(np.hypot(*(centroids[j] - left_centroids[k]))))
            masks[root(nearest)] |= left_labels == k
    return [masks[r] for r in roots]


def group_parts(regions: list, shape: tuple[int, int], motion: tuple[np.ndarray, np.ndarray, float] | None = None) -> list[list]:
    """Regions that reach the threshold in the same frame, strongest first, grouped into
    objects: a region mostly within PART_MARGIN of a group's box is a part of that object (a
    large object whose residual broke into pieces), as it would be one frame later
    (:func:`inside_objects`). With ``motion`` (the flow, the background's flow and the flow's
    noise scale), a region farther away is a part too when both move clearly against the
    background (by more than CLEAR_MOTION noise scales of the flow), their motions agree
    (:func:`agree`), the pixels between them move with them (:func:`joined`) and those around
    them (PART_MARGIN of their size) do not: the paper's motion segmentation, regions whose
    warps agree and touch are one object (a bus whose flat side leaves no residual between its
    front and back). A group grows from its strongest region until no other region lies in its
    zone, so a part is found however the pieces are ordered by strength."""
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
                near = mostly_within(xs + x0, ys + y0, part_zone(box))
                if near or (motion is not None and _moves_with(item, group, box, shape, *motion)):
                    group.append(item)
                    remaining.remove(item)
                    box = [min(box[0], x0), min(box[1], y0), max(box[2], x1), max(box[3], y1)]
                    grown = True
        groups.append(group)
    return groups


def _moves_with(item, group: list, box: list, shape: tuple[int, int], flow: np.ndarray, predicted: np.ndarray, sigma: float) -> bool:
    """Whether a candidate region ``item`` and a ``group`` of them (its box ``box``) are one
    object by their motion (:func:`group_parts`)."""
    _, x0, y0, x1, y1, region = item
    ys, xs = np.nonzero(region)
    ys, xs = ys + y0, xs + x0
    v, p = _moving_motion(ys, xs, flow, predicted, sigma)
    gx0, gy0, gx1, gy1 = box
    mask = np.zeros((gy1 - gy0, gx1 - gx0), bool)
    for _, ix0, iy0, ix1, iy1, part in group:
        mask[iy0 - gy0 : iy1 - gy0, ix0 - gx0 : ix1 - gx0] |= part
    obj = FollowedObject(mask, gx0, gy0)
    gys, gxs = np.nonzero(mask)
    u, q = _moving_motion(gys + gy0, gxs + gx0, flow, predicted, sigma)
    clear = CLEAR_MOTION * sigma
    if float(np.linalg.norm(v - p)) <= clear or float(np.linalg.norm(u - q)) <= clear:
        return False  # the flow cannot tell their motions from the background's: nearness alone decides
    if not agree(v, p, u, q, sigma):
        return False
    shift = 0.5 * (v + u)
    # around both, the view must move with the background: where it too moves with them, the
    # background's model is what is wrong there (a plane losing its anchor), not one object
    h, w = shape
    bx0, by0, bx1, by1 = min(gx0, x0), min(gy0, y0), max(gx1, x1), max(gy1, y1)
    mx, my = int(PART_MARGIN * (bx1 - bx0)) + FOLLOW_GROWTH_PX, int(PART_MARGIN * (by1 - by0)) + FOLLOW_GROWTH_PX
    ox0, oy0, ox1, oy1 = max(bx0 - mx, 0), max(by0 - my, 0), min(bx1 + mx, w), min(by1 + my, h)
    ring = np.ones((oy1 - oy0, ox1 - ox0), bool)
    ring[by0 - oy0 : by1 - oy0, bx0 - ox0 : bx1 - ox0] = False
    if ring.any():
        around, background = flow[oy0:oy1, ox0:ox1][ring], predicted[oy0:oy1, ox0:ox1][ring]
        if (np.linalg.norm(around - shift, axis=1) < np.linalg.norm(around - background, axis=1)).mean() > JOIN_FRACTION:
            return False
    now = np.zeros(shape, bool)
    now[y0:y1, x0:x1] = region
    return joined(now, obj, shift, flow, predicted, sigma)


def _moving_motion(ys: np.ndarray, xs: np.ndarray, flow: np.ndarray, predicted: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """The motion of the pixels ``(ys, xs)`` of a region and the background's there: the
    medians of the flow and the background's flow over those of them that move against the
    background (flow residual above 2 ``sigma``, as in :func:`segment_by_motion`) when they are
    at least a tenth of them, over all of them otherwise. An evidence region also holds the
    trail its mover left and the flow's halo around it, which move with the background: their
    median drags the region's motion towards the background's (DAVIS paragliding, frame 1: the
    pilot's region 3.2 px/frame against the background, his pixels that move 8.0, his wing 9.5)."""
    f, p = flow[ys, xs], predicted[ys, xs]
    moving = np.linalg.norm(f - p, axis=1) > 2.0 * sigma
    if moving.sum() >= max(10, 0.1 * len(ys)):
        f, p = f[moving], p[moving]
    return np.median(f, axis=0), np.median(p, axis=0)


def leaving_view(now: np.ndarray, shift: np.ndarray, band: int) -> bool:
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


def shifted(mask: np.ndarray, shift: np.ndarray) -> np.ndarray:
    """``mask`` moved by ``shift`` (px, rounded to the nearest pixel)."""
    dx, dy = (int(v) for v in np.rint(shift))
    out = np.zeros_like(mask)
    h, w = mask.shape
    out[max(dy, 0) : h + min(dy, 0), max(dx, 0) : w + min(dx, 0)] = mask[max(-dy, 0) : h + min(-dy, 0), max(-dx, 0) : w + min(-dx, 0)]
    return out


def reported_boxes(objects: list[FollowedObject], scale: float, size: tuple[int, int]) -> np.ndarray:
    """``(K, 4)`` boxes ``(x, y, w, h)`` at full resolution (``size``: width, height) of the
    followed objects that their residual marks in this frame, in order, each the box of the
    pixels it marks (:meth:`FollowedObject.marked`: the quiet ones are the object's memory, not
    where it is seen); objects carried without residual (``lost``) are not reported, so that no
    box stays on empty background."""
    return np.array([extend_to_border(o.marked().box(scale), size) for o in objects if not o.lost and o.pending is None]).reshape(-1, 4)
