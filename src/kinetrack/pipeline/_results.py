"""What a run produces: its events and its result (apart from the run, so that scoring and
the writers need not import the loop)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from kinetrack.datasets import MotRecords
from kinetrack.mapping import OccupancyMap
from kinetrack.pipeline._config import PipelineConfig
from kinetrack.pipeline._stabilize import Anchor
from kinetrack.video import FrameProblem

__all__ = ["Event", "RunResult"]


@dataclass(frozen=True, kw_only=True)
class Event:
    """A declaration as the run records it.

    Attributes
    ----------
    frame : int
        Index of the frame in the source at which the object was declared.
    time : float
        Seconds from the start.
    change_frame : int
        Estimated frame (source index) at which it started to move.
    box : ndarray, shape (4,)
    log_likelihood_ratio : float
    area : int
        Pixels of its mask.
    mask : str
        The mask PNG, relative to the run's folder.
    track : int or None
        The track it started or updated.
    """

    frame: int
    time: float
    change_frame: int
    box: np.ndarray
    log_likelihood_ratio: float
    area: int
    mask: str
    track: int | None

    def to_json(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["box"] = [round(float(v), 2) for v in self.box]
        return out


@dataclass(frozen=True, kw_only=True, eq=False)
class RunResult:
    """What a run produced (its files are in ``out_dir``).

    Attributes
    ----------
    out_dir : Path
    source : str
    config : PipelineConfig
        The run's, with the map's scale set for the video (:meth:`MapConfig.for_width`).
    frames : int
        Frames processed.
    frame_indices : ndarray, shape (T,)
        Source index of each processed frame (corrupt frames skipped leave gaps).
    size : (int, int)
    fps : float
        The source's frame rate.
    throughput : float
        Frames processed per second of wall time, outputs included.
    events : list of Event
        Declarations of new objects; a declaration that a live track explains (the detector
        lost the object's residual and found it again) re-acquires that track instead and is
        only counted (``run.json``: ``reacquisitions``).
    tracks : MotRecords
        Every measured track box (0-based frames).
    homographies : ndarray, shape (T, 3, 3)
        Estimated background chain from the anchor frame into each processed frame
        (:class:`kinetrack.pipeline.PlaneChain`: frame 0, re-anchored where the chain
        degenerates or the scene changes).
    occupancy : OccupancyMap or None
        The map of where tracked objects were, in plane units (``config.mapping.pixels_per_unit``, set for the video's width), on
        the image plane of the anchor ``map_frames[0]``: of the runs between anchors, the one
        with the most samples.
    timings : dict
        Seconds per stage.
    files : dict
        Name to path of each file written.
    problems : list of FrameProblem
        Frames the source could not deliver.
    scores : dict
        Against ground truth, when the run was given it.
    anchors : list of Anchor
        The reference planes of the chain (source frame indices and why).
    map_frames : (int, int)
        First (the anchor) and last source frame of the map's samples.
    reacquisitions : int
        Declarations that a live track explained (``run.json``: ``reacquisitions``).
    """

    out_dir: Path
    source: str
    config: PipelineConfig
    frames: int
    frame_indices: np.ndarray
    size: tuple[int, int]
    fps: float
    throughput: float
    events: list[Event]
    tracks: MotRecords
    homographies: np.ndarray
    occupancy: OccupancyMap | None
    timings: dict[str, float]
    files: dict[str, Path]
    problems: list[FrameProblem] = field(default_factory=list)
    scores: dict[str, float] = field(default_factory=dict)
    anchors: list[Anchor] = field(default_factory=list)
    map_frames: tuple[int, int] = (0, 0)
    reacquisitions: int = 0
