"""Live watching (`kinetrack watch`, ``kinetrack.live``): event latency and dropped frames on a
local MJPEG stream, memory over a long watch, and a mask over the trees of CDnet highway.

The stream is served by another process (:class:`kinetrack.live.MjpegServer`, a synthetic
scene with a shaking camera and five objects starting to move, looped), as a camera on the
network would be; the watch runs with default settings and default threads, reading the stream
on its own thread. Latency is from the declaring frame's capture (when the reader received it)
to the event's JSON line: the frame's wait in the reader's one-frame buffer plus its processing.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._harness import markdown_table
from kinetrack.datasets import data_root, read_cdnet
from kinetrack.live import EventSink, LiveRunner, StreamReader, mask_of
from kinetrack.pipeline import resolve_config

STREAM_SECONDS = 45  # per size and rate
SIZES = ((640, 480), (1280, 720))
RATES = (25, 30)
MEMORY_MINUTES = 10
TREES = [[0, 0], [190, 0], [150, 40], [90, 85], [30, 120], [0, 125]]  # CDnet highway's trees, (x, y) px at 320x240
CDNET_FRAMES = (469, 1699)  # the scored frames, as in the detection benchmark

SERVER = """
import sys, time
from kinetrack.live import MjpegServer
from kinetrack.synth import SceneConfig, render
w, h, fps = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
scene = render(SceneConfig(camera="shake", size=(w, h), n_frames=250, n_objects=5, start_frames=(20, 60, 100, 150, 200), rng=7))
server = MjpegServer(scene.frames, fps=fps, loop=True)
print(server.url, flush=True)
time.sleep(100000)
"""


class _Memory(EventSink):
    """Resident memory every ``every`` seconds of the watch."""

    def __init__(self, every: float) -> None:
        self.every, self.samples, self._next = every, [], 0.0
        self._start = time.monotonic()

    def frame(self, frame, record) -> None:
        now = time.monotonic() - self._start
        if now >= self._next:
            self.samples.append((now, _rss_mib()))
            self._next += self.every


def _rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _watch(size: tuple[int, int], fps: float, seconds: float, sinks=()) -> tuple[dict, list]:
    server = subprocess.Popen([sys.executable, "-c", SERVER, str(size[0]), str(size[1]), str(fps)], stdout=subprocess.PIPE, text=True)
    try:
        url = server.stdout.readline().strip()
        with tempfile.TemporaryDirectory() as tmp, StreamReader(url) as reader:
            summary = LiveRunner(resolve_config(), sinks=sinks).run(reader, tmp, duration=seconds)
            run = json.loads((Path(tmp) / "run.json").read_text())
            events = [json.loads(line) for line in (Path(tmp) / "events.jsonl").read_text().splitlines() if line]
    finally:
        server.kill()
        server.wait()
    return {"summary": summary, "run": run}, events


def streams() -> str:
    rows = []
    for size in SIZES:
        for fps in RATES:
            result, events = _watch(size, fps, STREAM_SECONDS)
            s = result["summary"]
            latency = np.array([e["latency_ms"] for e in events])
            rows.append([
                f"{size[0]}x{size[1]}", fps, s.frames_read, s.frames, s.dropped, f"{100 * s.dropped / max(s.frames_read, 1):.0f} %", f"{s.throughput:.1f}", len(events),
                f"{np.median(latency):.0f}" if len(latency) else "-", f"{np.quantile(latency, 0.99):.0f}" if len(latency) else "-", f"{latency.max():.0f}" if len(latency) else "-",
            ])
    return markdown_table(["stream", "frames/s in", "frames read", "processed", "dropped", "dropped share", "processed frames/s", "events", "latency median (ms)", "latency p99 (ms)", "latency max (ms)"], rows)


def memory() -> str:
    sink = _Memory(60.0)
    result, events = _watch((640, 480), 25, 60.0 * MEMORY_MINUTES, sinks=[sink])
    s = result["summary"]
    samples = " · ".join(f"{t / 60:.0f} min: {m:.0f}" for t, m in sink.samples)
    first = sink.samples[1][1] if len(sink.samples) > 1 else sink.samples[0][1]
    return (
        f"{MEMORY_MINUTES} minutes of a 640x480 stream at 25 frames/s: {s.frames_read} frames read, {s.frames} processed, {len(events)} events. "
        f"Resident memory (MiB) each minute: {samples}; from minute 1 to the end {sink.samples[-1][1] - first:+.0f} MiB."
    )


def foliage() -> str:
    try:
        folder = data_root() / "change" / "cdnet2014" / "highway"
    except FileNotFoundError as error:
        return f"(skipped: {error})"
    from kinetrack.evaluation import motion_label_metrics

    highway = read_cdnet(folder)
    first, last = CDNET_FRAMES
    labels = [highway.labels[t] for t in range(first, last + 1)]
    rows = []
    for name, polygons in (("none", []), ("the trees (a 6-point polygon)", [np.array(TREES, float)])):
        with tempfile.TemporaryDirectory() as tmp, StreamReader(folder / "input") as reader:
            size = reader.size
            ignore = mask_of(polygons, size) if polygons else None
            LiveRunner(resolve_config(overrides={"output.max_frames": last + 1}), ignore=ignore).run(reader, tmp)
            events = [json.loads(line) for line in (Path(tmp) / "events.jsonl").read_text().splitlines() if line]
        scored = [e for e in events if first <= e["frame"] <= last]
        trees = mask_of([np.array(TREES, float)], size)
        on_trees = sum(bool(trees[int(e["box"][1] + e["box"][3] / 2), int(e["box"][0] + e["box"][2] / 2)]) for e in scored)
        m = motion_label_metrics(np.array([e["frame"] - first for e in scored]), np.array([e["box"] for e in scored]).reshape(-1, 4), labels)
        rows.append([name, len(scored), on_trees, f"{m.precision:.2f}", f"{m.recalled}/{m.objects}"])
    return markdown_table(["mask", "events (frames 470-1700)", "centred on the trees", "precision", "objects recalled"], rows)


def run() -> str:
    return (
        "Default settings and threads, on a synthetic stream served by another process at the given rate (camera shake, five objects, looped every 250 frames).\n\n"
        f"### Latency and dropped frames ({STREAM_SECONDS} s per stream)\n\n{streams()}\n\n"
        f"### Memory over a long watch\n\n{memory()}\n\n"
        "### A mask over foliage: CDnet highway (320x240, its trees sway in the wind), read as a file, every frame\n\n"
        "Events are scored as in the detection section (right: >= 30 % of the box is annotated motion).\n\n"
        f"{foliage()}"
    )
