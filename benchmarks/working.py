"""The detector's working width on high-definition video (issue 19, real time; issue 18's
quality): the benchmark's synthetic suite (``benchmarks.detection.suite``, 48 scenes, half of
them with parallax, water, foliage, articulated movers, groups, blur and compression) rendered
at 1280x720, its speeds and explicitly set object sizes scaled by 1.5 (720 / 480); the objects'
default sizes and the dynamic regions scale with the frame by themselves. Not the 640x480 suite
seen by a finer camera in every respect: the renderer's ripples (wavelengths 12-30 px,
displacement 1.5 px), sway and textures are in pixels, so a water region holds twice the
ripples across. Our detector at the default threshold, at each of ``WIDTHS``: FAR, detection
rate, mean delay (``detection_metrics``, as the detection benchmark scores the suite) and the
detector's frames/s (one thread; the widths run on the same frames, one after the other, scene
by scene).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from benchmarks._harness import markdown_table, threads
from benchmarks.detection import N_FRAMES, _run, suite
from kinetrack.detection import DetectorConfig, MinimumDelayDetector
from kinetrack.evaluation import detection_metrics
from kinetrack.synth import render

SIZE = (1280, 720)
SCALE = 1.5  # 720 / 480: the suite's speeds (px/frame) and set sizes at this resolution
WIDTHS = (640, 854, 960)


def _hd(config):
    changes = {"size": SIZE, "object_speed": tuple(SCALE * v for v in config.object_speed)}
    if config.object_size is not None:
        changes["object_size"] = tuple(SCALE * v for v in config.object_size)
    return dataclasses.replace(config, **changes)


def run() -> str:
    totals = {(w, half): {"correct": 0, "false": 0, "detected": [], "delays": []} for w in WIDTHS for half in ("plane", "realistic")}
    seconds = dict.fromkeys(WIDTHS, 0.0)
    frames_run = 0
    scenes = suite()
    with threads(1):
        for index, (_, config) in enumerate(scenes):
            half = "plane" if index < len(scenes) // 2 else "realistic"
            video = render(_hd(config))
            frames = [video.frames[t] for t in range(N_FRAMES)]
            frames_run += len(frames)
            for width in WIDTHS:
                started = time.perf_counter()
                fs, boxes = _run(MinimumDelayDetector(DetectorConfig(working_width=width)), frames)
                seconds[width] += time.perf_counter() - started
                m = detection_metrics(fs, boxes, video.truth.boxes, video.truth.onsets)
                moving = np.isfinite(m.delays)
                entry = totals[(width, half)]
                entry["correct"] += m.correct
                entry["false"] += m.false_alarms
                entry["detected"] += m.detected[moving].tolist()
                entry["delays"] += m.delays[moving].tolist()
    rows = []
    for width in WIDTHS:
        cells = []
        for halves in (("plane",), ("realistic",), ("plane", "realistic")):
            correct = sum(totals[(width, h)]["correct"] for h in halves)
            false = sum(totals[(width, h)]["false"] for h in halves)
            detected = [x for h in halves for x in totals[(width, h)]["detected"]]
            delays = [x for h in halves for x in totals[(width, h)]["delays"]]
            cells.append(f"{false / max(correct + false, 1):.2f} / {np.mean(detected):.2f} / {np.mean(delays):.1f}")
        rows.append([f"{width} ({width}x{round(SIZE[1] * width / SIZE[0])})" + (" default" if width == DetectorConfig.working_width else ""), *cells, f"{frames_run / seconds[width]:.1f}"])
    return (
        f"The synthetic suite ({len(scenes)} scenes, {N_FRAMES} frames each) rendered at {SIZE[0]}x{SIZE[1]}, speeds and set sizes x {SCALE}; "
        f"ours at b = {DetectorConfig.threshold:g}, one thread. Each cell: FAR / detection rate / mean delay (frames).\n\n"
        + markdown_table(["working width", "plane half", "realistic half", "all", "detector frames/s"], rows)
    )


if __name__ == "__main__":
    print(run())
