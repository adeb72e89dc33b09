"""Tracking: linear-Gaussian motion models, Kalman filtering and smoothing (vectorised over
tracks), gating and data association (NN, GNN, PDA, JPDA), a multi-object box tracker, and the
hybrid tracker of a detector's objects (Kalman boxes, mean shift where the detector loses them).

Equations: ``docs/REFERENCE.md`` sec. 3 (Kalman 1960; Rauch, Tung & Striebel 1965;
Bar-Shalom & Fortmann 1988).
"""

from kinetrack.tracking._appearance import CamShiftConfig, CamShiftTracker, MeanShiftConfig, MeanShiftTracker, TrackState
from kinetrack.tracking._association import (
    Assignment,
    ClusterTooLargeError,
    PDAUpdateResult,
    combine_associations,
    gate_threshold,
    gnn_assignment,
    greedy_assignment,
    jpda_weights,
    mahalanobis_gate,
    pda_update,
)
from kinetrack.tracking._hybrid import HybridConfig, HybridTracker, TrackedObject
from kinetrack.tracking._kalman import (
    FilterResult,
    KalmanFilter,
    KalmanUpdateResult,
    SmootherResult,
    kalman_filter,
    kalman_predict,
    kalman_update,
    rts_smoother,
)
from kinetrack.tracking._models import (
    LinearGaussianModel,
    constant_acceleration,
    constant_velocity,
    observability_matrix,
    random_walk,
)
from kinetrack.tracking._tracker import (
    MultiObjectTracker,
    Track,
    TrackerConfig,
    box_model,
    track_records,
)

__all__ = [
    "Assignment",
    "CamShiftConfig",
    "CamShiftTracker",
    "ClusterTooLargeError",
    "FilterResult",
    "HybridConfig",
    "HybridTracker",
    "KalmanFilter",
    "KalmanUpdateResult",
    "LinearGaussianModel",
    "MeanShiftConfig",
    "MeanShiftTracker",
    "MultiObjectTracker",
    "PDAUpdateResult",
    "SmootherResult",
    "Track",
    "TrackState",
    "TrackedObject",
    "TrackerConfig",
    "box_model",
    "combine_associations",
    "constant_acceleration",
    "constant_velocity",
    "gate_threshold",
    "gnn_assignment",
    "greedy_assignment",
    "jpda_weights",
    "kalman_filter",
    "kalman_predict",
    "kalman_update",
    "mahalanobis_gate",
    "observability_matrix",
    "pda_update",
    "random_walk",
    "rts_smoother",
    "track_records",
]


def __getattr__(name: str):
    if name == "bhattacharyya":  # re-exported here for one release; it is kinetrack.density's
        from kinetrack._deprecation import moved
        from kinetrack.density import bhattacharyya

        return moved("kinetrack.tracking.bhattacharyya", "kinetrack.density.bhattacharyya", lambda: bhattacharyya)
    if name == "PDAUpdate":  # the old name of PDAUpdateResult, for one release (#20: results are *Result)
        from kinetrack._deprecation import moved

        return moved("kinetrack.tracking.PDAUpdate", "kinetrack.tracking.PDAUpdateResult", lambda: PDAUpdateResult)
    if name == "KalmanUpdate":  # the old name of KalmanUpdateResult, for one release (#20: results are *Result)
        from kinetrack._deprecation import moved

        return moved("kinetrack.tracking.KalmanUpdate", "kinetrack.tracking.KalmanUpdateResult", lambda: KalmanUpdateResult)
    raise AttributeError(f"module 'kinetrack.tracking' has no attribute {name!r}")
