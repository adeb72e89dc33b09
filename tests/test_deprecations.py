"""Old names kept for one release (#20 item 4): each still works, warns, and gives what the new
name gives."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from kinetrack.datasets import MotRecords
from kinetrack.evaluation import mot_metrics, sot_metrics


def test_sot_metrics_threshold_is_min_iou():
    truth = np.array([[0, 0, 10, 10], [0, 0, 10, 10.0], [0, 0, 10, 10.0]])
    predicted = np.array([[0, 0, 10, 10], [3, 0, 10, 10.0], [6, 0, 10, 10.0]])
    new = sot_metrics(predicted, truth, min_iou=0.4)
    with pytest.warns(DeprecationWarning, match=r"sot_metrics\(min_iou=...\)"):
        old = sot_metrics(predicted, truth, threshold=0.4)
    assert old == new and new.success_rate == pytest.approx(2 / 3)
    with pytest.raises(TypeError, match="both threshold="):
        sot_metrics(predicted, truth, threshold=0.4, min_iou=0.3)


def test_mot_metrics_iou_is_min_iou():
    gt = MotRecords.from_arrays([0, 1, 2], [1, 1, 1], [[0, 0, 10, 10]] * 3)
    hyp = MotRecords.from_arrays([0, 1, 2], [7, 7, 7], [[4, 0, 10, 10]] * 3)  # IoU 0.43
    assert mot_metrics(gt, hyp, min_iou=0.5).mota == pytest.approx(-1.0)  # no match at 0.5: 3 misses, 3 false positives
    new = mot_metrics(gt, hyp, min_iou=0.4)
    with pytest.warns(DeprecationWarning, match=r"mot_metrics\(min_iou=...\)"):
        old = mot_metrics(gt, hyp, iou=0.4)
    assert old == new and new.mota == pytest.approx(1.0)


def test_tracking_bhattacharyya_is_density_bhattacharyya():
    from kinetrack import tracking
    from kinetrack.density import bhattacharyya

    assert "bhattacharyya" not in tracking.__all__
    with pytest.warns(DeprecationWarning, match="kinetrack.density.bhattacharyya"):
        old = tracking.bhattacharyya
    assert old is bhattacharyya
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from kinetrack.tracking import MeanShiftTracker  # the other names do not warn

        assert MeanShiftTracker


def test_geometry_ransac_outcome_is_ransac_result():
    from kinetrack import geometry

    assert "RansacOutcome" not in geometry.__all__ and "RansacResult" in geometry.__all__
    with pytest.warns(DeprecationWarning, match="kinetrack.geometry.RansacResult"):
        old = geometry.RansacOutcome
    assert old is geometry.RansacResult
    result = geometry.ransac(geometry.HomographyModel(np.eye(4, 2) * 10 + 1, np.eye(4, 2) * 10 + 3), rng=0)
    assert isinstance(result, old) and result.ok is False and result.reason  # four points: no consensus of 2 x 4


def test_tracking_kalman_update_is_kalman_update_result():
    from kinetrack import tracking

    assert "KalmanUpdate" not in tracking.__all__
    with pytest.warns(DeprecationWarning, match="kinetrack.tracking.KalmanUpdateResult"):
        old = tracking.KalmanUpdate
    model = tracking.constant_velocity(1)
    assert old is tracking.KalmanUpdateResult and isinstance(tracking.kalman_update(np.zeros(2), np.eye(2), np.ones(1), model), old)


def test_detection_recorder_warns_and_still_records(tmp_path):
    import json

    from kinetrack.detection import MinimumDelayDetector
    from kinetrack.report import DetectionRecorder
    from kinetrack.synth import SceneConfig, render

    video = render(SceneConfig(size=(160, 120), n_frames=12, n_objects=1, start_frames=(3,), rng=1))
    detector = MinimumDelayDetector()
    with pytest.warns(DeprecationWarning, match=r"DetectionRecorder is deprecated: use Pipeline.*sinks="):
        recorder = DetectionRecorder(tmp_path, fps=25, threshold=detector.config.threshold)
    with recorder:
        for frame in video.frames:
            recorder.add(frame, detector.update(frame))
    saved = json.loads((tmp_path / "declarations.json").read_text())
    assert saved["frames"] == 12 and len(saved["declarations"]) == len(recorder.declarations) >= 1


@pytest.mark.parametrize(("old", "new"), [("ObjectTracks", "HybridTracker"), ("TrackConfig", "HybridConfig"), ("TrackedObject", "TrackedObject")])
def test_the_pipelines_tracker_is_kinetrack_tracking_s(old, new):
    from kinetrack import pipeline, tracking

    assert old not in pipeline.__all__ and new in tracking.__all__
    with pytest.warns(DeprecationWarning, match=rf"kinetrack.pipeline.{old} is deprecated: use kinetrack.tracking.{new}"):
        assert getattr(pipeline, old) is getattr(tracking, new)


def test_mean_shift_settings_as_keywords_are_a_config_now():
    from kinetrack.tracking import CamShiftConfig, CamShiftTracker, MeanShiftConfig, MeanShiftTracker

    with pytest.warns(DeprecationWarning, match=r"MeanShiftTracker\(parts=..., color_space=...\) is deprecated: use MeanShiftTracker\(MeanShiftConfig\(parts=..., colour_space=...\)\)"):
        old = MeanShiftTracker(parts=(2, 2), color_space="hsv")
    assert old.config == MeanShiftConfig(parts=(2, 2), colour_space="hsv") == MeanShiftTracker(MeanShiftConfig(parts=(2, 2), colour_space="hsv")).config
    with pytest.warns(DeprecationWarning, match=r"CamShiftTracker\(bins=...\) is deprecated"):
        assert CamShiftTracker(bins=(8, 8, 8)).config == CamShiftConfig(bins=(8, 8, 8))
    with pytest.raises(TypeError, match="a config and settings as keywords"):
        MeanShiftTracker(MeanShiftConfig(), parts=(1, 1))
    with pytest.raises(TypeError, match="config must be a MeanShiftConfig; got dict"):
        MeanShiftTracker({"parts": (1, 1)})


def test_pda_update_is_pda_update_result():
    from kinetrack import tracking

    assert "PDAUpdate" not in tracking.__all__ and "PDAUpdateResult" in tracking.__all__
    with pytest.warns(DeprecationWarning, match=r"kinetrack.tracking.PDAUpdate is deprecated: use kinetrack.tracking.PDAUpdateResult"):
        assert tracking.PDAUpdate is tracking.PDAUpdateResult



@pytest.mark.parametrize("kind", ["OccupancyMap", "SemanticMap"])
def test_maps_flat_settings_are_a_config(kind):
    from kinetrack.mapping import OccupancyConfig, OccupancyMap, SemanticConfig, SemanticMap

    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 4, (800, 2))
    classes = np.digitize(xy[:, 0], [1.5, 3.0])
    probe = rng.uniform(0, 4, (50, 2))
    if kind == "OccupancyMap":
        new, labels = OccupancyMap(OccupancyConfig(tile_size=2.0, margin=0.5)), classes > 0
        with pytest.warns(DeprecationWarning, match=r"OccupancyMap\(tile_size=..., margin=...\) is deprecated: use OccupancyMap\(OccupancyConfig\("):
            old = OccupancyMap(tile_size=2.0, margin=0.5)
        with pytest.raises(TypeError, match="a config and settings"):
            OccupancyMap(OccupancyConfig(), tile_size=2.0)
    else:
        new, labels = SemanticMap(3, SemanticConfig(noise=0.5, tile_size=2.0)), classes
        with pytest.warns(DeprecationWarning, match=r"SemanticMap\(noise=..., tile_size=...\) is deprecated: use SemanticMap\(SemanticConfig\("):
            old = SemanticMap(3, noise=0.5, tile_size=2.0)
        with pytest.raises(TypeError, match="a config and settings"):
            SemanticMap(3, SemanticConfig(), noise=0.5)
    assert old.config == new.config
    for a, b in zip(old.fit(xy, labels).predict(probe), new.fit(xy, labels).predict(probe)):
        assert np.array_equal(a, b)


def test_detection_background_motion_is_background_result():
    from kinetrack import detection

    assert "BackgroundMotion" not in detection.__all__ and "BackgroundResult" in detection.__all__
    with pytest.warns(DeprecationWarning, match="kinetrack.detection.BackgroundResult"):
        old = detection.BackgroundMotion
    assert old is detection.BackgroundResult
    lost = np.full((48, 64, 2), np.nan, np.float32)  # no finite flow: nothing to fit the homography to
    result = detection.estimate_background(np.zeros((48, 64), np.float32), lost)
    assert isinstance(result, old) and result.ok is False and result.reason
    textured = np.random.default_rng(0).random((48, 64)).astype(np.float32)
    fitted = detection.estimate_background(textured, np.ones((48, 64, 2), np.float32))
    assert fitted.ok and fitted.reason == "" and np.allclose(fitted.H, [[1, 0, 1], [0, 1, 1], [0, 0, 1]], atol=1e-6)


def test_colour_is_spelt_colour():
    """One spelling (#20 item 4): the old "color" names warn and give what the new ones give."""
    from kinetrack import flow, report

    field = np.stack([np.cos(np.linspace(0, 6, 16)), np.sin(np.linspace(0, 6, 16))], -1).reshape(4, 4, 2).astype(np.float32)
    assert "flow_to_color" not in flow.__all__ and "track_color" not in report.__all__
    with pytest.warns(DeprecationWarning, match="kinetrack.flow.flow_to_colour"):
        old = flow.flow_to_color
    assert old is flow.flow_to_colour and np.array_equal(old(field), flow.flow_to_colour(field))
    with pytest.warns(DeprecationWarning, match="kinetrack.report.track_colour"):
        assert report.track_color is report.track_colour


def test_read_image_color_is_colour(tmp_path):
    from kinetrack.video import read_image, write_image

    image = np.random.default_rng(0).integers(0, 256, (6, 8, 3), dtype=np.uint8)
    write_image(tmp_path / "a.png", image)
    with pytest.warns(DeprecationWarning, match=r"read_image\(colour=...\)"):
        old = read_image(tmp_path / "a.png", color=False)
    assert np.array_equal(old, read_image(tmp_path / "a.png", colour=False)) and old.ndim == 2
    with pytest.raises(TypeError, match="both color="):
        read_image(tmp_path / "a.png", color=False, colour=False)
