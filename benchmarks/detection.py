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
from kinetrack.detection import MinimumDelayDetector
from kinetrack.evaluation import iou_matrix
from kinetrack.synth import SceneConfig, render

CAMERAS = ("static", "pan", "shake", "zoom")
SEEDS = (2, 5)
N_FRAMES = 60
STARTS = (10, 25, N_FRAMES - 1)


def run() -> str:
    rows = []
    totals = {"objects": 0, "declared": 0, "false": 0, "delays": [], "still_declared": 0}
    with threads(1):
        for camera in CAMERAS:
            for seed in SEEDS:
                video = render(SceneConfig(camera=camera, n_frames=N_FRAMES, n_objects=3, start_frames=STARTS, rng=seed))
                truth = video.truth
                detector = MinimumDelayDetector()
                found: dict[int, int] = {}
                false = 0
                start = time.perf_counter()
                for t, frame in enumerate(video.frames):
                    for declaration in detector.update(frame).declarations:
                        overlap = iou_matrix(declaration.box[None], np.nan_to_num(truth.boxes[t]))[0]
                        k = int(np.argmax(overlap))
                        if overlap[k] >= 0.5 and k not in found:
                            found[k] = t
                        else:
                            false += 1
                fps = N_FRAMES / (time.perf_counter() - start)
                moving = [k for k in range(3) if truth.start_frames[k] < N_FRAMES - 1]
                delays = [found[k] - truth.start_frames[k] if k in found else N_FRAMES - truth.start_frames[k] for k in moving]
                still = sum(1 for k in range(3) if k not in moving and k in found)
                totals["objects"] += len(moving)
                totals["declared"] += sum(k in found for k in moving)
                totals["false"] += false + still
                totals["still_declared"] += still
                totals["delays"] += delays
                rows.append([camera, seed, f"{sum(k in found for k in moving)}/{len(moving)}", " ".join(map(str, delays)), false, still, fps])
    correct = totals["declared"]
    far = totals["false"] / max(correct + totals["false"], 1)
    summary = (
        f"Declared {correct}/{totals['objects']} moving objects, mean delay {np.mean(totals['delays']):.1f} frames, "
        f"FAR = #FA / (#correct + #FA) = {far:.2f}; never-moving objects declared: {totals['still_declared']}."
    )
    table = markdown_table(["camera", "seed", "declared", "delays (frames)", "false alarms", "still objects declared", "frames/s"], rows)
    return f"Default threshold b = 2500, 640x480, one thread.\n\n{table}\n\n{summary}"
