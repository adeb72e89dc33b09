"""Minimum-delay detection against its baselines (issue: detection).

(a) A fixed synthetic suite of 24 videos (4 cameras x 6 kinds: default objects; slow and small;
fast and large; four objects with one entering; sensor noise 4; flat-coloured objects), 90 frames
at 640x480, objects starting to move at frames 10-60 and one object per video that never moves.
A declaration is correct when its box overlaps a moving object's true box with IoU >= 0.5 and
is that object's first; otherwise it is a false alarm (a never-moving object declared included).
FAR = #FA / (#correct + #FA); delay = declaration frame - onset, a miss costing its remaining
visible frames. Each detector's knob is swept (b for ours and the single-frame baseline,
persistence k for frame differencing and MOG2): the delay-FAR curve, the best delay at
FAR <= 0.1 and <= 0.3, and frames/s. The curves are drawn in ``detection_delay_far.png``.
(b) DAVIS 2016 car-roundabout and car-shadow (moving camera), (c) CDnet highway frames 470-770
(fixed camera, a stream of cars; a car's identity is its ground-truth component linked over
frames by overlap).

The flow and background homography of each frame do not depend on the knob: they are computed
once per video and reused by every setting of every detector (frames/s are measured without).
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import cv2
import numpy as np

from benchmarks._harness import markdown_table, threads
from kinetrack.datasets import data_root, read_cdnet, read_davis
from kinetrack.detection import (
    BaselineConfig,
    DetectorConfig,
    FrameDifferenceDetector,
    MinimumDelayDetector,
    Mog2Detector,
    _baselines,
    _detector,
)
from kinetrack.evaluation import detection_metrics
from kinetrack.synth import SceneConfig, render

N_FRAMES = 90
CAMERAS = ("static", "pan", "shake", "zoom")
KINDS = {
    "default": {},
    "slow, small": dict(object_speed=(0.5, 1.2), object_size=(24.0, 40.0)),
    "fast, large": dict(object_speed=(3.0, 6.0), object_size=(80.0, 120.0)),
    "4 objects, 1 entering": dict(n_objects=4, entering=1),
    "noise 4": dict(noise=4.0),
    "flat colour": dict(appearance="flat"),
}
B_SWEEP = (500.0, 1000.0, 2500.0, 5000.0, 10000.0, 20000.0, 40000.0)
K_SWEEP = (1, 2, 3, 5, 8)
PLOT = Path(__file__).with_name("detection_delay_far.png")


def suite() -> list[tuple[str, SceneConfig]]:
    out = []
    for c, camera in enumerate(CAMERAS):
        for k, (kind, extra) in enumerate(KINDS.items()):
            rng = np.random.default_rng(100 * c + k)
            n = extra.get("n_objects", 3)
            entering = extra.get("entering", 0)
            starts = tuple(int(s) for s in rng.integers(10, 61, n - entering - 1)) + (N_FRAMES - 1,)
            out.append((f"{camera}, {kind}", SceneConfig(camera=camera, n_frames=N_FRAMES, start_frames=starts, rng=int(rng.integers(1 << 30)), **{"n_objects": n, **extra})))
    return out


@contextlib.contextmanager
def _cached_motion():
    """Memoise dense flow and the background fit by the frames' bytes (per video)."""
    cache_flow: dict = {}
    cache_bg: dict = {}
    flow, background = _detector.dense, _detector.estimate_background

    def dense(a, b, **kw):
        key = (hash(a.tobytes()), hash(b.tobytes()), kw.get("method"))
        if key not in cache_flow:
            cache_flow[key] = flow(a, b, **kw)
        return cache_flow[key]

    def estimate(gray, f, **kw):
        key = (hash(gray.tobytes()), id(f))
        if key not in cache_bg:
            cache_bg[key] = background(gray, f, **kw)
        return cache_bg[key]

    def clear():
        # both: a background fit is keyed by its flow's id, which a freed flow's successor may reuse
        cache_flow.clear()
        cache_bg.clear()

    for module in (_detector, _baselines):
        module.dense, module.estimate_background = dense, estimate
    try:
        yield clear
    finally:
        for module in (_detector, _baselines):
            module.dense, module.estimate_background = flow, background


def _detectors():
    yield "minimum-delay (ours)", "b", B_SWEEP, lambda b: MinimumDelayDetector(DetectorConfig(threshold=b))
    yield "single-frame residual", "b", B_SWEEP, lambda b: MinimumDelayDetector(DetectorConfig(threshold=b, accumulate=False))
    yield "frame differencing", "k", K_SWEEP, lambda k: FrameDifferenceDetector(BaselineConfig(persistence=k))
    yield "MOG2 (stabilised)", "k", K_SWEEP, lambda k: Mog2Detector(BaselineConfig(persistence=k))


def _run(detector, frames) -> tuple[np.ndarray, np.ndarray]:
    fs, boxes = [], []
    for t, frame in enumerate(frames):
        for d in detector.update(frame).declarations:
            fs.append(t)
            boxes.append(d.box)
    return np.array(fs, np.int64), np.array(boxes).reshape(-1, 4)


def synthetic() -> tuple[str, dict]:
    videos = suite()
    totals: dict = {}
    never_declared = 0
    with threads(1), _cached_motion() as clear:
        for _, config in videos:
            video = render(config)
            frames = [video.frames[t] for t in range(N_FRAMES)]
            truth = video.truth
            for name, _, knobs, make in _detectors():
                for knob in knobs:
                    fs, boxes = _run(make(knob), frames)
                    m = detection_metrics(fs, boxes, truth.boxes, truth.onsets)
                    moving = np.isfinite(m.delays)
                    entry = totals.setdefault((name, knob), {"delays": [], "detected": [], "correct": 0, "false": 0})
                    entry["delays"] += m.delays[moving].tolist()
                    entry["detected"] += m.detected[moving].tolist()
                    entry["correct"] += m.correct
                    entry["false"] += m.false_alarms
                    if name.startswith("minimum") and knob == DetectorConfig.threshold:
                        never_declared += _never_moving_declared(fs, boxes, truth)
            clear()
    points = {key: (v["false"] / max(v["correct"] + v["false"], 1), float(np.mean(v["detected"])), float(np.mean(v["delays"]))) for key, v in totals.items()}
    return never_declared, points


def _never_moving_declared(fs, boxes, truth) -> int:
    from kinetrack.evaluation import iou_matrix

    still = np.flatnonzero(truth.onsets < 0) if (truth.onsets < 0).any() else np.flatnonzero(truth.start_frames >= truth.n_frames - 1)
    count = 0
    for k in still:
        for f, box in zip(fs, boxes):
            if np.isfinite(truth.boxes[f, k]).all() and iou_matrix(box[None], truth.boxes[f, k][None])[0, 0] >= 0.5:
                count += 1
                break
    return count


SPEED_REPEATS = 5


def speed() -> tuple[list[list], list[list]]:
    """Frames/s of each detector at its default knob (median of SPEED_REPEATS passes, the
    detectors taking turns so that a slow spell of the machine hits them alike), and our
    detector's time per stage (ms/frame, medians)."""
    config = suite()[8][1]  # pan, fast and large
    video = render(config)
    frames = [video.frames[t] for t in range(N_FRAMES)]
    rates: dict[str, list[float]] = {}
    stages: dict[str, list[float]] = {}
    with threads(1):
        for _ in range(SPEED_REPEATS):
            for name, _, _, make in _detectors():
                default = DetectorConfig.threshold if name.endswith(("(ours)", "residual")) else BaselineConfig.persistence
                detector = make(default)
                start = time.perf_counter()
                for frame in frames:
                    detector.update(frame)
                rates.setdefault(name, []).append(N_FRAMES / (time.perf_counter() - start))
                if name.endswith("(ours)"):
                    for stage, seconds in detector.timings.items():
                        stages.setdefault(stage, []).append(1000 * seconds / (N_FRAMES - 1))
    rows = [[name, float(np.median(r)), min(r), max(r)] for name, r in rates.items()]
    breakdown = [[stage, float(np.median(ms))] for stage, ms in stages.items()]
    return rows, breakdown


def _best(points, name, far):
    candidates = [(v[2], k, v) for (n, k), v in points.items() if n == name and v[0] <= far]
    if not candidates:
        return None
    delay, knob, v = min(candidates)
    return knob, v


def _plot(points) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(7, 4.5), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    for name, _, knobs, _ in _detectors():
        xs = [points[(name, k)][0] for k in knobs]
        ys = [points[(name, k)][2] for k in knobs]
        axes.plot(xs, ys, "o-", label=name)
    axes.set_xlabel("FAR = #FA / (#correct + #FA)")
    axes.set_ylabel("mean delay (frames; a miss costs its remaining frames)")
    axes.set_title("synthetic suite, 24 videos: delay against false-alarm rate")
    axes.legend(fontsize=8)
    axes.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(PLOT, format="png")


def _sequence_rows(name, frames, truth_boxes, onsets, rows):
    with threads(1):
        for detector_name, _, _, make in _detectors():
            if detector_name.startswith("single"):
                continue
            default = DetectorConfig.threshold if detector_name.endswith("(ours)") else BaselineConfig.persistence
            start = time.perf_counter()
            fs, boxes = _run(make(default), frames)
            fps = len(frames) / (time.perf_counter() - start)
            m = detection_metrics(fs, boxes, truth_boxes, onsets)
            moving = np.isfinite(m.delays)
            rows.append([name, detector_name, f"{m.detected[moving].sum()}/{moving.sum()}", f"{np.mean(m.delays[moving]):.1f}", m.false_alarms, f"{m.far:.2f}", fps])


def _component_boxes(label: np.ndarray, min_area: int = 30) -> np.ndarray:
    n, _, stats, _ = cv2.connectedComponentsWithStats((label == 255).astype(np.uint8), connectivity=8)
    keep = stats[1:, cv2.CC_STAT_AREA] >= min_area
    return stats[1:, :4][keep].astype(np.float64)


def _link(boxes_per_frame: list[np.ndarray], min_iou: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Give ground-truth components identities by overlap with the previous frame's."""
    from kinetrack.evaluation import iou_matrix

    ids_per_frame, next_id = [], 0
    previous, previous_ids = np.zeros((0, 4)), []
    for boxes in boxes_per_frame:
        ids = []
        overlap = iou_matrix(boxes, previous) if len(previous) and len(boxes) else np.zeros((len(boxes), 0))
        for i in range(len(boxes)):
            j = int(np.argmax(overlap[i])) if overlap.shape[1] else -1
            if j >= 0 and overlap[i, j] >= min_iou:
                ids.append(previous_ids[j])
            else:
                ids.append(next_id)
                next_id += 1
        ids_per_frame.append(ids)
        previous, previous_ids = boxes, ids
    truth = np.full((len(boxes_per_frame), next_id, 4), np.nan)
    for t, (boxes, ids) in enumerate(zip(boxes_per_frame, ids_per_frame)):
        for box, k in zip(boxes, ids):
            truth[t, k] = box
    onsets = np.array([int(np.flatnonzero(np.isfinite(truth[:, k, 0]))[0]) for k in range(next_id)])
    return truth, onsets


def real() -> str:
    try:
        root = data_root() / "change"
    except FileNotFoundError as error:
        return f"(skipped: {error})"
    rows: list = []
    for name in ("car-roundabout", "car-shadow"):
        sequence = read_davis(root / "davis2016" / name)
        frames = [sequence.frames[t] for t in range(len(sequence.frames))]
        truth = np.array([_component_boxes(sequence.labels[t])[:1] if len(_component_boxes(sequence.labels[t])) else np.full((1, 4), np.nan) for t in range(len(frames))])
        # the object's box: the bounding box of its whole mask, not of one component
        for t in range(len(frames)):
            ys, xs = np.nonzero(sequence.labels[t] > 0)
            truth[t, 0] = [xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1] if len(xs) else np.nan
        _sequence_rows(f"DAVIS {name}", frames, truth, np.array([0]), rows)
    highway = read_cdnet(root / "cdnet2014" / "highway")
    first, last = 469, 769
    frames = [highway.frames[t] for t in range(first, last)]
    truth, onsets = _link([_component_boxes(highway.labels[t]) for t in range(first, last)])
    onsets = np.where(onsets == 0, -1, onsets)  # cars already in view at the first frame are not scored
    _sequence_rows(f"CDnet highway {first + 1}-{last}", frames, truth, onsets, rows)
    return markdown_table(["sequence", "detector (default knob)", "moving objects declared", "mean delay (frames)", "false alarms", "FAR", "frames/s"], rows)


def run() -> str:
    never, points = synthetic()
    _plot(points)
    rows = [[name, f"{label} = {knob:g}", f"{points[(name, knob)][0]:.2f}", f"{points[(name, knob)][1]:.2f}", f"{points[(name, knob)][2]:.1f}"] for name, label, knobs, _ in _detectors() for knob in knobs]
    curve = markdown_table(["detector", "knob", "FAR", "detection rate", "mean delay (frames)"], rows)
    best_rows = []
    for name, label, _, _ in _detectors():
        cells = [name]
        for far in (0.1, 0.3):
            best = _best(points, name, far)
            cells.append("-" if best is None else f"{best[1][2]:.1f} (rate {best[1][1]:.2f}, {label} = {best[0]:g})")
        best_rows.append(cells)
    best = markdown_table(["detector", "best mean delay at FAR <= 0.1", "at FAR <= 0.3"], best_rows)
    rates, stages = speed()
    return (
        f"One thread. 24 videos x 90 frames, 640x480; cameras {', '.join(CAMERAS)} x kinds {', '.join(KINDS)}.\n\n"
        f"### Delay against FAR\n\n{curve}\n\n![delay against FAR]({PLOT.name})\n\n### Best delay at a FAR bound\n\n{best}\n\n"
        f"Never-moving objects declared by ours at the default b = {DetectorConfig.threshold:g}: {never} (of 24).\n\n"
        f"### Speed (pan, fast and large objects; flow computed; {SPEED_REPEATS} passes)\n\n{markdown_table(['detector', 'frames/s (median)', 'min', 'max'], rates)}\n\n"
        f"Ours per stage (ms/frame, median; evidence includes following, regions and declarations):\n\n{markdown_table(['stage', 'ms/frame'], stages)}\n\n"
        f"### Real sequences\n\n{real()}"
    )
