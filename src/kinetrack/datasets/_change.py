"""Change- and moving-object-detection sequences: DAVIS 2016 (Perazzi et al., CVPR 2016) and
CDnet 2014 (Wang et al., CVPR workshops 2014)."""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import overload

import numpy as np

from kinetrack.datasets._synthetic import _ImageFrames
from kinetrack.video import open_video

__all__ = ["CDNET_LABELS", "ChangeSequence", "read_cdnet", "read_davis"]

CDNET_LABELS = {"static": 0, "shadow": 50, "outside_roi": 85, "unknown": 170, "moving": 255}
"""Grey levels of CDnet ground-truth images."""


@dataclass(frozen=True, kw_only=True, eq=False)
class ChangeSequence:
    """A video with per-frame ground truth of what moves.

    Attributes
    ----------
    name : str
    frames : sequence of ndarray, shape (H, W, 3), uint8
    labels : sequence of ndarray, shape (H, W), uint8
        DAVIS: 0 background, 255 the object. CDnet: see :data:`CDNET_LABELS`.
    evaluated : tuple of int
        ``(first, last)`` 0-based frames to score (CDnet's temporal ROI; all frames for DAVIS).
    """

    name: str
    frames: Sequence[np.ndarray]
    labels: Sequence[np.ndarray]
    evaluated: tuple[int, int]


def _sorted_files(folder: Path, suffixes: tuple[str, ...]) -> list[Path]:
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder} is missing")
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in suffixes)


class _VideoFrames(Sequence[np.ndarray]):
    """The frames of a video file, decoded on access: reading them in order decodes each once;
    going back reopens the file. Memory holds one frame."""

    def __init__(self, path: Path, count: int) -> None:
        self._path, self._count = path, count
        self._frames: Iterator | None = None
        self._source = None
        self._next = 0

    def __len__(self) -> int:
        return self._count

    def _rewind(self) -> None:
        if self._source is not None:
            self._source.close()
        self._source = open_video(self._path)
        self._frames, self._next = iter(self._source), 0

    @overload
    def __getitem__(self, index: int) -> np.ndarray: ...

    @overload
    def __getitem__(self, index: slice) -> list[np.ndarray]: ...

    def __getitem__(self, index: int | slice) -> np.ndarray | list[np.ndarray]:
        if isinstance(index, slice):
            return [self[i] for i in range(self._count)[index]]
        if not -self._count <= index < self._count:
            raise IndexError(f"frame index {index} out of range for {self._count} frames")
        index %= self._count
        if self._frames is None or index < self._next:
            self._rewind()
        while True:
            frame = next(self._frames, None)
            if frame is None:
                raise ValueError(f"{self._path} ends before frame {index} (it has {self._next} readable frames)")
            self._next = frame.index + 1
            if frame.index == index:
                return frame.image
            if frame.index > index:  # the decoder skipped a damaged frame
                raise ValueError(f"{self._path}: frame {index} cannot be decoded")


def read_davis(folder: str | os.PathLike[str]) -> ChangeSequence:
    """Read a DAVIS 2016 sequence folder: ``masks/%05d.png`` and the frames as
    ``frames/%05d.jpg`` (the original layout) or ``video.mp4`` (frame i of the video is mask
    i), decoded on access.

    Examples
    --------
    >>> read_davis("no/such/folder")
    Traceback (most recent call last):
    ...
    FileNotFoundError: no/such/folder/masks is missing
    """
    folder = Path(folder)
    masks = _sorted_files(folder / "masks", (".png",))
    if not (folder / "frames").is_dir() and (folder / "video.mp4").is_file():
        return ChangeSequence(name=folder.name, frames=_VideoFrames(folder / "video.mp4", len(masks)), labels=_ImageFrames(masks, colour=False), evaluated=(0, len(masks) - 1))
    frames = _sorted_files(folder / "frames", (".jpg", ".png"))
    if len(frames) != len(masks) or not frames:
        raise ValueError(f"{folder}: {len(frames)} frames but {len(masks)} masks")
    return ChangeSequence(name=folder.name, frames=_ImageFrames(frames), labels=_ImageFrames(masks, colour=False), evaluated=(0, len(frames) - 1))


def read_cdnet(folder: str | os.PathLike[str]) -> ChangeSequence:
    """Read a CDnet 2014 sequence folder (``input/in%06d.jpg``, ``groundtruth/gt%06d.png``,
    ``temporalROI.txt`` with 1-based first and last scored frames)."""
    folder = Path(folder)
    frames = _sorted_files(folder / "input", (".jpg", ".png"))
    labels = _sorted_files(folder / "groundtruth", (".png",))
    if len(frames) != len(labels) or not frames:
        raise ValueError(f"{folder}: {len(frames)} frames but {len(labels)} ground-truth images")
    roi = folder / "temporalROI.txt"
    first, last = 1, len(frames)
    if roi.is_file():
        values = roi.read_text().split()
        if len(values) != 2:
            raise ValueError(f"{roi} must hold two frame numbers; got {roi.read_text()!r}")
        first, last = int(values[0]), int(values[1])
    return ChangeSequence(name=folder.name, frames=_ImageFrames(frames), labels=_ImageFrames(labels, colour=False), evaluated=(first - 1, last - 1))
