"""The pipeline's pass on a live source: each object is emitted as an event the moment it is
declared, to the sinks the caller chose; ``run.json`` at the end, complete up to the stop."""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

import kinetrack
from kinetrack._files import atomic_path
from kinetrack.live._reader import LiveFrame, StreamReader
from kinetrack.live._sinks import ClipSink, EventSink, JsonLinesSink
from kinetrack.live._zones import Zones
from kinetrack.pipeline import NewObject, PipelineConfig, StreamingPass, remove_stale_temporaries
from kinetrack.video import write_image

__all__ = ["LiveRunner", "LiveSummary"]

MAX_LATENCIES = 100_000  # event latencies kept for run.json's quantiles (a long watch keeps the last ones)
AHEAD_WAIT_FRAMES = 1.5  # with two threads, how long (in the stream's frame intervals) a frame waits for the next one to come
AHEAD_WAIT_MAX_S = 0.1  # ... and at most this long (a stream that reports no or a wrong rate)


@dataclasses.dataclass(frozen=True, kw_only=True)
class LiveSummary:
    """What a watch did (also in ``run.json``).

    Attributes
    ----------
    out_dir : Path
    source : str
    stopped_by : str
        ``"end of stream"``, ``"stop"`` (a signal or :meth:`LiveRunner.stop`), ``"duration"``,
        ``"max_frames"`` or ``"error"``.
    frames : int
        Frames processed.
    frames_read : int
        Frames read from the source: processed + dropped, and at a stop those taken or waiting
        but not processed yet.
    dropped : int
        Frames dropped because processing was behind the stream.
    reconnects : int
    events : int
    latency_ms : dict
        ``median``, ``p99`` and ``max`` of the events' latency (capture to emit), ms; empty
        without events.
    throughput : float
        Frames processed per second of wall time.
    error : str or None
    """

    out_dir: Path
    source: str
    stopped_by: str
    frames: int
    frames_read: int
    dropped: int
    reconnects: int
    events: int
    latency_ms: dict[str, float]
    throughput: float
    error: str | None = None


@dataclasses.dataclass
class _Watch:
    """Where a live run stands: frames and events so far, recent latencies, why it stopped."""

    frames: int = 0
    events: int = 0
    latencies: list[float] = dataclasses.field(default_factory=list)
    stopped_by: str = "end of stream"
    error: str | None = None
    raised: BaseException | None = None
    first: int | None = None  # the reader's number of the first frame processed


class LiveRunner:
    """Watch a source: the pass of :class:`kinetrack.pipeline.Pipeline` (detection, the
    stabilised plane, tracks; :class:`kinetrack.pipeline.StreamingPass`) on the newest frames
    a :class:`StreamReader` delivers, emitting each new object as an event when it is declared.

    An event is a JSON-ready dict: ``event`` (number, from 1), ``frame`` (the reader's frame
    sequence number), ``capture_time`` and ``emit_time`` (wall clock, s), ``latency_ms`` (from
    the declaring frame's capture to the event's emission: the wait in the reader's buffer and
    the frame's processing), ``box`` (x, y, w, h, px), ``change_frame`` (the estimated frame
    it started to move), ``log_likelihood_ratio``, ``track``, ``zones`` (the names of those its
    mask overlaps), ``dropped_before`` (frames dropped just before the declaring one) and
    ``mask`` (its PNG in ``out_dir``, written just after the event is emitted), and ``clip``
    with a :class:`ClipSink`. Every event also goes to ``out_dir/events.jsonl`` (begun afresh by
    each run, like ``run.json``).

    With two threads (``config.execution``, the default where there are two cores), each frame
    is processed once the next one has come (waiting at most AHEAD_WAIT_FRAMES of the stream's
    frame intervals, AHEAD_WAIT_MAX_S), so that the next frame's motion is measured on the
    second thread meanwhile (as :class:`kinetrack.pipeline.Pipeline` does on a file): the
    frames processed per second go up, and with them the frames of a stream that are not
    dropped; each event waits for the frame after its own, part of its latency.

    Parameters
    ----------
    config : PipelineConfig, optional
        The detector's and tracker's settings (``output.max_frames`` stops the watch).
    sinks : iterable of EventSink
        Where events go besides ``events.jsonl``.
    ignore : ndarray, shape (H, W), bool, optional
        Where nothing is declared (:class:`kinetrack.detection.MinimumDelayDetector`).
    zones : Zones, optional

    Examples
    --------
    >>> import tempfile
    >>> from kinetrack.synth import SceneConfig
    >>> scene = SceneConfig(size=(160, 120), n_frames=14, n_objects=1, start_frames=(3,), rng=1)
    >>> with StreamReader(scene) as reader:
    ...     summary = LiveRunner().run(reader, tempfile.mkdtemp())
    >>> summary.stopped_by, summary.frames, summary.events
    ('end of stream', 14, 1)
    """

    def __init__(self, config: PipelineConfig | None = None, *, sinks: Iterable[EventSink] = (), ignore: np.ndarray | None = None, zones: Zones | None = None) -> None:
        if config is not None and not isinstance(config, PipelineConfig):
            raise TypeError(f"config must be a PipelineConfig; got {type(config).__name__}")
        self.config = PipelineConfig() if config is None else config
        self.sinks = list(sinks)
        for sink in self.sinks:
            if not isinstance(sink, EventSink):
                raise TypeError(f"sinks must be EventSink objects; got {type(sink).__name__}")
        if zones is not None and not isinstance(zones, Zones):
            raise TypeError(f"zones must be a Zones; got {type(zones).__name__}")
        self.ignore, self.zones = ignore, zones
        self._stop = threading.Event()

    def stop(self) -> None:
        """Ask a running :meth:`run` to stop after the frame it is on (safe from a signal
        handler or another thread)."""
        self._stop.set()

    def run(self, reader: StreamReader, out_dir: str | Path, *, duration: float | None = None) -> LiveSummary:
        """Watch ``reader`` until its source ends, :meth:`stop` is called, ``duration``
        seconds have passed or ``config.output.max_frames`` frames were processed; then close
        the sinks and write ``out_dir/run.json``. An error (or Ctrl-C) still writes both,
        then is raised.

        Parameters
        ----------
        reader : StreamReader
        out_dir : path-like
            Created if needed: ``events.jsonl``, ``masks/``, ``run.json``.
        duration : float, optional
            Seconds to watch.

        Returns
        -------
        LiveSummary
        """
        if not isinstance(reader, StreamReader):
            raise TypeError(f"reader must be a StreamReader; got {type(reader).__name__}")
        if duration is not None and not duration > 0:
            raise ValueError(f"duration must be positive seconds; got {duration!r}")
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise ValueError(f"out_dir must be a folder; {out} is a file")
        (out / "masks").mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(out)
        if self.ignore is not None and self.ignore.shape != (reader.size[1], reader.size[0]):
            raise ValueError(f"ignore must have the stream's shape {(reader.size[1], reader.size[0])}; got {self.ignore.shape}")
        # a clip sink names its clip in the event: it sees each event before those that write it
        sinks = [s for s in self.sinks if isinstance(s, ClipSink)] + [JsonLinesSink(out / "events.jsonl", append=False)] + [s for s in self.sinks if not isinstance(s, ClipSink)]
        info = {"source": reader.description, "size": list(reader.size), "fps": reader.fps, "live": reader.live}
        for sink in sinks:
            sink.open(info)
        stage = StreamingPass(self.config, reader.size, ignore=self.ignore)
        watch = _Watch()
        started = time.monotonic()
        self._stop.clear()
        threads = cv2.getNumThreads()
        if self.config.execution.read_ahead:
            cv2.setNumThreads(1)  # OpenCV's pool would contend with the second thread (as in Pipeline.run)
        try:
            self._watch(reader, stage, sinks, out, watch, started, duration)
        except KeyboardInterrupt:  # Ctrl-C without a handler: a stop like any other
            watch.stopped_by = "stop"
        except Exception as caught:  # noqa: BLE001 - written down in run.json, then raised
            watch.stopped_by, watch.error, watch.raised = "error", f"{type(caught).__name__}: {caught}", caught
        finally:
            cv2.setNumThreads(threads)
        summary = self._close(reader, out, sinks, stage, watch, time.monotonic() - started)
        if watch.raised is not None:
            raise watch.raised
        return summary

    def _stop_reason(self, watch: _Watch, started: float, duration: float | None) -> str | None:
        """Why the watch stops before the next frame, if it does."""
        if self._stop.is_set():
            return "stop"
        if duration is not None and time.monotonic() - started >= duration:
            return "duration"
        max_frames = self.config.output.max_frames
        if max_frames is not None and watch.frames >= max_frames:
            return "max_frames"
        return None

    def _watch(self, reader: StreamReader, stage: StreamingPass, sinks: list[EventSink], out: Path, watch: _Watch, started: float, duration: float | None) -> None:
        """The frame loop: each frame through the pass, each new object an event given to
        every sink (its mask written), every frame given to every sink, until a stop."""
        max_frames = self.config.output.max_frames
        read_ahead = self.config.execution.read_ahead
        wait = min(AHEAD_WAIT_FRAMES / reader.fps, AHEAD_WAIT_MAX_S) if reader.fps > 0 else AHEAD_WAIT_MAX_S
        upcoming: LiveFrame | None = None  # the next frame, taken before this one is processed
        while (reason := self._stop_reason(watch, started, duration)) is None:
            frame, upcoming = (upcoming, None) if upcoming is not None else (reader.get(timeout=0.2), None)
            if frame is not None and read_ahead and (max_frames is None or watch.frames + 1 < max_frames):
                upcoming = reader.get(timeout=wait)
            if frame is None:
                if reader.ended:
                    if reader.error is not None:
                        watch.stopped_by, watch.error = "error", reader.error
                    return
                continue
            if watch.first is None:
                watch.first = frame.sequence
            # the detector is told the frames dropped since the last one: it counts the
            # stream's frames from the first it was given
            record = stage.step(frame.image, frame.sequence, elapsed=1 + frame.dropped_before if watch.frames else 1, upcoming=None if upcoming is None else upcoming.image)
            watch.frames += 1
            for found in record.new_objects:
                watch.events += 1
                event = self._event(watch.events, frame, found, watch.first + found.declaration.change_frame)
                for sink in sinks:
                    sink.event(event)
                watch.latencies.append(event["latency_ms"])
                del watch.latencies[:-MAX_LATENCIES]
                write_image(out / event["mask"], found.declaration.mask.astype(np.uint8) * 255)
            for sink in sinks:
                sink.frame(frame, record)
        watch.stopped_by = reason

    def _close(self, reader: StreamReader, out: Path, sinks: list[EventSink], stage: StreamingPass, watch: _Watch, elapsed: float) -> LiveSummary:
        """The summary; every sink closed with it (one that fails is named in ``run.json``,
        which is written whatever happens)."""
        summary = LiveSummary(
            out_dir=out, source=reader.description, stopped_by=watch.stopped_by, frames=watch.frames, frames_read=reader.frames_read, dropped=reader.dropped,
            reconnects=reader.reconnects, events=watch.events, latency_ms=_quantiles(watch.latencies), throughput=watch.frames / elapsed if elapsed > 0 else 0.0, error=watch.error,
        )
        record = {
            "complete": watch.error is None,
            **{k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(summary).items()},
            "size": list(reader.size),
            "fps": reader.fps,
            "outages": [dataclasses.asdict(o) for o in reader.outages],
            "timings_s": dict(stage.detector.timings),
            "config": dataclasses.asdict(self.config),
            "kinetrack": kinetrack.__version__,
        }
        for sink in sinks:
            try:
                sink.close(record)
            except Exception as caught:  # noqa: BLE001 - one sink's failure must not lose run.json
                record.setdefault("sink_errors", []).append(f"{type(sink).__name__}: {caught}")
        with atomic_path(out / "run.json") as tmp:
            tmp.write_text(json.dumps(record, indent=2))
        return summary

    def _event(self, number: int, frame: LiveFrame, found: NewObject, change: int) -> dict[str, Any]:
        d = found.declaration
        zones = self.zones.of(d.mask) if self.zones is not None else []
        emitted = time.time()
        return {
            "event": number,
            "frame": frame.sequence,
            "capture_time": round(frame.capture_time, 6),
            "emit_time": round(emitted, 6),
            "latency_ms": round(1000.0 * (emitted - frame.capture_time), 3),
            "box": [round(float(v), 2) for v in d.box],
            "change_frame": int(change),
            "log_likelihood_ratio": round(float(d.log_likelihood_ratio), 3),
            "track": found.track,
            "zones": zones,
            "dropped_before": frame.dropped_before,
            "mask": f"masks/{number:04d}.png",
        }


def _quantiles(latencies: list[float]) -> dict[str, float]:
    if not latencies:
        return {}
    values = np.asarray(latencies)
    return {"median": float(np.median(values)), "p99": float(np.quantile(values, 0.99)), "max": float(values.max())}

