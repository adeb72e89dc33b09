"""A hybrid tracker of a detector's objects: a Kalman box tracker fed with the detector's
regions, and a mean-shift appearance model that measures an object when its region is gone (it
stopped, or is hard to see in the flow). The pipeline follows its declared objects with it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinetrack.geometry import iou_matrix
from kinetrack.tracking._appearance import MeanShiftConfig, MeanShiftTracker
from kinetrack.tracking._tracker import MultiObjectTracker, TrackerConfig

__all__ = ["HybridConfig", "HybridTracker", "TrackedObject"]

@dataclass(frozen=True, kw_only=True)
class HybridConfig:
    """The settings of a :class:`HybridTracker` (Kalman box state + mean-shift appearance).

    Parameters
    ----------
    min_iou : float
        Gate: a detector region updates a track only if its box overlaps the track's predicted
        box by at least this IoU (global nearest neighbour on ``1 - IoU`` inside the gate). Loose
        by default: the residual region of a walking person covers a changing part of them
        (on OpenCV's vtest.avi, 0.05 instead of 0.2 gave 83 instead of 237 tracks in 300 frames).
        :class:`kinetrack.tracking.TrackerConfig` keeps SORT's 0.3, for detectors' whole-object
        boxes.
    min_similarity : float
        Bhattacharyya coefficient below which the mean-shift appearance match is rejected.
    max_age : int
        Frames a track may go without any measurement (region or appearance) before it ends.
    max_appearance_frames : int
        Consecutive frames that mean shift alone may measure a track (no residual region);
        then only its Kalman prediction coasts, for ``max_age`` frames.
    bins : int
        Colour histogram bins per RGB channel of the mean-shift model.
    """

    min_iou: float = 0.05
    min_similarity: float = 0.6
    max_age: int = 20
    max_appearance_frames: int = 30
    bins: int = 16

    def __post_init__(self) -> None:
        if not 0 < self.min_iou <= 1:
            raise ValueError(f"min_iou must be in (0, 1]; got {self.min_iou!r}")
        if not 0 <= self.min_similarity <= 1:
            raise ValueError(f"min_similarity must be in [0, 1]; got {self.min_similarity!r}")
        if not (isinstance(self.max_age, int) and self.max_age >= 0):
            raise ValueError(f"max_age must be a non-negative int; got {self.max_age!r}")
        if not (isinstance(self.max_appearance_frames, int) and self.max_appearance_frames >= 0):
            raise ValueError(f"max_appearance_frames must be a non-negative int; got {self.max_appearance_frames!r}")
        if not (isinstance(self.bins, int) and 2 <= self.bins <= 64):
            raise ValueError(f"bins must be an int in [2, 64]; got {self.bins!r}")


MIN_BOX_PX = 4.0  # a box narrower than this (after clipping to the frame) is not measured


@dataclass(frozen=True, kw_only=True)
class TrackedObject:
    """One object as the pipeline reports it after a frame.

    Attributes
    ----------
    id : int
        1-based, in order of birth.
    box : ndarray, shape (4,)
        ``(x, y, w, h)`` of the Kalman state after this frame's update.
    source : {"region", "appearance"}
        What measured it in this frame: the detector's residual region, or mean shift.
    similarity : float
        Bhattacharyya coefficient of the appearance match (1 when measured by a region).
    new : bool
        Born in this frame.
    """

    id: int
    box: np.ndarray
    source: str
    similarity: float
    new: bool = False


def _clip(box: np.ndarray, width: int, height: int) -> np.ndarray | None:
    x0, y0 = max(box[0], 0.0), max(box[1], 0.0)
    x1, y1 = min(box[0] + box[2], width), min(box[1] + box[3], height)
    if x1 - x0 < MIN_BOX_PX or y1 - y0 < MIN_BOX_PX:
        return None
    return np.array([x0, y0, x1 - x0, y1 - y0])


class HybridTracker:
    """Tracks of a detector's objects, one ``update`` per frame: boxes by a Kalman filter,
    appearance where the detector loses them.

    Each frame, the detector's regions of declared objects are the measurements of a
    :class:`kinetrack.tracking.MultiObjectTracker` (constant-velocity Kalman filter on the box,
    IoU gate, global nearest neighbour). A live track that no region measures is searched by
    its :class:`kinetrack.tracking.MeanShiftTracker` from the Kalman prediction; a match above
    ``min_similarity`` measures it instead. A track without any measurement for ``max_age``
    frames ends, and appearance alone keeps a track for at most ``max_appearance_frames``
    (a colour model drifts onto the background in the end). New tracks are born only from
    declarations that no track explains, so every track starts with a declaration.

    The pipeline's tracker of declared objects (:class:`kinetrack.pipeline.StreamingPass`),
    whose regions cover a changing part of a mover, hence the loose IoU gate of
    :class:`HybridConfig`.

    Parameters
    ----------
    config : HybridConfig, optional

    Examples
    --------
    >>> image = np.zeros((120, 160, 3), np.uint8)
    >>> tracker = HybridTracker()
    >>> [(t.id, t.source) for t in tracker.update(image, np.array([[20.0, 30, 24, 16]]))]
    [(1, 'region')]
    >>> [(t.id, t.box.round().tolist()) for t in tracker.update(image, np.array([[22.0, 30, 24, 16]]))]
    [(1, [22.0, 30.0, 24.0, 16.0])]
    """

    def __init__(self, config: HybridConfig | None = None) -> None:
        if config is not None and not isinstance(config, HybridConfig):
            raise TypeError(f"config must be a HybridConfig; got {type(config).__name__}")
        self.config = HybridConfig() if config is None else config
        self._tracker = MultiObjectTracker(TrackerConfig(min_iou=self.config.min_iou, min_hits=0, max_age=self.config.max_age))
        self._appearance: dict[int, MeanShiftTracker] = {}
        self._predicted: dict[int, np.ndarray] = {}
        self._without_region: dict[int, int] = {}  # consecutive frames measured by appearance only

    def end_all(self) -> None:
        """End every track and its appearance model (a scene change); ids go on."""
        self._tracker.end_all()
        self._appearance.clear()
        self._predicted.clear()
        self._without_region.clear()

    def update(self, image: np.ndarray, regions: np.ndarray, new: np.ndarray | None = None) -> list[TrackedObject]:
        """Advance one frame.

        Parameters
        ----------
        image : ndarray, shape (H, W, 3), uint8
            The frame (RGB), for the appearance models.
        regions : ndarray, shape (R, 4)
            Boxes of the detector's regions of declared objects in this frame.
        new : ndarray, shape (R,), bool, optional
            Which regions were declared in this frame: only they may start a track (default:
            all). A region of an object declared earlier whose track has ended updates nothing.

        Returns
        -------
        list of TrackedObject
            The tracks measured in this frame.
        """
        height, width = image.shape[:2]
        regions = np.asarray(regions, dtype=np.float64).reshape(-1, 4)
        new = np.ones(len(regions), bool) if new is None else np.asarray(new, dtype=bool).reshape(len(regions))
        usable = np.isfinite(regions).all(axis=1) & (regions[:, 2] > 0) & (regions[:, 3] > 0)
        regions, new = regions[usable], new[usable]
        measurements = [regions]
        similarity: dict[int, float] = {}
        if self._predicted:
            ids = list(self._predicted)
            predicted = np.array([self._predicted[i] for i in ids])
            overlap = iou_matrix(predicted, regions) if len(regions) else np.zeros((len(ids), 0))
            for row, track_id in enumerate(ids):
                if overlap.shape[1] and overlap[row].max() >= self.config.min_iou:
                    continue  # a region will measure it
                box = _clip(predicted[row], width, height)
                tracker = self._appearance.get(track_id)
                if box is None or tracker is None or self._without_region.get(track_id, 0) >= self.config.max_appearance_frames:
                    continue
                tracker.reposition(box)
                state = tracker.update(image)
                if state.similarity >= self.config.min_similarity and not state.lost:
                    measurements.append(state.box[None])
                    similarity[len(np.concatenate(measurements)) - 1] = state.similarity
        boxes = np.concatenate(measurements)
        births = np.zeros(len(boxes), bool)
        births[: len(regions)] = new
        tracks = self._tracker.update(boxes, births=births)
        out = []
        self._predicted = {}
        alive = set()
        for track in tracks:
            alive.add(track.id)
            # the next frame's prediction: constant velocity on the centre
            self._predicted[track.id] = track.box + np.array([track.velocity[0], track.velocity[1], 0.0, 0.0])
            if track.time_since_update > 0:
                continue
            box = _clip(track.box, width, height)
            if box is None:
                continue
            match = int(np.argmax(iou_matrix(track.box[None], boxes)[0])) if len(boxes) else -1
            from_appearance = match in similarity
            self._without_region[track.id] = self._without_region.get(track.id, 0) + 1 if from_appearance else 0
            if track.id not in self._appearance:
                self._appearance[track.id] = MeanShiftTracker(MeanShiftConfig(bins=(self.config.bins,) * 3))
                self._appearance[track.id].start(image, tuple(box))
            out.append(TrackedObject(id=track.id, box=track.box.copy(), source="appearance" if from_appearance else "region", similarity=similarity.get(match, 1.0), new=track.age == 0))
        for track_id in list(self._appearance):
            if track_id not in alive:
                del self._appearance[track_id]
                self._without_region.pop(track_id, None)
        return out
