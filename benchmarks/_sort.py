"""SORT (Bewley, Ge, Ott, Ramos & Upcroft, "Simple online and realtime tracking", ICIP 2016),
re-implemented as the peer of the tracking benchmark, with the reference implementation's
settings: a constant-velocity Kalman filter on ``[cx, cy, s, r, vcx, vcy, vs]`` (centre, area,
aspect ratio), R = diag(1, 1, 10, 10), P0 = diag(10, 10, 10, 10, 1e4, 1e4, 1e4), Q = diag(1, 1,
1, 1, 1e-2, 1e-2, 1e-4); the pairs above IoU 0.3 when each track and detection has at most
one, otherwise the Hungarian assignment on -IoU over all pairs, a match kept when its IoU is
>= 0.3; a track born from every unmatched detection, reported when updated in the frame
and after 3 consecutive hits (every updated track in the first 3 frames), deleted after
``max_age`` = 1 frames without a detection; the area's rate zeroed when it would make the area
negative. Written from the paper and the settings it publishes, independent of
``kinetrack.tracking`` (which is what it is compared against).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from kinetrack.datasets import MotRecords

F = np.eye(7)
F[0, 4] = F[1, 5] = F[2, 6] = 1.0
H = np.eye(4, 7)
R = np.diag([1.0, 1.0, 10.0, 10.0])
Q = np.diag([1.0, 1.0, 1.0, 1.0, 1e-2, 1e-2, 1e-4])
P0 = np.diag([10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4])


def _z(box: np.ndarray) -> np.ndarray:
    x, y, w, h = box
    return np.array([x + w / 2, y + h / 2, w * h, w / h])


def _box(x: np.ndarray) -> np.ndarray:
    w = np.sqrt(x[2] * x[3]) if x[2] * x[3] > 0 else np.nan
    h = x[2] / w
    return np.array([x[0] - w / 2, x[1] - h / 2, w, h])


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) IoU of (x, y, w, h) boxes."""
    ax0, ay0, ax1, ay1 = a[:, 0, None], a[:, 1, None], (a[:, 0] + a[:, 2])[:, None], (a[:, 1] + a[:, 3])[:, None]
    bx0, by0, bx1, by1 = b[None, :, 0], b[None, :, 1], (b[:, 0] + b[:, 2])[None], (b[:, 1] + b[:, 3])[None]
    inter = np.clip(np.minimum(ax1, bx1) - np.maximum(ax0, bx0), 0, None) * np.clip(np.minimum(ay1, by1) - np.maximum(ay0, by0), 0, None)
    union = a[:, 2:].prod(axis=1)[:, None] + b[:, 2:].prod(axis=1)[None] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


class _Track:
    def __init__(self, box: np.ndarray, track_id: int) -> None:
        self.x = np.concatenate([_z(box), np.zeros(3)])
        self.P = P0.copy()
        self.id = track_id
        self.hits = self.hit_streak = 1
        self.time_since_update = 0

    def predict(self) -> np.ndarray:
        if self.x[2] + self.x[6] <= 0:
            self.x[6] = 0.0
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q
        if self.time_since_update > 0:
            self.hit_streak = 0
        self.time_since_update += 1
        return _box(self.x)

    def update(self, box: np.ndarray) -> None:
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (_z(box) - H @ self.x)
        self.P = (np.eye(7) - K @ H) @ self.P
        self.time_since_update = 0
        self.hits += 1
        self.hit_streak += 1


class Sort:
    """``update(boxes (N, 4) as x, y, w, h) -> [(id, box)]`` per frame."""

    def __init__(self, max_age: int = 1, min_hits: int = 3, iou_threshold: float = 0.3) -> None:
        self.max_age, self.min_hits, self.iou_threshold = max_age, min_hits, iou_threshold
        self.tracks: list[_Track] = []
        self.frame_count = 0
        self._next_id = 1

    def update(self, boxes: np.ndarray) -> list[tuple[int, np.ndarray]]:
        self.frame_count += 1
        predicted = [t.predict() for t in self.tracks]
        keep = [i for i, p in enumerate(predicted) if np.isfinite(p).all()]
        self.tracks = [self.tracks[i] for i in keep]
        predicted = np.array([predicted[i] for i in keep]).reshape(-1, 4)
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        matched_dets: set[int] = set()
        if len(self.tracks) and len(boxes):
            iou = _iou(predicted, boxes)
            above = iou > self.iou_threshold
            if above.sum(axis=1).max() == 1 and above.sum(axis=0).max() == 1:  # each pair unambiguous: taken as it is
                rows, cols = np.nonzero(above)
            else:
                rows, cols = linear_sum_assignment(-iou)
            for r, c in zip(rows, cols):
                if iou[r, c] >= self.iou_threshold:
                    self.tracks[r].update(boxes[c])
                    matched_dets.add(int(c))
        for c in range(len(boxes)):
            if c not in matched_dets:
                self.tracks.append(_Track(boxes[c], self._next_id))
                self._next_id += 1
        out = []
        for t in self.tracks:
            if t.time_since_update < 1 and (t.hit_streak >= self.min_hits or self.frame_count <= self.min_hits):
                out.append((t.id, _box(t.x)))
        self.tracks = [t for t in self.tracks if t.time_since_update <= self.max_age]
        return out


def sort_records(detections: MotRecords) -> MotRecords:
    """SORT over a table of detections (frames 0-based), its reported tracks as a table."""
    tracker = Sort()
    frames, ids, boxes = [], [], []
    last = int(detections.frames.max()) + 1 if len(detections) else 0
    for frame in range(last):
        for track_id, box in tracker.update(detections.at_frame(frame).boxes):
            frames.append(frame)
            ids.append(track_id)
            boxes.append(box)
    return MotRecords.from_arrays(frames, ids, np.reshape(boxes, (-1, 4)))
