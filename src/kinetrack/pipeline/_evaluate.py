"""Scoring a run against ground truth: detection delay and FAR, CLEAR MOT / IDF1, map AUC."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from kinetrack.datasets import GroundTruth
from kinetrack.evaluation import detection_metrics, mot_metrics, roc_auc

if TYPE_CHECKING:
    from kinetrack.pipeline._results import RunResult

__all__ = ["score_run"]


def _map_auc(result: RunResult, truth: GroundTruth) -> float:
    """ROC AUC of the map's occupancy probability at grid points of the frames between the
    sampled ones (of the frames the map covers), labelled by the true masks of the objects
    moving then, placed on the map's plane by the true homographies."""
    config = result.config.mapping
    if result.occupancy is None:
        return float("nan")
    w, h = result.size
    xs, ys = np.meshgrid(np.arange(config.spacing / 4, w, config.spacing), np.arange(config.spacing / 4, h, config.spacing))
    pixels = np.column_stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])
    cols, rows = pixels[:, 0].astype(int), pixels[:, 1].astype(int)
    first, last = result.map_frames
    anchor = truth.homographies[first]  # the map lives on the anchor frame's plane
    points, labels = [], []
    for i in range(config.every // 2, result.frames, config.every):
        t = int(result.frame_indices[i])
        if not first <= t <= last:
            continue
        to_frame0 = anchor @ np.linalg.inv(truth.homographies[t])
        q = pixels @ to_frame0.T
        points.append(q[:, :2] / q[:, 2:])
        moving = truth.ids[(truth.onsets >= 0) & (truth.onsets <= t)]  # a still object is background
        labels.append(np.isin(truth.labels(t)[rows, cols], moving))
    if not points:
        return float("nan")
    y = np.concatenate(labels)
    if y.all() or not y.any():
        return float("nan")
    p, _ = result.occupancy.predict(np.concatenate(points) / config.pixels_per_unit)
    return roc_auc(y, p)


def score_run(result: RunResult, truth: GroundTruth) -> dict[str, float]:
    """Scores of a run of a synthetic (or recorded) scene against its ground truth.

    Parameters
    ----------
    result : RunResult
    truth : GroundTruth
        Of the same video (frame indices of the run index it).

    Returns
    -------
    dict
        ``detection_rate``, ``false_alarm_rate`` (#FA / (#correct + #FA)), ``mean_delay``
        (frames; a miss costs its remaining visible frames), ``mota``, ``idf1`` (against the
        moving objects from their onset: a still object is background), ``map_auc``.
    """
    if truth.size != result.size:
        raise ValueError(f"truth is for {truth.size[0]}x{truth.size[1]} frames; the run's are {result.size[0]}x{result.size[1]}")
    frames = np.array([e.frame for e in result.events], np.int64)
    boxes = np.array([e.box for e in result.events]).reshape(-1, 4)
    last = int(result.frame_indices[-1]) + 1 if result.frames else 0
    detection = detection_metrics(frames, boxes, truth.boxes[:last], truth.onsets)
    # the pipeline tracks what moves: an object counts from its onset of motion on
    gt = truth.to_mot()
    onset = dict(zip(truth.ids.tolist(), truth.onsets.tolist()))
    moving = np.array([0 <= onset[i] <= f for f, i in zip(gt.frames.tolist(), gt.ids.tolist())], bool).reshape(-1)
    gt = gt.select(moving & (gt.frames < last))
    tracking = mot_metrics(gt, result.tracks)
    return {
        "detection_rate": detection.detection_rate,
        "false_alarm_rate": detection.far,
        "mean_delay": detection.mean_delay,
        "false_alarms": detection.false_alarms,
        "mota": tracking.mota,
        "idf1": tracking.idf1,
        "map_auc": _map_auc(result, truth),
    }
