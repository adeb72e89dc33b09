"""The per-frame computation of a run, as a stage that yields one record per frame: detection,
the stabilised plane's chain and the tracks, with the rule that tells a new object from a
tracked one found again. :class:`kinetrack.pipeline.Pipeline` writes a run's files from these
records; :mod:`kinetrack.live` emits events from them as they come."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from kinetrack.detection import Declaration, DetectorState, MinimumDelayDetector
from kinetrack.geometry import iou_matrix
from kinetrack.pipeline._config import PipelineConfig
from kinetrack.pipeline._stabilize import PlaneChain
from kinetrack.tracking import HybridTracker, TrackedObject

__all__ = ["FrameRecord", "NewObject", "StreamingPass"]


@dataclass(frozen=True, kw_only=True)
class NewObject:
    """A declaration of an object that no live track explains: a new object.

    Attributes
    ----------
    declaration : Declaration
        The detector's (box and mask in full-resolution pixels of this frame).
    track : int or None
        The track it started (None if the tracker could not measure its box).
    """

    declaration: Declaration
    track: int | None


@dataclass(frozen=True, kw_only=True, eq=False)
class FrameRecord:
    """What one frame of the pass produced.

    Attributes
    ----------
    index : int
        The frame's index in the source.
    state : DetectorState
        The detector's report.
    chain : ndarray, shape (3, 3)
        Homography from the plane's anchor frame into this frame (:class:`PlaneChain`).
    reanchored : bool
        The chain restarted at this frame (a scene change, or the chain degenerated): what
        lives on the plane (the map) starts again.
    tracks : list of TrackedObject
        Every live track after this frame.
    new_objects : list of NewObject
        The declarations of new objects, in the detector's order.
    reacquired : int
        Declarations that a live track explains (the detector lost the object's residual and
        found it again): not new objects.
    statistic : float
        The detection statistic: the largest log Lambda among candidates and declarations.
    seconds : dict
        Seconds this frame spent in detection and tracking.
    """

    index: int
    state: DetectorState
    chain: np.ndarray
    reanchored: bool
    tracks: list[TrackedObject]
    new_objects: list[NewObject]
    reacquired: int
    statistic: float
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def boxes(self) -> np.ndarray:
        """``(K, 4)`` boxes ``(x, y, w, h)`` of :attr:`tracks`."""
        return np.array([t.box for t in self.tracks]).reshape(-1, 4)


class StreamingPass:
    """The pass of :class:`kinetrack.pipeline.Pipeline` one frame at a time: minimum-delay
    detection (:class:`kinetrack.detection.MinimumDelayDetector`), the chain of background
    homographies into the stabilised plane (:class:`PlaneChain`; a scene change re-anchors it
    and ends every track), the tracks (:class:`kinetrack.tracking.HybridTracker`), and the rule that a declaration
    overlapping a track older than this frame re-acquires it rather than being a new object.
    Memory is the detector's and the tracker's, bounded whatever the length of the video.

    Parameters
    ----------
    config : PipelineConfig
    size : (int, int)
        ``(width, height)`` of the frames.
    ignore : ndarray, shape (H, W), bool, optional
        Where nothing is declared (:class:`kinetrack.detection.MinimumDelayDetector`).

    Examples
    --------
    >>> from kinetrack.synth import SceneConfig, render
    >>> video = render(SceneConfig(size=(160, 120), n_frames=14, n_objects=1, start_frames=(3,), rng=1))
    >>> stage = StreamingPass(PipelineConfig(), (160, 120))
    >>> records = [stage.step(frame, t) for t, frame in enumerate(video.frames)]
    >>> [(r.index, r.new_objects[0].track) for r in records if r.new_objects]
    [(6, 1)]
    """

    def __init__(self, config: PipelineConfig, size: tuple[int, int], *, ignore: np.ndarray | None = None) -> None:
        if not isinstance(config, PipelineConfig):
            raise TypeError(f"config must be a PipelineConfig; got {type(config).__name__}")
        self.config = config
        self.size = size
        self.detector = MinimumDelayDetector(config.detector, ignore=ignore)
        self.tracker = HybridTracker(config.tracking)
        self.chain: PlaneChain | None = None

    def step(self, image: np.ndarray, index: int, *, elapsed: int = 1, upcoming: np.ndarray | None = None) -> FrameRecord:
        """Process the next frame (``index``: its index in the source).

        Parameters
        ----------
        image : ndarray, shape (H, W, 3) or (H, W)
            The frame, of ``size``.
        index : int
        elapsed : int
            Source frames since the previous frame given (more than 1 where a live reader
            dropped frames): the detector counts its frames so
            (:meth:`kinetrack.detection.MinimumDelayDetector.update`).
        upcoming : ndarray, optional
            The frame the next step will get, where the caller has it: the detector measures
            the motion to it on a worker thread meanwhile (same outputs).

        Returns
        -------
        FrameRecord
        """
        t0 = time.perf_counter()
        state = self.detector.update(image, elapsed=elapsed, upcoming=upcoming)
        reanchored = False
        if self.chain is None:
            self.chain = PlaneChain(self.size, index)
        elif state.scene_change or (state.background is not None and self.chain.update(state.background.H, index)):
            if state.scene_change:  # a cut: the frames before are of another scene
                self.chain.reanchor(index, "scene change")
                self.tracker.end_all()
            reanchored = True
        t1 = time.perf_counter()
        new = np.zeros(len(state.objects), bool)
        new[len(state.objects) - len(state.declarations) :] = True  # declared now: listed last
        tracked = self.tracker.update(image, state.objects, new)
        boxes = np.array([t.box for t in tracked]).reshape(-1, 4)
        new_objects, reacquired = [], 0
        for d in state.declarations:
            overlap = iou_matrix(d.box[None], boxes)[0] if len(boxes) else np.zeros(0)
            best = int(np.argmax(overlap)) if len(overlap) and overlap.max() > 0 else None
            if best is not None and not tracked[best].new:
                reacquired += 1  # a tracked object declared again: not a new object
                continue
            new_objects.append(NewObject(declaration=d, track=None if best is None else tracked[best].id))
        statistic = max([state.max_log_likelihood_ratio] + [d.log_likelihood_ratio for d in state.declarations])
        seconds = {"detection": t1 - t0, "tracking": time.perf_counter() - t1}
        return FrameRecord(index=index, state=state, chain=self.chain.H.copy(), reanchored=reanchored, tracks=tracked, new_objects=new_objects, reacquired=reacquired, statistic=statistic, seconds=seconds)
