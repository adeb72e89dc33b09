"""One streaming pass over a video: frames -> flow -> background motion -> minimum-delay
detection -> tracks -> a dynamic-occupancy map on the stabilised plane, each frame's record
handed to the run's sinks, which write its files (:mod:`kinetrack.pipeline._sinks`)."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import queue
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from kinetrack._progress import Progress, progress_bar
from kinetrack.datasets import GroundTruth, MotRecords
from kinetrack.mapping import OccupancyMap
from kinetrack.pipeline._config import PipelineConfig
from kinetrack.pipeline._pass import FrameRecord, StreamingPass
from kinetrack.pipeline._results import Event, RunResult
from kinetrack.pipeline._sinks import RunEnd, RunJsonSink, RunSink, RunStart, default_sinks
from kinetrack.video import CorruptFrameWarning, Frame, FrameProblem, open_video

__all__ = ["Pipeline", "remove_stale_temporaries"]


def remove_stale_temporaries(folder: Path) -> int:
    """Delete the hidden temporary files that a killed run left in ``folder`` (written by
    :func:`kinetrack._files.atomic_path`, never renamed); returns how many."""
    removed = 0
    if folder.is_dir():
        for path in list(folder.glob(".*.tmp*")) + list(folder.glob("*/.*.tmp*")):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
                removed += 1
    return removed


class _Sampler:
    """Samples of the view for the map: a grid in each sampled frame, occupied inside the
    tracks' boxes (the caller moves them into the anchor's plane, :meth:`PlaneChain.to_plane`)."""

    def __init__(self, size: tuple[int, int], spacing: float) -> None:
        w, h = size
        xs, ys = np.meshgrid(np.arange(spacing / 2, w, spacing), np.arange(spacing / 2, h, spacing))
        self.points = np.column_stack([xs.ravel(), ys.ravel()])

    def labels(self, boxes: np.ndarray) -> np.ndarray:
        x, y = self.points[:, :1], self.points[:, 1:]
        b = boxes.reshape(1, -1, 4)
        inside = (x >= b[..., 0]) & (x < b[..., 0] + b[..., 2]) & (y >= b[..., 1]) & (y < b[..., 1] + b[..., 3])
        return inside.any(axis=1)


class _MapSegments:
    """The occupancy map of the current anchor's plane, and the best one (most samples) of the
    planes before: a map lives on one plane, so a re-anchored chain starts a new one."""

    def __init__(self, anchor: int) -> None:
        self.current, self.span = OccupancyMap(), [anchor, anchor]
        self.best: OccupancyMap | None = None
        self.best_span = (anchor, anchor)

    def add(self, points: np.ndarray, labels: np.ndarray, frame: int) -> None:
        keep = np.isfinite(points).all(axis=1)
        if keep.any():
            self.current.add(points[keep], labels[keep])
            self.span[1] = frame

    def reanchor(self, anchor: int) -> None:
        if self.best is None or self.current.n_cells > self.best.n_cells:
            self.best, self.best_span = self.current, tuple(self.span)
        self.current, self.span = OccupancyMap(), [anchor, anchor]

    def result(self) -> tuple[OccupancyMap, tuple[int, int]]:
        if self.best is None or self.current.n_cells >= self.best.n_cells:
            return self.current, (self.span[0], self.span[1])
        return self.best, self.best_span


class _MapStage:
    """The map's samples, frame by frame: a grid of the view every ``mapping.every`` frames,
    occupied inside the tracks' boxes, moved into the chain's plane; a re-anchored chain
    starts a new map (:class:`_MapSegments`). Computation, not output: the map is part of the
    run's result, which :class:`kinetrack.pipeline.MapFileSink` saves."""

    def __init__(self, config: PipelineConfig, size: tuple[int, int]) -> None:
        self.config = config.mapping
        self.sampler = _Sampler(size, config.mapping.spacing)
        self.segments: _MapSegments | None = None
        self.frames = 0

    def frame(self, record: FrameRecord, stage: StreamingPass) -> None:
        if self.segments is None and self.config.enabled and not self.frames:
            self.segments = _MapSegments(record.index)
        elif self.segments is not None and record.reanchored:
            self.segments.reanchor(record.index)
        self.frames += 1
        if self.segments is not None and self.frames % self.config.every == 1 % self.config.every:
            self.segments.add(stage.chain.to_plane(self.sampler.points) / self.config.pixels_per_unit, self.sampler.labels(record.boxes), record.index)

    def result(self) -> tuple[OccupancyMap | None, tuple[int, int]]:
        """The map, fitted (None when nothing was sampled), and its first and last frame."""
        if self.segments is None:
            return None, (0, 0)
        occupancy, frames = self.segments.result()
        if occupancy.n_cells:
            occupancy.fit()
        return occupancy, frames


class _FrameSinks:
    """The sinks' per-frame work, in the frames' order: on the caller's thread, or (``threaded``)
    on a thread of its own behind a queue of QUEUED_FRAMES frames, so that the detector's
    thread only computes (drawing and encoding the overlay of a 1920x1080 frame took 19 ms,
    2026-12-24). A sink's error is raised on the caller's thread at the next frame or at
    :meth:`drain`; the frames before it are written, none after it. The time the sinks take
    goes to ``timings["outputs"]``."""

    QUEUED_FRAMES = 3

    def __init__(self, sinks: list[RunSink], timings: dict[str, float], threaded: bool) -> None:
        self._sinks, self._timings = sinks, timings
        self._error: BaseException | None = None
        self._queue: queue.Queue | None = None
        self._thread: threading.Thread | None = None
        if threaded:
            self._queue = queue.Queue(maxsize=self.QUEUED_FRAMES)
            self._thread = threading.Thread(target=self._work, name="kinetrack outputs", daemon=True)
            self._thread.start()

    def frame(self, frame: Frame, record: FrameRecord, events: list[Event]) -> None:
        if self._queue is None:
            self._write((frame, record, events))
            return
        self._raise()
        self._queue.put((frame, record, events))

    def drain(self) -> None:
        """Wait for the queued frames to be written (the thread then ends); raise a sink's error."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        self._raise()

    def _write(self, item: tuple[Frame, FrameRecord, list[Event]]) -> None:
        t0 = time.perf_counter()
        for sink in self._sinks:
            sink.frame(*item)
        self._timings["outputs"] += time.perf_counter() - t0

    def _work(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._error is not None:
                continue  # after a sink's error: the frames still queued are not written
            try:
                self._write(item)
            except BaseException as caught:  # noqa: BLE001 - raised on the caller's thread
                self._error = caught

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error


@dataclasses.dataclass
class _Collected:
    """What the frame loop gathers for the run's result, and where it stopped."""

    indices: list[int] = dataclasses.field(default_factory=list)
    chains: list[np.ndarray] = dataclasses.field(default_factory=list)
    events: list[Event] = dataclasses.field(default_factory=list)
    rows: list[tuple[float, ...]] = dataclasses.field(default_factory=list)
    timings: dict[str, float] = dataclasses.field(default_factory=lambda: {"read": 0.0, "tracking": 0.0, "mapping": 0.0, "outputs": 0.0})
    reacquired: int = 0
    stage: str = "read"
    error: BaseException | None = None
    failed_stage: str | None = None

    def fail(self, error: BaseException, stage: str) -> None:
        """Record ``error`` unless one was recorded before (the first is the cause)."""
        if self.error is None:
            self.error, self.failed_stage = error, stage

    def tracks(self) -> MotRecords:
        if not self.rows:
            return MotRecords.from_arrays([], [], np.zeros((0, 4)))
        table = np.array(self.rows, dtype=np.float64)
        return MotRecords.from_arrays(table[:, 0], table[:, 1], table[:, 2:6], table[:, 6])


class Pipeline:
    """The whole system in one streaming pass.

    Per frame (:class:`StreamingPass`): dense flow and the background homography,
    minimum-delay detection (:class:`kinetrack.detection.MinimumDelayDetector`), tracks of the
    declared objects (:class:`kinetrack.tracking.HybridTracker`), and samples of where they are for an
    :class:`kinetrack.mapping.OccupancyMap` on the stabilised plane (frame 0, through the
    chained background homographies). Each frame's record goes to the run's sinks
    (:class:`RunSink`), which write its files. Memory is bounded: the detector keeps its maps,
    the tracker its tracks, the map its cells; videos stream to disk as they are drawn.

    Parameters
    ----------
    config : PipelineConfig, optional

    Examples
    --------
    >>> import tempfile
    >>> from kinetrack.synth import SceneConfig
    >>> from kinetrack.pipeline import resolve_config
    >>> scene = SceneConfig(size=(160, 120), n_frames=12, n_objects=1, start_frames=(3,))
    >>> result = Pipeline(resolve_config()).run(scene, tempfile.mkdtemp(), progress=False)
    >>> result.frames, sorted(result.files)
    (12, ['events.json', 'map.npz', 'run.json', 'tracks.txt'])

    The drawings (overlay video, plots, HTML report) are sinks of :mod:`kinetrack.report`,
    as the command line writes them: ``sinks=kinetrack.report.run_sinks(config)``.
    """

    def __init__(self, config: PipelineConfig | None = None) -> None:
        if config is not None and not isinstance(config, PipelineConfig):
            raise TypeError(f"config must be a PipelineConfig; got {type(config).__name__}")
        self.config = PipelineConfig() if config is None else config

    def run(
        self,
        source: Any,
        out_dir: str | os.PathLike[str],
        *,
        progress: bool | Progress = True,
        truth: GroundTruth | None = None,
        sinks: Sequence[RunSink] | None = None,
    ) -> RunResult:
        """Process ``source`` (anything :func:`kinetrack.video.open_video` opens) and write the
        run's files into ``out_dir``.

        Parameters
        ----------
        source : str, path-like, int, SceneConfig or SyntheticVideo
        out_dir : path-like
            Created if needed. Files are written atomically; ``run.json`` last, with
            ``"complete": true`` only when the whole source was processed. A run that fails
            (a frame of another size, say) still writes what it computed and a ``run.json``
            saying why, then raises.
        progress : bool or callable
            True: a progress bar on stderr; a callable receives ``(frames done, total or None)``.
        truth : GroundTruth, optional
            Score the run against it (detection delay and FAR, MOTA/IDF1, map AUC); the scores
            go into ``run.json``, the report and :attr:`RunResult.scores`.
        sinks : sequence of RunSink, optional
            Where each frame's record goes, in order (each is opened, given every frame and
            closed once). None: :func:`default_sinks` of the config, the run's data files.
            ``run.json`` is written after them all, whatever they are.

        Returns
        -------
        RunResult
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise ValueError(f"out_dir must be a folder; {out} is a file")
        chosen = default_sinks(self.config) if sinks is None else list(sinks)
        for k, sink in enumerate(chosen):
            if not isinstance(sink, RunSink):
                raise TypeError(f"sinks[{k}] must be a RunSink; got {type(sink).__name__}")
        out.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(out)
        with contextlib.ExitStack() as stack:
            if progress is True:
                progress = stack.enter_context(progress_bar("kinetrack run"))
            elif progress is False:
                progress = None
            video = stack.enter_context(open_video(source))
            return self._run(video, out, progress, truth, stack, [*chosen, RunJsonSink()])

    def _run(self, video: Any, out: Path, progress: Progress | None, truth: GroundTruth | None, stack: contextlib.ExitStack, sinks: list[RunSink]) -> RunResult:
        size, fps = video.size, float(video.fps)
        config = dataclasses.replace(self.config, mapping=self.config.mapping.for_width(size[0]))  # the map's scale, set for this video
        stage = StreamingPass(config, size)
        if config.execution.read_ahead and cv2.getNumThreads() > 1:
            # OpenCV's pool and the second thread would contend for the cores: OpenCV gets one
            # thread for the run (measured on 2 cores, DAVIS hike: 15 frames/s with its pool,
            # 20 without it; 12.5 on one thread)
            stack.callback(cv2.setNumThreads, cv2.getNumThreads())
            cv2.setNumThreads(1)
        for sink in sinks:
            sink.open(RunStart(out_dir=out, source=video.description, size=size, fps=fps, config=config))
        mapping = _MapStage(config, size)
        got = _Collected()
        total = min(filter(None, (video.frame_count, config.output.max_frames)), default=None)
        outputs = _FrameSinks(sinks, got.timings, threaded=config.execution.threaded_outputs)
        started = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CorruptFrameWarning)  # recorded in video.problems
            try:
                for frame, upcoming in _frames(video, config, got):
                    self._step(frame, upcoming, stage, mapping, outputs, got, fps)
                    if progress is not None:
                        progress(len(got.indices), total)
            except (Exception, KeyboardInterrupt) as caught:  # noqa: BLE001 - recorded with its stage, raised once what was computed is written
                got.fail(caught, got.stage)
            try:
                outputs.drain()  # what was computed is written, whatever stopped the loop
            except (Exception, KeyboardInterrupt) as caught:  # noqa: BLE001 - as above
                got.fail(caught, "outputs")
        if got.error is None:
            try:
                _check_sizes(video.problems, video.description)
            except ValueError as caught:
                got.fail(caught, "read")
        if not got.indices:
            got.fail(ValueError(f"{video.description} delivered no frames (empty or unreadable video)"), "read")
        return self._finish(video, out, config, stage, mapping, sinks, got, truth, time.perf_counter() - started)

    def _step(self, frame: Frame, upcoming: Frame | None, stage: StreamingPass, mapping: _MapStage, outputs: _FrameSinks, got: _Collected, fps: float) -> None:
        """One frame: the pass's record, the map's samples, the events, the sinks (their time
        is counted where they run: :class:`_FrameSinks`)."""
        got.stage = "detection"
        record = stage.step(frame.image, frame.index, upcoming=None if upcoming is None else upcoming.image)
        got.indices.append(frame.index)
        got.chains.append(record.chain)
        got.stage = "tracking"
        got.rows.extend((frame.index, t.id, *map(float, t.box), t.similarity) for t in record.tracks)
        got.timings["tracking"] += record.seconds["tracking"]
        got.stage = "mapping"
        t0 = time.perf_counter()
        mapping.frame(record, stage)
        got.stage = "outputs"
        t1 = time.perf_counter()
        got.reacquired += record.reacquired
        events = []
        for found in record.new_objects:
            d = found.declaration
            number = len(got.events) + 1
            change = got.indices[min(d.change_frame, len(got.indices) - 1)]
            events.append(Event(frame=frame.index, time=frame.index / fps, change_frame=change, box=d.box, log_likelihood_ratio=float(d.log_likelihood_ratio), area=int(d.mask.sum()), mask=f"masks/{number:04d}.png", track=found.track))
            got.events.append(events[-1])
        got.timings["mapping"] += t1 - t0
        outputs.frame(frame, record, events)
        got.stage = "read"

    def _finish(self, video: Any, out: Path, config: PipelineConfig, stage: StreamingPass, mapping: _MapStage, sinks: list[RunSink], got: _Collected, truth: GroundTruth | None, elapsed: float) -> RunResult:
        """The map fitted, the result, every sink closed (each writes what it can: a sink
        that fails does not keep the others from writing), then the run's error raised."""
        timings = {**stage.detector.timings, **got.timings}
        t0 = time.perf_counter()
        occupancy, map_frames = None, (0, 0)
        try:
            occupancy, map_frames = mapping.result()
        except Exception as caught:  # noqa: BLE001 - recorded; the files are written all the same
            got.fail(caught, "finish: map")
        files: dict[str, Path] = {}
        n = len(got.indices)
        result = RunResult(
            out_dir=out, source=video.description, config=config, frames=n, frame_indices=np.array(got.indices, np.int64), size=video.size, fps=float(video.fps),
            throughput=n / elapsed if elapsed > 0 else 0.0, events=got.events, tracks=got.tracks(),
            homographies=np.array(got.chains).reshape(-1, 3, 3), occupancy=occupancy if occupancy is not None and occupancy.n_tiles else None,
            timings=timings, files=files, problems=list(video.problems),
            anchors=[] if stage.chain is None else list(stage.chain.anchors), map_frames=map_frames, reacquisitions=got.reacquired,
        )
        if truth is not None and got.error is None:
            from kinetrack.pipeline._evaluate import score_run

            result = dataclasses.replace(result, scores=score_run(result, truth))
        for sink in sinks:
            timings["finish"] = time.perf_counter() - t0
            try:
                files.update(sink.close(RunEnd(result=result, error=got.error, failed_stage=got.failed_stage)))
            except Exception as caught:  # noqa: BLE001 - recorded; the next sinks still write
                got.fail(caught, f"finish: {sink.name}")
        if got.error is not None:
            got.error.add_note(f"at {got.failed_stage}, after {n} frames; what was computed is in {out} (run.json says what)")
            raise got.error
        return result


def _frames(video: Any, config: PipelineConfig, got: _Collected) -> Iterator[tuple[Frame, Frame | None]]:
    """The frames to process, each with the next one where it is read ahead
    (``execution.read_ahead``), stopping at ``output.max_frames``; a frame of another size
    stops the run (:func:`_check_sizes`, checked for the problems met before each frame). An
    error met reading ahead is raised once the frame before it is processed."""
    frames = iter(video)
    limit = config.output.max_frames
    upcoming: Frame | None = None
    deferred: BaseException | None = None
    checked = 0
    while limit is None or len(got.indices) < limit:
        t0 = time.perf_counter()
        frame, upcoming = (upcoming, None) if upcoming is not None else (next(frames, None), None)
        if frame is not None and config.execution.read_ahead and (limit is None or len(got.indices) + 1 < limit):
            try:
                upcoming = next(frames, None)
            except Exception as caught:  # noqa: BLE001 - whatever it is, raised after this frame
                deferred = caught
        got.timings["read"] += time.perf_counter() - t0
        if frame is None:
            return
        due = checked  # the problems met before this frame (reading ahead may have met later ones)
        while due < len(video.problems) and video.problems[due].index < frame.index:
            due += 1
        _check_sizes(video.problems[checked:due], video.description)
        checked = due
        yield frame, upcoming
        if deferred is not None:
            raise deferred

def _check_sizes(problems: list[FrameProblem], description: str) -> None:
    """A frame of another size means the source mixes sequences: stop (what was computed is
    written) rather than skip it as a damaged frame."""
    for problem in problems:
        if problem.kind == "size":
            raise ValueError(f"{description}: frame {problem.index}: {problem.reason.removesuffix('; skipped')}; every frame must have the size of the first")
