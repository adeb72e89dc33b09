"""The command line, run in-process."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

import kinetrack
from kinetrack._cli import app
from kinetrack.datasets import read_synthetic
from kinetrack.video import read_image

runner = CliRunner()


def test_help_lists_the_commands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for command in ("synth", "info", "demo"):
        assert command in result.output


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"kinetrack {kinetrack.__version__}"


def test_synth_writes_a_scene_that_reads_back(tmp_path):
    out = tmp_path / "scene"
    result = runner.invoke(app, ["--quiet", "synth", "--out", str(out), "--frames", "5", "--size", "96x64", "--objects", "2", "--camera", "shake", "--seed", "4", "--mp4"])
    assert result.exit_code == 0, result.output
    scene = read_synthetic(out)
    assert scene.truth.n_frames == 5 and scene.truth.n_objects == 2 and scene.seed == 4
    assert scene.config["camera"] == "shake" and scene.frames[0].shape == (64, 96, 3)
    assert (out / "video.mp4").is_file() and len(list((out / "flow").iterdir())) == 4


def test_synth_reports_bad_options_in_one_line(tmp_path):
    result = runner.invoke(app, ["synth", "--out", str(tmp_path), "--camera", "dolly"])
    assert result.exit_code == 1
    assert "error: camera must be one of" in result.output
    assert "Traceback" not in result.output
    result = runner.invoke(app, ["synth", "--out", str(tmp_path), "--size", "big"])
    assert result.exit_code == 1 and "WIDTHxHEIGHT" in result.output


def test_info_on_a_video_and_errors(tmp_path):
    out = tmp_path / "scene"
    assert runner.invoke(app, ["-q", "synth", "--out", str(out), "--frames", "4", "--size", "96x64", "--mp4", "--no-flow"]).exit_code == 0
    result = runner.invoke(app, ["info", str(out / "video.mp4")])
    assert result.exit_code == 0, result.output
    assert "96x64" in result.output and "30" in result.output and "4" in result.output
    result = runner.invoke(app, ["info", str(out / "frames")])
    assert result.exit_code == 0 and "96x64" in result.output
    missing = runner.invoke(app, ["info", str(tmp_path / "missing.mp4")])
    assert missing.exit_code == 1 and missing.output.strip().startswith("error: no such file")
    junk = tmp_path / "junk.mp4"
    junk.write_text("not a video")
    result = runner.invoke(app, ["info", str(junk)])
    assert result.exit_code == 1 and len(result.output.strip().splitlines()) == 1


def test_debug_shows_the_exception(tmp_path):
    result = runner.invoke(app, ["--debug", "info", str(tmp_path / "missing.mp4")])
    assert result.exit_code != 0 and isinstance(result.exception, FileNotFoundError)


def test_demo_writes_frames_truth_and_contact_sheet(tmp_path):
    out = tmp_path / "demo"
    result = runner.invoke(app, ["--quiet", "demo", "--out", str(out)])
    assert result.exit_code == 0, result.output
    scene = read_synthetic(out)
    assert scene.truth.n_frames == 60 and scene.frames[0].shape == (480, 640, 3)
    assert (out / "gt" / "gt.txt").is_file() and (out / "video.mp4").is_file()
    sheet = read_image(out / "contact_sheet.png")
    assert sheet.shape[0] > 240 and sheet.shape[1] > 640 and sheet.std() > 10
    assert np.isfinite(scene.truth.flow(0)).mean() > 0.9


def test_track_and_eval_on_a_synthetic_scene(tmp_path):
    out = tmp_path / "scene"
    assert runner.invoke(app, ["-q", "synth", "--out", str(out), "--frames", "12", "--size", "160x120", "--objects", "3", "--no-flow"]).exit_code == 0
    tracks = tmp_path / "tracks.txt"
    result = runner.invoke(app, ["track", str(out / "gt" / "gt.txt"), "--out", str(tracks)])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["eval", "mot", str(out / "gt" / "gt.txt"), str(tracks)])
    assert result.exit_code == 0 and "MOTA" in result.output
    from kinetrack.datasets import read_mot
    from kinetrack.evaluation import mot_metrics

    metrics = mot_metrics(read_mot(out / "gt" / "gt.txt"), read_mot(tracks))
    assert metrics.mota > 0.9 and metrics.id_switches == 0  # perfect detections in, near-perfect tracks out


def test_track_reports_a_bad_file_in_one_line(tmp_path):
    bad = tmp_path / "det.txt"
    bad.write_text("2,-1,0,0,10,10,1\n1,-1,0,0,10,10,1\n")
    result = runner.invoke(app, ["track", str(bad), "--out", str(tmp_path / "t.txt")])
    assert result.exit_code == 1 and "line 2: frame 1 comes after frame 2" in result.output


def test_flow_writes_a_flo_and_a_png(tmp_path):
    from kinetrack.datasets import read_flo
    from kinetrack.synth import SceneConfig, render
    from kinetrack.video import write_image

    video = render(SceneConfig(size=(160, 120), n_frames=2, camera="pan", noise=0, rng=1))
    write_image(tmp_path / "a.png", video.frames[0])
    write_image(tmp_path / "b.png", video.frames[1])
    result = runner.invoke(app, ["flow", str(tmp_path / "a.png"), str(tmp_path / "b.png"), "--out", str(tmp_path / "f.flo"), "--png", str(tmp_path / "f.png")])
    assert result.exit_code == 0, result.output
    field = read_flo(tmp_path / "f.flo")
    truth = video.truth.flow(0)
    known = np.isfinite(truth).all(axis=2)
    assert np.abs(np.median(field[known], axis=0) - np.median(truth[known], axis=0)).max() < 0.3
    assert read_image(tmp_path / "f.png").shape == (120, 160, 3)
    missing = runner.invoke(app, ["flow", str(tmp_path / "nope.png"), str(tmp_path / "b.png"), "--out", str(tmp_path / "g.flo")])
    assert missing.exit_code == 1 and "image file not found" in missing.output


def test_detect_writes_declarations_plot_and_overlay(tmp_path):
    import json

    from kinetrack.synth import SceneConfig, render, save

    save(render(SceneConfig(size=(320, 240), n_frames=20, n_objects=2, start_frames=(5, 19), rng=2)), tmp_path / "scene", flow=False)
    result = runner.invoke(app, ["-q", "detect", str(tmp_path / "scene" / "frames"), "--out", str(tmp_path / "det")])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "det" / "declarations.json").read_text())
    assert report["frames"] == 20 and len(report["declarations"]) == 1
    assert 5 < report["declarations"][0]["frame"] <= 8
    assert read_image(tmp_path / "det" / "statistics.png").shape[2] == 3
    assert (tmp_path / "det" / "overlay.mp4").stat().st_size > 1000


@pytest.mark.real_data
def test_map_writes_png_and_npz(tmp_path, data_root):
    from kinetrack.mapping import OccupancyMap

    result = runner.invoke(app, ["map", str(data_root / "mapping/intel/sample_Intel_dataset.mat"), "--out", str(tmp_path), "--resolution", "0.2"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "map.png").stat().st_size > 10_000
    m = OccupancyMap.load(tmp_path / "map.npz")
    assert m.n_tiles > 500


def test_map_reports_a_missing_file_in_one_line(tmp_path):
    result = runner.invoke(app, ["map", str(tmp_path / "nope.mat"), "--out", str(tmp_path)])
    assert result.exit_code != 0
    assert "laser scan file not found" in result.output
