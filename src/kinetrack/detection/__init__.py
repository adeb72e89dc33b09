"""Moving-object detection with minimum delay (``docs/REFERENCE.md`` sec. 5).

So far: quickest change detection on scalar streams (:mod:`kinetrack.detection` exposes
CUSUM, Shiryaev-Roberts, a window-limited GLR, the mean-change F-statistic, and threshold
calibration). The minimum-delay detector on motion residuals is built on them.
"""

from kinetrack.detection._quickest import (
    Cusum,
    MeanChange,
    MeanShiftGLR,
    ShiryaevRoberts,
    calibrate_threshold,
    cusum_threshold,
    mean_change_f,
)

__all__ = ["Cusum", "MeanChange", "MeanShiftGLR", "ShiryaevRoberts", "calibrate_threshold", "cusum_threshold", "mean_change_f"]
