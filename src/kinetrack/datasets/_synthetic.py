"""Ground truth of a synthetic scene, and the folder layout :func:`kinetrack.synth.save` writes.

Layout of a scene folder::

    frames/00000.png ...   RGB frames
    video.mp4              the same frames (optional)
    gt/gt.txt              MOTChallenge ground truth: frame,id,x,y,w,h,1,class=1,visibility
    masks/00000.png ...    label images: 0 background, object id elsewhere (visible pixels)
    flow/00000.flo ...     true flow t -> t+1 (Middlebury .flo), one file fewer than frames
    truth.json             scene configuration, seed, homographies, boxes, visibility,
                           identities, motion start and first-visible frames
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, overload

import numpy as np

from kinetrack._files import atomic_path
from kinetrack.datasets._flo import read_flo, write_flo
from kinetrack.datasets._mot import MotRecords, write_mot
from kinetrack.video import VideoWriter, read_image, write_image

__all__ = ["DenseTruth", "GroundTruth", "RecordedScene", "read_synthetic", "write_synthetic"]

TRUTH_FORMAT = "kinetrack-synthetic-scene"
TRUTH_VERSION = 1
FRAME_PATTERN = "{:05d}.png"
FLOW_PATTERN = "{:05d}.flo"


class DenseTruth(Protocol):
    """Per-frame dense fields, computed or read on demand (they are too large to keep)."""

    def flow(self, t: int) -> np.ndarray: ...

    def labels(self, t: int) -> np.ndarray: ...


@dataclass(frozen=True, kw_only=True, eq=False)
class GroundTruth:
    """Complete ground truth of a synthetic scene of T frames and K objects.

    Attributes
    ----------
    size : tuple of int
        ``(width, height)``.
    homographies : ndarray, shape (T, 3, 3), float64
        ``H_t`` maps the ground plane into frame t (``H_0`` is the identity: the plane's
        coordinates are those of frame 0).
    boxes : ndarray, shape (T, K, 4), float64
        ``(x, y, w, h)`` of each object's whole silhouette clipped to the frame (occluded
        parts included, as MOTChallenge ground truth); NaN when the object is out of view.
    visibility : ndarray, shape (T, K), float64
        Fraction of each object's silhouette that is visible in the frame (not occluded, not
        out of view).
    ids : ndarray, shape (K,), int64
        Object identities, 1-based; the value of the object's pixels in :meth:`labels`.
    start_frames : ndarray, shape (K,), int64
        Object k is still in frames ``0 .. start_frames[k]`` and moves afterwards, so
        ``flow(start_frames[k])`` is the first flow field in which it moves. 0 for objects that
        move from the start (those entering the view).
    first_visible : ndarray, shape (K,), int64
        First frame in which object k is at least partly in view; -1 if never.
    """

    size: tuple[int, int]
    homographies: np.ndarray
    boxes: np.ndarray
    visibility: np.ndarray
    ids: np.ndarray
    start_frames: np.ndarray
    first_visible: np.ndarray
    dense: DenseTruth

    def __post_init__(self) -> None:
        t, k = self.visibility.shape
        expected = {"homographies": (t, 3, 3), "boxes": (t, k, 4), "ids": (k,), "start_frames": (k,), "first_visible": (k,)}
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"{name} must have shape {shape}; got {getattr(self, name).shape}")

    @property
    def n_frames(self) -> int:
        return self.visibility.shape[0]

    @property
    def n_objects(self) -> int:
        return self.visibility.shape[1]

    @property
    def onsets(self) -> np.ndarray:
        """Frame from which each object is both moving and in view: the change a detector
        should find. ``flow(onsets[k])`` is the first field showing object k move."""
        return np.where(self.first_visible < 0, -1, np.maximum(self.start_frames, self.first_visible))

    def flow(self, t: int) -> np.ndarray:
        """True flow from frame ``t`` to ``t + 1``, shape (H, W, 2), float32.

        Every pixel has the motion of the surface it shows, background and objects alike
        (also when the point leaves the view). NaN where that surface is hidden by another
        surface in frame ``t + 1``: there the point has no correspondence.
        """
        if not 0 <= t < self.n_frames - 1:
            raise IndexError(f"t must be in [0, {self.n_frames - 2}] for flow; got {t}")
        return self.dense.flow(t)

    def labels(self, t: int) -> np.ndarray:
        """Label image of frame ``t``, shape (H, W), uint8: 0 background, ``ids[k]`` where
        object k is visible."""
        if not 0 <= t < self.n_frames:
            raise IndexError(f"t must be in [0, {self.n_frames - 1}]; got {t}")
        return self.dense.labels(t)

    def masks(self, t: int) -> np.ndarray:
        """Visible masks of frame ``t``, shape (K, H, W), bool (``labels(t) == ids[k]``)."""
        return self.labels(t)[None] == self.ids[:, None, None].astype(np.uint8)

    def to_mot(self) -> MotRecords:
        """The boxes as MOTChallenge ground-truth rows (class 1, visibility), in-view only."""
        frames, objects = np.nonzero(~np.isnan(self.boxes[..., 0]))
        return MotRecords.from_arrays(
            frames,
            self.ids[objects],
            self.boxes[frames, objects],
            np.ones(len(frames)),
            np.column_stack([np.ones(len(frames)), self.visibility[frames, objects]]),
        )

    def to_json(self) -> dict[str, Any]:
        """The non-dense truth as JSON-ready lists (floats kept exact; NaN as null)."""

        def listed(array: np.ndarray) -> Any:
            return np.where(np.isnan(array), None, array).tolist() if array.dtype.kind == "f" else array.tolist()

        return {
            "size": list(self.size),
            "homographies": listed(self.homographies),
            "boxes": listed(self.boxes),
            "visibility": listed(self.visibility),
            "ids": listed(self.ids),
            "start_frames": listed(self.start_frames),
            "first_visible": listed(self.first_visible),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any], dense: DenseTruth) -> GroundTruth:
        """Inverse of :meth:`to_json`."""

        def floats(value: Any) -> np.ndarray:
            return np.array(value, dtype=object).astype(np.float64)  # null -> nan

        n_objects = len(data["ids"])
        n_frames = len(data["homographies"])
        return cls(
            size=(int(data["size"][0]), int(data["size"][1])),
            homographies=floats(data["homographies"]).reshape(n_frames, 3, 3),
            boxes=floats(data["boxes"]).reshape(n_frames, n_objects, 4),
            visibility=floats(data["visibility"]).reshape(n_frames, n_objects),
            ids=np.array(data["ids"], dtype=np.int64).reshape(n_objects),
            start_frames=np.array(data["start_frames"], dtype=np.int64).reshape(n_objects),
            first_visible=np.array(data["first_visible"], dtype=np.int64).reshape(n_objects),
            dense=dense,
        )


class _ImageFrames(Sequence[np.ndarray]):
    """Images read from files on access: RGB frames, or one-channel label images with
    ``colour=False``."""

    def __init__(self, paths: list[Path], *, colour: bool = True) -> None:
        self._paths = paths
        self._colour = colour

    def __len__(self) -> int:
        return len(self._paths)

    @overload
    def __getitem__(self, index: int) -> np.ndarray: ...

    @overload
    def __getitem__(self, index: slice) -> list[np.ndarray]: ...

    def __getitem__(self, index: int | slice) -> np.ndarray | list[np.ndarray]:
        if isinstance(index, slice):
            return [read_image(p, colour=self._colour) for p in self._paths[index]]
        return read_image(self._paths[index], colour=self._colour)


class _FolderDense:
    def __init__(self, folder: Path) -> None:
        self._folder = folder

    def flow(self, t: int) -> np.ndarray:
        return read_flo(self._folder / "flow" / FLOW_PATTERN.format(t))

    def labels(self, t: int) -> np.ndarray:
        return read_image(self._folder / "masks" / FRAME_PATTERN.format(t), colour=False)


@dataclass(frozen=True, kw_only=True, eq=False)
class RecordedScene:
    """A synthetic scene read back from a folder.

    Attributes
    ----------
    frames : sequence of ndarray, shape (H, W, 3), uint8
        Read from ``frames/`` on access.
    truth : GroundTruth
    config : dict
        The scene configuration as it was saved (``SceneConfig`` fields).
    seed : int
        The seed the scene was rendered with.
    fps : float
    """

    frames: Sequence[np.ndarray]
    truth: GroundTruth
    config: dict[str, Any]
    seed: int
    fps: float


def read_synthetic(folder: str | os.PathLike[str]) -> RecordedScene:
    """Read a scene folder written by :func:`kinetrack.synth.save`.

    Raises
    ------
    FileNotFoundError
        If the folder or its ``truth.json`` is missing.
    ValueError
        If ``truth.json`` is not a Kinetrack scene description, or frames are missing.
    """
    folder = Path(folder)
    meta_path = folder / "truth.json"
    if not meta_path.is_file():
        raise FileNotFoundError(f"{folder} is not a synthetic scene folder: {meta_path.name} is missing")
    meta = json.loads(meta_path.read_text())
    if meta.get("format") != TRUTH_FORMAT:
        raise ValueError(f"{meta_path} is not a Kinetrack synthetic scene (format {meta.get('format')!r})")
    if meta.get("version") != TRUTH_VERSION:
        raise ValueError(f"{meta_path}: version {meta.get('version')} is not supported (expected {TRUTH_VERSION})")
    truth = GroundTruth.from_json(meta["truth"], _FolderDense(folder))
    paths = [folder / "frames" / FRAME_PATTERN.format(t) for t in range(truth.n_frames)]
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise ValueError(f"{folder}: {len(missing)} frames are missing from frames/ (first: {missing[0]})")
    return RecordedScene(frames=_ImageFrames(paths), truth=truth, config=meta["config"], seed=int(meta["seed"]), fps=float(meta["fps"]))


def write_synthetic(
    folder: str | os.PathLike[str],
    frames: Sequence[np.ndarray],
    truth: GroundTruth,
    *,
    config: dict[str, Any],
    seed: int,
    fps: float,
    mp4: bool = False,
    flow: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write a scene and its ground truth in the folder format :func:`read_synthetic` reads
    (``frames/``, ``masks/``, ``flow/``, ``gt/gt.txt``, ``truth.json``, optional ``video.mp4``).

    Parameters
    ----------
    folder : path-like
        Created if missing.
    frames : sequence of ndarray, shape (H, W, 3), uint8
        ``truth.n_frames`` of them (read one at a time: a rendered scene's lazy frames).
    truth : GroundTruth
    config : dict
        The scene's settings, as JSON-able values (``dataclasses.asdict`` of a SceneConfig).
    seed : int
    fps : float
    mp4 : bool
        Also write the frames as ``video.mp4``.
    flow : bool
        Write the true flow fields (2.4 MB each at 640x480).
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame.

    Returns
    -------
    Path
        The folder. ``truth.json`` is written last, so a folder that has it is complete.
    """
    folder = Path(folder)
    n = truth.n_frames
    writer = VideoWriter(folder / "video.mp4", fps=fps) if mp4 else None
    try:
        for t in range(n):
            image = frames[t]
            write_image(folder / "frames" / FRAME_PATTERN.format(t), image)
            write_image(folder / "masks" / FRAME_PATTERN.format(t), truth.labels(t))
            if flow and t < n - 1:
                write_flo(folder / "flow" / FLOW_PATTERN.format(t), truth.flow(t))
            if writer is not None:
                writer.write(image)
            if progress is not None:
                progress(t + 1, n)
    finally:
        if writer is not None:
            writer.close()
    write_mot(folder / "gt" / "gt.txt", truth.to_mot())
    meta = {"format": TRUTH_FORMAT, "version": TRUTH_VERSION, "config": config, "seed": seed, "fps": fps, "truth": truth.to_json()}
    with atomic_path(folder / "truth.json") as tmp:
        tmp.write_text(json.dumps(meta))
    return folder
