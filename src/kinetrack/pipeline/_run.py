"""One streaming pass over a video: frames -> flow -> background motion -> minimum-delay
detection -> tracks -> a dynamic-occupancy map on the stabilised plane, and the run's files."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import platform
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import kinetrack
from kinetrack._files import atomic_path
from kinetrack._progress import Progress, progress_bar
from kinetrack.datasets import GroundTruth, MotRecords, write_mot
from kinetrack.mapping import OccupancyMap
from kinetrack.pipeline._config import PipelineConfig, config_to_toml
from kinetrack.pipeline._pass import StreamingPass
from kinetrack.pipeline._results import Event, RunResult
from kinetrack.report import draw_overlay, plot_map, plot_statistics, thumbnail, write_report
from kinetrack.video import CorruptFrameWarning, FrameProblem, VideoWriter, open_video, write_image

__all__ = ["Pipeline", "remove_stale_temporaries"]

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


def _versions() -> dict[str, str]:
    import matplotlib
    import scipy

    return {"kinetrack": kinetrack.__version__, "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__, "opencv": cv2.__version__, "matplotlib": matplotlib.__version__}


def _write_json(path: Path, data: dict[str, Any]) -> Path:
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


class Pipeline:
    """The whole system in one streaming pass.

    Per frame: dense flow and the background homography, minimum-delay detection
    (:class:`kinetrack.detection.MinimumDelayDetector`), tracks of the declared objects
    (:class:`ObjectTracks`), and samples of where they are for an
    :class:`kinetrack.mapping.OccupancyMap` on the stabilised plane (frame 0, through the
    chained background homographies). Memory is bounded: the detector keeps its maps, the
    tracker its tracks, the map its cells; videos stream to disk as they are drawn.

    Parameters
    ----------
    config : PipelineConfig, optional

    Examples
    --------
    >>> import tempfile
    >>> from kinetrack.synth import SceneConfig
    >>> from kinetrack.pipeline import resolve_config
    >>> config = resolve_config(overrides={"output.overlay": False, "output.report": False})
    >>> scene = SceneConfig(size=(160, 120), n_frames=12, n_objects=1, start_frames=(3,))
    >>> result = Pipeline(config).run(scene, tempfile.mkdtemp(), progress=False)
    >>> result.frames, sorted(result.files)[:3]
    (12, ['events.json', 'map.npz', 'map.png'])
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

        Returns
        -------
        RunResult
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise ValueError(f"out_dir must be a folder; {out} is a file")
        out.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(out)
        with contextlib.ExitStack() as stack:
            if progress is True:
                progress = stack.enter_context(progress_bar("kinetrack run"))
            elif progress is False:
                progress = None
            video = stack.enter_context(open_video(source))
            return self._run(video, out, progress, truth, stack)

    def _run(self, video: Any, out: Path, progress: Progress | None, truth: GroundTruth | None, stack: contextlib.ExitStack) -> RunResult:
        size, fps = video.size, float(video.fps)
        config = dataclasses.replace(self.config, mapping=self.config.mapping.for_width(size[0]))  # the map's scale, set for this video
        total = min(filter(None, (video.frame_count, config.output.max_frames)), default=None)
        stage_pass = StreamingPass(config, size)
        detector = stage_pass.detector
        segments: _MapSegments | None = None
        occupancy: OccupancyMap | None = None
        map_frames = (0, 0)
        sampler = _Sampler(size, config.mapping.spacing)
        overlay = stack.enter_context(VideoWriter(out / "overlay.mp4", fps=fps)) if config.output.overlay else None
        stabilized = stack.enter_context(VideoWriter(out / "stabilized.mp4", fps=fps)) if config.output.stabilized else None
        (out / "masks").mkdir(exist_ok=True)
        timings = {"read": 0.0, "tracking": 0.0, "mapping": 0.0, "outputs": 0.0}
        statistics: list[float] = []
        indices: list[int] = []
        chains: list[np.ndarray] = []
        events: list[Event] = []
        thumbs: list[tuple[str, np.ndarray]] = []
        rows: list[tuple[int, int, float, float, float, float, float]] = []
        stage = "read"
        reacquired = 0
        seen_problems = 0
        error: BaseException | None = None
        failed_stage: str | None = None
        started = time.perf_counter()
        frames = iter(video)
        limit = config.output.max_frames
        read_ahead = config.execution.read_ahead
        if read_ahead and cv2.getNumThreads() > 1:
            # OpenCV's pool and the second thread would contend for the cores: OpenCV gets one
            # thread for the run (measured on 2 cores, DAVIS hike: 15 frames/s with its pool,
            # 20 without it; 12.5 on one thread)
            stack.callback(cv2.setNumThreads, cv2.getNumThreads())
            cv2.setNumThreads(1)
        upcoming: Any = None  # the next frame, read ahead (ExecutionConfig.threads)
        deferred: BaseException | None = None  # reading it failed: raised once this frame is done
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", CorruptFrameWarning)  # recorded in video.problems
                while limit is None or len(indices) < limit:
                    t0 = time.perf_counter()
                    frame, upcoming = (upcoming, None) if upcoming is not None else (next(frames, None), None)
                    if frame is not None and read_ahead and (limit is None or len(indices) + 1 < limit):
                        try:
                            upcoming = next(frames, None)
                        except Exception as caught:  # noqa: BLE001 - whatever it is, raised after this frame (the loop's handler records it)
                            deferred = caught
                    timings["read"] += time.perf_counter() - t0
                    if frame is None:
                        break
                    # the problems met before this frame (reading ahead may have met later ones)
                    due = seen_problems
                    while due < len(video.problems) and video.problems[due].index < frame.index:
                        due += 1
                    if due > seen_problems:
                        _check_sizes(video.problems[seen_problems:due], video.description)
                        seen_problems = due
                    image = frame.image
                    stage = "detection"
                    record = stage_pass.step(image, frame.index, upcoming=None if upcoming is None else upcoming.image)
                    if segments is None and config.mapping.enabled and not indices:
                        segments = _MapSegments(frame.index)
                    elif segments is not None and record.reanchored:
                        segments.reanchor(frame.index)
                    indices.append(frame.index)
                    chains.append(record.chain)
                    stage = "tracking"
                    tracked = record.tracks
                    boxes = record.boxes
                    ids = [t.id for t in tracked]
                    for t in tracked:
                        rows.append((frame.index, t.id, *map(float, t.box), t.similarity))
                    stage = "mapping"
                    t2 = time.perf_counter()
                    if segments is not None and len(indices) % config.mapping.every == 1 % config.mapping.every:
                        segments.add(stage_pass.chain.to_plane(sampler.points) / config.mapping.pixels_per_unit, sampler.labels(boxes), frame.index)
                    stage = "outputs"
                    t3 = time.perf_counter()
                    statistics.append(record.statistic)
                    reacquired += record.reacquired
                    new_masks = []
                    for found in record.new_objects:
                        d, track_id = found.declaration, found.track
                        number = len(events) + 1
                        mask_path = write_image(out / "masks" / f"{number:04d}.png", d.mask.astype(np.uint8) * 255)
                        new_masks.append(d.mask)
                        change = indices[min(d.change_frame, len(indices) - 1)]
                        events.append(Event(frame=frame.index, time=frame.index / fps, change_frame=change, box=d.box, log_likelihood_ratio=float(d.log_likelihood_ratio), area=int(d.mask.sum()), mask=str(mask_path.relative_to(out)), track=track_id))
                        if len(thumbs) < MAX_THUMBNAILS:
                            thumbs.append((f"#{number} frame {frame.index}, track {track_id}", thumbnail(image, d.box, d.mask)))
                    if overlay is not None:
                        overlay.write(draw_overlay(image, boxes=boxes, ids=ids, masks=new_masks, statistics=statistics, threshold=config.detector.threshold, label=f"frame {frame.index}"))
                    if stabilized is not None:
                        stabilized.write(cv2.warpPerspective(image, np.linalg.inv(record.chain), size, flags=cv2.INTER_LINEAR))
                    timings["tracking"] += record.seconds["tracking"]
                    timings["mapping"] += t3 - t2
                    timings["outputs"] += time.perf_counter() - t3
                    if progress is not None:
                        progress(len(indices), total)
                    stage = "read"
                    if deferred is not None:
                        raise deferred
        except (Exception, KeyboardInterrupt) as caught:
            error, failed_stage = caught, stage
        if error is None:
            try:
                _check_sizes(video.problems[seen_problems:], video.description)
            except ValueError as caught:
                error, failed_stage = caught, "read"
        elapsed = time.perf_counter() - started
        if not indices and error is None:
            error, failed_stage = ValueError(f"{video.description} delivered no frames (empty or unreadable video)"), "read"
        timings = {**detector.timings, **timings}
        files: dict[str, Path] = {}
        t4 = time.perf_counter()
        records = MotRecords.from_arrays([], [], np.zeros((0, 4)))
        if rows:
            table = np.array(rows, dtype=np.float64)
            records = MotRecords.from_arrays(table[:, 0], table[:, 1], table[:, 2:6], table[:, 6])
        stage = "finish: tracks and events"
        try:  # what was computed is written even if one of these fails; run.json says why
            files["tracks.txt"] = write_mot(out / "tracks.txt", records)
            files["events.json"] = _write_json(out / "events.json", {"source": video.description, "threshold": config.detector.threshold, "fps": fps, "frames": len(indices), "events": [e.to_json() for e in events]})
            stage = "finish: plots"
            if statistics:
                files["statistics.png"] = plot_statistics(np.array(statistics), config.detector.threshold, out / "statistics.png", declarations=[e.frame for e in events], title=f"detection statistic: {video.description}")
            stage = "finish: map"
            if segments is not None:
                occupancy, map_frames = segments.result()
            if occupancy is not None and occupancy.n_cells:
                occupancy.fit()
                files["map.npz"] = occupancy.save(out / "map.npz")
                resolution = _render_resolution(occupancy.bounds, config.mapping.resolution)
                files["map.png"] = plot_map(occupancy.render(resolution=resolution), out / "map.png", title="where tracked objects were", y_down=True, unit=f"{config.mapping.pixels_per_unit:g} px")
        except Exception as caught:
            if error is None:
                error, failed_stage = caught, stage
        timings["finish"] = time.perf_counter() - t4
        if overlay is not None:
            overlay.close()
            files["overlay.mp4"] = overlay.path
        if stabilized is not None:
            stabilized.close()
            files["stabilized.mp4"] = stabilized.path
        result = RunResult(
            out_dir=out, source=video.description, config=config, frames=len(indices), frame_indices=np.array(indices, np.int64), size=size, fps=fps,
            throughput=len(indices) / elapsed if elapsed > 0 else 0.0, events=events, tracks=records,
            homographies=np.array(chains).reshape(-1, 3, 3), occupancy=occupancy if occupancy is not None and occupancy.n_tiles else None,
            timings=timings, files=files, problems=list(video.problems),
            anchors=[] if stage_pass.chain is None else list(stage_pass.chain.anchors), map_frames=map_frames,
        )
        if truth is not None and error is None:
            from kinetrack.pipeline._evaluate import score_run

            result = dataclasses.replace(result, scores=score_run(result, truth))
        if config.output.report and indices:
            files["report.html"] = _report(result, thumbs, error)
        summary = {
            "complete": error is None,
            "error": None if error is None else f"{type(error).__name__}: {error}",
            "failed_stage": failed_stage if error is not None else None,
            "source": video.description,
            "size": list(size),
            "fps": fps,
            "frames": len(indices),
            "declarations": len(events),
            "reacquisitions": reacquired,
            "tracks": int(len(np.unique(records.ids))),
            "anchors": [dataclasses.asdict(a) for a in result.anchors],
            "map_frames": list(map_frames) if result.occupancy is not None else None,
            "throughput_fps": result.throughput,
            "timings_s": timings,
            "problems": [dataclasses.asdict(p) for p in video.problems],
            "scores": result.scores,
            "files": {name: str(path.relative_to(out)) for name, path in files.items()},
            "config": dataclasses.asdict(config),
            "versions": _versions(),
            "command": sys.argv,
        }
        files["run.json"] = _write_json(out / "run.json", summary)
        if error is not None:
            error.add_note(f"at {failed_stage}, after {len(indices)} frames; what was computed is in {out} (run.json says what)")
            raise error
        return result


def _render_resolution(bounds: tuple[float, float, float, float], resolution: float) -> float:
    """``resolution``, or the coarser one at which a map over ``bounds`` has MAX_MAP_CELLS
    cells: a picture, whatever the extent the video's camera covered."""
    xmin, ymin, xmax, ymax = bounds
    return max(resolution, float(np.sqrt(max(xmax - xmin, 0.0) * max(ymax - ymin, 0.0) / MAX_MAP_CELLS)))


def _check_sizes(problems: list[FrameProblem], description: str) -> None:
    """A frame of another size means the source mixes sequences: stop (what was computed is
    written) rather than skip it as a damaged frame."""
    for problem in problems:
        if problem.kind == "size":
            raise ValueError(f"{description}: frame {problem.index}: {problem.reason.removesuffix('; skipped')}; every frame must have the size of the first")


def _report(result: RunResult, thumbs: list[tuple[str, np.ndarray]], error: BaseException | None) -> Path:
    out = result.out_dir
    frames = max(result.frames, 1)
    summary: dict[str, object] = {
        "source": result.source,
        "frames": result.frames,
        "size": f"{result.size[0]}x{result.size[1]} at {result.fps:g} fps",
        "objects declared": len(result.events),
        "tracks": int(len(np.unique(result.tracks.ids))),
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
