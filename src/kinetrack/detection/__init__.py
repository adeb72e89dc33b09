"""Moving-object detection with minimum delay (``docs/REFERENCE.md`` sec. 5).

Quickest change detection on scalar streams (CUSUM, Shiryaev-Roberts, a window-limited GLR,
the mean-change F-statistic, threshold calibration), the background motion from dense flow,
and :class:`MinimumDelayDetector`, which accumulates the residual of the background-only model
per scene point and declares regions whose log-likelihood ratio reaches the threshold.
"""

from kinetrack.detection._background import BackgroundResult, estimate_background
from kinetrack.detection._baselines import BaselineConfig, FrameDifferenceDetector, Mog2Detector
from kinetrack.detection._calibrate import threshold_for_false_alarm_rate
from kinetrack.detection._detector import (
    Declaration,
    DetectorConfig,
    DetectorState,
    MinimumDelayDetector,
)
from kinetrack.detection._quickest import (
    Cusum,
    MeanChange,
    MeanShiftGLR,
    ShiryaevRoberts,
    calibrate_threshold,
    cusum_threshold,
    mean_change_f,
)

__all__ = [
    "BackgroundResult",
    "BaselineConfig",
    "Cusum",
    "Declaration",
    "DetectorConfig",
    "DetectorState",
    "FrameDifferenceDetector",
    "MeanChange",
    "MeanShiftGLR",
    "MinimumDelayDetector",
    "Mog2Detector",
    "ShiryaevRoberts",
    "calibrate_threshold",
    "cusum_threshold",
    "estimate_background",
    "mean_change_f",
    "threshold_for_false_alarm_rate",
]


def __getattr__(name: str):
    if name == "BackgroundMotion":  # the old name of BackgroundResult, kept for one release (#20: results are *Result)
        from kinetrack._deprecation import moved

        return moved("kinetrack.detection.BackgroundMotion", "kinetrack.detection.BackgroundResult", lambda: BackgroundResult)
    raise AttributeError(f"module 'kinetrack.detection' has no attribute {name!r}")
