"""Metrics against ground truth: box overlap and multi-object tracking scores (CLEAR MOT,
identity measures). Formats and metrics only; no algorithm lives here."""

from kinetrack.evaluation._boxes import iou_matrix
from kinetrack.evaluation._mot import MotMetrics, mot_metrics

__all__ = ["MotMetrics", "iou_matrix", "mot_metrics"]
