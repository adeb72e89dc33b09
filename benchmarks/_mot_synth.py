"""Synthetic multi-object tracking sequences: the ground-truth boxes of :mod:`kinetrack.synth`
scenes (walkers crossing, occluding one another, entering) and a simulated detector with misses,
false positives and box noise at a chosen rate, for the tracking benchmark.

A detector sees an object with probability ``(1 - miss) * min(1, 2 v)`` for its visible
fraction v (the occluded half of a walker is found less often); its box is the true one with
the centre moved by N(0, noise * side) and each side scaled by exp(N(0, noise)); false positives
arrive at ``false_per_frame`` per frame (Poisson), uniform over the view, each the size of a
random true box of the sequence. The ground truth holds every box with v >= MIN_VISIBLE.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kinetrack.datasets import MotRecords
from kinetrack.synth import SceneConfig, render

MIN_VISIBLE = 0.25  # the ground truth's boxes: at least this much of the object in view


@dataclass(frozen=True)
class DetectorNoise:
    """A simulated detector: miss probability, false positives per frame, relative box noise."""

    name: str
    miss: float
    false_per_frame: float
    noise: float


REGIMES = (
    DetectorNoise("clean (5 % missed, 0.2 FP/frame, 3 % box noise)", 0.05, 0.2, 0.03),
    DetectorNoise("moderate (15 %, 1 FP/frame, 6 %)", 0.15, 1.0, 0.06),
    DetectorNoise("hard (30 %, 3 FP/frame, 10 %)", 0.30, 3.0, 0.10),
)
CROWDS = (6, 16)  # walkers per scene
FRAMES = 150
SIZE = (640, 480)


def scene_truth(n_objects: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Boxes (T, K, 4) and visible fractions (T, K) of a static-camera scene of ``n_objects``
    walkers (a third entering from outside the view), 30-80 px, 1-4 px/frame."""
    config = SceneConfig(size=SIZE, n_frames=FRAMES, n_objects=n_objects, entering=n_objects // 3, object_size=(30.0, 80.0), object_speed=(1.0, 4.0), start_range=(0, 20), rng=seed)
    truth = render(config).truth
    return truth.boxes, truth.visibility


def sequence(n_objects: int, seed: int, regime: DetectorNoise) -> tuple[MotRecords, MotRecords]:
    """The ground truth and the simulated detections of one sequence."""
    boxes, visibility = scene_truth(n_objects, seed)
    rng = np.random.default_rng([seed, n_objects, int(1000 * regime.miss), int(1000 * regime.false_per_frame), int(1000 * regime.noise)])
    T = visibility.shape[0]
    gt_rows, det_rows = [], []
    seen = np.isfinite(boxes[..., 0]) & (visibility >= MIN_VISIBLE)
    sizes = boxes[seen][:, 2:]
    w, h = SIZE
    for t in range(T):
        for k in np.flatnonzero(seen[t]):
            gt_rows.append((t, k + 1, *boxes[t, k]))
            if rng.random() < (1 - regime.miss) * min(1.0, 2 * visibility[t, k]):
                x, y, bw, bh = boxes[t, k]
                cx, cy = x + bw / 2 + rng.normal(0, regime.noise * bw), y + bh / 2 + rng.normal(0, regime.noise * bh)
                bw, bh = bw * np.exp(rng.normal(0, regime.noise)), bh * np.exp(rng.normal(0, regime.noise))
                det_rows.append((t, -1, cx - bw / 2, cy - bh / 2, bw, bh))
        for _ in range(rng.poisson(regime.false_per_frame)):
            bw, bh = sizes[rng.integers(len(sizes))]
            det_rows.append((t, -1, rng.uniform(0, w - bw), rng.uniform(0, h - bh), bw, bh))

    def records(rows: list) -> MotRecords:
        a = np.array(rows, dtype=np.float64).reshape(-1, 6)
        return MotRecords.from_arrays(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2:])

    return records(gt_rows), records(det_rows)
