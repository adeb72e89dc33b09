"""Scoring declarations of moving objects: delay and false-alarm rate (REFERENCE.md sec. 5,
the protocol of Lao & Sundaramoorthi's follow-up code)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinetrack.evaluation._boxes import iou_matrix

__all__ = ["DetectionMetrics", "detection_metrics"]


@dataclass(frozen=True, kw_only=True)
class DetectionMetrics:
    """Attributes
    ----------
    detected : ndarray, shape (K,), bool
        Moving objects with a correct declaration.
    delays : ndarray, shape (K,)
        Declaration frame minus onset; a missed object costs its remaining visible frames;
        NaN for objects that never move.
    correct, false_alarms : int
    far : float
        ``#FA / (#correct + #FA)``.
    mean_delay : float
        Over the moving objects.
    detection_rate : float
    """

    detected: np.ndarray
    delays: np.ndarray
    correct: int
    false_alarms: int
    far: float
    mean_delay: float
    detection_rate: float


def detection_metrics(frames: np.ndarray, boxes: np.ndarray, truth_boxes: np.ndarray, onsets: np.ndarray, *, iou: float = 0.5) -> DetectionMetrics:
    """Score declarations against ground truth.

    Parameters
    ----------
    frames : ndarray, shape (D,)
        Frame of each declaration.
    boxes : ndarray, shape (D, 4)
        Box ``(x, y, w, h)`` of each declaration, in its frame.
    truth_boxes : ndarray, shape (T, K, 4)
        True boxes per frame (NaN when out of view).
    onsets : ndarray, shape (K,)
        Frame from which each object moves and is visible; negative or >= T - 1 for objects
        that never move (declaring one is a false alarm).
    iou : float
        Overlap for a declaration to be correct.

    Returns
    -------
    DetectionMetrics

    Notes
    -----
    A declaration is correct when it overlaps a moving object that has started with IoU >=
    ``iou`` and is that object's first correct declaration; any other declaration is a false
    alarm.

    Examples
    --------
    >>> truth = np.tile([[0.0, 0, 10, 10]], (20, 1, 1))
    >>> m = detection_metrics(np.array([7, 9]), np.array([[0, 0, 10, 10], [50, 50, 5, 5.0]]), truth, np.array([5]))
    >>> m.correct, m.false_alarms, float(m.delays[0]), m.far
    (1, 1, 2.0, 0.5)
    """
    frames = np.asarray(frames, dtype=np.int64).reshape(-1)
    boxes = np.asarray(boxes, dtype=np.float64).reshape(len(frames), 4)
    truth_boxes = np.asarray(truth_boxes, dtype=np.float64)
    onsets = np.asarray(onsets, dtype=np.int64).reshape(-1)
    if truth_boxes.ndim != 3 or truth_boxes.shape[1:] != (len(onsets), 4):
        raise ValueError(f"truth_boxes must have shape (T, {len(onsets)}, 4); got {truth_boxes.shape}")
    T = truth_boxes.shape[0]
    moving = (onsets >= 0) & (onsets < T - 1)
    first: dict[int, int] = {}
    false_alarms = 0
    for index in np.argsort(frames, kind="stable"):
        t = int(frames[index])
        if not 0 <= t < T:
            raise ValueError(f"declaration frame {t} is outside the {T} frames of the truth")
        overlap = iou_matrix(boxes[index][None], np.nan_to_num(truth_boxes[t]))[0]
        overlap[~moving | (onsets > t)] = 0.0
        k = int(np.argmax(overlap)) if len(overlap) else -1
        if k >= 0 and overlap[k] >= iou and k not in first:
            first[k] = t
        else:
            false_alarms += 1
    delays = np.full(len(onsets), np.nan)
    for k in np.flatnonzero(moving):
        if k in first:
            delays[k] = first[k] - onsets[k]
        else:
            visible = np.isfinite(truth_boxes[onsets[k]:, k, 0]).sum()
            delays[k] = visible
    detected = np.array([k in first for k in range(len(onsets))])
    correct = len(first)
    return DetectionMetrics(
        detected=detected,
        delays=delays,
        correct=correct,
        false_alarms=false_alarms,
        far=false_alarms / (correct + false_alarms) if correct + false_alarms else 0.0,
        mean_delay=float(np.nanmean(delays[moving])) if moving.any() else float("nan"),
        detection_rate=float(detected[moving].mean()) if moving.any() else float("nan"),
    )
