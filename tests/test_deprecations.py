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
