"""The minimum-delay detector on a small synthetic suite (issue: detection; first cut).

Eight videos: cameras static, pan, shake, zoom x two seeds; three objects each, two starting
to move at frames 10 and 25, one never moving. A declaration is correct when its box overlaps
a moving object's true box with IoU >= 0.5 and it is that object's first; otherwise it is a
false alarm. Delay = declaration frame - start frame; a missed object costs the frames left.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks._harness import markdown_table, threads
from kinetrack.detection import DetectorConfig, MinimumDelayDetector
from kinetrack.datasets import data_root, read_davis
from kinetrack.evaluation import detection_metrics
from kinetrack.synth import SceneConfig, render

CAMERAS = ("static", "pan", "shake", "zoom")
SEEDS = (2, 5)
N_FRAMES = 60
STARTS = (10, 25, N_FRAMES - 1)


def run() -> str:
    rows = []
    delays, detected, correct, false = [], [], 0, 0
    with threads(1):
        for camera in CAMERAS:
            for seed in SEEDS:
                video = render(SceneConfig(camera=camera, n_frames=N_FRAMES, n_objects=3, start_frames=STARTS, rng=seed))
                detector = MinimumDelayDetector()
                frames, boxes = [], []
                start = time.perf_counter()
                for frame in video.frames:
                    for declaration in detector.update(frame).declarations:
                        frames.append(declaration.frame)
                        boxes.append(declaration.box)
                fps = N_FRAMES / (time.perf_counter() - start)
                m = detection_metrics(np.array(frames), np.array(boxes).reshape(-1, 4), video.truth.boxes, video.truth.onsets)
                moving = np.isfinite(m.delays)
                delays += m.delays[moving].tolist()
                detected += m.detected[moving].tolist()
                correct, false = correct + m.correct, false + m.false_alarms
                rows.append([camera, seed, f"{m.detected[moving].sum()}/{moving.sum()}", " ".join(str(int(d)) for d in m.delays[moving]), m.false_alarms, fps])
    summary = (
        f"Declared {sum(detected)}/{len(detected)} moving objects, mean delay {np.mean(delays):.1f} frames (a miss costs its remaining frames), "
        f"FAR = #FA / (#correct + #FA) = {false / max(correct + false, 1):.2f}."
    )
    table = markdown_table(["camera", "seed", "declared", "delays (frames)", "false alarms (incl. never-moving objects)", "frames/s"], rows)
    return (
        f"Default threshold b = 2500, 640x480, one thread.\n\n{table}\n\n{summary}\n\n"
        f"### Delay against FAR over thresholds (same suite)\n\n{sweep()}\n\n"
        f"### The same with small (24-40 px), slow (0.8-1.5 px/frame) objects and noise 3\n\n{sweep(**HARD)}\n\n"
        f"### DAVIS 2016 (moving camera, real 3-D scenes)\n\n{davis()}"
    )


SWEEP = (500.0, 1000.0, 2500.0, 5000.0, 10000.0, 20000.0)


HARD = dict(object_size=(24.0, 40.0), object_speed=(0.8, 1.5), noise=3.0)  # small, slow, noisier


def sweep(**scene) -> str:
    """Delay against FAR for the detector and its single-frame baseline, over thresholds."""
    videos = [render(SceneConfig(camera=c, n_frames=N_FRAMES, n_objects=3, start_frames=STARTS, rng=s, **scene)) for c in CAMERAS for s in SEEDS]
    rows = []
    with threads(1):
        for name, accumulate in (("minimum-delay (accumulated)", True), ("single-frame baseline", False)):
            for b in SWEEP:
                delays, detected, correct, false = [], [], 0, 0
                for video in videos:
                    detector = MinimumDelayDetector(DetectorConfig(threshold=b, accumulate=accumulate))
                    frames, boxes = [], []
                    for frame in video.frames:
                        for declaration in detector.update(frame).declarations:
                            frames.append(declaration.frame)
                            boxes.append(declaration.box)
                    m = detection_metrics(np.array(frames), np.array(boxes).reshape(-1, 4), video.truth.boxes, video.truth.onsets)
                    moving = np.isfinite(m.delays)
                    delays += m.delays[moving].tolist()
                    detected += m.detected[moving].tolist()
                    correct, false = correct + m.correct, false + m.false_alarms
                rows.append([name, b, f"{false / max(correct + false, 1):.2f}", f"{np.mean(detected):.2f}", f"{np.mean(delays):.1f}"])
    return markdown_table(["detector", "threshold b", "FAR", "detection rate", "mean delay (frames)"], rows)


def davis() -> str:
    try:
        root = data_root() / "change" / "davis2016"
    except FileNotFoundError as error:
        return f"(skipped: {error})"
    rows = []
    with threads(1):
        for name in ("car-roundabout", "car-shadow"):
            sequence = read_davis(root / name)
            detector = MinimumDelayDetector()
            frames, boxes, truth = [], [], []
            start = time.perf_counter()
            for t in range(len(sequence.frames)):
                for declaration in detector.update(sequence.frames[t]).declarations:
                    frames.append(t)
                    boxes.append(declaration.box)
                ys, xs = np.nonzero(sequence.labels[t] > 0)
                truth.append([[xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1]] if len(xs) else [[np.nan] * 4])
            fps = len(sequence.frames) / (time.perf_counter() - start)
            m = detection_metrics(np.array(frames), np.array(boxes).reshape(-1, 4), np.array(truth, float), np.array([0]))
            rows.append([name, len(sequence.frames), "yes" if m.detected[0] else "no", m.false_alarms, f"{m.far:.2f}", fps])
    return markdown_table(["sequence", "frames", "object declared (IoU >= 0.5)", "false alarms", "FAR", "frames/s"], rows) + (
        "\n\nThe planar background model does not explain parallax: static 3-D structure is declared. "
        "The smooth residual background flow of the issue is not built yet."
    )
