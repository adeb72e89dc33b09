"""The whole pipeline end to end (issue: the pipeline; issue 19, real time): throughput at
640x480 with the time per stage and the profile's top entries, throughput at the resolutions
people film in (854x480, 1280x720, 1920x1080), peak memory after 300 and after 3000 frames of
one run, and the shared real videos.

The synthetic video is written to an MP4 first, so that the run decodes a file as a user's run
does (rendering is not timed). Outputs (overlay.mp4, report, map) are written as by
``kinetrack run``. Throughput is measured on one thread (``execution.threads = 1``, the
reference) and on two (the default where there are two cores: the next frame's motion is
measured on a second thread), OpenCV and BLAS pinned to one thread each.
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
from kinetrack.pipeline import ExecutionConfig, Pipeline, PipelineConfig
from kinetrack.report import run_sinks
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
THREADS = (1, 2)  # ExecutionConfig.threads: the reference and the default where there are two cores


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


def _run(config: PipelineConfig, *args, **kwargs):
    """A run with every output the command line writes (the drawings' sinks included)."""
    return Pipeline(config).run(*args, sinks=run_sinks(config), **kwargs)


def _config(count: int) -> PipelineConfig:
    return PipelineConfig(execution=ExecutionConfig(threads=count))


def _throughput(video: Path, folder: Path) -> dict[int, tuple[list[float], dict[str, float]]]:
    """Frames/s and ms per stage on one thread and on two (``ExecutionConfig.threads``), the
    passes interleaved, OpenCV and BLAS pinned to one thread each."""
    rates: dict[int, list[float]] = {c: [] for c in THREADS}
    stages: dict[int, dict[str, list[float]]] = {c: {s: [] for s in STAGES} for c in THREADS}
    with threads(1):
        _run(_config(1), video, folder / "warmup", progress=False)
        for i in range(REPEAT):
            for count in THREADS:
                result = _run(_config(count), video, folder / f"run{count}_{i}", progress=False)
                rates[count].append(result.throughput)
                for s in STAGES:
                    stages[count][s].append(1000 * result.timings.get(s, 0.0) / result.frames)
    return {c: (rates[c], {s: statistics.median(v) for s, v in stages[c].items()}) for c in THREADS}


def _profile(video: Path, folder: Path) -> str:
    """The top entries by own time of one run on one thread (cProfile)."""
    with threads(1):
        profiler = cProfile.Profile()
        profiler.enable()
        _run(_config(1), video, folder / "profile", progress=False)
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
        rates: dict[int, list[float]] = {c: [] for c in THREADS}
        with threads(1):
            _run(_config(1), video, folder / f"warm_{w}", progress=False)
            for i in range(RESOLUTION_REPEAT):
                for count in THREADS:
                    rates[count].append(_run(_config(count), video, folder / f"res_{w}_{count}_{i}", progress=False).throughput)
        working = PipelineConfig().detector.working_width
        one, two = statistics.median(rates[1]), statistics.median(rates[2])
        rows.append([f"{w}x{h}", f"{min(w, working or w)} px wide", RESOLUTION_REPEAT, one, min(rates[1]), two, min(rates[2]), f"{two / one:.2f}"])
    return rows


def run() -> str:
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        scene = SceneConfig(n_frames=THROUGHPUT_FRAMES, camera="shake", n_objects=5, entering=2, rng=1)
        video = _write(folder / "scene.mp4", scene)
        passes = _throughput(video, folder)
        (one, stages_one), (two, stages_two) = passes[1], passes[2]
        out.append(f"### Throughput, 640x480, {THROUGHPUT_FRAMES} frames (camera shake, 5 objects, 2 entering), everything written\n")
        out.append(f"One thread (`execution.threads = 1`) and two (the default where there are two cores: the next frame's motion measured on a second thread), {REPEAT} passes each, interleaved; OpenCV and BLAS on one thread.\n")
        out.append(markdown_table(
            ["threads", "runs", "median frames/s", "min", "max"],
            [[str(c), len(r), statistics.median(r), min(r), max(r)] for c, r in ((1, one), (2, two))],
        ))
        out.append(f"\nTwo threads / one: {statistics.median(two) / statistics.median(one):.2f}.\n")
        out.append("\nTime per stage (ms per frame, median over runs; `finish` is the map fit, plots and report at the end, spread over the frames; on two threads flow and background run on the second one, alongside the rest):\n")
        out.append(markdown_table(["stage", "1 thread", "2 threads"], [[s, stages_one[s], stages_two[s]] for s in STAGES]))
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
            result = _run(_config(2), long_video, folder / "long", progress=progress)
            seconds = time.perf_counter() - started
        growth = peaks[MEMORY_FRAMES[1]] / peaks[MEMORY_FRAMES[0]] - 1
        out.append(f"\n### Memory over one run of {MEMORY_FRAMES[-1]} frames ({MEMORY_SIZE[0]}x{MEMORY_SIZE[1]}, objects starting over 2000 frames; two threads)\n")
        out.append(markdown_table(
            ["peak RSS after 300 frames (MiB)", "after 3000 (MiB)", "growth", "declarations", "tracks", "run (s)"],
            [[peaks[300], peaks[3000], f"{100 * growth:+.1f} %", len(result.events), len(set(result.tracks.ids.tolist())), seconds]],
        ))

        out.append(f"\n### Throughput by resolution ({RESOLUTION_FRAMES} frames, camera shake, 4 objects, 1 entering; everything written; passes interleaved)\n")
        out.append(markdown_table(["size", "detector works at", "runs", "1 thread: median frames/s", "min", "2 threads: median frames/s", "min", "2 / 1"], _resolutions(folder)))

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
                    runs = {c: _run(_config(c), source, folder / f"{c}_{name.replace('/', '_').replace(' ', '_')}", progress=False) for c in THREADS}
                    result = runs[2]
                    missing = [f for f in ("events.json", "tracks.txt", "overlay.mp4", "statistics.png", "map.png", "map.npz", "run.json", "report.html") if f not in result.files]
                    same = all((runs[1].out_dir / f).read_text() == (runs[2].out_dir / f).read_text() for f in ("events.json", "tracks.txt"))
                    rows.append([name, f"{result.size[0]}x{result.size[1]}", result.frames, runs[1].throughput, result.throughput, len(result.events), len(set(result.tracks.ids.tolist())), "all" if not missing else "missing " + ", ".join(missing), "yes" if same else "NO"])
            out.append("\n### Shared real videos\n")
            out.append(markdown_table(["source", "size", "frames", "1 thread: frames/s", "2 threads: frames/s", "declarations", "tracks", "outputs", "events and tracks the same"], rows))
        else:
            out.append("\n(real videos skipped: KINETRACK_DATA is not set)")
    return "\n".join(out)
