"""The files of a detection run, written while it streams: overlay.mp4 frame by frame, then
declarations.json and statistics.png at the end."""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from kinetrack._files import atomic_path
from kinetrack.detection import Declaration, DetectorState
from kinetrack.report._plots import plot_statistics
from kinetrack.video import VideoWriter

__all__ = ["DetectionRecorder"]

NEW_COLOR = (255, 60, 40)  # a declaration in its own frame
OLD_COLOR = (255, 200, 0)  # earlier declarations, kept on screen


class DetectionRecorder:
    """Record a streaming detection run into a folder.

    ``add(image, state)`` after each :meth:`MinimumDelayDetector.update` draws the declarations
    so far on the frame into ``overlay.mp4``; :meth:`close` (or leaving the ``with`` block, also
    through an exception, so that nothing computed is lost) writes ``declarations.json``
    (frame, time, change frame, box, log Lambda, mask area) and ``statistics.png``. Memory holds
    the declarations and one number per frame.

    Deprecated: ``kinetrack detect`` now runs the pipeline's loop with the sinks
    ``[EventsSink(), StatisticsPlotSink(), OverlaySink()]`` (:meth:`kinetrack.pipeline.Pipeline.run`,
    ``sinks=``), whose ``events.json`` is the one events format; this class and its
    ``declarations.json`` go in the next release.
    """

    def __init__(self, out: str | os.PathLike[str], *, fps: float, threshold: float) -> None:
        warnings.warn(
            "DetectionRecorder is deprecated: use Pipeline(config).run(source, out, sinks=[EventsSink(), StatisticsPlotSink(), OverlaySink()]), whose events.json replaces declarations.json; the old name goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.fps, self.threshold = float(fps), float(threshold)
        self.declarations: list[Declaration] = []
        self.statistics: list[float] = []
        self._writer = VideoWriter(self.out / "overlay.mp4", fps=fps)

    def add(self, image: np.ndarray, state: DetectorState) -> None:
        self.declarations += state.declarations
        self.statistics.append(max([state.max_log_likelihood_ratio] + [d.log_likelihood_ratio for d in state.declarations]))
        canvas = np.ascontiguousarray(image).copy()
        for d in self.declarations:
            x, y, w, h = (int(round(v)) for v in d.box)
            cv2.rectangle(canvas, (x, y), (x + w, y + h), NEW_COLOR if d.frame == state.frame else OLD_COLOR, 2)
        self._writer.write(canvas)

    def close(self) -> Path:
        self._writer.close()
        events = [
            {"frame": d.frame, "time": d.frame / self.fps, "change_frame": d.change_frame, "box": [round(float(v), 2) for v in d.box], "log_likelihood_ratio": d.log_likelihood_ratio, "area": int(d.mask.sum())}
            for d in self.declarations
        ]
        with atomic_path(self.out / "declarations.json") as tmp:
            tmp.write_text(json.dumps({"threshold": self.threshold, "frames": len(self.statistics), "declarations": events}, indent=2))
        plot_statistics(np.array(self.statistics), self.threshold, self.out / "statistics.png", declarations=[d.frame for d in self.declarations])
        return self.out

    def __enter__(self) -> DetectionRecorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
