"""Writing videos (mp4 by default) atomically."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from types import TracebackType

import cv2
import numpy as np

from kinetrack.image import as_uint8, check_image

__all__ = ["VideoWriter"]


class VideoWriter:
    """Write RGB frames to a video file, renamed into place when closed.

    Parameters
    ----------
    path : path-like
        Destination; the container follows the suffix (``.mp4``, ``.avi``).
    fps : float
        Frame rate, > 0.
    codec : str
        FourCC code. ``"mp4v"`` (MPEG-4 part 2) is available in every OpenCV build with FFmpeg;
        ``"MJPG"`` suits ``.avi``.

    Notes
    -----
    The frame size is taken from the first frame; every later frame must match it. Frames go to
    a hidden temporary file next to ``path``; :meth:`close` (or leaving a ``with`` block, also
    through an exception) finalises the file and renames it, so the frames written so far are
    kept and a killed process leaves no half-written file under the real name.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "clip.mp4"
    >>> with VideoWriter(path, fps=25) as writer:
    ...     for i in range(3):
    ...         writer.write(np.full((48, 64, 3), 40 * i, np.uint8))
    >>> path.is_file(), writer.frames_written
    (True, 3)
    """

    def __init__(self, path: str | os.PathLike[str], *, fps: float, codec: str = "mp4v") -> None:
        if not (isinstance(fps, (int, float)) and fps > 0):
            raise ValueError(f"fps must be a positive number; got {fps!r}")
        if not (isinstance(codec, str) and len(codec) == 4):
            raise ValueError(f"codec must be a four-character FourCC code; got {codec!r}")
        self.path = Path(path)
        self.fps = float(fps)
        self.codec = codec
        self.frames_written = 0
        self._size: tuple[int, int] | None = None
        self._writer: cv2.VideoWriter | None = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.stem}.{os.getpid()}.tmp{self.path.suffix}")

    @property
    def size(self) -> tuple[int, int] | None:
        """``(width, height)`` of the video, known once the first frame is written."""
        return self._size

    def write(self, image: np.ndarray) -> None:
        """Append one frame, ``(H, W, 3)`` RGB or ``(H, W)`` gray, uint8 or float in [0, 1]."""
        image = as_uint8(check_image(image, "image"))
        size = (image.shape[1], image.shape[0])
        if self._writer is None:
            if self.frames_written:
                raise ValueError(f"{self.path}: the writer is closed")
            self._writer = cv2.VideoWriter(
                str(self._tmp), cv2.VideoWriter_fourcc(*self.codec), self.fps, size
            )
            if not self._writer.isOpened():
                self._writer = None
                raise ValueError(
                    f"cannot write {self.path}: OpenCV has no encoder for codec {self.codec!r} "
                    f"in a {self.path.suffix!r} container; try codec='mp4v' with .mp4"
                )
            self._size = size
        elif size != self._size:
            raise ValueError(f"image must be {self._size[0]}x{self._size[1]} like the first frame; got {size[0]}x{size[1]}")
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        else:
            image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        self._writer.write(image)
        self.frames_written += 1

    def close(self) -> None:
        """Finalise the file and rename it into place (no-op when nothing was written)."""
        if self._writer is None:
            return
        self._writer.release()
        self._writer = None
        os.replace(self._tmp, self.path)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            if self._writer is not None:
                self._writer.release()
