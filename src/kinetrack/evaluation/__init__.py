"""Metrics against ground truth: box overlap and multi-object tracking scores (CLEAR MOT,
identity measures). Formats and metrics only; no algorithm lives here."""

from kinetrack.evaluation._boxes import box_iou, iou_matrix
from kinetrack.evaluation._detection import DetectionMetrics, detection_metrics
from kinetrack.evaluation._mot import MotMetrics, mot_metrics
from kinetrack.evaluation._real import (
    AnnotatedObjectMetrics,
    FollowedBoxMetrics,
    MotionLabelMetrics,
    annotated_object_metrics,
    followed_box_metrics,
    mask_box,
    motion_label_metrics,
)
from kinetrack.evaluation._roc import roc_auc
from kinetrack.evaluation._sot import SotMetrics, sot_metrics

__all__ = [
    "AnnotatedObjectMetrics",
    "DetectionMetrics",
    "FollowedBoxMetrics",
    "MotMetrics",
    "MotionLabelMetrics",
    "SotMetrics",
    "annotated_object_metrics",
    "box_iou",
    "detection_metrics",
    "followed_box_metrics",
    "iou_matrix",
    "mask_box",
    "mot_metrics",
    "motion_label_metrics",
    "roc_auc",
    "sot_metrics",
]
