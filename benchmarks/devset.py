"""The whole pipeline over the real dev set, as a user runs it: ``kinetrack batch`` with default
settings over the 30 DAVIS 2016 train videos (854x480, moving cameras), every output written.
Per video: whether it completed, frames, frames/s, declarations, tracks, and the re-anchorings
of the stabilised plane (where the chained homography degenerated or the scene changed).

The batch runs two worker processes at once (one per core), so each video's frames/s is
measured under that load; the one-thread figures are in the pipeline section.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from benchmarks._harness import markdown_table
from kinetrack.datasets import data_root

DEV_SET = ("change", "davis2016-train")
WORKERS = 2


def run() -> str:
    try:
        root = data_root().joinpath(*DEV_SET)
    except FileNotFoundError as error:
        return f"(skipped: {error})"
    from kinetrack.batch import run_batch

    sources = sorted(str(p / "video.mp4") for p in root.iterdir() if (p / "video.mp4").is_file())
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        result = run_batch(sources, Path(tmp), workers=WORKERS)
        seconds = time.perf_counter() - started
        rows, frames, done = [], 0, 0
        for outcome in result.outcomes:
            run_json = Path(outcome.out_dir) / "run.json"
            meta = json.loads(run_json.read_text()) if run_json.is_file() else {}
            anchors = [f"{a['frame']} ({a['reason']})" for a in meta.get("anchors", [])[1:]]
            name = Path(outcome.source).parent.name
            rows.append([
                name, "yes" if outcome.status == "done" else f"no: {outcome.stage}: {outcome.error}", outcome.frames,
                f"{meta.get('throughput_fps', float('nan')):.1f}", outcome.declarations, meta.get("tracks", "-"), ", ".join(anchors) or "-",
            ])
            frames += outcome.frames
            done += outcome.status == "done"
    table = markdown_table(["video", "completed", "frames", "frames/s", "declarations", "tracks", "plane re-anchored at"], rows)
    return (
        f"`kinetrack batch` over the {len(sources)} DAVIS 2016 train videos, default settings, {WORKERS} workers: "
        f"**{done} of {len(sources)} complete**, {frames} frames in {seconds:.0f} s ({frames / seconds:.1f} frames/s in all).\n\n{table}"
    )
