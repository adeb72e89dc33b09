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
(b) Real video, one knob for every video: the 30 DAVIS 2016 train videos (the dev set,
moving cameras: water, parallax, crowds, fast pans) under the DAVIS protocol, every detector's
knob swept (``detection_delay_far_davis.png``; every "other" of ours at the default listed in
``detection_others_davis.md``), and CDnet highway
frames 470-1700 (fixed camera, every mover labelled), with a contact sheet of our declarations
per video under ``results/detection/``. ``python -m benchmarks.detection real`` runs (b) alone.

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
# the realistic half: what a single homography does not explain, and what real cameras add
REALISTIC_CAMERAS = ("static", "shake", "track", "pan")
REALISTIC_KINDS = {
    "parallax": dict(structures=4),
    "water": dict(dynamic_textures=("water",)),
    "foliage, flicker": dict(dynamic_textures=("foliage", "flicker")),
    "articulated": dict(articulated=2),
    "group of 3": dict(n_objects=4, group_size=3),
    "blur, JPEG, noise, light": dict(noise=3.0, illumination_drift=0.15, motion_blur=0.5, jpeg_quality=70),
}
B_SWEEP = (500.0, 1000.0, 2500.0, 5000.0, 10000.0, 20000.0, 40000.0)
K_SWEEP = (1, 2, 3, 5, 8)
PLOT = Path(__file__).with_name("detection_delay_far.png")


def suite(realistic: bool = True) -> list[tuple[str, SceneConfig]]:
    """The 24 plane scenes (``CAMERAS`` x ``KINDS``), then, with ``realistic``, the 24 with
    nuisances (``REALISTIC_CAMERAS`` x ``REALISTIC_KINDS``); in each, the last object never moves."""
    out = []
    halves = [(0, CAMERAS, KINDS)] + ([(1000, REALISTIC_CAMERAS, REALISTIC_KINDS)] if realistic else [])
    for base, cameras, kinds in halves:
        for c, camera in enumerate(cameras):
            for k, (kind, extra) in enumerate(kinds.items()):
                rng = np.random.default_rng(base + 100 * c + k)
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
    halves: dict = {}  # (half, detector) at its default knob
    never_declared = 0
    with threads(1), _cached_motion() as clear:
        for index, (_, config) in enumerate(videos):
            half = "plane scenes" if index < len(CAMERAS) * len(KINDS) else "realistic scenes"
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
                    if knob == _default(name):
                        part = halves.setdefault((half, name), {"delays": [], "detected": [], "correct": 0, "false": 0})
                        part["delays"] += m.delays[moving].tolist()
                        part["detected"] += m.detected[moving].tolist()
                        part["correct"] += m.correct
                        part["false"] += m.false_alarms
                    if name.startswith("minimum") and knob == DetectorConfig.threshold:
                        never_declared += _never_moving_declared(fs, boxes, truth)
            clear()

    def summary(v):
        return (v["false"] / max(v["correct"] + v["false"], 1), float(np.mean(v["detected"])), float(np.mean(v["delays"])))

    points = {key: summary(v) for key, v in totals.items()}
    return never_declared, points, {key: summary(v) for key, v in halves.items()}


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


def _plot(points, path: Path, title: str, miss: str) -> None:
    """Each detector's delay against FAR over its knob's sweep (``points[(name, knob)]`` =
    (FAR, rate, delay, ...)), written as a PNG to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(7, 4.5), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    for name in dict.fromkeys(n for n, _ in points):
        knobs = sorted(k for n, k in points if n == name)
        axes.plot([points[(name, k)][0] for k in knobs], [points[(name, k)][2] for k in knobs], "o-", label=name)
    axes.set_xlabel("FAR = #FA / (#correct + #FA)")
    axes.set_ylabel(f"mean delay (frames; a miss costs {miss})")
    axes.set_title(title)
    axes.legend(fontsize=8)
    axes.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, format="png")

DEV_SET = "davis2016-train"  # 30 videos, one annotated object each
CDNET_FRAMES = (469, 1699)  # 0-based, CDnet highway's temporal ROI (470-1700)
CDNET_MIN_FRAMES = 10  # also scored: the objects in view this long (16 of the 49 last 3 frames or less: pieces of cars passing each other)
RESULTS_DIR = Path(__file__).resolve().parents[1] / "results" / "detection"  # contact sheets (not in git)
KIND_COLOURS = {"correct": (40, 200, 60), "false alarm": (230, 40, 40), "other": (240, 200, 0)}


def _default(name: str):
    return DetectorConfig.threshold if name.endswith(("(ours)", "residual")) else BaselineConfig.persistence


def _declarations(detector, frames) -> tuple[list[int], list[np.ndarray], list[np.ndarray], float, list[np.ndarray]]:
    """Frames, boxes and masks of a detector's declarations over ``frames`` (any iterable),
    its frames/s, and the boxes it followed its objects by in each frame."""
    fs, boxes, masks, objects = [], [], [], []
    start, n = time.perf_counter(), 0
    for t, frame in enumerate(frames):
        n += 1
        state = detector.update(frame)
        objects.append(state.objects)
        for d in state.declarations:
            fs.append(t)
            boxes.append(d.box)
            masks.append(d.mask)
    return fs, boxes, masks, n / (time.perf_counter() - start), objects


def _sheet(name: str, frames, fs, boxes, masks, kinds) -> Path | None:
    """A contact sheet of a video's declarations (thumbnail of each: frame, box, mask), framed in
    the colour of its kind, written under ``results/detection/``."""
    from kinetrack.report import thumbnail
    from kinetrack.video import write_image

    if not fs:
        return None
    tiles = []
    for t, box, mask, kind in list(zip(fs, boxes, masks, kinds))[:60]:
        tile = thumbnail(frames[t], box, mask, size=140)
        cv2.rectangle(tile, (0, 0), (139, 139), KIND_COLOURS[kind], 3)
        cv2.putText(tile, f"t={t} {kind}", (5, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(tile)
    columns = 10
    rows = -(-len(tiles) // columns)
    sheet = np.zeros((rows * 144, min(columns, len(tiles)) * 144, 3), np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * 144 : r * 144 + 140, c * 144 : c * 144 + 140] = tile
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    return write_image(RESULTS_DIR / f"{name}.png", sheet)


DAVIS_B_SWEEP = (1000.0, 2500.0, 5000.0, 10000.0, 40000.0)  # the dev set's sweep, shorter than the synthetic one: each knob is a pass over 2200 frames
DAVIS_K_SWEEP = (1, 3, 8)
DAVIS_PLOT = Path(__file__).with_name("detection_delay_far_davis.png")
OTHERS = Path(__file__).with_name("detection_others_davis.md")


def davis_dev(videos: list[str] | None = None) -> tuple[str, str]:
    """The DAVIS protocol over the dev set (``evaluation.annotated_object_metrics``): every
    detector over its knob's sweep (one knob for every video; flow and background computed
    once per video), the delay-FAR curve drawn in ``detection_delay_far_davis.png``, the
    tables at the default knobs, and every "other" of ours listed in
    ``detection_others_davis.md``."""
    from kinetrack.evaluation import annotated_object_metrics

    root = data_root() / "change" / DEV_SET
    names = videos or sorted(p.name for p in root.iterdir() if (p / "masks").is_dir())
    per_video: list = []
    others: list = []
    totals: dict = {}
    with threads(1), _cached_motion() as clear:
        for name in names:
            sequence = read_davis(root / name)
            frames = [sequence.frames[t] for t in range(len(sequence.frames))]
            masks = [sequence.labels[t] for t in range(len(frames))]
            for detector_name, label, _, make in _detectors():
                default = _default(detector_name)
                for knob in (default, *(k for k in (DAVIS_B_SWEEP if label == "b" else DAVIS_K_SWEEP) if k != default)):
                    fs, boxes, dmasks, fps, objects = _declarations(make(knob), frames)
                    m = annotated_object_metrics(np.array(fs), np.array(boxes).reshape(-1, 4), masks, objects=objects)
                    entry = totals.setdefault((detector_name, knob), {"declared": 0, "delays": [], "fa": 0, "others": 0, "fps": [], "frames": 0, "follow": []})
                    entry["declared"] += m.declared
                    entry["delays"].append(m.delay)
                    entry["fa"] += m.false_alarms
                    entry["others"] += m.others
                    entry["fps"].append(fps)
                    entry["frames"] += len(frames)
                    if np.isfinite(m.follow_iou):
                        entry["follow"].append(m.follow_iou)
                    if detector_name.endswith("(ours)") and knob == default:
                        _sheet(f"davis-{name}", frames, fs, boxes, dmasks, m.kinds)
                        per_video.append([name, len(frames), "yes" if m.declared else "no", f"{m.delay:.0f}", m.false_alarms, m.others, "-" if np.isnan(m.follow_iou) else f"{m.follow_iou:.2f}", f"{fps:.1f}"])
                        others += [[name, t, " ".join(f"{v:.0f}" for v in box)] for t, box, kind in zip(fs, boxes, m.kinds) if kind == "other"]
            clear()
            print(f"  {name}: {per_video[-1]}", flush=True)
    points = {key: (e["fa"] / max(e["declared"] + e["fa"], 1), e["declared"] / len(e["delays"]), float(np.mean(e["delays"])), e["others"] / len(e["delays"])) for key, e in totals.items()}
    _plot(points, DAVIS_PLOT, "DAVIS 2016 train (dev set, 30 videos): delay against false-alarm rate", "the rest of its video")
    OTHERS.write_text(
        "# Every \"other\" of ours on the DAVIS dev set at the default b\n\n"
        "Written by `python -m benchmarks detection`: declarations disjoint from the annotated object (an unannotated mover "
        "or a false alarm; the contact sheets `results/detection/davis-<video>.png` show each). Box: x y w h, full "
        f"resolution.\n\n{markdown_table(['video', 'frame', 'box'], others)}\n"
    )
    rows = []
    for (detector_name, knob), e in totals.items():
        if knob != _default(detector_name):
            continue
        n = len(e["delays"])
        far = e["fa"] / max(e["declared"] + e["fa"], 1)
        follow = f"{np.mean(e['follow']):.2f}" if e["follow"] else "-"
        rows.append([detector_name, f"{e['declared']}/{n}", f"{np.mean(e['delays']):.1f}", e["fa"], f"{far:.2f}", f"{e['others'] / n:.1f}", follow, f"{np.median(e['fps']):.1f}"])
    total = markdown_table(
        ["detector (default knob)", "declared", "mean delay (frames)", "false alarms", "FAR", "others per video", "followed IoU (mean over the declared)", "frames/s (median; the others reuse ours' flow)"], rows
    )
    sweep_rows = [[name, f"{'b' if name.endswith(('(ours)', 'residual')) else 'k'} = {knob:g}", f"{v[1] * len(names):.0f}/{len(names)}", f"{v[2]:.1f}", f"{v[0]:.2f}", f"{v[3]:.1f}"] for (name, knob), v in sorted(points.items(), key=lambda kv: (kv[0][0], kv[0][1]))]
    sweep = markdown_table(["detector", "knob", "declared", "mean delay (frames)", "FAR", "others per video"], sweep_rows)
    videos_table = markdown_table(["video (ours)", "frames", "declared", "delay", "false alarms", "others", "followed IoU", "frames/s"], per_video)
    return f"{total}\n\nThe knobs swept (delay against FAR: `{DAVIS_PLOT.name}`):\n\n{sweep}\n\n![dev set: delay against FAR]({DAVIS_PLOT.name})", videos_table


def cdnet_highway() -> str:
    """CDnet highway over its scored frames (``evaluation.motion_label_metrics``)."""
    from kinetrack.evaluation import followed_box_metrics, motion_label_metrics

    highway = read_cdnet(data_root() / "change" / "cdnet2014" / "highway")
    first, last = CDNET_FRAMES
    frames = [highway.frames[t] for t in range(first, last + 1)]
    labels = [highway.labels[t] for t in range(first, last + 1)]
    rows = []
    with threads(1), _cached_motion() as clear:
        for detector_name, _, _, make in _detectors():
            fs, boxes, dmasks, fps, objects = _declarations(make(_default(detector_name)), frames)
            m = motion_label_metrics(np.array(fs), np.array(boxes).reshape(-1, 4), labels)
            followed = followed_box_metrics(objects, labels)
            lasting = motion_label_metrics(np.array(fs), np.array(boxes).reshape(-1, 4), labels, min_frames=CDNET_MIN_FRAMES)
            delay = np.nanmean(m.delays) if np.isfinite(m.delays).any() else float("nan")
            rows.append(
                [detector_name, len(fs), f"{m.precision:.2f}", f"{m.recalled}/{m.objects}", f"{m.recall:.2f}", f"{lasting.recalled}/{lasting.objects}", f"{delay:.1f}", f"{followed.purity:.2f}", f"{followed.empty:.2f}", f"{followed.merged:.2f}", f"{fps:.1f}"]
            )
            if detector_name.endswith("(ours)"):
                kinds = ["correct" if r else "false alarm" for r in m.right]
                _sheet("cdnet-highway", frames, fs, boxes, dmasks, kinds)
        clear()
    return markdown_table(
        [
            "detector (default knob)",
            "declarations",
            "precision",
            "objects recalled",
            "recall",
            f"recalled of those in view >= {CDNET_MIN_FRAMES} frames",
            "mean delay of recalled (frames)",
            "followed boxes: moving share",
            "empty (< 30 % moving)",
            "holding >= 2 cars",
            "frames/s (the others reuse ours' flow)",
        ],
        rows,
    )


def real() -> str:
    try:
        data_root()
    except FileNotFoundError as error:
        return f"(skipped: {error})"
    total, per_video = davis_dev()
    return (
        f"#### DAVIS 2016 train (dev set, 30 videos, 854x480), DAVIS protocol\n\n"
        "A declaration is correct when its box has IoU >= 0.5 with the annotated mask's box at its frame and the object "
        "was not declared before; one that holds annotated pixels but is not correct (a part, a merge, a repeat) is a "
        "false alarm; one disjoint from the mask is an other (an unannotated mover or a false alarm). Followed IoU: from "
        "the correct declaration on, the mean over frames of the best IoU of a followed box with the annotation's box "
        "(`AnnotatedObjectMetrics.follow_iou`). Delay: "
        "declaration frame - first frame with the object; a miss costs the rest of the video. FAR = FA / (correct + FA). "
        f"Contact sheets of our declarations: `results/detection/davis-<video>.png` (not in git); every \"other\" of ours, "
        f"with frame and box: `{OTHERS.name}`.\n\n{total}\n\n{per_video}\n\n"
        f"#### CDnet 2014 highway, frames {CDNET_FRAMES[0] + 1}-{CDNET_FRAMES[1] + 1} (320x240, fixed camera)\n\n"
        "A declaration is right when >= 30 % of its box is ground-truth motion (label 255 dilated 3 px); objects are the "
        "connected components of label 255 linked over frames (IoU >= 0.3) that enter during the frames; one is recalled "
        "when a declaration matches it (IoU >= 0.3). The followed boxes (`DetectorState.objects`, what a tracker is given "
        "every frame; `evaluation.followed_box_metrics`): the mean share of a box's pixels that move, the share of boxes "
        "on empty ground, the share that hold most of two or more cars.\n\n"
        f"{cdnet_highway()}"
    )


def run() -> str:
    # the real-video part runs in a second process alongside the synthetic one (each on one
    # thread): on a 2-core machine this halves the wall time of the benchmark
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1) as pool:
        real_part = pool.submit(real)
        never, points, halves = synthetic()
        real_section = real_part.result()
    return _report(never, points, halves, real_section)


def _report(never, points, halves, real_section: str) -> str:
    _plot(points, PLOT, "synthetic suite, 48 videos: delay against false-alarm rate", "its remaining frames")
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
    half_rows = [[half, name, f"{v[0]:.2f}", f"{v[1]:.2f}", f"{v[2]:.1f}"] for (half, name), v in sorted(halves.items())]
    by_half = markdown_table(["videos", "detector (default knob)", "FAR", "detection rate", "mean delay (frames)"], half_rows)
    rates, stages = speed()
    return (
        f"One thread. 48 videos x 90 frames, 640x480: 24 plane scenes (cameras {', '.join(CAMERAS)} x kinds {', '.join(KINDS)}) "
        f"and 24 realistic ones (cameras {', '.join(REALISTIC_CAMERAS)} x {', '.join(REALISTIC_KINDS)}).\n\n"
        f"### Delay against FAR (all 48)\n\n{curve}\n\n![delay against FAR]({PLOT.name})\n\n### Best delay at a FAR bound (all 48)\n\n{best}\n\n"
        f"### Plane and realistic scenes apart (default knobs)\n\n{by_half}\n\n"
        f"Never-moving objects declared by ours at the default b = {DetectorConfig.threshold:g}: {never} (of 48).\n\n"
        f"### Speed (pan, fast and large objects; flow computed; {SPEED_REPEATS} passes)\n\n{markdown_table(['detector', 'frames/s (median)', 'min', 'max'], rates)}\n\n"
        f"Ours per stage (ms/frame, median; evidence includes following, regions and declarations):\n\n{markdown_table(['stage', 'ms/frame'], stages)}\n\n"
        f"### Real sequences\n\n{real_section}"
    )


if __name__ == "__main__":  # python -m benchmarks.detection [real]: one part, printed, not recorded
    import sys

    print(real() if sys.argv[1:] == ["real"] else run())
