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
