"""The whole system in one streaming pass: frames -> flow -> background motion -> minimum-delay
detection -> tracks -> a dynamic-occupancy map, with the run's files and report.

:class:`Pipeline` runs it; :class:`StreamingPass` is its per-frame computation, one
:class:`FrameRecord` per frame (what :mod:`kinetrack.live` emits events from), and each record
goes to the run's sinks (:class:`RunSink`), which write its files (:func:`default_sinks`: the
data; :func:`kinetrack.report.run_sinks` adds the drawings); :class:`PipelineConfig` holds every setting, one section per stage,
read from TOML by :func:`resolve_config`; :func:`stabilize` writes a video warped into its
first frame.
"""

from kinetrack.pipeline._config import (
    ExecutionConfig,
    MapConfig,
    OutputConfig,
    PipelineConfig,
    config_to_toml,
    resolve_config,
)
from kinetrack.pipeline._evaluate import score_run
from kinetrack.pipeline._pass import FrameRecord, NewObject, StreamingPass
from kinetrack.pipeline._results import Event, RunResult
from kinetrack.pipeline._run import Pipeline, remove_stale_temporaries
from kinetrack.pipeline._sinks import (
    EventsSink,
    MapFileSink,
    RunEnd,
    RunJsonSink,
    RunSink,
    RunStart,
    StabilizedSink,
    TracksSink,
    default_sinks,
)
from kinetrack.pipeline._stabilize import (
    Anchor,
    PlaneChain,
    StabilizationResult,
    stabilize,
    threshold_for_false_alarm_rate,
)

__all__ = [
    "Anchor",
    "Event",
    "EventsSink",
    "ExecutionConfig",
    "FrameRecord",
    "MapConfig",
    "MapFileSink",
    "NewObject",
    "OutputConfig",
    "Pipeline",
    "PipelineConfig",
    "PlaneChain",
    "RunEnd",
    "RunJsonSink",
    "RunResult",
    "RunSink",
    "RunStart",
    "StabilizationResult",
    "StabilizedSink",
    "StreamingPass",
    "TracksSink",
    "config_to_toml",
    "default_sinks",
    "remove_stale_temporaries",
    "resolve_config",
    "score_run",
    "stabilize",
    "threshold_for_false_alarm_rate",
]


_MOVED = {  # old name: (new name, where it lives now), for one release (#20: tracking where it belongs)
    "ObjectTracks": ("kinetrack.tracking.HybridTracker", "HybridTracker"),
    "TrackConfig": ("kinetrack.tracking.HybridConfig", "HybridConfig"),
    "TrackedObject": ("kinetrack.tracking.TrackedObject", "TrackedObject"),
}


def __getattr__(name: str):
    if name in _MOVED:
        from kinetrack import tracking
        from kinetrack._deprecation import moved

        new, attribute = _MOVED[name]
        return moved(f"kinetrack.pipeline.{name}", new, lambda: getattr(tracking, attribute))
    raise AttributeError(f"module 'kinetrack.pipeline' has no attribute {name!r}")
