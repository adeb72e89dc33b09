"""MOTChallenge text tables: ``frame,id,x,y,w,h,conf,...`` (Milan et al., "MOT16: A
Benchmark for Multi-Object Tracking", 2016, section 3.3)."""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinetrack._files import atomic_path

__all__ = ["MotRecords", "read_mot", "write_mot"]

_FIXED_COLUMNS = 7  # frame, id, x, y, w, h, conf


@dataclass(frozen=True, kw_only=True, eq=False)
class MotRecords:
    """Rows of a MOTChallenge file, column by column.

    Attributes
    ----------
    frames : ndarray, shape (N,), int64
        **0-based** frame index (files are 1-based; :func:`read_mot` converts).
    ids : ndarray, shape (N,), int64
        Track or object identity; -1 for detections.
    boxes : ndarray, shape (N, 4), float64
        ``(x, y, w, h)``, top-left corner.
    scores : ndarray, shape (N,), float64
        The 7th column: detection confidence, or the "consider" flag of ground truth.
    extra : ndarray, shape (N, E), float64
        Columns 8 onwards as they stand in the file: ``x, y, z`` world coordinates (-1) in
        MOT15, ``class, visibility`` in MOT16/17 ground truth. Their meaning depends on the
        benchmark, so they are kept, not interpreted.
    """

    frames: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray
    scores: np.ndarray
    extra: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.frames)
        for name, shape in (("ids", (n,)), ("boxes", (n, 4)), ("scores", (n,))):
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} must have shape {shape}; got {getattr(self, name).shape}")
        if self.extra.ndim != 2 or self.extra.shape[0] != n:
            raise ValueError(f"extra must have shape ({n}, E); got {self.extra.shape}")

    @classmethod
    def from_arrays(
        cls,
        frames: np.ndarray,
        ids: np.ndarray,
        boxes: np.ndarray,
        scores: np.ndarray | None = None,
        extra: np.ndarray | None = None,
    ) -> MotRecords:
        """Build records from array-likes; ``scores`` default to 1, ``extra`` to no column."""
        frames = np.asarray(frames, dtype=np.int64).reshape(-1)
        n = len(frames)
        return cls(
            frames=frames,
            ids=np.asarray(ids, dtype=np.int64).reshape(-1),
            boxes=np.asarray(boxes, dtype=np.float64).reshape(n, 4),
            scores=np.ones(n) if scores is None else np.asarray(scores, dtype=np.float64).reshape(-1),
            extra=np.zeros((n, 0)) if extra is None else np.asarray(extra, dtype=np.float64).reshape(n, -1),
        )

    def __len__(self) -> int:
        return len(self.frames)

    def select(self, rows: np.ndarray) -> MotRecords:
        """The records at ``rows`` (a boolean mask or an index array)."""
        return MotRecords(
            frames=self.frames[rows],
            ids=self.ids[rows],
            boxes=self.boxes[rows],
            scores=self.scores[rows],
            extra=self.extra[rows],
        )

    def at_frame(self, frame: int) -> MotRecords:
        """The records of one (0-based) frame."""
        return self.select(self.frames == frame)


def read_mot(path: str | os.PathLike[str], *, strict: bool = False) -> MotRecords:
    """Read a MOTChallenge ``gt.txt``, ``det.txt`` or tracker result file.

    Parameters
    ----------
    path : path-like
        Comma-separated rows ``frame, id, x, y, w, h, conf[, ...]`` with 1-based frames.
    strict : bool
        Also require what an online tracker needs of a detection file: frame numbers that
        never decrease, and boxes with finite, positive width and height. (Ground-truth files
        of MOT16 and later are sorted by identity, so this is off by default.)

    Returns
    -------
    MotRecords
        With 0-based ``frames``, sorted by frame then id.

    Raises
    ------
    FileNotFoundError, ValueError
        For a missing file, or a row with fewer than 7 columns, non-numbers, a frame below 1,
        or rows of unequal length.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"MOT file not found: {path}")
    text = path.read_text()
    lines = [line for line in text.splitlines() if line.strip()]
    if not lines:
        return MotRecords.from_arrays(np.zeros(0), np.zeros(0), np.zeros((0, 4)))
    try:
        table = np.loadtxt(io.StringIO("\n".join(lines)), delimiter=",", ndmin=2, dtype=np.float64)
    except ValueError as error:
        raise ValueError(f"{path} is not a MOTChallenge table: {error}") from None
    if table.shape[1] < _FIXED_COLUMNS:
        raise ValueError(f"{path}: rows need at least {_FIXED_COLUMNS} columns (frame,id,x,y,w,h,conf); got {table.shape[1]}")
    if (table[:, 0] < 1).any() or (table[:, 0] != np.round(table[:, 0])).any():
        raise ValueError(f"{path}: frame numbers must be whole numbers from 1")
    if strict:
        lines = [i + 1 for i, line in enumerate(text.splitlines()) if line.strip()]
        back = np.flatnonzero(np.diff(table[:, 0]) < 0)
        if len(back):
            i = int(back[0]) + 1
            raise ValueError(f"{path}, line {lines[i]}: frame {int(table[i, 0])} comes after frame {int(table[i - 1, 0])}; rows must be in frame order")
        bad = np.flatnonzero(~np.isfinite(table[:, 2:6]).all(axis=1) | (table[:, 4] <= 0) | (table[:, 5] <= 0))
        if len(bad):
            i = int(bad[0])
            raise ValueError(f"{path}, line {lines[i]}: box {table[i, 2:6].tolist()} must have finite, positive width and height")
    order = np.lexsort((table[:, 1], table[:, 0]))
    table = table[order]
    return MotRecords(
        frames=table[:, 0].astype(np.int64) - 1,
        ids=table[:, 1].astype(np.int64),
        boxes=table[:, 2:6].copy(),
        scores=table[:, 6].copy(),
        extra=table[:, _FIXED_COLUMNS:].copy(),
    )


def _format(value: float) -> str:
    if value == int(value) and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.10g}"


def write_mot(path: str | os.PathLike[str], records: MotRecords) -> Path:
    """Write ``records`` as a MOTChallenge file (1-based frames), atomically.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "gt.txt"
    >>> rec = MotRecords.from_arrays([0, 1], [7, 7], [[1, 2, 3, 4], [2.5, 2, 3, 4]])
    >>> print(write_mot(path, rec).read_text(), end="")
    1,7,1,2,3,4,1
    2,7,2.5,2,3,4,1
    >>> read_mot(path).frames
    array([0, 1])
    """
    if not isinstance(records, MotRecords):
        raise TypeError(f"records must be MotRecords; got {type(records).__name__}")
    rows = []
    for i in range(len(records)):
        values = [
            str(int(records.frames[i]) + 1),
            str(int(records.ids[i])),
            *(_format(v) for v in records.boxes[i]),
            _format(records.scores[i]),
            *(_format(v) for v in records.extra[i]),
        ]
        rows.append(",".join(values))
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text("".join(row + "\n" for row in rows))
    return path
