"""Mean-shift clustering against scikit-learn; mean-shift tracking on OTB Car4 against
OpenCV's meanShift and CamShift (issue: kernel density and mean shift)."""

from __future__ import annotations

import time

import cv2
import numpy as np

from benchmarks._harness import markdown_table, measure, threads
from kinetrack.datasets import data_root, read_otb
from kinetrack.density import mean_shift
from kinetrack.evaluation import sot_metrics
from kinetrack.tracking import CamShiftTracker, MeanShiftTracker

CENTRES = np.array([[0.0, 0.0], [6.0, 6.0], [0.0, 8.0]])
BANDWIDTH = 1.0


def clustering() -> str:
    from scipy.optimize import linear_sum_assignment
    from sklearn.cluster import MeanShift

    rows = []
    for n in (10_000, 100_000):
        rng = np.random.default_rng(0)
        x = np.concatenate([rng.normal(c, 0.6, (n // 3, 2)) for c in CENTRES])
        ours = mean_shift(x, bandwidth=BANDWIDTH, bin_seeding=True)
        theirs = MeanShift(bandwidth=BANDWIDTH, bin_seeding=True).fit(x)
        counts = np.zeros((len(ours.modes), len(theirs.cluster_centers_)))
        np.add.at(counts, (ours.labels, theirs.labels_), 1)
        r, c = linear_sum_assignment(-counts)
        agreement = counts[r, c].sum() / len(x)
        gap = max(np.linalg.norm(ours.modes - m, axis=1).min() for m in theirs.cluster_centers_)
        a = measure(lambda: mean_shift(x, bandwidth=BANDWIDTH, bin_seeding=True), name="ours", repeat=5)
        b = measure(lambda: MeanShift(bandwidth=BANDWIDTH, bin_seeding=True).fit(x), name="sklearn", repeat=3)
        rows.append([n, len(ours.modes), len(theirs.cluster_centers_), f"{agreement:.4f}", f"{gap:.4f}", a.median_ms, b.median_ms, a.median_ms / b.median_ms])
    return markdown_table(["points", "our modes", "sklearn modes", "same labels", "max mode gap", "ours ms", "sklearn ms", "time ratio"], rows)


def _opencv(frames, first, kind: str) -> tuple[np.ndarray, float]:
    x, y, w, h = (int(round(v)) for v in first)
    hsv = cv2.cvtColor(frames[0], cv2.COLOR_RGB2HSV)
    hist = cv2.calcHist([hsv[y : y + h, x : x + w]], [0, 1], None, [16, 16], [0, 180, 0, 256])
    cv2.normalize(hist, hist, 0, 255, cv2.NORM_MINMAX)
    window, criteria = (x, y, w, h), (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 1)
    boxes = [np.asarray(first, float)]
    start = time.perf_counter()
    for frame in frames[1:]:
        back = cv2.calcBackProject([cv2.cvtColor(frame, cv2.COLOR_RGB2HSV)], [0, 1], hist, [0, 180, 0, 256], 1)
        _, window = (cv2.meanShift if kind == "meanShift" else cv2.CamShift)(back, window, criteria)
        boxes.append(np.array(window, float))
    return np.array(boxes), (len(frames) - 1) / (time.perf_counter() - start)


def _ours(frames, first, tracker) -> tuple[np.ndarray, float]:
    tracker.start(frames[0], first)
    boxes = [np.asarray(first, float)]
    start = time.perf_counter()
    for frame in frames[1:]:
        boxes.append(tracker.update(frame).box)
    return np.array(boxes), (len(frames) - 1) / (time.perf_counter() - start)


def car4() -> str:
    try:
        sequence = read_otb(data_root() / "sot" / "otb" / "Car4")
    except FileNotFoundError as error:
        return f"(Car4 skipped: {error})"
    frames = [sequence.frames[t] for t in range(len(sequence.frames))]
    first = sequence.boxes[0]
    runs = {
        "kinetrack MeanShiftTracker (rgb 16^3, BWH, scale)": lambda: _ours(frames, first, MeanShiftTracker()),
        "kinetrack MeanShiftTracker (no scale adaptation)": lambda: _ours(frames, first, MeanShiftTracker(adapt_scale=False)),
        "kinetrack CamShiftTracker": lambda: _ours(frames, first, CamShiftTracker()),
        "cv2.meanShift (hue-saturation back-projection)": lambda: _opencv(frames, first, "meanShift"),
        "cv2.CamShift (hue-saturation back-projection)": lambda: _opencv(frames, first, "CamShift"),
    }
    rows, scores = [], {}
    for name, run in runs.items():
        boxes, fps = run()
        m = sot_metrics(boxes, sequence.boxes)
        scores[name] = (m.success_rate, m.mean_iou, fps)
        rows.append([name, m.success_rate, m.mean_iou, m.auc, fps])
    table = markdown_table(["tracker", "success (IoU >= 0.5)", "mean IoU", "AUC", "frames/s"], rows)
    ours = scores["kinetrack MeanShiftTracker (rgb 16^3, BWH, scale)"]
    best_success = max(scores["cv2.meanShift (hue-saturation back-projection)"][0], scores["cv2.CamShift (hue-saturation back-projection)"][0])
    best_iou = max(scores["cv2.meanShift (hue-saturation back-projection)"][1], scores["cv2.CamShift (hue-saturation back-projection)"][1])
    verdict = (
        f"- success {ours[0]:.3f} vs 1.5 x {best_success:.3f} = {1.5 * best_success:.3f}: {'holds' if ours[0] >= 1.5 * best_success else 'DOES NOT HOLD'}\n"
        f"- mean IoU {ours[1]:.3f} vs 1.5 x {best_iou:.3f} = {1.5 * best_iou:.3f}: {'holds' if ours[1] >= 1.5 * best_iou else 'DOES NOT HOLD'}\n"
        f"- {ours[2]:.0f} frames/s (needs >= 500): {'holds' if ours[2] >= 500 else 'DOES NOT HOLD'}"
    )
    return f"{table}\n\nCar4 is a gray sequence: hue and saturation carry no information, so OpenCV's recipe sees a flat back-projection.\n\n{verdict}"


def run() -> str:
    with threads(1):
        return f"One thread.\n\n### Clustering, three blobs, bandwidth {BANDWIDTH}, bin seeding\n\n{clustering()}\n\n### OTB Car4 (659 frames, 360x240)\n\n{car4()}"
