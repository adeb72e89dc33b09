"""Scoring declarations on real video whose ground truth is a mask per frame: DAVIS (one
annotated object; other movers are not annotated) and CDnet (every moving pixel labelled)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from kinetrack.evaluation._boxes import iou_matrix

__all__ = ["AnnotatedObjectMetrics", "FollowedBoxMetrics", "MotionLabelMetrics", "annotated_object_metrics", "followed_box_metrics", "mask_box", "motion_label_metrics"]

CORRECT, FALSE_ALARM, OTHER = "correct", "false alarm", "other"


def mask_box(mask: np.ndarray) -> np.ndarray:
    """The bounding box ``(x, y, w, h)`` of a mask's nonzero pixels (NaN when empty).

    Examples
    --------
    >>> mask = np.zeros((6, 8), np.uint8); mask[2:4, 3:7] = 255
    >>> mask_box(mask).tolist()
    [3.0, 2.0, 4.0, 2.0]
    """
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return np.full(4, np.nan)
    return np.array([xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1], np.float64)


def _window(box: np.ndarray, shape: tuple[int, ...]) -> tuple[slice, slice]:
    """The pixels a box ``(x, y, w, h)`` covers in an image of ``shape``, clipped to it."""
    h, w = shape[:2]
    x0, y0 = int(np.clip(np.floor(box[0]), 0, w)), int(np.clip(np.floor(box[1]), 0, h))
    x1, y1 = int(np.clip(np.ceil(box[0] + box[2]), 0, w)), int(np.clip(np.ceil(box[1] + box[3]), 0, h))
    return slice(y0, max(y1, y0)), slice(x0, max(x1, x0))


@dataclass(frozen=True, kw_only=True)
class AnnotatedObjectMetrics:
    """Declarations against the one annotated object of a video (the DAVIS protocol).

    Attributes
    ----------
    kinds : list of str
        Per declaration, in the order given: ``"correct"`` (box IoU >= the bound with the
        mask's box at its frame, the object not declared before), ``"false alarm"`` (its box
        holds annotated pixels but it is not correct: a part, a merge, a repeat) or
        ``"other"`` (disjoint from the annotated mask: an unannotated mover or a false alarm,
        which the annotation cannot tell apart).
    declared : bool
    delay : float
        Frame of the correct declaration minus the first frame with the object; a miss costs
        the rest of the video (frames from the first with the object to the end).
    false_alarms, others : int
    onset : int
        First frame with the object (-1 when it never appears).
    follow_iou : float
        With the boxes the detector followed its objects by (``objects``): the mean, over the
        frames from the correct declaration on in which the object is in view, of the largest
        IoU of a followed box with the annotation's box (0 in a frame with none). It scores what
        the declaration's box alone does not: whether the object is still followed, and by a box
        its size, not one grown over its surroundings. NaN without ``objects`` or a correct
        declaration.
    """

    kinds: list[str]
    declared: bool
    delay: float
    false_alarms: int
    others: int
    onset: int
    follow_iou: float = float("nan")


def annotated_object_metrics(
    frames: np.ndarray, boxes: np.ndarray, masks: Sequence[np.ndarray], *, iou: float = 0.5, objects: Sequence[np.ndarray] | None = None
) -> AnnotatedObjectMetrics:
    """Score the declarations of a video with one annotated object.

    Parameters
    ----------
    frames : ndarray, shape (D,)
        Frame of each declaration.
    boxes : ndarray, shape (D, 4)
        ``(x, y, w, h)``.
    masks : sequence of ndarray, shape (H, W)
        The object's mask in every frame (nonzero: the object).
    iou : float
    objects : sequence of ndarray, shape (K_t, 4), optional
        Per frame, the boxes ``(x, y, w, h)`` of the objects the detector follows
        (:attr:`kinetrack.detection.DetectorState.objects`): scored as ``follow_iou``.

    Returns
    -------
    AnnotatedObjectMetrics

    Examples
    --------
    >>> masks = [np.zeros((20, 20), np.uint8) for _ in range(10)]
    >>> for m in masks[2:]: m[5:10, 5:10] = 255
    >>> frames = np.array([3, 4, 6, 7])
    >>> boxes = np.array([[5, 5, 2, 2], [5, 5, 5, 5], [5, 5, 5, 5], [15, 15, 3, 3.0]])
    >>> m = annotated_object_metrics(frames, boxes, masks)
    >>> m.kinds, m.declared, m.delay, m.false_alarms, m.others
    (['false alarm', 'correct', 'false alarm', 'other'], True, 2.0, 2, 1)

    Followed on from frame 4 by its own box for three frames, then by one four times its area,
    then by none:

    >>> objects = [np.zeros((0, 4))] * 4 + [np.array([[5, 5, 5, 5.0]])] * 3 + [np.array([[5, 5, 10, 10.0]]), np.zeros((0, 4)), np.zeros((0, 4))]
    >>> round(annotated_object_metrics(frames, boxes, masks, objects=objects).follow_iou, 4)
    0.5417
    """
    frames = np.asarray(frames, dtype=np.int64).reshape(-1)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(len(frames), 4)
    T = len(masks)
    truth = np.array([mask_box(masks[t]) for t in range(T)]).reshape(T, 4)
    present = np.flatnonzero(np.isfinite(truth[:, 0]))
    onset = int(present[0]) if len(present) else -1
    kinds: list[str] = []
    declared_at: int | None = None
    for t, box in zip(frames.tolist(), boxes):
        if not 0 <= t < T:
            raise ValueError(f"declaration frame {t} is outside the {T} frames of the masks")
        if not np.isfinite(truth[t, 0]):
            kinds.append(OTHER)
            continue
        overlap = float(iou_matrix(box[None], truth[t][None])[0, 0])
        if declared_at is None and overlap >= iou:
            declared_at = t
            kinds.append(CORRECT)
            continue
        kinds.append(FALSE_ALARM if np.any(masks[t][_window(box, masks[t].shape)]) else OTHER)
    if onset < 0:
        delay = float("nan")
    elif declared_at is None:
        delay = float(T - onset)
    else:
        delay = float(declared_at - onset)
    follow_iou = float("nan")
    if objects is not None:
        if len(objects) != T:
            raise ValueError(f"objects must hold one array of boxes per frame of the masks ({T}); got {len(objects)}")
        if declared_at is not None:
            scored = [t for t in range(declared_at, T) if np.isfinite(truth[t, 0])]
            follow_iou = float(np.mean([_best_iou(objects[t], truth[t]) for t in scored])) if scored else float("nan")
    return AnnotatedObjectMetrics(
        kinds=kinds, declared=declared_at is not None, delay=delay, false_alarms=kinds.count(FALSE_ALARM), others=kinds.count(OTHER), onset=onset, follow_iou=follow_iou
    )


def _best_iou(boxes: np.ndarray, box: np.ndarray) -> float:
    """The largest IoU of ``boxes`` (K x 4) with ``box``; 0 when there are none."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    return float(iou_matrix(boxes, box[None]).max()) if len(boxes) else 0.0


@dataclass(frozen=True, kw_only=True)
class MotionLabelMetrics:
    """Declarations against labels of every moving pixel (the CDnet protocol).

    Attributes
    ----------
    right : ndarray, shape (D,), bool
        Per declaration: at least ``min_moving`` of its box is labelled moving (dilated).
    precision : float
        Fraction of declarations that are right (NaN when there are none).
    objects : int
        Moving objects that enter the scene during the scored frames (connected components of
        the moving label, linked over frames by overlap).
    recalled : int
        Of those, how many some declaration matches (IoU >= ``min_iou`` at its frame).
    recall : float
    delays : ndarray, shape (objects,)
        Frames from an object's entry to its first matching declaration; NaN when missed.
    """

    right: np.ndarray
    precision: float
    objects: int
    recalled: int
    recall: float
    delays: np.ndarray


def _components(moving: np.ndarray, min_area: int) -> np.ndarray:
    n, _, stats, _ = cv2.connectedComponentsWithStats(moving.astype(np.uint8), connectivity=8)
    keep = stats[1:, cv2.CC_STAT_AREA] >= min_area
    return stats[1:, :4][keep].astype(np.float64)


def _link(tracks: list[list[tuple[int, np.ndarray]]], previous: list[tuple[int, np.ndarray]], comps: np.ndarray, t: int, min_iou: float) -> list[tuple[int, np.ndarray]]:
    """Frame ``t``'s component boxes ``comps`` added to ``tracks``: each to the track of the
    previous frame's box it overlaps most (IoU >= ``min_iou``), or to a new track; returns the
    ``(track, box)`` pairs of this frame."""
    current: list[tuple[int, np.ndarray]] = []
    if not len(comps):
        return current
    prev_boxes = np.array([b for _, b in previous]).reshape(-1, 4)
    overlap = iou_matrix(comps, prev_boxes) if len(prev_boxes) else np.zeros((len(comps), 0))
    for c, box in enumerate(comps):
        j = int(np.argmax(overlap[c])) if overlap.shape[1] else -1
        if j >= 0 and overlap[c, j] >= min_iou:
            track = previous[j][0]
        else:
            track = len(tracks)
            tracks.append([])
        tracks[track].append((t, box))
        current.append((track, box))
    return current


def motion_label_metrics(
    frames: np.ndarray,
    boxes: np.ndarray,
    labels: Sequence[np.ndarray],
    *,
    moving_label: int = 255,
    min_moving: float = 0.3,
    dilate_px: int = 3,
    min_iou: float = 0.3,
    min_area: int = 30,
    min_frames: int = 1,
) -> MotionLabelMetrics:
    """Score declarations against per-pixel motion labels.

    Parameters
    ----------
    frames : ndarray, shape (D,)
        Frame of each declaration, indexing ``labels``.
    boxes : ndarray, shape (D, 4)
    labels : sequence of ndarray, shape (H, W)
        Per frame; ``moving_label`` marks moving pixels (CDnet: 255).
    moving_label : int
    min_moving : float
        A declaration is right when at least this fraction of its box is moving (after
        dilating the moving label by ``dilate_px``).
    dilate_px : int
    min_iou : float
        A declaration matches an object's component at this overlap.
    min_area : int
        Components smaller than this (px) are not objects.
    min_frames : int
        Objects linked over fewer frames than this are not counted: on CDnet highway 16 of the
        49 "objects" of frames 470-1700 last 3 frames or less (cars whose components split and
        merge as they pass each other, each piece a new object by the linking).

    Returns
    -------
    MotionLabelMetrics
        An object is a connected component of the moving label linked over frames by IoU >=
        ``min_iou`` with the previous frame's; those already in view at frame 0 are not
        counted as entering.

    Examples
    --------
    >>> labels = [np.zeros((30, 40), np.uint8) for _ in range(6)]
    >>> for t in range(2, 6): labels[t][10:20, 5 + 2 * t : 15 + 2 * t] = 255
    >>> m = motion_label_metrics(np.array([3, 4]), np.array([[11, 10, 10, 10], [30, 0, 8, 8.0]]), labels)
    >>> m.right.tolist(), m.objects, m.recalled, m.delays.tolist()
    ([True, False], 1, 1, [1.0])
    """
    frames = np.asarray(frames, dtype=np.int64).reshape(-1)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(len(frames), 4)
    T = len(labels)
    kernel = np.ones((2 * dilate_px + 1, 2 * dilate_px + 1), np.uint8)
    right = np.zeros(len(frames), bool)
    by_frame: dict[int, list[int]] = {}
    for i, t in enumerate(frames.tolist()):
        if not 0 <= t < T:
            raise ValueError(f"declaration frame {t} is outside the {T} labelled frames")
        by_frame.setdefault(t, []).append(i)
    # objects: components linked over frames
    tracks: list[list[tuple[int, np.ndarray]]] = []
    previous: list[tuple[int, np.ndarray]] = []  # (track, box) of the previous frame
    for t in range(T):
        moving = np.asarray(labels[t]) == moving_label
        if t in by_frame:
            grown = cv2.dilate(moving.astype(np.uint8), kernel).astype(bool)
            for i in by_frame[t]:
                covered = grown[_window(boxes[i], grown.shape)]
                right[i] = covered.size > 0 and covered.sum() >= min_moving * covered.size
        previous = _link(tracks, previous, _components(moving, min_area), t, min_iou)
    if not (isinstance(min_frames, int) and min_frames >= 1):
        raise ValueError(f"min_frames must be a positive int; got {min_frames!r}")
    entering = [track for track in tracks if track[0][0] > 0 and len(track) >= min_frames]
    delays = np.full(len(entering), np.nan)
    for k, track in enumerate(entering):
        for t, box in track:
            hits = [i for i in by_frame.get(t, []) if iou_matrix(boxes[i][None], box[None])[0, 0] >= min_iou]
            if hits:
                delays[k] = t - track[0][0]
                break
    recalled = int(np.isfinite(delays).sum())
    return MotionLabelMetrics(
        right=right,
        precision=float(right.mean()) if len(right) else float("nan"),
        objects=len(entering),
        recalled=recalled,
        recall=recalled / len(entering) if entering else float("nan"),
        delays=delays,
    )


@dataclass(frozen=True, kw_only=True)
class FollowedBoxMetrics:
    """The boxes a detector follows its declared objects by, frame by frame, against labels of
    every moving pixel (CDnet).

    Attributes
    ----------
    boxes : int
        Boxes scored, over all frames.
    purity : float
        Mean fraction of a box's pixels that are labelled moving (dilated): near 1 for a box
        the size of its object, low for one grown over the ground around it (NaN without boxes).
    empty : float
        Fraction of the boxes less than ``min_moving`` moving: boxes left on empty ground.
    merged : float
        Fraction of the boxes that hold most of two or more moving objects (connected
        components of the label): movers followed as one.
    """

    boxes: int
    purity: float
    empty: float
    merged: float


def followed_box_metrics(
    objects: Sequence[np.ndarray],
    labels: Sequence[np.ndarray],
    *,
    moving_label: int = 255,
    min_moving: float = 0.3,
    dilate_px: int = 3,
    min_area: int = 30,
    within: float = 0.5,
) -> FollowedBoxMetrics:
    """Score the boxes a detector follows its objects by against per-pixel motion labels.

    Declarations (:func:`motion_label_metrics`) say when an object was found; these boxes are
    what a tracker is given in every frame after, and numbers of declarations hide a box that
    grew over the road and the cars next to it.

    Parameters
    ----------
    objects : sequence of ndarray, shape (K_t, 4)
        Per frame, the followed boxes ``(x, y, w, h)``
        (:attr:`kinetrack.detection.DetectorState.objects`).
    labels : sequence of ndarray, shape (H, W)
        Per frame; ``moving_label`` marks moving pixels (CDnet: 255).
    moving_label : int
    min_moving : float
        A box less than this fraction moving (after dilating the label by ``dilate_px``) is
        empty, as :func:`motion_label_metrics` calls a declaration wrong.
    dilate_px : int
    min_area : int
        Components smaller than this (px) are not objects.
    within : float
        A box holds an object when it covers this fraction of the object's component box.

    Returns
    -------
    FollowedBoxMetrics

    Examples
    --------
    Two cars; one box on the first, one over both and the road between them, one on the road:

    >>> label = np.zeros((40, 60), np.uint8); label[10:20, 5:15] = 255; label[10:20, 40:50] = 255
    >>> objects = [np.array([[5, 10, 10, 10], [5, 10, 45, 10], [20, 25, 10, 10.0]])]
    >>> m = followed_box_metrics(objects, [label], dilate_px=0)
    >>> m.boxes, round(m.purity, 3), round(m.empty, 3), round(m.merged, 3)
    (3, 0.481, 0.333, 0.333)
    """
    if len(objects) != len(labels):
        raise ValueError(f"objects must hold one array of boxes per frame of the labels ({len(labels)}); got {len(objects)}")
    kernel = np.ones((2 * dilate_px + 1, 2 * dilate_px + 1), np.uint8)
    purity, empty, merged = [], 0, 0
    for boxes, label in zip(objects, labels):
        boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
        if not len(boxes):
            continue
        moving = np.asarray(label) == moving_label
        grown = cv2.dilate(moving.astype(np.uint8), kernel).astype(bool)
        comps = _components(moving, min_area)
        for box in boxes:
            covered = grown[_window(box, grown.shape)]
            if covered.size == 0:
                continue  # wholly outside the view
            share = float(covered.mean())
            purity.append(share)
            empty += share < min_moving
            if len(comps):
                ix = np.clip(np.minimum(box[0] + box[2], comps[:, 0] + comps[:, 2]) - np.maximum(box[0], comps[:, 0]), 0, None)
                iy = np.clip(np.minimum(box[1] + box[3], comps[:, 1] + comps[:, 3]) - np.maximum(box[1], comps[:, 1]), 0, None)
                merged += int((ix * iy >= within * comps[:, 2] * comps[:, 3]).sum() >= 2)
    n = len(purity)
    nan = float("nan")
    return FollowedBoxMetrics(boxes=n, purity=float(np.mean(purity)) if n else nan, empty=empty / n if n else nan, merged=merged / n if n else nan)
