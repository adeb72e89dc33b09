"""A multi-object tracker of boxes: Kalman prediction, gated association, birth and death.

It is SORT (Bewley, Ge, Ott, Ramos & Upcroft, "Simple online and realtime tracking", ICIP
2016): a constant-velocity Kalman filter on the box centre, area and aspect ratio, IoU cost,
global nearest neighbour, min 3 hits; by default a track also coasts through up to 5 frames
without a detection and, once confirmed, is reported again as soon as a detection takes it
(``TrackerConfig(max_age=1, keep_confirmed=False)`` is SORT's own setting).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from kinetrack.geometry import iou_matrix
from kinetrack.tracking._association import (
    ClusterTooLargeError,
    combine_associations,
    gate_threshold,
    gnn_assignment,
    greedy_assignment,
    jpda_weights,
)
from kinetrack.tracking._kalman import kalman_predict, kalman_update
from kinetrack.tracking._models import LinearGaussianModel

__all__ = ["MultiObjectTracker", "Track", "TrackerConfig", "box_model", "track_records"]

COSTS = ("iou", "mahalanobis")
ASSOCIATIONS = ("gnn", "greedy", "jpda")
# SORT's noise settings (sort.py, KalmanBoxTracker): measurement [cx, cy, area, aspect]
SORT_MEASUREMENT_VARIANCE = (1.0, 1.0, 10.0, 10.0)
SORT_PROCESS_VARIANCE = (1.0, 1.0, 1.0, 1.0, 1e-2, 1e-2, 1e-4)  # [cx, cy, s, r, vx, vy, vs]: SORT's Q (the identity, its rates' entries x 0.01, the area rate's x 1e-4)
SORT_INITIAL_VARIANCE = (10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4)
ASSOCIATION_RELATIVE_NOISE = 0.1  # detector noise per box side, as a fraction of the side
JPDA_DETECTED = 0.5  # a track counts as updated, a detection as explained, above this probability


def box_model() -> LinearGaussianModel:
    """SORT's box model: state ``[cx, cy, s, r, vcx, vcy, vs]`` (centre, area, aspect ratio
    w/h and the rates of the first three), constant velocity with ``dt = 1``; measurement
    ``[cx, cy, s, r]``."""
    F = np.eye(7)
    F[0, 4] = F[1, 5] = F[2, 6] = 1.0
    H = np.eye(4, 7)
    return LinearGaussianModel(F=F, Q=np.diag(SORT_PROCESS_VARIANCE), H=H, R=np.diag(SORT_MEASUREMENT_VARIANCE))


def _to_measurement(boxes: np.ndarray) -> np.ndarray:
    x, y, w, h = boxes.T
    return np.column_stack([x + w / 2, y + h / 2, w * h, w / h])


def _to_box(states: np.ndarray) -> np.ndarray:
    area = np.maximum(states[:, 2], 1e-9)
    w = np.sqrt(area * np.maximum(states[:, 3], 1e-9))
    h = area / w
    return np.column_stack([states[:, 0] - w / 2, states[:, 1] - h / 2, w, h])


@dataclass(frozen=True, kw_only=True)
class TrackerConfig:
    """Settings of :class:`MultiObjectTracker` (defaults: SORT's, but for ``max_age`` and
    ``keep_confirmed``; ``TrackerConfig(max_age=1, keep_confirmed=False)`` is SORT).

    Parameters
    ----------
    cost : {"iou", "mahalanobis"}
        ``1 - IoU`` of the predicted and detected boxes, or the squared Mahalanobis distance of
        the detection to the predicted measurement.
    association : {"gnn", "greedy", "jpda"}
        Hungarian assignment, greedy nearest neighbour, or joint probabilistic data
        association (every gated detection updates a track, weighted).
    min_iou : float
        IoU gate (cost "iou"). 0.3 is SORT's, for a detector's boxes of whole objects; the
        hybrid tracker of the pipeline's declared objects (:class:`HybridConfig`) gates
        at 0.05 because its measurements are residual regions, which cover a changing part of
        a mover: the same name, the same meaning, tuned to a different measurement.
    gate_probability : float
        Chi-square gate probability (cost "mahalanobis" and "jpda").
    min_hits : int
        Consecutive updates before a track is reported ("confirmed"). During the first
        ``min_hits`` frames every updated track is reported, as in SORT.
    max_age : int
        Frames without an update after which a track is deleted (SORT: 1). A track coasts on
        its prediction meanwhile, reported again when a detection takes it.
    keep_confirmed : bool
        A confirmed track stays confirmed through frames without a detection (it is reported
        whenever a detection updates it). False is SORT's rule: a missed frame resets the count
        of consecutive updates, so a walker the detector misses once is not reported for the
        next ``min_hits - 1`` frames.
    min_score : float
        Detections scoring below this are ignored.
    detection_probability, clutter_density : float
        P_D and lambda of JPDA; lambda counts false detections per unit of a track's
        innovation volume (the likelihoods are normalised by it).

    Notes
    -----
    ``max_age`` 5 and ``keep_confirmed`` (2026-12-21, ``python -m benchmarks tracking``): on
    TUD-Campus MOTA 64.9 %, IDF1 69.9 % against SORT's 63.2 %, 60.7 % (its settings here, and a
    separate re-implementation, score the same); on the synthetic MOT suite (crossing walkers,
    a detector missing 5-30 % of them) above SORT in every row, MOTA by 9-36 points, IDF1 by
    10-54. Coasting alone (max_age 2 or 3) fell below SORT's MOTA on TUD-Campus (62.95 %):
    SORT's rule then hides every re-found track for min_hits - 1 frames.
    """

    cost: Literal["iou", "mahalanobis"] = "iou"
    association: Literal["gnn", "greedy", "jpda"] = "gnn"
    min_iou: float = 0.3
    gate_probability: float = 0.99
    min_hits: int = 3
    max_age: int = 5
    keep_confirmed: bool = True
    min_score: float = 0.0
    detection_probability: float = 0.9
    clutter_density: float = 0.05

    def __post_init__(self) -> None:
        if self.cost not in COSTS:
            raise ValueError(f"cost must be one of {COSTS}; got {self.cost!r}")
        if self.association not in ASSOCIATIONS:
            raise ValueError(f"association must be one of {ASSOCIATIONS}; got {self.association!r}")
        if not 0 < self.min_iou <= 1:
            raise ValueError(f"min_iou must be in (0, 1]; got {self.min_iou!r}")
        for name in ("gate_probability", "detection_probability"):
            if not 0 < getattr(self, name) < 1 + (name == "detection_probability"):
                raise ValueError(f"{name} must be in (0, 1); got {getattr(self, name)!r}")
        for name in ("min_hits", "max_age"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 0):
                raise ValueError(f"{name} must be a non-negative int; got {value!r}")


@dataclass(frozen=True, kw_only=True)
class Track:
    """A track as reported after a frame.

    Attributes
    ----------
    id : int
        From this tracker's own counter, starting at 1.
    box : ndarray, shape (4,)
        ``(x, y, w, h)`` of the current state estimate.
    velocity : ndarray, shape (2,)
        Of the box centre, px per frame.
    state : {"tentative", "confirmed", "lost"}
        Confirmed: updated in this frame and reportable; lost: not updated in this frame.
    age : int
        Frames since birth.
    hits : int
        Updates received.
    time_since_update : int
    """

    id: int
    box: np.ndarray
    velocity: np.ndarray
    state: str
    age: int
    hits: int
    time_since_update: int


class MultiObjectTracker:
    """Track boxes over frames: ``update(boxes, scores) -> list[Track]``.

    Parameters
    ----------
    config : TrackerConfig, optional

    Examples
    --------
    >>> tracker = MultiObjectTracker()
    >>> for t in range(5):
    ...     tracks = tracker.update(np.array([[10.0 + 3 * t, 20, 30, 60], [200, 50, 40, 40]]))
    >>> sorted((track.id, track.state) for track in tracks)
    [(1, 'confirmed'), (2, 'confirmed')]
    >>> [track.state for track in tracker.update(np.zeros((0, 4)))]  # an empty frame: both coast
    ['lost', 'lost']
    """

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = TrackerConfig() if config is None else config
        self.model = box_model()
        self.frame_count = 0
        self.jpda_fallbacks = 0
        """Frames where a JPDA cluster was too large to enumerate and GNN was used instead."""
        self._next_id = 1
        n = self.model.dim_state
        self._x = np.zeros((0, n))
        self._P = np.zeros((0, n, n))
        self._ids = np.zeros(0, np.int64)
        self._age = np.zeros(0, np.int64)
        self._hits = np.zeros(0, np.int64)
        self._streak = np.zeros(0, np.int64)
        self._since = np.zeros(0, np.int64)
        self._confirmed = np.zeros(0, bool)  # reached min_hits consecutive updates once

    def __len__(self) -> int:
        return len(self._ids)

    def end_all(self) -> None:
        """End every live track (a scene change: what was tracked is gone); the ids of new
        tracks go on from the last one, so no id is reused.

        Examples
        --------
        >>> tracker = MultiObjectTracker(TrackerConfig(min_hits=0))
        >>> [t.id for t in tracker.update(np.array([[0, 0, 10, 10.0]]))]
        [1]
        >>> tracker.end_all()
        >>> [t.id for t in tracker.update(np.array([[0, 0, 10, 10.0]]))]
        [2]
        """
        alive = np.zeros(len(self._ids), bool)
        for name in ("_x", "_P", "_ids", "_age", "_hits", "_streak", "_since", "_confirmed"):
            setattr(self, name, getattr(self, name)[alive])

    def _check(self, boxes: np.ndarray, scores: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        boxes = np.asarray(boxes, dtype=np.float64)
        if boxes.ndim != 2 or boxes.shape[1] != 4:
            raise ValueError(f"boxes must have shape (N, 4) as (x, y, w, h); got {boxes.shape}")
        bad = ~np.isfinite(boxes).all(axis=1) | (boxes[:, 2] <= 0) | (boxes[:, 3] <= 0)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise ValueError(f"boxes row {row} must be finite with positive width and height; got {boxes[row].tolist()}")
        if scores is None:
            scores = np.ones(len(boxes))
        scores = np.asarray(scores, dtype=np.float64)
        if scores.shape != (len(boxes),):
            raise ValueError(f"scores must have shape ({len(boxes)},); got {scores.shape}")
        keep = scores >= self.config.min_score
        return boxes[keep], scores[keep], keep

    def update(self, boxes: np.ndarray, scores: np.ndarray | None = None, *, births: np.ndarray | None = None) -> list[Track]:
        """Advance one frame with its detections.

        Parameters
        ----------
        boxes : ndarray, shape (N, 4)
            ``(x, y, w, h)`` detections (N may be 0).
        scores : ndarray, shape (N,), optional
        births : ndarray, shape (N,), bool, optional
            Which detections may start a track when no track takes them (default: all);
            the others only update tracks.

        Returns
        -------
        list of Track
            Every live track, with its state; confirmed ones are what a tracker reports.
        """
        boxes, _, keep = self._check(boxes, scores)
        if births is not None:
            births = np.asarray(births, dtype=bool)
            if births.shape != keep.shape:
                raise ValueError(f"births must have shape {keep.shape} like boxes; got {births.shape}")
            births = births[keep]
        self.frame_count += 1
        # predict (SORT: an area that would go negative stops shrinking)
        shrinking = self._x[:, 2] + self._x[:, 6] <= 0
        self._x[shrinking, 6] = 0.0
        self._x, self._P = kalman_predict(self._x, self._P, self.model)
        self._age += 1
        self._streak[self._since > 0] = 0
        self._since += 1
        z = _to_measurement(boxes)
        unmatched = self._associate_and_update(boxes, z)
        for k in unmatched:  # births
            if births is None or births[k]:
                self._birth(z[k])
        return self._report()

    def _associate_and_update(self, boxes: np.ndarray, z: np.ndarray) -> np.ndarray:
        config, model = self.config, self.model
        n_tracks, n_dets = len(self._ids), len(boxes)
        if n_tracks == 0 or n_dets == 0:
            return np.arange(n_dets)
        H, R = model.H, model.R
        predicted = self._x @ H.T
        S = H @ self._P @ H.T + R
        nu = z[None, :, :] - predicted[:, None, :]
        # association model: detector noise grows with the box (SORT's R is tuned for IoU and
        # is far too small in area units), sigma = ASSOCIATION_RELATIVE_NOISE of each side
        w, h = _to_box(self._x)[:, 2:].T
        k = ASSOCIATION_RELATIVE_NOISE
        relative = np.stack([(k * w) ** 2, (k * h) ** 2, (2 * k * predicted[:, 2]) ** 2, (k * predicted[:, 3]) ** 2], axis=1)
        S_assoc = S + relative[:, :, None] * np.eye(4)
        d2 = np.einsum("tki,tki->tk", nu, np.linalg.solve(S_assoc[:, None], nu[..., None])[..., 0])
        inside = d2 <= gate_threshold(config.gate_probability, model.dim_measurement)
        if config.cost == "iou":
            overlap = iou_matrix(_to_box(self._x), boxes)
            cost, max_cost, gated = 1.0 - overlap, 1.0 - config.min_iou, overlap >= config.min_iou
        else:
            cost, max_cost, gated = d2, gate_threshold(config.gate_probability, model.dim_measurement), inside
        betas = None
        if config.association == "jpda":
            # likelihoods per unit of each track's innovation volume, so that clutter_density
            # is a rate per gate-sized region rather than per px^2 x area x aspect unit
            try:
                betas = jpda_weights(np.exp(-0.5 * d2), gated, detection_probability=config.detection_probability, clutter_density=config.clutter_density)
            except ClusterTooLargeError:
                self.jpda_fallbacks += 1  # too crowded to enumerate: this frame uses GNN
        if betas is not None:
            K = np.swapaxes(np.linalg.solve(S, H @ self._P), -1, -2)
            updated = betas[:, 0] <= JPDA_DETECTED
            for t in np.flatnonzero(updated):
                self._x[t], self._P[t] = combine_associations(self._x[t], self._P[t], nu[t], K[t], S[t], betas[t])
            self._mark_updated(updated)
            return np.flatnonzero(betas[:, 1:].max(axis=0, initial=0.0) < JPDA_DETECTED)
        assign = greedy_assignment if config.association == "greedy" else gnn_assignment
        result = assign(np.where(gated, cost, np.inf), max_cost=max_cost)
        tracks, dets = result.matches[:, 0], result.matches[:, 1]
        if len(tracks):
            update = kalman_update(self._x[tracks], self._P[tracks], z[dets], model)
            self._x[tracks], self._P[tracks] = update.x, update.P
        updated = np.zeros(n_tracks, bool)
        updated[tracks] = True
        self._mark_updated(updated)
        return result.unmatched_columns

    def _mark_updated(self, updated: np.ndarray) -> None:
        self._since[updated] = 0
        self._hits[updated] += 1
        self._streak[updated] += 1

    def _birth(self, z: np.ndarray) -> None:
        x = np.concatenate([z, np.zeros(3)])
        self._x = np.vstack([self._x, x])
        self._P = np.concatenate([self._P, np.diag(SORT_INITIAL_VARIANCE)[None]])
        self._ids = np.append(self._ids, self._next_id)
        self._next_id += 1
        self._age = np.append(self._age, 0)
        self._hits = np.append(self._hits, 1)
        self._streak = np.append(self._streak, 1)
        self._since = np.append(self._since, 0)
        self._confirmed = np.append(self._confirmed, False)

    def _report(self) -> list[Track]:
        config = self.config
        alive = self._since <= config.max_age
        for name in ("_x", "_P", "_ids", "_age", "_hits", "_streak", "_since", "_confirmed"):
            setattr(self, name, getattr(self, name)[alive])
        self._confirmed |= self._streak >= config.min_hits
        boxes = _to_box(self._x)
        out = []
        for i in range(len(self._ids)):
            if self._since[i] > 0:
                state = "lost"
            elif self._streak[i] >= config.min_hits or self.frame_count <= config.min_hits or (config.keep_confirmed and self._confirmed[i]):
                state = "confirmed"
            else:
                state = "tentative"
            out.append(Track(id=int(self._ids[i]), box=boxes[i], velocity=self._x[i, 4:6].copy(), state=state, age=int(self._age[i]), hits=int(self._hits[i]), time_since_update=int(self._since[i])))
        return out


def track_records(detections: Any, config: TrackerConfig | None = None) -> Any:
    """Run a :class:`MultiObjectTracker` over a table of detections (e.g. a MOTChallenge
    ``det.txt``) and return the confirmed tracks as a table of the same kind.

    Parameters
    ----------
    detections : kinetrack.datasets.MotRecords
        Boxes per (0-based) frame with their scores; ids are ignored. Any table with the same
        ``frames``, ``at_frame`` (giving ``boxes`` and ``scores``) and ``from_arrays`` will do
        (tracking knows no file format).
    config : TrackerConfig, optional

    Returns
    -------
    kinetrack.datasets.MotRecords
        One row per confirmed track and frame, with the track's id, score 1 (of the type of
        ``detections``).

    Examples
    --------
    >>> from kinetrack.datasets import MotRecords
    >>> dets = MotRecords.from_arrays(range(5), [-1] * 5, [[10.0 + 2 * t, 10, 20, 40] for t in range(5)])
    >>> tracks = track_records(dets)
    >>> tracks.frames.tolist(), sorted(set(tracks.ids.tolist()))
    ([0, 1, 2, 3, 4], [1])
    """
    if not all(hasattr(detections, name) for name in ("frames", "at_frame", "from_arrays")):
        raise TypeError(f"detections must be MotRecords; got {type(detections).__name__}")
    tracker = MultiObjectTracker(config)
    frames, ids, boxes = [], [], []
    last = int(detections.frames.max()) + 1 if len(detections) else 0
    for frame in range(last):
        current = detections.at_frame(frame)
        for track in tracker.update(current.boxes, current.scores):
            if track.state == "confirmed":
                frames.append(frame)
                ids.append(track.id)
                boxes.append(track.box)
    return type(detections).from_arrays(frames, ids, np.reshape(boxes, (-1, 4)))
