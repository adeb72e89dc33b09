"""Optical flow: dense inverse search ("fast"; "opencv" by OpenCV), TV-L1 ("accurate"), dense Lucas-Kanade, sparse
point tracking, and
flow errors, consistency and colour coding (``docs/REFERENCE.md`` sec. 1).

Flow is ``(H, W, 2)`` float32 with ``I1(x + flow(x)) ≈ I0(x)``; unknown flow is NaN.
"""

from kinetrack.flow._api import METHODS, dense, dis, lucas_kanade, opencv_dis, track_points, tvl1
from kinetrack.flow._lk import TrackedPoints
from kinetrack.flow._metrics import angular_error, endpoint_error, flow_to_colour, forward_backward_error

__all__ = [
    "METHODS",
    "TrackedPoints",
    "angular_error",
    "dense",
    "dis",
    "endpoint_error",
    "flow_to_colour",
    "forward_backward_error",
    "lucas_kanade",
    "opencv_dis",
    "track_points",
    "tvl1",
]


def __getattr__(name: str):
    if name == "flow_to_color":  # the old spelling of flow_to_colour, kept for one release (#20: the project spells it "colour")
        from kinetrack._deprecation import moved

        return moved("kinetrack.flow.flow_to_color", "kinetrack.flow.flow_to_colour", lambda: flow_to_colour)
    raise AttributeError(f"module 'kinetrack.flow' has no attribute {name!r}")
