"""Reading frames from files, image folders, cameras and synthetic scenes."""

from __future__ import annotations

import abc
import contextlib
import glob
import os
import re
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np

from kinetrack.video._images import read_image

__all__ = ["CorruptFrameWarning", "Frame", "FrameProblem", "VideoSource", "from_frames", "open_stream", "open_video", "stream_url"]

IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm", ".webp"})
DEFAULT_IMAGE_FPS = 30.0
"""Frame rate assumed for image sequences and cameras that do not report one."""
MAX_CONSECUTIVE_FAILURES = 8
"""Unreadable frames in a row after which a video file is taken to end there."""
STREAM_SCHEMES = frozenset({"rtsp", "rtsps", "rtmp", "http", "https", "udp", "tcp", "srt"})
"""URL schemes opened as live streams through OpenCV's FFmpeg back end."""
STREAM_TIMEOUT_S = 10.0
"""Seconds a stream may take to open, or to deliver its next frame, before it counts as lost."""


@dataclass(frozen=True, kw_only=True)
class Frame:
    """One decoded frame.

    Attributes
    ----------
    index : int
        Position in the source, from 0. Frames skipped as corrupt leave a gap.
    timestamp : float
        Seconds from the start (``index / fps`` unless the source knows better).
    image : ndarray, shape (H, W, 3), uint8, RGB
    """

    index: int
    timestamp: float
    image: np.ndarray


@dataclass(frozen=True, kw_only=True)
class FrameProblem:
    """A frame that could not be delivered: where, why, and what kind of problem (``"decode"``:
    unreadable; ``"size"``: another size than the first frame; ``"truncated"``: the stream
    ended before the frames its header announces)."""

    index: int
    reason: str
    kind: str = "decode"


class CorruptFrameWarning(UserWarning):
    """A frame could not be decoded and was skipped; the frames around it are delivered."""


def _natural_key(path: Path) -> list[Any]:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


class VideoSource(abc.ABC):
    """A stream of :class:`Frame` objects with its properties.

    Iterate over it (once per :func:`open_video` for files and cameras) to receive frames.
    Frames that cannot be decoded are skipped, recorded in :attr:`problems` and reported with a
    :class:`CorruptFrameWarning`; the frames before and after them are still delivered.
    Use as a context manager, or call :meth:`close`, to release the device or file.
    """

    description: str
    """What was opened, for messages."""

    def __init__(self, description: str) -> None:
        self.description = description
        self.problems: list[FrameProblem] = []

    @property
    @abc.abstractmethod
    def size(self) -> tuple[int, int]:
        """``(width, height)`` in pixels."""

    @property
    @abc.abstractmethod
    def fps(self) -> float:
        """Frames per second."""

    @property
    @abc.abstractmethod
    def frame_count(self) -> int | None:
        """Number of frames when known in advance (None for cameras)."""

    @property
    def codec(self) -> str | None:
        """The FourCC of a video file, or None."""
        return None

    @abc.abstractmethod
    def _frames(self) -> Iterator[Frame]: ...

    def __iter__(self) -> Iterator[Frame]:
        return self._frames()

    def _report(self, index: int, reason: str, kind: str = "decode") -> None:
        problem = FrameProblem(index=index, reason=reason, kind=kind)
        self.problems.append(problem)
        warnings.warn(f"{self.description}: frame {index}: {reason}", CorruptFrameWarning, stacklevel=3)

    def close(self) -> None:
        """Release the underlying file or device."""

    def __enter__(self) -> VideoSource:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __repr__(self) -> str:
        width, height = self.size
        return f"<{type(self).__name__} {self.description} {width}x{height} @ {self.fps:g} fps, {self.frame_count} frames>"


class _CaptureSource(VideoSource):
    """A video file or a camera through ``cv2.VideoCapture``."""

    def __init__(self, capture: cv2.VideoCapture, description: str, *, live: bool) -> None:
        super().__init__(description)
        self._capture = capture
        self._live = live
        width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self._size = (width, height)
        fps = capture.get(cv2.CAP_PROP_FPS)
        self._fps = float(fps) if fps and np.isfinite(fps) and fps > 0 else DEFAULT_IMAGE_FPS
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        self._count = None if live or count <= 0 else count
        fourcc = int(capture.get(cv2.CAP_PROP_FOURCC))
        self._codec = "".join(chr((fourcc >> (8 * i)) & 0xFF) for i in range(4)).strip("\x00 ") or None

    @property
    def size(self) -> tuple[int, int]:
        return self._size

    @property
    def fps(self) -> float:
        return self._fps

    @property
    def frame_count(self) -> int | None:
        return self._count

    @property
    def codec(self) -> str | None:
        return None if self._live else self._codec

    def _frames(self) -> Iterator[Frame]:
        index = 0
        failures = 0
        while self._count is None or index < self._count:
            ok, image = self._capture.read()
            if not ok or image is None:
                if self._count is None:
                    return  # a camera or a stream of unknown length has ended
                failures += 1
                if failures >= MAX_CONSECUTIVE_FAILURES:
                    self._report(
                        index - failures + 1,
                        f"the stream ends after {index - failures + 1} of the {self._count} frames "
                        "its header announces (the file is truncated or damaged)",
                        kind="truncated",
                    )
                    return
                index += 1
                continue
            if failures:
                for lost in range(index - failures, index):
                    self._report(lost, "cannot be decoded; skipped")
                failures = 0
            yield Frame(index=index, timestamp=index / self._fps, image=cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
            index += 1
        if failures:
            self._report(
                index - failures,
                f"the stream ends after {index - failures} of the {self._count} frames "
                "its header announces (the file is truncated or damaged)",
                kind="truncated",
            )

    def close(self) -> None:
        self._capture.release()


class _ImageSequence(VideoSource):
    """Image files in natural order (``frame2`` before ``frame10``)."""

    def __init__(self, paths: Sequence[Path], description: str, *, fps: float) -> None:
        super().__init__(description)
        self._paths = list(paths)
        self._fps = float(fps)
        self._size = (0, 0)
        for path in self._paths:  # the first readable image sets the size
            try:
                first = read_image(path)
            except ValueError:
                continue
            self._size = (first.shape[1], first.shape[0])
            break
        else:
            raise ValueError(f"{description}: none of the {len(self._paths)} images can be read")

    @property
    def size(self) -> tuple[int, int]:
        return self._size

    @property
    def fps(self) -> float:
        return self._fps

    @property
    def frame_count(self) -> int:
        return len(self._paths)

    @property
    def paths(self) -> list[Path]:
        """The image files, in the order they are delivered."""
        return list(self._paths)

    def _frames(self) -> Iterator[Frame]:
        for index, path in enumerate(self._paths):
            try:
                image = read_image(path)
            except (ValueError, FileNotFoundError) as error:
                self._report(index, f"{error}; skipped")
                continue
            if (image.shape[1], image.shape[0]) != self._size:
                self._report(index, f"{path.name} is {image.shape[1]}x{image.shape[0]}, not {self._size[0]}x{self._size[1]}; skipped", kind="size")
                continue
            yield Frame(index=index, timestamp=index / self._fps, image=image)


class _ArraySource(VideoSource):
    """Frames from any sequence of RGB arrays (a rendered synthetic scene)."""

    def __init__(self, frames: Sequence[np.ndarray], description: str, *, fps: float) -> None:
        super().__init__(description)
        if len(frames) == 0:
            raise ValueError(f"{description} has no frames")
        self._frames_seq = frames
        self._fps = float(fps)
        first = frames[0]
        self._size = (first.shape[1], first.shape[0])

    @property
    def size(self) -> tuple[int, int]:
        return self._size

    @property
    def fps(self) -> float:
        return self._fps

    @property
    def frame_count(self) -> int:
        return len(self._frames_seq)

    def _frames(self) -> Iterator[Frame]:
        for index in range(len(self._frames_seq)):
            yield Frame(index=index, timestamp=index / self._fps, image=self._frames_seq[index])


def from_frames(frames: Sequence[np.ndarray], *, description: str = "frames", fps: float = 30.0) -> VideoSource:
    """A video source over a sequence of RGB frames (a list, an array (T, H, W, 3), a rendered
    scene's lazily rendered frames), each read when it is reached.

    Parameters
    ----------
    frames : sequence of ndarray, shape (H, W, 3) or (H, W)
        All of one size.
    description : str
        How the source is named in messages and run files.
    fps : float

    Returns
    -------
    VideoSource

    Examples
    --------
    >>> source = from_frames([np.zeros((4, 6, 3), np.uint8)] * 2, fps=10)
    >>> source.size, source.fps, [f.timestamp for f in source]
    ((6, 4), 10.0, [0.0, 0.1])
    """
    if not (isinstance(fps, (int, float)) and fps > 0):
        raise ValueError(f"fps must be a positive number; got {fps!r}")
    return _ArraySource(frames, description, fps=fps)


def _image_files(folder: Path) -> list[Path]:
    return sorted(
        (p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES),
        key=_natural_key,
    )


@contextlib.contextmanager
def _opencv_errors_only() -> Iterator[None]:
    """OpenCV's own log at errors only, within the block (then as it was)."""
    previous = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        yield
    finally:
        cv2.utils.logging.setLogLevel(previous)


def open_video(source: Any, *, fps: float | None = None) -> VideoSource:
    """Open a source of frames.

    Parameters
    ----------
    source : str, path-like, int, SceneConfig, SyntheticVideo, VideoSource or frames
        - a video file (anything OpenCV's FFmpeg back end decodes);
        - a folder of images (``.png``, ``.jpg``, ...), read in natural order;
        - a glob pattern of images, e.g. ``"frames/*.jpg"``;
        - an ``int``: a camera index;
        - a stream URL (``rtsp://``, ``http(s)://`` MJPEG or any stream FFmpeg reads,
          ``udp://``, ...): :func:`open_stream`;
        - a :class:`kinetrack.synth.SceneConfig` (rendered) or a rendered
          :class:`kinetrack.synth.SyntheticVideo`: any object with a
          ``to_video_source(fps=None)`` method, which is called;
        - a list or tuple of frames, or an array (T, H, W, 3): :func:`from_frames`;
        - an open :class:`VideoSource` (:func:`from_frames`, :func:`open_stream`), returned
          as it is.
    fps : float, optional
        Frame rate for sources that do not carry one (image sequences: 30 by default);
        ignored for video files and cameras, which report their own.

    Returns
    -------
    VideoSource

    Raises
    ------
    FileNotFoundError
        If a path does not exist or a pattern matches no image.
    ValueError
        If a file is not a readable video, a folder holds no images, or a camera cannot be
        opened.
    TypeError
        If ``source`` is none of the above.

    Examples
    --------
    >>> from kinetrack.synth import SceneConfig
    >>> with open_video(SceneConfig(n_frames=3, size=(64, 48))) as video:
    ...     [(frame.index, frame.image.shape) for frame in video]
    [(0, (48, 64, 3)), (1, (48, 64, 3)), (2, (48, 64, 3))]
    """
    if fps is not None and not (isinstance(fps, (int, float)) and fps > 0):
        raise ValueError(f"fps must be a positive number; got {fps!r}")
    if isinstance(source, VideoSource):
        return source  # already open (from_frames, open_stream): as it is
    # a source that knows how to be one (synth's SceneConfig and SyntheticVideo): video
    # imports nothing of synth, which renders with video's writers (no import cycle)
    to_source = getattr(source, "to_video_source", None)
    if callable(to_source) and not isinstance(source, (str, os.PathLike, int)):
        return to_source(fps=fps)
    if (isinstance(source, np.ndarray) and source.ndim == 4) or (isinstance(source, (list, tuple)) and all(isinstance(f, np.ndarray) for f in source)):
        return from_frames(source, fps=fps or DEFAULT_IMAGE_FPS)
    if isinstance(source, bool) or not isinstance(source, (str, os.PathLike, int)):
        raise TypeError(
            "source must be a path, a glob pattern, a camera index (int), a stream URL, a SceneConfig, "
            f"a SyntheticVideo, a VideoSource or a sequence of frames; got {type(source).__name__}"
        )
    if isinstance(source, str) and stream_url(source):
        return open_stream(source)
    if isinstance(source, int):
        with _opencv_errors_only():  # each back end tried warns; the error below says it once
            capture = cv2.VideoCapture(source)
        if not capture.isOpened():
            raise ValueError(f"camera {source} cannot be opened")
        return _CaptureSource(capture, f"camera {source}", live=True)
    text = os.fspath(source)
    path = Path(text)
    if path.is_dir():
        files = _image_files(path)
        if not files:
            raise ValueError(f"{path} is a folder with no images ({', '.join(sorted(IMAGE_SUFFIXES))})")
        return _ImageSequence(files, str(path), fps=fps or DEFAULT_IMAGE_FPS)
    if path.is_file():
        if path.suffix.lower() in IMAGE_SUFFIXES:
            return _ImageSequence([path], str(path), fps=fps or DEFAULT_IMAGE_FPS)
        capture = cv2.VideoCapture(str(path))
        if not capture.isOpened() or int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)) <= 0:
            capture.release()
            raise ValueError(f"{path} is not a readable video (damaged, or a format OpenCV cannot decode)")
        return _CaptureSource(capture, str(path), live=False)
    if glob.has_magic(text):
        files = sorted((Path(p) for p in glob.glob(text) if Path(p).suffix.lower() in IMAGE_SUFFIXES), key=_natural_key)
        if not files:
            raise FileNotFoundError(f"no images match {text!r}")
        return _ImageSequence(files, text, fps=fps or DEFAULT_IMAGE_FPS)
    raise FileNotFoundError(f"no such file or folder: {path}")


def stream_url(text: str) -> bool:
    """Whether ``text`` is a URL of a live stream (its scheme is one of STREAM_SCHEMES).

    Examples
    --------
    >>> stream_url("rtsp://camera.local/live"), stream_url("http://127.0.0.1:8080/video.mjpg"), stream_url("clip.mp4")
    (True, True, False)
    """
    match = re.match(r"([A-Za-z][A-Za-z0-9+.-]*)://", text)
    return bool(match) and match.group(1).lower() in STREAM_SCHEMES


def open_stream(url: str, *, timeout: float = STREAM_TIMEOUT_S) -> VideoSource:
    """Open a live stream: an ``rtsp://``, ``http(s)://`` (MJPEG, HLS, ...), ``udp://`` or
    other URL that OpenCV's FFmpeg back end reads.

    Parameters
    ----------
    url : str
    timeout : float
        Seconds the stream may take to open and, once open, to deliver each frame; a stream
        silent for longer ends (:class:`kinetrack.live.StreamReader` reconnects it).

    Returns
    -------
    VideoSource
        Live: ``frame_count`` is None; iteration ends when the stream does.

    Raises
    ------
    ValueError
        If ``url`` is not a stream URL, ``timeout`` is not positive, or the stream cannot be
        opened within ``timeout`` (refused, unreachable, silent, or not a video).
    """
    if not isinstance(url, str) or not stream_url(url):
        raise ValueError(f"url must be a stream URL ({', '.join(sorted(STREAM_SCHEMES))}); got {url!r}")
    if not timeout > 0:
        raise ValueError(f"timeout must be positive seconds; got {timeout!r}")
    ms = int(timeout * 1000)
    capture = cv2.VideoCapture(url, cv2.CAP_FFMPEG, [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms])
    if not capture.isOpened() or int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)) <= 0:
        capture.release()
        raise ValueError(f"stream {url} cannot be opened (refused, unreachable, silent for {timeout:g} s, or not a video)")
    return _CaptureSource(capture, url, live=True)
