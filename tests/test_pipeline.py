"""The pipeline: configuration, one streaming run end to end, its files, tracks, map and
stabilisation, and the threshold calibration."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kinetrack.datasets import read_mot
from kinetrack.detection import DetectorConfig
from kinetrack.evaluation import roc_auc
from kinetrack.mapping import OccupancyMap
from kinetrack.pipeline import (
    ExecutionConfig,
    Pipeline,
    PipelineConfig,
    RunSink,
    config_to_toml,
    default_sinks,
    resolve_config,
    stabilize,
    threshold_for_false_alarm_rate,
)
from kinetrack.pipeline._run import _FrameSinks
from kinetrack.report import run_sinks
from kinetrack.synth import SceneConfig, render
from kinetrack.tracking import HybridTracker

QUIET = {"output.overlay": False, "output.report": False}


# -- configuration -------------------------------------------------------------------------
def test_defaults_file_and_overrides_resolve_in_that_order(tmp_path):
    assert resolve_config() == PipelineConfig()
    path = tmp_path / "run.toml"
    path.write_text('[detector]\nthreshold = 800\nflow_method = "fast"\n[mapping]\nevery = 5\n')
    config = resolve_config(path, overrides={"mapping.every": 2, "output.max_frames": None})
    assert config.detector.threshold == 800.0 and isinstance(config.detector.threshold, float)
    assert config.mapping.every == 2  # the override wins over the file
    assert config.output.max_frames is None and config.tracking == PipelineConfig().tracking


def test_config_round_trips_through_toml(tmp_path):
    config = resolve_config(overrides={"detector.threshold": 1234.5, "detector.accumulate": False, "output.max_frames": 99, "tracking.bins": 8})
    path = tmp_path / "c.toml"
    path.write_text(config_to_toml(config))
    assert resolve_config(path) == config


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"detector.treshold": 1}, "unknown setting 'detector.treshold'"),
        ({"tracker.max_age": 1}, "unknown section 'tracker'"),
        ({"detector.threshold": "high"}, "detector.threshold must be a number"),
        ({"detector.threshold": -1.0}, "detector.threshold must be positive"),
        ({"tracking.max_age": 2.5}, "tracking.max_age must be an integer"),
        ({"output.overlay": 1}, "output.overlay must be true or false"),
        ({"mapping.every": 0}, "mapping.every must be a positive int"),
        ({"mapping.spacing": 0.0}, "mapping.spacing must be a positive number or None"),
        ({"mapping.resolution": -0.1}, "mapping.resolution must be a positive number"),
        ({"execution.threads": 0}, "execution.threads must be None"),
        ({"execution.threads": True}, "execution.threads must be an integer"),
    ],
)
def test_bad_settings_name_the_key(settings, message):
    with pytest.raises(ValueError, match=message):
        resolve_config(overrides=settings)


def test_a_file_that_is_not_a_table_of_sections_is_rejected(tmp_path):
    path = tmp_path / "flat.toml"
    path.write_text("threshold = 3\n")
    with pytest.raises(ValueError, match="must be a \\[section\\] table"):
        resolve_config(path)
    with pytest.raises(FileNotFoundError, match="config file not found"):
        resolve_config(tmp_path / "missing.toml")


# -- a run ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def scene():
    return render(SceneConfig(size=(320, 240), n_frames=30, n_objects=2, start_frames=(8, 29), camera="shake", rng=4))


@pytest.fixture(scope="module")
def run(scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    config = resolve_config(overrides={"output.stabilized": True})
    return Pipeline(config).run(scene, out, progress=False, truth=scene.truth, sinks=run_sinks(config))


def test_a_run_declares_the_mover_not_the_still_object(run, scene):
    onset = scene.truth.onsets[0]
    assert len(run.events) == 1
    event = run.events[0]
    assert onset < event.frame <= onset + 4 and abs(event.change_frame - onset) <= 2
    assert run.scores["detection_rate"] == 1.0 and run.scores["false_alarms"] == 0


def test_one_thread_and_two_write_the_same_run(run, scene, tmp_path):
    """The default run reads the next frame ahead and measures its motion on a second thread
    (ExecutionConfig); on one thread, and with the outputs on a third, every output is the
    same, the videos frame for frame."""
    from kinetrack.video import open_video

    assert ExecutionConfig(threads=2).read_ahead and not ExecutionConfig(threads=1).read_ahead
    config = resolve_config(overrides={"output.stabilized": True, "execution.threads": 1})
    one = Pipeline(config).run(scene, tmp_path, progress=False, truth=scene.truth, sinks=run_sinks(config))
    two = run.out_dir  # threads=2: the fixture's run, where the test machines have two cores
    assert one.scores == run.scores
    config3 = resolve_config(overrides={"output.stabilized": True, "execution.threads": 3})  # the outputs on a third thread
    three = Pipeline(config3).run(scene, tmp_path / "three", progress=False, truth=scene.truth, sinks=run_sinks(config3)).out_dir
    for other in (two, three):
        for name in ("events.json", "tracks.txt"):
            assert (one.out_dir / name).read_text() == (other / name).read_text(), name
        for name in ("overlay.mp4", "stabilized.mp4"):
            with open_video(one.out_dir / name) as a, open_video(other / name) as b:
                frames_a, frames_b = [f.image for f in a], [f.image for f in b]
            assert len(frames_a) == len(frames_b) == 30 and all(np.array_equal(x, y) for x, y in zip(frames_a, frames_b, strict=True)), name


class _Failing(RunSink):
    """A sink whose ``frame`` fails at one frame."""

    name = "failing"

    def __init__(self, at: int) -> None:
        self.at, self.seen = at, []

    def frame(self, frame, record, events):
        if frame.index == self.at:
            raise OSError("the disk went away")
        self.seen.append(frame.index)


class _Recording(RunSink):
    """A sink that notes each frame's index and the thread that wrote it."""

    def __init__(self) -> None:
        self.seen, self.threads = [], set()

    def frame(self, frame, record, events):
        import threading

        self.seen.append(frame.index)
        self.threads.add(threading.get_ident())


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_with_three_threads_the_sinks_write_on_their_own_thread_in_order(tmp_path, threads):
    """With a third thread the sinks' per-frame work (overlay, masks) leaves the detector's
    thread: every frame still reaches every sink, in order, before the run returns."""
    import threading

    scene = SceneConfig(size=(160, 120), n_frames=12, n_objects=0, rng=1)
    config = resolve_config(overrides={**QUIET, "execution.threads": threads})
    recording = _Recording()
    result = Pipeline(config).run(scene, tmp_path, progress=False, sinks=[*default_sinks(config), recording])
    assert recording.seen == list(range(12)) == list(result.frame_indices)
    caller = threading.get_ident()
    assert recording.threads == ({caller} if threads < 3 else recording.threads - {caller}) and len(recording.threads) == 1
    assert result.timings["outputs"] > 0.0


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_a_sink_that_fails_on_a_frame_stops_the_run_at_outputs_with_what_came_before_written(tmp_path, threads):
    scene = SceneConfig(size=(160, 120), n_frames=20, n_objects=0, rng=1)
    config = resolve_config(overrides={**QUIET, "execution.threads": threads})
    failing = _Failing(at=6)
    with pytest.raises(OSError, match="the disk went away"):
        Pipeline(config).run(scene, tmp_path, progress=False, sinks=[*default_sinks(config), failing])
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["failed_stage"] == "outputs" and not meta["complete"]
    assert failing.seen == list(range(6))  # the frames before it written, in order
    if threads < 3:
        assert meta["frames"] == 7
    else:  # the caller is ahead of the failing frame by at most the queue, the frame whose put the
        # error's first skipped frame freed, and the one it then computes (the error is raised there)
        assert 7 <= meta["frames"] <= 7 + _FrameSinks.QUEUED_FRAMES + 2


def test_a_frame_that_cannot_be_read_ahead_stops_the_run_after_the_one_before(tmp_path):
    """Reading ahead, the frame after this one is read before this one is processed: its
    failure (here a frame of another size) is raised once this one is done, so a run keeps
    every frame it could read, as on one thread."""
    from kinetrack.video import write_image

    frames = render(SceneConfig(size=(160, 120), n_frames=8, n_objects=0, rng=1)).frames
    folder = tmp_path / "mixed"
    folder.mkdir()
    for i, image in enumerate(frames):
        write_image(folder / f"{i:03d}.png", image if i < 6 else image[:100])
    for threads in (1, 2):
        with pytest.raises(ValueError, match="every frame must have the size of the first"):
            Pipeline(resolve_config(overrides={**QUIET, "execution.threads": threads})).run(str(folder), tmp_path / f"out{threads}", progress=False)
        meta = json.loads((tmp_path / f"out{threads}" / "run.json").read_text())
        assert meta["frames"] == 6 and meta["failed_stage"] == "read", threads


def test_tracks_follow_the_declared_object(run, scene):
    tracks = read_mot(run.out_dir / "tracks.txt")
    assert len(np.unique(tracks.ids)) == 1 and tracks.frames.min() == run.events[0].frame
    assert tracks.frames.max() == scene.truth.n_frames - 1  # followed to the end
    assert run.scores["idf1"] > 0.6


def test_every_file_of_a_run_is_written(run):
    out = run.out_dir
    for name in ("events.json", "tracks.txt", "overlay.mp4", "stabilized.mp4", "statistics.png", "map.png", "map.npz", "run.json", "report.html"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] and meta["frames"] == 30 and meta["config"]["output"]["stabilized"]
    assert {"flow", "background", "evidence", "tracking", "mapping"} <= set(meta["timings_s"])
    events = json.loads((out / "events.json").read_text())["events"]
    assert events[0]["frame"] == run.events[0].frame and (out / events[0]["mask"]).is_file()
    assert "data:image/png;base64" in (out / "report.html").read_text()
    assert not list(out.rglob(".*.tmp*"))


class _Recorder(RunSink):
    """Remembers every call a run makes to it."""

    name = "recorder"

    def __init__(self, fail: bool = False) -> None:
        self.calls, self.fail = [], fail

    def open(self, start):
        self.calls.append(("open", start.size, start.out_dir))

    def frame(self, frame, record, events):
        assert frame.index == record.index and len(events) == len(record.new_objects)
        self.calls.append(("frame", record.index, [e.frame for e in events]))

    def close(self, end):
        self.calls.append(("close", end.result.frames, sorted(end.result.files), end.error))
        if self.fail:
            raise OSError("no space left on device")
        return {}


def test_a_run_gives_each_sink_every_frame_between_open_and_close_and_writes_run_json_last(tmp_path):
    scene = SceneConfig(size=(160, 120), n_frames=14, n_objects=1, start_frames=(3,), rng=1)
    config = resolve_config(overrides=QUIET)
    recorder = _Recorder()
    result = Pipeline(config).run(scene, tmp_path, progress=False, sinks=[*default_sinks(config), recorder])
    kinds = [c[0] for c in recorder.calls]
    assert kinds == ["open"] + ["frame"] * 14 + ["close"] and recorder.calls[0][1:] == ((160, 120), tmp_path)
    assert [c[1] for c in recorder.calls[1:-1]] == list(result.frame_indices)
    declared = [f for c in recorder.calls[1:-1] for f in c[2]]
    assert declared == [e.frame for e in result.events] and declared  # each event given once, in the frame it was declared in
    assert recorder.calls[-1][1:] == (14, ["events.json", "map.npz", "tracks.txt"], None)  # the sinks before it had written theirs
    assert sorted(result.files) == ["events.json", "map.npz", "run.json", "tracks.txt"]  # no drawings unless asked for
    assert sorted(json.loads((tmp_path / "run.json").read_text())["files"]) == ["events.json", "map.npz", "tracks.txt"]


def test_a_sink_that_fails_while_closing_leaves_the_others_writing_and_the_run_says_where(tmp_path):
    scene = SceneConfig(size=(160, 120), n_frames=8, n_objects=0, rng=1)
    config = resolve_config(overrides=QUIET)
    with pytest.raises(OSError, match="no space left") as caught:
        Pipeline(config).run(scene, tmp_path, progress=False, sinks=[_Recorder(fail=True), *default_sinks(config)])
    assert "at finish: recorder" in str(caught.value.__notes__)
    meta = json.loads((tmp_path / "run.json").read_text())
    assert not meta["complete"] and meta["failed_stage"] == "finish: recorder" and meta["frames"] == 8
    assert (tmp_path / "tracks.txt").is_file() and (tmp_path / "events.json").is_file()


def test_sinks_must_be_run_sinks(tmp_path):
    with pytest.raises(TypeError, match=r"sinks\[1\] must be a RunSink; got str"):
        Pipeline().run(SceneConfig(size=(160, 120), n_frames=4, n_objects=0), tmp_path, progress=False, sinks=[_Recorder(), "overlay"])


def test_the_chain_of_background_homographies_matches_the_camera(run, scene):
    corners = np.array([[40.0, 40.0, 1.0], [280.0, 40.0, 1.0], [280.0, 200.0, 1.0], [40.0, 200.0, 1.0]])
    truth = scene.truth.homographies
    for t in (10, 29):
        true = corners @ (truth[t] @ np.linalg.inv(truth[0])).T
        est = corners @ run.homographies[t].T
        error = np.linalg.norm(true[:, :2] / true[:, 2:] - est[:, :2] / est[:, 2:], axis=1)
        assert error.max() < 1.5, (t, error)


def test_the_map_says_where_the_object_went(run, scene):
    loaded = OccupancyMap.load(run.out_dir / "map.npz")
    assert run.scores["map_auc"] > 0.8
    track = read_mot(run.out_dir / "tracks.txt")
    x, y, w, h = track.boxes[-1]
    ppu = run.config.mapping.pixels_per_unit
    centre = np.array([[x + w / 2, y + h / 2, 1.0]]) @ np.linalg.inv(run.homographies[-1]).T
    p_object, _ = loaded.predict(centre[:, :2] / centre[:, 2:] / ppu)
    p_corner, _ = loaded.predict(np.array([[20.0, 220.0]]) / ppu)
    assert p_object[0] > p_corner[0] + 0.1


def test_stabilize_undoes_the_camera(tmp_path):
    scene = render(SceneConfig(size=(320, 240), n_frames=10, camera="pan", n_objects=0, rng=1))
    result = stabilize(scene, tmp_path / "s.mp4")
    corners = np.array([[40.0, 40.0, 1.0], [280.0, 200.0, 1.0]])
    true = corners @ (scene.truth.homographies[-1] @ np.linalg.inv(scene.truth.homographies[0])).T
    est = corners @ result.homographies[-1].T
    moved = np.abs(true[:, :2] / true[:, 2:] - corners[:, :2]).max()
    error = np.abs(true[:, :2] / true[:, 2:] - est[:, :2] / est[:, 2:]).max()
    assert result.ok and result.reason == "" and result.fitted.shape == (10,) and result.fitted.all()
    assert moved > 10 and error < 1.0, (moved, error)


def test_stabilization_result_is_ok_only_when_every_frame_was_fitted(tmp_path):
    from kinetrack.pipeline import StabilizationResult

    failed = StabilizationResult(path=tmp_path / "s.mp4", homographies=np.tile(np.eye(3), (3, 1, 1)), fitted=np.array([True, False, True]))
    assert failed.ok is False and failed.reason.startswith("1 of 3 frames") and "frame 1" in failed.reason
    fine = StabilizationResult(path=tmp_path / "s.mp4", homographies=np.tile(np.eye(3), (2, 1, 1)), fitted=np.array([True, True]))
    assert fine.ok is True and fine.reason == ""


def test_a_static_scene_with_a_moving_camera_declares_nothing(tmp_path):
    scene = render(SceneConfig(size=(320, 240), n_frames=40, camera="shake", n_objects=2, start_frames=(39, 39), rng=7))
    result = Pipeline(resolve_config(overrides=QUIET)).run(scene, tmp_path, progress=False)
    assert result.events == [] and len(result.tracks) == 0


def test_memory_is_bounded_by_the_state_not_the_length(tmp_path):
    """What the run keeps per frame is a few numbers (statistic, index, homography); the map
    keeps its cells, which stop growing once the view is covered."""
    config = resolve_config(overrides=QUIET | {"mapping.every": 1})
    short = Pipeline(config).run(SceneConfig(size=(160, 120), n_frames=20, n_objects=0, rng=2), tmp_path / "a", progress=False)
    long = Pipeline(config).run(SceneConfig(size=(160, 120), n_frames=80, n_objects=0, rng=2), tmp_path / "b", progress=False)
    assert long.occupancy is not None and short.occupancy is not None
    assert long.occupancy.n_cells <= 1.05 * short.occupancy.n_cells


# -- tracks --------------------------------------------------------------------------------
def test_appearance_keeps_a_track_when_the_regions_stop():
    rng = np.random.default_rng(0)
    ground = rng.integers(90, 110, (120, 160, 3), dtype=np.uint8)
    target = rng.integers(0, 256, (20, 24, 3), dtype=np.uint8)
    tracks = HybridTracker()
    for t in range(12):
        frame = ground.copy()
        x = 30 + 3 * t
        frame[50:70, x : x + 24] = target
        regions = np.array([[x, 50, 24, 20]], float) if t < 4 else np.zeros((0, 4))  # the residual vanishes
        reported = tracks.update(frame, regions)
        assert len(reported) == 1 and reported[0].id == 1
        assert abs(reported[0].box[0] - x) < 4, (t, reported[0].box)
        assert reported[0].source == ("region" if t < 4 else "appearance")


def test_a_scene_change_ends_every_track_and_its_appearance():
    """After a cut the objects tracked are gone: neither a region of the new scene nor the
    colours under the old boxes may continue their tracks (the pipeline calls ``end_all`` at a
    detector's scene change)."""
    rng = np.random.default_rng(0)
    ground = rng.integers(90, 110, (120, 160, 3), dtype=np.uint8)
    frame = ground.copy()
    frame[50:70, 30:54] = rng.integers(0, 256, (20, 24, 3), dtype=np.uint8)
    box = np.array([[30, 50, 24, 20]], float)
    tracks = HybridTracker()
    assert [t.id for t in tracks.update(frame, box)] == [1]
    assert [t.id for t in tracks.update(frame, np.zeros((0, 4)))] == [1]  # appearance keeps it
    tracks.end_all()
    assert tracks.update(frame, np.zeros((0, 4))) == []  # nothing follows the old colours
    assert tracks.update(frame, box, np.array([False])) == []  # an old object's region starts nothing
    assert [t.id for t in tracks.update(frame, box)] == [2]  # a new declaration: a new id


def test_a_lost_track_ends_after_max_age():
    ground = np.full((120, 160, 3), 100, np.uint8)
    ground[50:70, 30:54] = 250
    tracks = HybridTracker(resolve_config(overrides={"tracking.max_age": 2}).tracking)
    assert len(tracks.update(ground, np.array([[30.0, 50, 24, 20]]))) == 1
    blank = np.full_like(ground, 100)  # the object is gone: no region, no appearance match
    assert [len(tracks.update(blank, np.zeros((0, 4)))) for _ in range(4)] == [0, 0, 0, 0]
    assert len(tracks._tracker) == 0


# -- calibration and metrics ---------------------------------------------------------------
def test_a_lower_false_alarm_rate_needs_a_higher_threshold():
    from kinetrack.detection import threshold_for_false_alarm_rate as calibrate

    # settings that leave the null scene some false evidence to calibrate on: at the defaults
    # its flow, at the full resolution of these small frames (``flow_options``), leaves none,
    # and every threshold is the floor, 1
    config = DetectorConfig(threshold=100.0, min_sigma=0.1, min_area=5)
    assert calibrate(0.05, size=(160, 120), frames=60) == 1.0
    loose = calibrate(0.05, size=(160, 120), config=config, frames=60)
    strict = calibrate(0.001, size=(160, 120), config=config, frames=60)
    assert 1.0 <= loose < strict
    with pytest.raises(ValueError, match="far must be"):
        calibrate(1.5, size=(160, 120))
    with pytest.raises(TypeError, match="DetectorConfig"):
        calibrate(0.05, size=(160, 120), config=PipelineConfig())
    # the old home: the same number, with a deprecation warning, from a PipelineConfig as before
    with pytest.warns(DeprecationWarning, match="kinetrack.detection.threshold_for_false_alarm_rate"):
        old = threshold_for_false_alarm_rate(0.05, size=(160, 120), config=PipelineConfig(detector=config), frames=60)
    assert old == loose


def test_roc_auc_matches_scikit_learn_with_ties():
    from sklearn.metrics import roc_auc_score

    rng = np.random.default_rng(3)
    labels = rng.random(500) < 0.3
    scores = np.round(rng.normal(labels * 0.8, 1.0), 1)  # rounded: many ties
    assert roc_auc(labels, scores) == pytest.approx(roc_auc_score(labels, scores), abs=1e-12)
    assert roc_auc(labels, -scores) == pytest.approx(1 - roc_auc(labels, scores))
    with pytest.raises(ValueError, match="both classes"):
        roc_auc(np.ones(3, bool), np.arange(3.0))


def test_a_turning_camera_re_anchors_the_chain_before_it_degenerates():
    """Regression (DAVIS car-turn): the chained homographies of a turning camera sent the view
    towards the plane's horizon, and the map of the plane asked for 18 TiB."""
    from kinetrack.pipeline import PlaneChain

    w, h = 320, 240
    k = np.array([[w, 0, w / 2], [0, w, h / 2], [0, 0, 1.0]])
    c, s = np.cos(np.deg2rad(3)), np.sin(np.deg2rad(3))
    step = k @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ np.linalg.inv(k)
    chain = PlaneChain((w, h))
    for t in range(1, 31):  # 90 degrees
        chain.update(step, t)
        view = chain.to_plane(np.array([[0.0, 0.0], [w - 1.0, h - 1.0], [0.0, h - 1.0], [w - 1.0, 0.0]]))
        assert np.isfinite(view).all() and np.abs(view).max() < 40 * w
    assert len(chain.anchors) >= 2 and chain.anchors[0].reason == "start"
    assert {a.reason for a in chain.anchors[1:]} <= {"horizon", "area", "extent"}
    # up to the first re-anchoring, the chain is the product of the steps
    first = chain.anchors[1].frame
    replay = PlaneChain((w, h))
    for t in range(1, first):
        replay.update(step, t)
    expected = np.linalg.matrix_power(step, first - 1)
    np.testing.assert_allclose(replay.H, expected / expected[2, 2], atol=1e-9)


def test_a_map_over_a_huge_extent_renders_at_a_capped_size():
    from kinetrack.mapping._sparse import grid_points
    from kinetrack.pipeline._run import _MapSegments
    from kinetrack.report._sinks import MAX_MAP_CELLS, _render_resolution

    segments = _MapSegments(0)
    rng = np.random.default_rng(0)
    points = np.concatenate([rng.uniform(0, 5, (200, 2)), [[4000.0, 3000.0]]])  # one far sample
    segments.add(points, rng.random(len(points)) < 0.2, 10)
    segments.add(np.full((3, 2), np.inf), np.zeros(3, bool), 11)  # a point at the horizon is dropped
    occupancy, span = segments.result()
    assert span == (0, 10) and np.isfinite(occupancy.bounds).all()
    resolution = _render_resolution(occupancy.bounds, 0.1)
    _, shape = grid_points(occupancy.bounds, resolution)
    assert resolution > 0.1 and shape[0] * shape[1] <= MAX_MAP_CELLS * 1.01
    assert _render_resolution((0.0, 0.0, 5.0, 5.0), 0.1) == 0.1  # a small map keeps the asked resolution
