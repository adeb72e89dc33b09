"""Where a run's records go: each writer of a run's files is a sink with ``open / frame /
close`` (DESIGN.md, "Streaming"), and :class:`kinetrack.pipeline.Pipeline` calls every sink it
is given, in order. The sinks here write the run's data: the declared objects' masks and
``events.json``, ``tracks.txt``, ``map.npz``, ``stabilized.mp4`` and ``run.json``. Drawings
(the overlay video, plots, the HTML report) are sinks of :mod:`kinetrack.report`, a layer
above, which the command line adds (:func:`kinetrack.report.run_sinks`)."""

from __future__ import annotations

import dataclasses
import json
import platform
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import kinetrack
from kinetrack._files import atomic_path
from kinetrack.datasets import write_mot
from kinetrack.pipeline._config import PipelineConfig
from kinetrack.pipeline._pass import FrameRecord
from kinetrack.pipeline._results import Event, RunResult
from kinetrack.video import Frame, VideoWriter, write_image

__all__ = ["EventsSink", "MapFileSink", "RunEnd", "RunJsonSink", "RunSink", "RunStart", "StabilizedSink", "TracksSink", "default_sinks"]


@dataclass(frozen=True, kw_only=True)
class RunStart:
    """What a sink learns when a run opens.

    Attributes
    ----------
    out_dir : Path
        The run's folder (it exists).
    source : str
        The source's description.
    size : (int, int)
        ``(width, height)`` of the frames.
    fps : float
        The source's frame rate.
    config : PipelineConfig
        The run's (the map's scale set for the video).
    """

    out_dir: Path
    source: str
    size: tuple[int, int]
    fps: float
    config: PipelineConfig


@dataclass(frozen=True, kw_only=True)
class RunEnd:
    """What a sink learns when a run closes.

    Attributes
    ----------
    result : RunResult
        What the run produced; its ``files`` are those the sinks closed before this one wrote.
    error : BaseException or None
        Why the run stopped early, if it did (the sinks still write what was computed).
    failed_stage : str or None
        The stage that raised ``error``.
    """

    result: RunResult
    error: BaseException | None = None
    failed_stage: str | None = None


class RunSink:
    """A writer of a run's records. Every method does nothing unless overridden.

    ``open(start)`` once, before the first frame (:class:`RunStart`); ``frame(frame, record,
    events)`` after each processed frame, with the frame as read (:class:`kinetrack.video.Frame`),
    the pass's :class:`FrameRecord` and the :class:`Event` of each new object declared in it;
    ``close(end)`` once, at the end, even when the run stopped early (:class:`RunEnd`), returning
    the files it wrote by name. ``name`` says what it writes (a run that fails while it closes
    reports ``"finish: <name>"``).
    """

    name = "outputs"

    def open(self, start: RunStart) -> None:
        pass

    def frame(self, frame: Frame, record: FrameRecord, events: list[Event]) -> None:
        pass

    def close(self, end: RunEnd) -> dict[str, Path]:
        return {}


def default_sinks(config: PipelineConfig) -> list[RunSink]:
    """The sinks of a run's data files, as ``config.output`` asks: ``tracks.txt``, the masks
    and ``events.json``, ``map.npz``, ``stabilized.mp4`` (``output.stabilized``); ``run.json``
    is always the last sink of a run (:class:`kinetrack.pipeline.Pipeline` adds it)."""
    sinks: list[RunSink] = [TracksSink(), EventsSink(), MapFileSink()]
    if config.output.stabilized:
        sinks.append(StabilizedSink())
    return sinks


class TracksSink(RunSink):
    """``tracks.txt``: every measured track box, MOTChallenge format."""

    name = "tracks"

    def open(self, start: RunStart) -> None:
        self.path = start.out_dir / "tracks.txt"

    def close(self, end: RunEnd) -> dict[str, Path]:
        return {"tracks.txt": write_mot(self.path, end.result.tracks)}


class EventsSink(RunSink):
    """Each new object's mask as ``masks/NNNN.png`` (written as it is declared: a run that
    stops keeps them) and ``events.json``, the events with the run's threshold and frame rate."""

    name = "events"

    def open(self, start: RunStart) -> None:
        self.out = start.out_dir
        (self.out / "masks").mkdir(exist_ok=True)

    def frame(self, frame: Frame, record: FrameRecord, events: list[Event]) -> None:
        for found, event in zip(record.new_objects, events, strict=True):
            write_image(self.out / event.mask, found.declaration.mask.astype(np.uint8) * 255)

    def close(self, end: RunEnd) -> dict[str, Path]:
        result = end.result
        return {"events.json": write_json(self.out / "events.json", {"source": result.source, "threshold": result.config.detector.threshold, "fps": result.fps, "frames": result.frames, "events": [e.to_json() for e in result.events]})}


class MapFileSink(RunSink):
    """``map.npz``: the run's occupancy map (:meth:`kinetrack.mapping.OccupancyMap.save`), when
    it has cells."""

    name = "map"

    def open(self, start: RunStart) -> None:
        self.path = start.out_dir / "map.npz"

    def close(self, end: RunEnd) -> dict[str, Path]:
        occupancy = end.result.occupancy
        if occupancy is None or not occupancy.n_cells:
            return {}
        return {"map.npz": occupancy.save(self.path)}


class StabilizedSink(RunSink):
    """``stabilized.mp4``: every frame warped into the plane of its chain's anchor."""

    name = "stabilized video"

    def open(self, start: RunStart) -> None:
        self.size = start.size
        self.writer = VideoWriter(start.out_dir / "stabilized.mp4", fps=start.fps)

    def frame(self, frame: Frame, record: FrameRecord, events: list[Event]) -> None:
        self.writer.write(cv2.warpPerspective(frame.image, np.linalg.inv(record.chain), self.size, flags=cv2.INTER_LINEAR))

    def close(self, end: RunEnd) -> dict[str, Path]:
        self.writer.close()
        return {"stabilized.mp4": self.writer.path}


class RunJsonSink(RunSink):
    """``run.json``, the run's summary, written last: ``"complete": true`` only when the whole
    source was processed; otherwise the error and the stage it came from."""

    name = "run.json"

    def open(self, start: RunStart) -> None:
        self.path = start.out_dir / "run.json"

    def close(self, end: RunEnd) -> dict[str, Path]:
        result, error = end.result, end.error
        out = result.out_dir
        summary = {
            "complete": error is None,
            "error": None if error is None else f"{type(error).__name__}: {error}",
            "failed_stage": end.failed_stage if error is not None else None,
            "source": result.source,
            "size": list(result.size),
            "fps": result.fps,
            "frames": result.frames,
            "declarations": len(result.events),
            "reacquisitions": result.reacquisitions,
            "tracks": len(np.unique(result.tracks.ids)),
            "anchors": [dataclasses.asdict(a) for a in result.anchors],
            "map_frames": list(result.map_frames) if result.occupancy is not None else None,
            "throughput_fps": result.throughput,
            "timings_s": result.timings,
            "problems": [dataclasses.asdict(p) for p in result.problems],
            "scores": result.scores,
            "files": {name: str(path.relative_to(out)) for name, path in result.files.items()},
            "config": dataclasses.asdict(result.config),
            "versions": _versions(),
            "command": sys.argv,
        }
        return {"run.json": write_json(self.path, summary)}


def write_json(path: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as indented JSON, atomically (NumPy scalars, arrays and paths as JSON
    values); returns ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, default=_json_default))
    return path


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def _versions() -> dict[str, str]:
    import matplotlib
    import scipy

    return {"kinetrack": kinetrack.__version__, "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__, "opencv": cv2.__version__, "matplotlib": matplotlib.__version__}
