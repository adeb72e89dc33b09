"""Single-object tracking scores (Wu, Lim & Yang, "Online object tracking: a benchmark",
CVPR 2013: success plot and precision)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinetrack._deprecation import renamed_keyword
from kinetrack.evaluation._boxes import box_iou

__all__ = ["SotMetrics", "sot_metrics"]

PRECISION_PX = 20.0  # OTB's centre-error threshold
SUCCESS_THRESHOLDS = np.linspace(0.0, 1.0, 21)  # for the area under the success curve


@dataclass(frozen=True, kw_only=True)
class SotMetrics:
    """Attributes: ``success_rate`` (fraction of frames with IoU >= threshold), ``mean_iou``,
    ``auc`` (area under the success curve, thresholds 0..1), ``precision`` (fraction with
    centre error <= 20 px), ``n_frames``."""

    success_rate: float
    mean_iou: float
    auc: float
    precision: float
    n_frames: int


def sot_metrics(predicted: np.ndarray, truth: np.ndarray, *, min_iou: float = 0.5, threshold: float | None = None) -> SotMetrics:
    """Score a single-object track against ground truth, frame by frame.

    Parameters
    ----------
    predicted, truth : ndarray, shape (T, 4)
        ``(x, y, w, h)`` per frame; a NaN prediction (target lost) scores IoU 0.
    min_iou : float
        IoU for a frame to count as a success (the name :func:`mot_metrics` and the trackers
        use for the same idea).
    threshold : float, optional
        Deprecated spelling of ``min_iou``.

    Examples
    --------
    >>> truth = np.array([[0, 0, 10, 10], [0, 0, 10, 10.0]])
    >>> m = sot_metrics(np.array([[0, 0, 10, 10], [5, 0, 10, 10.0]]), truth)
    >>> m.success_rate, round(m.mean_iou, 3)
    (0.5, 0.667)
    """
    predicted = np.asarray(predicted, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if predicted.ndim != 2 or predicted.shape[1] != 4 or predicted.shape != truth.shape:
        raise ValueError(f"predicted and truth must both have shape (T, 4); got {predicted.shape} and {truth.shape}")
    min_iou = renamed_keyword("sot_metrics", "threshold", "min_iou", threshold, min_iou, 0.5)
    if not 0 < min_iou <= 1:
        raise ValueError(f"min_iou must be in (0, 1]; got {min_iou!r}")
    overlap = box_iou(predicted, truth)
    centre = lambda b: b[:, :2] + b[:, 2:] / 2  # noqa: E731
    error = np.linalg.norm(centre(predicted) - centre(truth), axis=1)
    success_curve = [(overlap > t).mean() for t in SUCCESS_THRESHOLDS]
    return SotMetrics(
        success_rate=float((overlap >= min_iou).mean()),
        mean_iou=float(overlap.mean()),
        auc=float(np.mean(success_curve)),
        precision=float(np.nan_to_num(error <= PRECISION_PX).mean()),
        n_frames=len(truth),
    )
