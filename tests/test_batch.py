"""Batch runs on a local Dask cluster: isolation of a failing video, resume after a kill."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("distributed", reason="kinetrack batch needs the [distributed] extra (dask.distributed)")

from kinetrack.batch import is_complete, run_batch
from kinetrack.pipeline import resolve_config
from kinetrack.synth import SceneConfig, render
from kinetrack.video import VideoWriter

CONFIG = resolve_config(overrides={"output.report": False})


def _videos(folder, n, frames=16):
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(n):
        scene = render(SceneConfig(size=(192, 144), n_frames=frames, n_objects=1, start_frames=(4,), rng=i))
        path = folder / f"clip{i}.mp4"
        with VideoWriter(path, fps=25) as writer:
            for image in scene.frames:
                writer.write(image)
        paths.append(path)
    return paths


def test_a_corrupt_video_is_reported_while_the_others_finish(tmp_path):
    _videos(tmp_path / "in", 4)
    (tmp_path / "in" / "broken.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42 truncated")
    result = run_batch(str(tmp_path / "in" / "*.mp4"), tmp_path / "out", config=CONFIG, workers=2)
    status = {os.path.basename(o.source): o.status for o in result.outcomes}
    assert status == {"broken.mp4": "failed", "clip0.mp4": "done", "clip1.mp4": "done", "clip2.mp4": "done", "clip3.mp4": "done"}
    assert "not a readable video" in result.failed[0].error
    assert [o.ok for o in result.outcomes].count(False) == 1 and not result.failed[0].ok
    assert all(o.reason == "" for o in result.outcomes if o.ok) and "not a readable video" in result.failed[0].reason
    summary = json.loads(result.summary.read_text())
    assert summary["videos"] == 5 and summary["failed"] == 1
    assert (tmp_path / "out" / "batch.csv").read_text().count("\n") == 6
    for i in range(4):
        assert is_complete(tmp_path / "out" / f"clip{i}")
    again = run_batch(str(tmp_path / "in" / "*.mp4"), tmp_path / "out", config=CONFIG, workers=1)
    assert sorted(o.status for o in again.outcomes) == ["failed", "skipped", "skipped", "skipped", "skipped"]


@pytest.mark.slow
def test_a_killed_batch_resumes_without_redoing_finished_videos(tmp_path):
    _videos(tmp_path / "in", 4, frames=40)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "kinetrack", "-q", "batch", str(tmp_path / "in" / "*.mp4"), "--out", str(out), "--workers", "1"]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    try:
        while not any(is_complete(out / f"clip{i}") for i in range(4)):
            assert process.poll() is None, "the batch ended before it could be killed"
            assert time.monotonic() < deadline, "no video finished in 120 s"
            time.sleep(0.05)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)  # the CLI, its scheduler and its workers
        process.wait()
    finished = [i for i in range(4) if is_complete(out / f"clip{i}")]
    assert 1 <= len(finished) < 4
    stamps = {i: (out / f"clip{i}" / "run.json").stat().st_mtime_ns for i in finished}
    result = run_batch(str(tmp_path / "in" / "*.mp4"), out, config=resolve_config(), workers=1)
    status = {os.path.basename(o.source): o.status for o in result.outcomes}
    for i in range(4):
        assert status[f"clip{i}.mp4"] == ("skipped" if i in finished else "done")
        assert is_complete(out / f"clip{i}")
    assert {i: (out / f"clip{i}" / "run.json").stat().st_mtime_ns for i in finished} == stamps
    assert not list(out.rglob(".*.tmp*"))  # no partial file anywhere


def test_bad_batch_arguments_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no files match"):
        run_batch(str(tmp_path / "*.mp4"), tmp_path / "out")
    with pytest.raises(ValueError, match="not both"):
        run_batch([str(tmp_path / "a.mp4")], tmp_path / "out", workers=1, scheduler="tcp://127.0.0.1:1")
    with pytest.raises(ValueError, match="workers must be a positive int"):
        run_batch([str(tmp_path / "a.mp4")], tmp_path / "out", workers=0)


def test_an_existing_scheduler_runs_the_batch(tmp_path):
    from dask.distributed import LocalCluster

    _videos(tmp_path / "in", 2, frames=8)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        result = run_batch(str(tmp_path / "in" / "*.mp4"), tmp_path / "out", config=CONFIG, scheduler=cluster.scheduler_address)
    assert [o.status for o in result.outcomes] == ["done", "done"]


def test_a_failed_video_records_the_frames_it_processed_and_the_stage(tmp_path):
    """Regression: a video that failed was recorded with ``frames: 0``, though its frames had
    been processed and written; a frame of another size (a folder that mixes sequences) stops
    the run after 6 frames."""
    from kinetrack.video import write_image

    scene = render(SceneConfig(size=(160, 120), n_frames=8, n_objects=0, rng=1))
    folder = tmp_path / "in" / "mixed"
    folder.mkdir(parents=True)
    for i, image in enumerate(scene.frames):
        write_image(folder / f"{i:03d}.png", image if i < 6 else image[:100])
    result = run_batch([str(folder)], tmp_path / "out", config=CONFIG, workers=1)
    (outcome,) = result.outcomes
    assert outcome.status == "failed" and "every frame must have the size of the first" in outcome.error
    assert outcome.frames == 6 and outcome.stage == "read"
    assert not outcome.ok and outcome.reason.startswith("read: ") and "every frame must have the size" in outcome.reason
    assert json.loads((tmp_path / "out" / "mixed" / "run.json").read_text())["failed_stage"] == "read"


def test_repeated_stems_take_their_folders_name():
    from kinetrack.batch._batch import _folders

    assert _folders(["a/bear/video.mp4", "a/boat/video.mp4", "b/car.mp4"]) == ["bear-video", "boat-video", "car"]
    assert _folders(["x/video.mp4", "y/x/video.mp4"]) == ["x-video", "x-video-2"]
