"""The command line, run in-process."""

from __future__ import annotations

import re
import sys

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


def test_every_help_text_shows_as_written():
    """typer renders help as rich markup: a "[detector]" of plain text must be escaped, or
    it is taken for a style tag and vanishes from the help."""
    import typer
    from rich.markup import render

    def walk(command, path):
        yield path, command
        for name, sub in getattr(command, "commands", {}).items():
            yield from walk(sub, f"{path} {name}")

    commands = dict(walk(typer.main.get_command(app), "kinetrack"))
    assert {"kinetrack run", "kinetrack watch", "kinetrack eval mot"} <= set(commands), sorted(commands)
    for path, command in commands.items():
        texts = [("help", command.help or "")] + [(p.name, getattr(p, "help", None) or "") for p in command.params]
        for name, text in texts:
            assert render(text).plain == re.sub(r"\\\[", "[", text), f"{path} {name}: {text!r}"
    shown = runner.invoke(app, ["run", "--help"], env={"COLUMNS": "400"})
    assert "[detector], [tracking], [mapping], [output], [execution]" in shown.output


def test_brackets_in_paths_and_reasons_print_as_written(tmp_path):
    from kinetrack.synth import SceneConfig, render, save

    save(render(SceneConfig(size=(160, 120), n_frames=6, n_objects=1, rng=2)), tmp_path / "[clips]", flow=False)
    (tmp_path / "[clips]" / "frames" / "9999[red].png").write_text("not an image")  # a damaged frame: a warning naming it
    out = tmp_path / "run[" / "x]"  # printed as ".../run[/x]": a closing tag to rich markup
    result = runner.invoke(app, ["-q", "run", str(tmp_path / "[clips]" / "frames"), "--out", str(out)], env={"COLUMNS": "400"})
    assert result.exit_code == 0, result.output
    assert "[clips]" in result.output and "9999[red].png" in result.output and f"-> {out}" in result.output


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


def test_synth_writes_a_realistic_scene(tmp_path):
    out = tmp_path / "scene"
    command = ["-q", "synth", "--out", str(out), "--frames", "4", "--size", "96x64", "--objects", "2", "--camera", "track",
               "--structures", "2", "--dynamic", "water", "--dynamic", "flicker", "--articulated", "1", "--jpeg-quality", "80", "--seed", "3"]
    result = runner.invoke(app, command)
    assert result.exit_code == 0, result.output
    scene = read_synthetic(out)
    assert scene.config["structures"] == 2 and list(scene.config["dynamic_textures"]) == ["water", "flicker"]
    assert scene.config["articulated"] == 1 and scene.config["jpeg_quality"] == 80 and scene.config["camera"] == "track"
    bad = runner.invoke(app, ["synth", "--out", str(tmp_path / "b"), "--dynamic", "lava"])
    assert bad.exit_code == 1 and "dynamic_textures must be a tuple of" in bad.output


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
    fields = dict(re.findall(r"(\w+)\s*│\s*(\S+)", result.output))  # the table's rows
    assert (fields.get("size"), fields.get("fps"), fields.get("frames")) == ("96x64", "30", "4"), result.output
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


def test_demo_runs_the_pipeline_and_scores_it(tmp_path):
    import json

    out = tmp_path / "demo"
    result = runner.invoke(app, ["--quiet", "demo", "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("events.json", "tracks.txt", "overlay.mp4", "statistics.png", "map.png", "map.npz", "run.json", "report.html"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for column in ("declared", "FAR", "mean delay", "MOTA", "IDF1", "map AUC"):
        assert column in result.output
    run = json.loads((out / "run.json").read_text())
    assert run["complete"] and run["frames"] == 60
    scores = run["scores"]
    assert scores["detection_rate"] == 1.0 and scores["false_alarm_rate"] == 0.0
    assert scores["mean_delay"] < 5 and scores["map_auc"] > 0.8 and scores["idf1"] > 0.5
    scene = read_synthetic(out / "scene")  # the scene itself, to rerun or inspect
    assert scene.truth.n_frames == 60 and (out / "scene" / "video.mp4").is_file()
    sheet = read_image(out / "scene" / "contact_sheet.png")
    assert sheet.shape[1] > 640 and sheet.std() > 10


def _scene_folder(tmp_path, **kwargs):
    from kinetrack.synth import SceneConfig, render, save

    config = dict(size=(320, 240), n_frames=20, n_objects=1, start_frames=(5,), rng=2) | kwargs
    save(render(SceneConfig(**config)), tmp_path / "scene", flow=False)
    return tmp_path / "scene" / "frames"


def test_run_writes_every_output(tmp_path):
    import json

    frames = _scene_folder(tmp_path)
    out = tmp_path / "run"
    result = runner.invoke(app, ["-q", "run", str(frames), "--out", str(out), "--stabilized", "--max-frames", "15"])
    assert result.exit_code == 0, result.output
    for name in ("events.json", "tracks.txt", "overlay.mp4", "stabilized.mp4", "statistics.png", "map.png", "map.npz", "run.json", "report.html"):
        assert (out / name).is_file(), name
    events = json.loads((out / "events.json").read_text())["events"]
    assert len(events) == 1 and 5 < events[0]["frame"] <= 8 and (out / events[0]["mask"]).is_file()
    assert json.loads((out / "run.json").read_text())["frames"] == 15
    assert not list(out.rglob(".*.tmp*"))


def test_config_show_prints_what_run_uses(tmp_path):
    import tomllib

    from kinetrack.pipeline import resolve_config

    toml = tmp_path / "k.toml"
    toml.write_text("[detector]\nthreshold = 900\n[tracking]\nmax_age = 4\n")
    result = runner.invoke(app, ["config", "--show", "--config", str(toml), "--max-frames", "50"])
    assert result.exit_code == 0, result.output
    shown = tomllib.loads(result.output)
    assert shown["detector"]["threshold"] == 900 and shown["tracking"]["max_age"] == 4 and shown["output"]["max_frames"] == 50
    (tmp_path / "shown.toml").write_text(result.output)
    assert resolve_config(tmp_path / "shown.toml") == resolve_config(toml, overrides={"output.max_frames": 50})
    flag = runner.invoke(app, ["config", "--show", "--config", str(toml), "--threshold", "1200"])  # flags win
    assert tomllib.loads(flag.output)["detector"]["threshold"] == 1200


def _bad_inputs(tmp_path):
    """(name, argv) of inputs a user gets wrong; each must fail in one line."""
    import cv2

    cases = [("missing path", ["run", str(tmp_path / "nope.mp4"), "--out", str(tmp_path / "o1")])]
    corrupt = tmp_path / "corrupt.mp4"
    corrupt.write_bytes(np.random.default_rng(0).integers(0, 256, 20_000, dtype=np.uint8).tobytes())
    cases.append(("corrupt video", ["run", str(corrupt), "--out", str(tmp_path / "o2")]))
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    cases.append(("empty video", ["run", str(empty), "--out", str(tmp_path / "o3")]))
    sizes = tmp_path / "sizes"
    sizes.mkdir()
    for i, (w, h) in enumerate([(64, 48), (64, 48), (80, 48)]):
        cv2.imwrite(str(sizes / f"f{i}.png"), np.random.default_rng(i).integers(0, 255, (h, w, 3), dtype=np.uint8))
    cases.append(("frames that change size", ["run", str(sizes), "--out", str(tmp_path / "o4")]))
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("not an image")
    (junk / "data.csv").write_text("1,2,3")
    cases.append(("folder with non-images", ["run", str(junk), "--out", str(tmp_path / "o5")]))
    key = tmp_path / "key.toml"
    key.write_text("[detector]\ntreshold = 3\n")
    cases.append(("invalid config key", ["run", str(sizes), "--out", str(tmp_path / "o6"), "--config", str(key)]))
    value = tmp_path / "value.toml"
    value.write_text("[detector]\nthreshold = -3\n")
    cases.append(("invalid config value", ["run", str(sizes), "--out", str(tmp_path / "o7"), "--config", str(value)]))
    kind = tmp_path / "kind.toml"
    kind.write_text("[tracking]\nmax_age = 'long'\n")
    cases.append(("config value of the wrong type", ["config", "--config", str(kind)]))
    broken = tmp_path / "broken.toml"
    broken.write_text("[detector\nthreshold = 3\n")
    cases.append(("config that is not TOML", ["config", "--config", str(broken)]))
    return cases


def test_bad_input_gives_one_line_and_a_nonzero_exit(tmp_path):
    expected = {
        "missing path": "no such file",
        "corrupt video": "not a readable video",
        "empty video": "not a readable video",
        "frames that change size": "64x48",
        "folder with non-images": "no images",
        "invalid config key": "treshold",
        "invalid config value": "detector.threshold must be positive",
        "config value of the wrong type": "tracking.max_age must be an integer",
        "config that is not TOML": "not valid TOML",
    }
    for name, argv in _bad_inputs(tmp_path):
        result = runner.invoke(app, ["-q", *argv])
        lines = result.output.strip().splitlines()
        assert result.exit_code == 1, (name, result.output)
        assert len(lines) == 1 and lines[0].startswith("error:"), (name, result.output)
        assert expected[name] in lines[0], (name, lines[0])


def test_a_run_that_fails_midway_keeps_what_it_computed(tmp_path):
    import json

    import cv2

    frames = _scene_folder(tmp_path, n_frames=12)
    odd = cv2.imread(str(sorted(frames.iterdir())[-1]))
    cv2.imwrite(str(frames / "zz_last.png"), cv2.resize(odd, (160, 120)))  # sorts last
    out = tmp_path / "run"
    result = runner.invoke(app, ["-q", "run", str(frames), "--out", str(out)])
    assert result.exit_code == 1 and "160x120" in result.output
    run = json.loads((out / "run.json").read_text())
    assert run["complete"] is False and run["frames"] == 12 and "160x120" in run["error"]
    assert json.loads((out / "events.json").read_text())["frames"] == 12 and len(json.loads((out / "events.json").read_text())["events"]) == 1
    assert (out / "overlay.mp4").is_file() and (out / "tracks.txt").stat().st_size > 0
    assert not list(out.rglob(".*.tmp*"))


def _one_error_line(result, exit_code: int = 1) -> str:
    lines = result.output.strip().splitlines()
    assert result.exit_code == exit_code, result.output
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    return lines[0]


def test_a_missing_extra_is_one_line_with_its_install_hint(tmp_path, monkeypatch):
    frames = _scene_folder(tmp_path, n_frames=6)
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # `import dask.distributed` fails
    line = _one_error_line(runner.invoke(app, ["-q", "batch", str(frames), "--out", str(tmp_path / "b")]))
    assert line == "error: kinetrack batch needs dask.distributed: pip install 'kinetrack[distributed]'"  # brackets kept


def test_an_unwritable_out_is_one_line_that_names_it(tmp_path):
    frames = _scene_folder(tmp_path, n_frames=6)
    (tmp_path / "a-file").write_text("not a folder")
    line = _one_error_line(runner.invoke(app, ["-q", "run", str(frames), "--out", str(tmp_path / "a-file" / "run")]))
    assert line.startswith("error: Not a directory") and str(tmp_path / "a-file") in line


def test_a_full_disk_is_one_line_that_names_the_file(tmp_path, monkeypatch):
    import errno

    from kinetrack.pipeline import _sinks

    frames = _scene_folder(tmp_path, n_frames=6)
    real = _sinks.write_json

    def write_json(path, data):
        if path.name == "events.json":  # the disk fills up there; run.json still fits
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, data)

    monkeypatch.setattr(_sinks, "write_json", write_json)
    out = tmp_path / "run"
    line = _one_error_line(runner.invoke(app, ["-q", "run", str(frames), "--out", str(out)]))
    assert "No space left on device" in line and "finish" in line and str(out) in line, line
    import json

    run = json.loads((out / "run.json").read_text())
    assert run["complete"] is False and "No space left" in run["error"] and (out / "tracks.txt").is_file()
    assert run["failed_stage"] == "finish: events" and (out / "report.html").is_file()  # the sinks after it still wrote


def test_ctrl_c_is_one_line_status_130_and_keeps_what_was_computed(tmp_path, monkeypatch):
    import json

    from kinetrack.detection import MinimumDelayDetector

    frames = _scene_folder(tmp_path, n_frames=12)
    update, calls = MinimumDelayDetector.update, []

    def interrupted(self, frame, **kwargs):
        calls.append(1)
        if len(calls) == 8:
            raise KeyboardInterrupt
        return update(self, frame, **kwargs)

    monkeypatch.setattr(MinimumDelayDetector, "update", interrupted)
    out = tmp_path / "run"
    line = _one_error_line(runner.invoke(app, ["-q", "run", str(frames), "--out", str(out)]), exit_code=130)
    assert line.startswith("interrupted") and "after 7 frames" in line and str(out) in line, line
    run = json.loads((out / "run.json").read_text())
    assert run["complete"] is False and run["frames"] == 7 and run["error"].startswith("KeyboardInterrupt")


def test_stabilize_writes_a_video(tmp_path):
    frames = _scene_folder(tmp_path, camera="pan", n_frames=8)
    result = runner.invoke(app, ["-q", "stabilize", str(frames), "--out", str(tmp_path / "s.mp4")])
    assert result.exit_code == 0, result.output
    from kinetrack.video import open_video

    with open_video(tmp_path / "s.mp4") as video:
        assert video.frame_count == 8 and video.size == (320, 240)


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


def test_detect_writes_events_plot_and_overlay_through_the_run_loop(tmp_path):
    import json

    from kinetrack.synth import SceneConfig, render, save

    save(render(SceneConfig(size=(320, 240), n_frames=20, n_objects=2, start_frames=(5, 19), rng=2)), tmp_path / "scene", flow=False)
    result = runner.invoke(app, ["-q", "detect", str(tmp_path / "scene" / "frames"), "--out", str(tmp_path / "det")])
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "det" / "events.json").read_text())  # the format of `run`'s events
    assert report["frames"] == 20 and len(report["events"]) == 1
    assert 5 < report["events"][0]["frame"] <= 8 and (tmp_path / "det" / report["events"][0]["mask"]).is_file()
    assert read_image(tmp_path / "det" / "statistics.png").shape[2] == 3
    assert (tmp_path / "det" / "overlay.mp4").stat().st_size > 1000
    run = json.loads((tmp_path / "det" / "run.json").read_text())
    assert run["complete"] and run["map_frames"] is None and not (tmp_path / "det" / "map.npz").exists()


def test_detect_takes_a_false_alarm_rate_instead_of_b(tmp_path):
    import json

    frames = _scene_folder(tmp_path, size=(160, 120), n_frames=8)
    result = runner.invoke(app, ["-q", "detect", str(frames), "--out", str(tmp_path / "det"), "--far", "0.01"])
    assert result.exit_code == 0, result.output
    from kinetrack.detection import threshold_for_false_alarm_rate

    b = json.loads((tmp_path / "det" / "events.json").read_text())["threshold"]
    assert b == pytest.approx(threshold_for_false_alarm_rate(0.01, size=(160, 120))) and b != 2500.0
    both = runner.invoke(app, ["-q", "detect", str(frames), "--out", str(tmp_path / "d2"), "--far", "0.01", "--threshold", "3"])
    assert both.exit_code == 1 and "not both" in both.output


@pytest.mark.real_data
def test_map_writes_png_and_npz(tmp_path, data_root):
    import scipy.io

    from kinetrack.mapping import OccupancyMap

    # the first 80 of the Intel scans, in the file's own format, free samples every metre: the
    # lab's extent (600+ tiles) in 25-40 s; all 743 at 0.3 m took 2-3 min, the suite's longest test
    data = scipy.io.loadmat(data_root / "mapping/intel/sample_Intel_dataset.mat")
    pose = data["robotPose"][0, 0]
    scipy.io.savemat(tmp_path / "first.mat", {"robotPose": {k: pose[k][:80] for k in ("x", "y", "h")}, "laserScan": data["laserScan"][:80]})
    result = runner.invoke(app, ["map", str(tmp_path / "first.mat"), "--out", str(tmp_path), "--resolution", "0.2", "--free-spacing", "1.0"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "map.png").stat().st_size > 10_000
    m = OccupancyMap.load(tmp_path / "map.npz")
    assert m.n_tiles > 500
    x0, y0, x1, y1 = m.bounds
    assert x1 - x0 > 25 and y1 - y0 > 25  # metres: the lab, not a corner of it


def test_map_reports_a_missing_file_in_one_line(tmp_path):
    result = runner.invoke(app, ["map", str(tmp_path / "nope.mat"), "--out", str(tmp_path)])
    assert result.exit_code != 0
    assert "laser scan file not found" in result.output


def test_compile_caches_every_kernel_the_pipeline_uses(tmp_path):
    """``kinetrack compile`` (make's install step) leaves numba's cache holding the flow's and
    the robust homography's, the Kalman filter's and the mean-shift tracker's kernels, so that a first run
    compiles nothing."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    subprocess.run([sys.executable, "-m", "kinetrack", "--quiet", "compile"], check=True, env=env, timeout=300)
    cached = {p.name.split(".")[1].split("-")[0] for p in tmp_path.rglob("*.nbi")}
    assert {"_inverse_search", "_densify", "_refine", "_patch_cost", "predict_batch", "update_batch", "_track_level", "_tvl1_warp", "localise", "bin_columns", "pattern_arrays", "homography_totals", "homography_minimal", "homography_irls_step", "transfer_gauss_newton", "normalise_points", "repeated_rows"} <= cached
