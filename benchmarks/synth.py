"""Rendering speed of the default synthetic scene (issue: >= 100 frames/s at 640x480)."""

from __future__ import annotations

from benchmarks._harness import markdown_table, measure, threads
from kinetrack.synth import SceneConfig, render

TARGET_FPS = 100.0


def run() -> str:
    config = SceneConfig()  # the default 640x480 scene, 60 frames
    n = config.n_frames
    rows = []
    for count, label in ((1, "1 thread"), (None, "default threads")):
        with threads(count):
            setup = measure(lambda: render(config), name="render() set-up", repeat=5)
            video = render(config)

            def frames(video=video) -> None:
                for t in range(n):
                    video.frames[t]

            def with_truth(video=video) -> None:
                for t in range(n - 1):
                    video.frames[t]
                    video.truth.flow(t)

            frame_time = measure(frames, name="frames", repeat=5)
            truth_time = measure(with_truth, name="frames + flow + labels", repeat=5)
        rows.append([label, setup.median_ms, 1e3 * n / frame_time.median_ms, 1e3 * (n - 1) / truth_time.median_ms])
    table = markdown_table(["threads", "set-up ms (texture, noise, boxes)", "frames/s", "frames/s with dense truth"], rows)
    verdict = "meets" if min(r[2] for r in rows) >= TARGET_FPS else "MISSES"
    return (
        f"Default scene {config.size[0]}x{config.size[1]}, {n} frames, 3 objects, noise on; median of 5 runs after a warm-up.\n\n"
        f"{table}\n\nFrame rendering {verdict} the {TARGET_FPS:.0f} frames/s target."
    )
