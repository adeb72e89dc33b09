"""The whole pipeline end to end (issue: the pipeline; issue 19, real time): throughput at
640x480 with the time per stage and the profile's top entries, throughput at the resolutions
people film in (854x480, 1280x720, 1920x1080), peak memory after 300 and after 3000 frames of
one run, and the shared real videos.

The synthetic video is written to an MP4 first, so that the run decodes a file as a user's run
does (rendering is not timed). Outputs (overlay.mp4, report, map) are written as by
``kinetrack run``. Throughput is measured with every library on one thread (the headline) and
with the default thread pools.
"""

from __future__ import annotations

import cProfile
import io
import pstats
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks._harness import markdown_table, threads
from kinetrack.datasets import data_root
from kinetrack.pipeline import Pipeline, PipelineConfig
from kinetrack.synth import SceneConfig, render
from kinetrack.video import VideoWriter

THROUGHPUT_FRAMES = 300
REPEAT = 5
MEMORY_FRAMES = (300, 3000)
MEMORY_SIZE = (1280, 720)
STAGES = ("read", "flow", "background", "evidence", "tracking", "mapping", "outputs", "finish")
RESOLUTIONS = ((640, 480), (854, 480), (1280, 720), (1920, 1080))
RESOLUTION_FRAMES = 100
RESOLUTION_REPEAT = 3
PROFILE_ENTRIES = 15


def _write(path: Path, config: SceneConfig) -> Path:
    with VideoWriter(path, fps=config.fps) as writer:
        for image in render(config).frames:
            writer.write(image)
    return path


def _peak_rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _throughput(video: Path, folder: Path, count: int | None) -> tuple[list[float], dict[str, float]]:
    rates, stages = [], {s: [] for s in STAGES}
    with threads(count):
        Pipeline().run(video, folder / "warmup", progress=False)
        for i in range(REPEAT if count == 1 else 3):
            result = Pipeline().run(video, folder / f"run{i}", progress=False)
            rates.append(result.throughput)
            for s in STAGES:
                stages[s].append(1000 * result.timings.get(s, 0.0) / result.frames)
    return rates, {s: statistics.median(v) for s, v in stages.items()}


def _profile(video: Path, folder: Path) -> str:
    """The top entries by own time of one run on one thread (cProfile)."""
    with threads(1):
        profiler = cProfile.Profile()
        profiler.enable()
        Pipeline().run(video, folder / "profile", progress=False)
        profiler.disable()
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(PROFILE_ENTRIES)
    lines = [line.replace(str(Path.cwd()) + "/", "") for line in text.getvalue().splitlines() if line.strip()]
    start = next(i for i, line in enumerate(lines) if line.lstrip().startswith("ncalls"))
    return "```\n" + "\n".join([lines[0].strip()] + lines[start:]) + "\n```"


def _resolutions(folder: Path) -> list[list]:
    rows = []
    for w, h in RESOLUTIONS:
        video = _write(folder / f"scene_{w}x{h}.mp4", SceneConfig(size=(w, h), n_frames=RESOLUTION_FRAMES, camera="shake", n_objects=4, entering=1, rng=5))
        with threads(1):
            Pipeline().run(video, folder / f"warm_{w}", progress=False)
            rates = [Pipeline().run(video, folder / f"res_{w}_{i}", progress=False).throughput for i in range(RESOLUTION_REPEAT)]
        working = PipelineConfig().detector.working_width
        rows.append([f"{w}x{h}", f"{min(w, working or w)} px wide", RESOLUTION_REPEAT, statistics.median(rates), min(rates), max(rates)])
    return rows


def run() -> str:
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        scene = SceneConfig(n_frames=THROUGHPUT_FRAMES, camera="shake", n_objects=5, entering=2, rng=1)
        video = _write(folder / "scene.mp4", scene)
        one, stages_one = _throughput(video, folder, 1)
        default, stages_default = _throughput(video, folder, None)
        out.append(f"### Throughput, 640x480, {THROUGHPUT_FRAMES} frames (camera shake, 5 objects, 2 entering), everything written\n")
        out.append(markdown_table(
            ["threads", "runs", "median frames/s", "min", "max"],
            [["1", len(one), statistics.median(one), min(one), max(one)], ["default", len(default), statistics.median(default), min(default), max(default)]],
        ))
        out.append("\nTime per stage (ms per frame, median over runs; `finish` is the map fit, plots and report at the end, spread over the frames):\n")
        out.append(markdown_table(["stage", "1 thread", "default threads"], [[s, stages_one[s], stages_default[s]] for s in STAGES]))
        out.append(f"\nThe profile of one run (one thread, the {PROFILE_ENTRIES} entries with the most own time):\n")
        out.append(_profile(video, folder))
        # before the other sizes' runs: the peak (VmHWM) is the process's
        long_scene = SceneConfig(size=MEMORY_SIZE, n_frames=MEMORY_FRAMES[-1], camera="shake", n_objects=6, entering=3, start_range=(10, 2000), rng=2)
        long_video = _write(folder / "long.mp4", long_scene)
        peaks: dict[int, float] = {}

        def progress(done: int, total: int | None) -> None:
            if done in MEMORY_FRAMES:
                peaks[done] = _peak_rss_mib()

        with threads(1):
            started = time.perf_counter()
            result = Pipeline().run(long_video, folder / "long", progress=progress)
            seconds = time.perf_counter() - started
        growth = peaks[MEMORY_FRAMES[1]] / peaks[MEMORY_FRAMES[0]] - 1
        out.append(f"\n### Memory over one run of {MEMORY_FRAMES[-1]} frames ({MEMORY_SIZE[0]}x{MEMORY_SIZE[1]}, objects starting over 2000 frames)\n")
        out.append(markdown_table(
            ["peak RSS after 300 frames (MiB)", "after 3000 (MiB)", "growth", "declarations", "tracks", "run (s)"],
            [[peaks[300], peaks[3000], f"{100 * growth:+.1f} %", len(result.events), len(set(result.tracks.ids.tolist())), seconds]],
        ))

        out.append(f"\n### Throughput by resolution ({RESOLUTION_FRAMES} frames, camera shake, 4 objects, 1 entering; one thread, everything written)\n")
        out.append(markdown_table(["size", "detector works at", "runs", "median frames/s", "min", "max"], _resolutions(folder)))

        rows = []
        root = None
        try:
            root = data_root()
        except (FileNotFoundError, ValueError):
            pass
        if root is not None:
            sources = [("video/vtest.avi", root / "video" / "vtest.avi")]
            sources += [(f"DAVIS {p.name}", p / "frames") for p in sorted((root / "change" / "davis2016").iterdir()) if (p / "frames").is_dir()]
            with threads(1):
                for name, source in sources:
                    result = Pipeline(PipelineConfig()).run(source, folder / name.replace("/", "_").replace(" ", "_"), progress=False)
                    missing = [f for f in ("events.json", "tracks.txt", "overlay.mp4", "statistics.png", "map.png", "map.npz", "run.json", "report.html") if f not in result.files]
                    rows.append([name, f"{result.size[0]}x{result.size[1]}", result.frames, result.throughput, len(result.events), len(set(result.tracks.ids.tolist())), "all" if not missing else "missing " + ", ".join(missing)])
            out.append("\n### Shared real videos (one thread)\n")
            out.append(markdown_table(["source", "size", "frames", "frames/s", "declarations", "tracks", "outputs"], rows))
        else:
            out.append("\n(real videos skipped: KINETRACK_DATA is not set)")
    return "\n".join(out)
