"""Frames of a live source read on their own thread, the newest kept: a consumer slower than
the stream drops the oldest unprocessed frames instead of queueing them without bound."""

from __future__ import annotations

import collections
import threading
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from kinetrack.video import CorruptFrameWarning, VideoSource, open_video

__all__ = ["LiveFrame", "Outage", "StreamReader"]

FIRST_BACKOFF_S = 0.5  # the first wait before reconnecting a lost stream; doubled after each failed try


@dataclass(frozen=True, kw_only=True, eq=False)
class LiveFrame:
    """A frame as the reader delivers it.

    Attributes
    ----------
    sequence : int
        Frames read from the source before this one (dropped ones included), from 0.
    capture_time : float
        Wall-clock time (``time.time()``, seconds) at which it was read.
    image : ndarray, shape (H, W, 3), uint8, RGB
    dropped_before : int
        Frames dropped between the previous delivered frame and this one.
    """

    sequence: int
    capture_time: float
    image: np.ndarray
    dropped_before: int


@dataclass(frozen=True, kw_only=True)
class Outage:
    """A time the stream was lost: from ``start`` (wall clock, s) for ``seconds``, after
    ``sequence`` frames."""

    start: float
    seconds: float
    sequence: int


class StreamReader:
    """Read a source on a thread of its own and hand its newest frames to one consumer.

    A live source (a camera, a stream URL) is read as fast as it delivers. At most ``buffer``
    frames wait for the consumer; when one more arrives, the oldest waiting one is dropped and
    counted (:attr:`dropped`), so memory stays bounded however slow the consumer is. A lost
    stream (it ends, or is silent for the open timeout) is reopened with exponential backoff
    (0.5 s, doubling, at most ``max_backoff``) and each loss is recorded (:attr:`outages`). A
    video file is read frame by frame without drops, or, with ``realtime``, paced at its own
    frame rate and dropped like a stream (a rehearsal of a live feed on recorded video).

    Parameters
    ----------
    source : str, int or path-like
        A camera index, a stream URL (:func:`kinetrack.video.open_stream`), or anything
        :func:`kinetrack.video.open_video` opens.
    realtime : bool
        Play a file at its frame rate (ignored for live sources).
    buffer : int
        Frames that may wait for the consumer (1: always the newest).
    reconnect : bool
        Reopen a live source that ends; False: the reader ends with it.
    max_backoff : float
        Longest wait between reconnection tries, s.
    give_up_after : float, optional
        Stop reconnecting after the stream has been lost this long, s (None: never).

    Raises
    ------
    ValueError
        If the source cannot be opened (one line: what and why).

    Examples
    --------
    >>> from kinetrack.synth import SceneConfig
    >>> with StreamReader(SceneConfig(n_frames=5, size=(64, 48))) as reader:
    ...     frames = list(reader)
    >>> [f.sequence for f in frames], reader.dropped
    ([0, 1, 2, 3, 4], 0)
    """

    def __init__(self, source: Any, *, realtime: bool = False, buffer: int = 1, reconnect: bool = True, max_backoff: float = 30.0, give_up_after: float | None = None) -> None:
        if not (isinstance(buffer, int) and buffer >= 1):
            raise ValueError(f"buffer must be a positive integer; got {buffer!r}")
        if not max_backoff > 0:
            raise ValueError(f"max_backoff must be positive seconds; got {max_backoff!r}")
        if give_up_after is not None and not give_up_after >= 0:
            raise ValueError(f"give_up_after must be None or seconds >= 0; got {give_up_after!r}")
        self._source = source
        video = open_video(source)
        self.description: str = video.description
        self.size: tuple[int, int] = video.size
        self.fps: float = float(video.fps)
        self.live: bool = video.frame_count is None
        self._pace = realtime and not self.live
        self._lossless = not self.live and not realtime
        self._buffer = buffer
        self._reconnect = reconnect and self.live
        self._max_backoff = float(max_backoff)
        self._give_up_after = give_up_after
        self._waiting: collections.deque[LiveFrame] = collections.deque()
        self._condition = threading.Condition()
        self._stop = threading.Event()
        self._ended = False
        self._read = 0
        self._delivered = -1
        self.dropped = 0
        """Frames dropped because the consumer was behind."""
        self.reconnects = 0
        """Times the stream was lost and opened again."""
        self.outages: list[Outage] = []
        """Each time the stream was lost, and for how long."""
        self.error: str | None = None
        """Why the reader ended early, if it did (a stream that came back at another size, one
        that stayed lost past ``give_up_after``)."""
        self._thread = threading.Thread(target=self._run, args=(video,), name=f"kinetrack reader {self.description}", daemon=True)
        self._thread.start()

    @property
    def ended(self) -> bool:
        """The source has ended (or the reader was closed) and every frame read was taken."""
        with self._condition:
            return self._ended and not self._waiting

    @property
    def frames_read(self) -> int:
        """Frames read from the source so far."""
        return self._read

    def get(self, timeout: float | None = None) -> LiveFrame | None:
        """The oldest waiting frame (the newest one when ``buffer`` is 1), waiting up to
        ``timeout`` seconds (None: until one comes or the source ends); None when none came."""
        with self._condition:
            if not self._condition.wait_for(lambda: self._waiting or self._ended, timeout):
                return None
            if not self._waiting:
                return None
            frame = self._waiting.popleft()
            self._condition.notify_all()
        dropped = frame.sequence - self._delivered - 1
        self._delivered = frame.sequence
        return LiveFrame(sequence=frame.sequence, capture_time=frame.capture_time, image=frame.image, dropped_before=dropped)

    def __iter__(self):
        while True:
            frame = self.get()
            if frame is None:
                return
            yield frame

    def close(self) -> None:
        """Stop reading and release the source (waits for the reader thread)."""
        self._stop.set()
        with self._condition:
            self._condition.notify_all()
        self._thread.join(timeout=30.0)

    def __enter__(self) -> StreamReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _push(self, image: np.ndarray) -> None:
        frame = LiveFrame(sequence=self._read, capture_time=time.time(), image=image, dropped_before=0)
        self._read += 1
        with self._condition:
            if self._lossless:
                self._condition.wait_for(lambda: len(self._waiting) < self._buffer or self._stop.is_set())
            elif len(self._waiting) >= self._buffer:
                self._waiting.popleft()
                self.dropped += 1
            self._waiting.append(frame)
            self._condition.notify_all()

    def _play(self, video: VideoSource) -> None:
        start = time.monotonic()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CorruptFrameWarning)  # a damaged frame is skipped
            for n, frame in enumerate(video):
                if self._stop.is_set():
                    return
                if self._pace:
                    delay = start + n / self.fps - time.monotonic()
                    if delay > 0 and self._stop.wait(delay):
                        return
                self._push(frame.image)

    def _run(self, video: VideoSource) -> None:
        try:
            while True:
                try:
                    self._play(video)
                finally:
                    video.close()
                if self._stop.is_set() or not self._reconnect:
                    return
                video = self._reopen()
                if video is None:
                    return
        except Exception as error:  # noqa: BLE001 - the consumer learns why from .error; the thread must not die silently
            self.error = f"{type(error).__name__}: {error}"
        finally:
            with self._condition:
                self._ended = True
                self._condition.notify_all()

    def _reopen(self) -> VideoSource | None:
        lost, lost_wall = time.monotonic(), time.time()
        backoff = FIRST_BACKOFF_S
        while not self._stop.wait(backoff):
            try:
                video = open_video(self._source)
            except (ValueError, OSError):
                if self._give_up_after is not None and time.monotonic() - lost > self._give_up_after:
                    self.error = f"{self.description} was lost and did not come back within {self._give_up_after:g} s"
                    return None
                backoff = min(2 * backoff, self._max_backoff)
                continue
            if video.size != self.size:
                video.close()
                self.error = f"{self.description} came back at {video.size[0]}x{video.size[1]}, not {self.size[0]}x{self.size[1]}"
                return None
            self.reconnects += 1
            self.outages.append(Outage(start=lost_wall, seconds=time.monotonic() - lost, sequence=self._read))
            return video
        return None
