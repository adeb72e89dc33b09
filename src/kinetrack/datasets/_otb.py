"""OTB single-object tracking sequences (Wu, Lim & Yang, "Object tracking benchmark", PAMI
2015): ``img/%04d.jpg`` and ``groundtruth_rect.txt``."""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinetrack.datasets._synthetic import _ImageFrames

__all__ = ["OtbSequence", "read_otb"]


@dataclass(frozen=True, kw_only=True, eq=False)
class OtbSequence:
    """An OTB sequence.

    Attributes
    ----------
    name : str
    frames : sequence of ndarray, shape (H, W, 3), uint8
        Read on access.
    boxes : ndarray, shape (T, 4)
        Ground truth ``(x, y, w, h)``, converted from OTB's 1-based pixel coordinates to
        Kinetrack's 0-based ones (x and y minus 1).
    """

    name: str
    frames: Sequence[np.ndarray]
    boxes: np.ndarray


def read_otb(folder: str | os.PathLike[str]) -> OtbSequence:
    """Read an OTB sequence folder.

    Raises
    ------
    FileNotFoundError
        If ``img/`` or ``groundtruth_rect.txt`` is missing.
    ValueError
        If the ground truth is malformed or its length differs from the number of images.
    """
    folder = Path(folder)
    truth_path, images = folder / "groundtruth_rect.txt", folder / "img"
    if not truth_path.is_file() or not images.is_dir():
        raise FileNotFoundError(f"{folder} is not an OTB sequence: it needs img/ and groundtruth_rect.txt")
    rows = []
    for number, line in enumerate(truth_path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        values = [v for v in re.split(r"[,\s]+", line.strip()) if v]
        if len(values) != 4:
            raise ValueError(f"{truth_path}, line {number}: expected x, y, w, h; got {line!r}")
        rows.append([float(v) for v in values])
    boxes = np.array(rows).reshape(-1, 4)
    boxes[:, :2] -= 1.0
    paths = sorted(p for p in images.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))
    if len(paths) != len(boxes):
        raise ValueError(f"{folder}: {len(paths)} images but {len(boxes)} ground-truth boxes")
    return OtbSequence(name=folder.name, frames=_ImageFrames(paths), boxes=boxes)
