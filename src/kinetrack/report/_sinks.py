"""The drawings of a run as sinks (:class:`kinetrack.pipeline.RunSink`): the overlay video,
the statistic's plot, the map's picture and the HTML report. :func:`run_sinks` gives a run's
sinks as its config asks, the data files' included; the command line runs with them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kinetrack.pipeline import (
    Event,
    FrameRecord,
    PipelineConfig,
    RunEnd,
    RunResult,
    RunSink,
    RunStart,
    config_to_toml,
    default_sinks,
)
from kinetrack.report._html import write_report
from kinetrack.report._maps import plot_map
from kinetrack.report._overlay import draw_overlay, thumbnail
from kinetrack.report._plots import plot_statistics
from kinetrack.video import Frame, VideoWriter

__all__ = ["MapPlotSink", "OverlaySink", "ReportSink", "StatisticsPlotSink", "run_sinks"]

MAX_THUMBNAILS = 48  # declarations shown in the report (all of them are in events.json)
MAX_MAP_CELLS = 250_000  # map.png is rendered at a coarser resolution than asked rather than larger

SCORE_NAMES = {
    "detection_rate": "moving objects declared (fraction)",
    "false_alarm_rate": "false-alarm rate (#false / #declared)",
    "mean_delay": "mean delay (frames after the onset of motion)",
    "false_alarms": "false alarms",
    "mota": "MOTA (tracking accuracy)",
    "idf1": "IDF1 (identity consistency)",
    "map_auc": "map ROC AUC",
}
STAGE_NAMES = {
    "read": "reading frames",
    "flow": "optical flow",
    "background": "camera motion (homography)",
    "evidence": "residual evidence and regions",
    "tracking": "tracking",
    "mapping": "map samples",
    "outputs": "drawing and writing videos",
    "finish": "map fit, plots, files (at the end)",
}


def run_sinks(config: PipelineConfig) -> list[RunSink]:
    """A run's sinks as ``config.output`` asks: the data files
    (:func:`kinetrack.pipeline.default_sinks`), ``statistics.png`` and ``map.png``, then
    ``overlay.mp4`` (``output.overlay``) and ``report.html`` (``output.report``), in that order
    (the report shows the plots).

    Parameters
    ----------
    config : PipelineConfig

    Returns
    -------
    list of RunSink
        For :meth:`kinetrack.pipeline.Pipeline.run`'s ``sinks``.

    Examples
    --------
    >>> from kinetrack.pipeline import resolve_config
    >>> [type(s).__name__ for s in run_sinks(resolve_config(overrides={"output.overlay": False}))]
    ['TracksSink', 'EventsSink', 'MapFileSink', 'StatisticsPlotSink', 'MapPlotSink', 'ReportSink']
    """
    sinks = [*default_sinks(config), StatisticsPlotSink(), MapPlotSink()]
    if config.output.overlay:
        sinks.append(OverlaySink())
    if config.output.report:
        sinks.append(ReportSink())
    return sinks


class StatisticsPlotSink(RunSink):
    """``statistics.png``: the detection statistic of every frame against the threshold, the
    declarations marked (:func:`plot_statistics`)."""

    name = "plots"

    def open(self, start: RunStart) -> None:
        self.path, self.statistics = start.out_dir / "statistics.png", []

    def frame(self, frame: Frame, record: FrameRecord, events: list[Event]) -> None:
        self.statistics.append(record.statistic)

    def close(self, end: RunEnd) -> dict[str, Path]:
        result = end.result
        if not self.statistics:
            return {}
        return {"statistics.png": plot_statistics(np.array(self.statistics), result.config.detector.threshold, self.path, declarations=[e.frame for e in result.events], title=f"detection statistic: {result.source}")}


class MapPlotSink(RunSink):
    """``map.png``: the run's occupancy map and its uncertainty (:func:`plot_map`), at the
    config's resolution or, for a map over a large extent, the coarser one of MAX_MAP_CELLS."""

    name = "map picture"

    def open(self, start: RunStart) -> None:
        self.path = start.out_dir / "map.png"

    def close(self, end: RunEnd) -> dict[str, Path]:
        occupancy, config = end.result.occupancy, end.result.config
        if occupancy is None or not occupancy.n_cells:
            return {}
        resolution = _render_resolution(occupancy.bounds, config.mapping.resolution)
        return {"map.png": plot_map(occupancy.render(resolution=resolution), self.path, title="where tracked objects were", y_down=True, unit=f"{config.mapping.pixels_per_unit:g} px")}


class OverlaySink(RunSink):
    """``overlay.mp4``: each frame with the tracks' boxes and ids, the masks of the objects
    declared in it and the statistic against its threshold (:func:`draw_overlay`)."""

    name = "overlay video"

    def open(self, start: RunStart) -> None:
        self.threshold, self.statistics = start.config.detector.threshold, []
        self.writer = VideoWriter(start.out_dir / "overlay.mp4", fps=start.fps)

    def frame(self, frame: Frame, record: FrameRecord, events: list[Event]) -> None:
        self.statistics.append(record.statistic)
        masks = [found.declaration.mask for found in record.new_objects]
        ids = [t.id for t in record.tracks]
        self.writer.write(draw_overlay(frame.image, boxes=record.boxes, ids=ids, masks=masks, statistics=self.statistics, threshold=self.threshold, label=f"frame {frame.index}"))

    def close(self, end: RunEnd) -> dict[str, Path]:
        self.writer.close()
        return {"overlay.mp4": self.writer.path}


class ReportSink(RunSink):
    """``report.html``: the run's summary, scores, declarations (with a thumbnail of each of
    the first MAX_THUMBNAILS), time per stage and the plots the sinks before it drew."""

    name = "report"

    def open(self, start: RunStart) -> None:
        self.thumbs: list[tuple[str, np.ndarray]] = []
        self.declared = 0

    def frame(self, frame: Frame, record: FrameRecord, events: list[Event]) -> None:
        for found, event in zip(record.new_objects, events, strict=True):
            self.declared += 1
            if len(self.thumbs) < MAX_THUMBNAILS:
                d = found.declaration
                self.thumbs.append((f"#{self.declared} frame {frame.index}, track {event.track}", thumbnail(frame.image, d.box, d.mask)))

    def close(self, end: RunEnd) -> dict[str, Path]:
        if not end.result.frames:
            return {}
        return {"report.html": _report(end.result, self.thumbs, end.error)}


def _render_resolution(bounds: tuple[float, float, float, float], resolution: float) -> float:
    """``resolution``, or the coarser one at which a map over ``bounds`` has MAX_MAP_CELLS
    cells: a picture, whatever the extent the video's camera covered."""
    xmin, ymin, xmax, ymax = bounds
    return max(resolution, float(np.sqrt(max(xmax - xmin, 0.0) * max(ymax - ymin, 0.0) / MAX_MAP_CELLS)))


def _report(result: RunResult, thumbs: list[tuple[str, np.ndarray]], error: BaseException | None) -> Path:
    out = result.out_dir
    frames = max(result.frames, 1)
    summary: dict[str, object] = {
        "source": result.source,
        "frames": result.frames,
        "size": f"{result.size[0]}x{result.size[1]} at {result.fps:g} fps",
        "objects declared": len(result.events),
        "tracks": len(np.unique(result.tracks.ids)),
        "threshold b": result.config.detector.threshold,
        "processing speed": f"{result.throughput:.1f} frames/s",
    }
    if error is not None:
        summary["stopped early"] = f"{type(error).__name__}: {error}"
    if result.problems:
        summary["frames skipped"] = ", ".join(f"{p.index} ({p.reason})" for p in result.problems[:5])
    sections = []
    if result.scores:
        sections.append(("Scores against ground truth", "Detection: a declaration is correct when its box overlaps a moving object by IoU >= 0.5; delay counts frames from the onset of motion. Tracking: CLEAR MOT and IDF1. Map: ROC AUC of the map's occupancy at sampled points.", [(SCORE_NAMES.get(k, k), v) for k, v in result.scores.items()], ("measure", "value")))
    sections.append(("Declarations", "Each object declared: when (frame, and the estimated frame it started to move), where (box x, y, w, h), and its evidence log Λ at declaration.",
                     [(e.frame, e.change_frame, " ".join(f"{v:.0f}" for v in e.box), e.log_likelihood_ratio, e.track if e.track is not None else "-") for e in result.events],
                     ("frame", "moving since", "box", "log Λ", "track")))
    sections.append(("Time per stage", "Milliseconds per frame spent in each stage of the pass.", [(STAGE_NAMES.get(k, k), 1000 * v / frames) for k, v in result.timings.items()], ("stage", "ms / frame")))
    plots = [
        ("Detection statistic", out / "statistics.png", "The largest log-likelihood ratio among candidate regions at each frame (log scale), against the threshold b; green lines mark declarations."),
        ("Map", out / "map.png", "Dynamic occupancy on the plane of the first frame (camera motion removed): the probability that a tracked object is at each place at a random time (left), and how uncertain the map is (right)."),
    ]
    return write_report(out / "report.html", title=f"Kinetrack run: {Path(result.source).name}", summary=summary, sections=sections, plots=plots, thumbnails=thumbs, details=config_to_toml(result.config))
