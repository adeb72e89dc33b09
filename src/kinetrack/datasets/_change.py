"""Change- and moving-object-detection sequences: DAVIS 2016 (Perazzi et al., CVPR 2016) and
CDnet 2014 (Wang et al., CVPR workshops 2014)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinetrack.datasets._synthetic import _ImageFrames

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


def read_davis(folder: str | os.PathLike[str]) -> ChangeSequence:
    """Read a DAVIS 2016 sequence folder (``frames/%05d.jpg``, ``masks/%05d.png``)."""
    folder = Path(folder)
    frames = _sorted_files(folder / "frames", (".jpg", ".png"))
    masks = _sorted_files(folder / "masks", (".png",))
    if len(frames) != len(masks) or not frames:
        raise ValueError(f"{folder}: {len(frames)} frames but {len(masks)} masks")
    return ChangeSequence(name=folder.name, frames=_ImageFrames(frames), labels=_ImageFrames(masks, color=False), evaluated=(0, len(frames) - 1))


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
    return ChangeSequence(name=folder.name, frames=_ImageFrames(frames), labels=_ImageFrames(labels, color=False), evaluated=(first - 1, last - 1))
