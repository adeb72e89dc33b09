"""Tracking: agreement with filterpy, invariants, association known answers, MOT metrics."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack.datasets import MotRecords, read_mot
from kinetrack.evaluation import iou_matrix, mot_metrics
from kinetrack.tracking import (
    KalmanFilter,
    MultiObjectTracker,
    TrackerConfig,
    constant_acceleration,
    constant_velocity,
    gate_threshold,
    gnn_assignment,
    greedy_assignment,
    jpda_weights,
    kalman_filter,
    kalman_predict,
    kalman_update,
    mahalanobis_gate,
    pda_update,
    random_walk,
    rts_smoother,
    track_records,
)

import filterpy.kalman as filterpy  # the [test] extra installs it


def _sequence(model, steps, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=model.dim_state)
    zs = []
    for _ in range(steps):
        x = model.F @ x + rng.multivariate_normal(np.zeros(model.dim_state), model.Q)
        zs.append(model.H @ x + rng.multivariate_normal(np.zeros(model.dim_measurement), model.R))
    return np.array(zs)


@pytest.mark.parametrize("make", [constant_velocity, constant_acceleration])
@pytest.mark.parametrize("seed", [0, 1])
def test_filter_and_smoother_match_filterpy(make, seed):
    rng = np.random.default_rng(seed)
    model = make(2, dt=rng.uniform(0.1, 2), q=rng.uniform(0.1, 3), r=rng.uniform(0.5, 4))
    zs = _sequence(model, 60, seed)
    zs[[7, 8, 30]] = np.nan  # missing measurements
    n = model.dim_state
    x0, P0 = np.zeros(n), np.eye(n) * 10.0
    ours = kalman_filter(zs, model, x0, P0)
    kf = filterpy.KalmanFilter(dim_x=n, dim_z=model.dim_measurement)
    kf.F, kf.Q, kf.H, kf.R = model.F, model.Q, model.H, model.R
    kf.x, kf.P = x0[:, None].copy(), P0.copy()
    xs, Ps, loglik = [], [], 0.0
    for k, z in enumerate(zs):
        if k:
            kf.predict()
        if np.isnan(z).all():
            kf.update(None)
        else:
            kf.update(z)
            loglik += kf.log_likelihood
        xs.append(kf.x.ravel().copy())
        Ps.append(kf.P.copy())
    assert np.abs(ours.x - np.array(xs)).max() < 1e-9
    assert np.abs(ours.P - np.array(Ps)).max() < 1e-9
    assert ours.log_likelihood == pytest.approx(loglik, abs=1e-9)
    smoothed = rts_smoother(ours, model)
    sx, sP, _, _ = filterpy.rts_smoother(np.array(xs)[..., None], np.array(Ps), [model.F] * len(zs), [model.Q] * len(zs))
    assert np.abs(smoothed.x - sx[..., 0]).max() < 1e-9
    assert np.abs(smoothed.P - sP).max() < 1e-9


def test_batched_smoother_equals_the_per_track_smoother():
    model = constant_velocity(2, q=0.7, r=1.5)
    zs = np.stack([_sequence(model, 40, seed) for seed in range(3)], axis=1)  # (T, 3, 2)
    zs[5, 1] = np.nan
    n = model.dim_state
    batch = rts_smoother(kalman_filter(zs, model, np.zeros((3, n)), np.broadcast_to(np.eye(n) * 10.0, (3, n, n)).copy()), model)
    for b in range(3):
        one = rts_smoother(kalman_filter(zs[:, b], model, np.zeros(n), np.eye(n) * 10.0), model)
        assert np.abs(batch.x[:, b] - one.x).max() < 1e-9 and np.abs(batch.P[:, b] - one.P).max() < 1e-9
        assert np.abs(batch.C[:, b] - one.C).max() < 1e-9
    # smoothing never increases the variance, and the last step is the filter's
    assert (np.diagonal(batch.P, axis1=-2, axis2=-1) <= np.diagonal(kalman_filter(zs, model, np.zeros((3, n)), np.broadcast_to(np.eye(n) * 10.0, (3, n, n)).copy()).P, axis1=-2, axis2=-1) + 1e-12).all()


def test_batched_step_equals_the_per_track_loop():
    model = constant_velocity(2, q=0.5, r=2.0)
    rng = np.random.default_rng(3)
    B, n = 1000, model.dim_state
    x = rng.normal(size=(B, n))
    A = rng.normal(size=(B, n, n))
    P = A @ np.swapaxes(A, 1, 2) + np.eye(n)
    z = rng.normal(size=(B, 2))
    z[::7] = np.nan
    xp, Pp = kalman_predict(x, P, model)
    batch = kalman_update(xp, Pp, z, model)
    for i in range(0, B, 37):
        xi, Pi = kalman_predict(x[i], P[i], model)
        one = kalman_update(xi, Pi, z[i], model)
        assert np.allclose(batch.x[i], one.x, atol=1e-12) and np.allclose(batch.P[i], one.P, atol=1e-12)
        assert batch.log_likelihood[i] == pytest.approx(float(one.log_likelihood), abs=1e-12)
    assert np.array_equal(batch.x[::7], xp[::7]) and (batch.log_likelihood[::7] == 0).all()


def test_covariance_stays_symmetric_positive_definite_over_10000_steps():
    model = constant_acceleration(2, dt=0.1, q=1e-3, r=1e-2)
    rng = np.random.default_rng(4)
    kf = KalmanFilter(model, np.zeros(6), np.eye(6) * 1e3)
    for k in range(10_000):
        kf.predict().update(None if k % 50 == 3 else rng.normal(size=2))
        assert np.array_equal(kf.P, kf.P.T)
    assert np.linalg.eigvalsh(kf.P).min() > 0


def test_missing_measurements_only_predict():
    model = random_walk(1, q=1.0, r=1.0)
    result = kalman_filter(np.array([[0.0], [np.nan], [np.nan]]), model, np.zeros(1), np.eye(1))
    assert np.allclose(result.x[:, 0], result.x[0, 0])
    assert result.P[2, 0, 0] == pytest.approx(result.P[0, 0, 0] + 2.0)  # variance grows by q per step
    with pytest.raises(ValueError, match="all-NaN row"):
        kalman_update(np.zeros(2), np.eye(2), np.array([np.nan, 1.0]), random_walk(2))


def test_pda_with_one_measurement_certain_detection_and_no_clutter_is_the_kalman_update():
    model = constant_velocity(2, q=0.3, r=1.5)
    rng = np.random.default_rng(5)
    x = rng.normal(size=4)
    P = np.diag([2.0, 3.0, 1.0, 0.5])
    z = rng.normal(size=2)
    pda = pda_update(x, P, z[None], model, detection_probability=1.0, gate_probability=1.0, clutter_density=0.0)
    kalman = kalman_update(x, P, z, model)
    assert np.abs(pda.x - kalman.x).max() < 1e-9 and np.abs(pda.P - kalman.P).max() < 1e-9
    assert pda.betas.tolist() == [0.0, 1.0]
    # with clutter and a missed-detection chance, the update is softer and P larger
    soft = pda_update(x, P, np.stack([z, z + 3]), model, detection_probability=0.8, clutter_density=0.01)
    assert soft.betas.sum() == pytest.approx(1.0) and soft.betas[0] > 0
    assert np.trace(soft.P) > np.trace(kalman.P)


def test_jpda_weights_by_enumeration():
    # two targets, one measurement each, no sharing: JPDA reduces to PDA per target
    L = np.array([[0.5, 0.0], [0.0, 0.2]])
    betas = jpda_weights(L, L > 0, detection_probability=0.9, clutter_density=0.1)
    assert np.allclose(betas.sum(axis=1), 1)
    # events for target 0: missed (weight 1 - P_D, its measurement is clutter: lambda) or detected
    assert betas[0, 1] == pytest.approx(0.9 * 0.5 / (0.1 * 0.1 + 0.9 * 0.5))
    # two targets sharing one measurement: it can only belong to one of them
    shared = jpda_weights(np.array([[1.0], [1.0]]), np.ones((2, 1), bool), detection_probability=0.9, clutter_density=0.0)
    assert shared[:, 1].sum() == pytest.approx(1.0) and shared[0, 1] == pytest.approx(0.5)


def test_gating_and_assignment():
    assert gate_threshold(0.95, 2) == pytest.approx(5.99, abs=0.01)
    d2, inside = mahalanobis_gate(np.zeros((1, 2)), np.eye(2)[None], np.array([[1.0, 1.0], [3.0, 3.0]]))
    assert np.allclose(d2, [[2.0, 18.0]]) and inside.tolist() == [[True, False]]
    cost = np.array([[1.0, 2.0], [1.1, 10.0]])
    # greedy takes (0, 0) first and is left with (1, 1): total 11; GNN finds 3.1
    greedy, gnn = greedy_assignment(cost), gnn_assignment(cost)
    assert greedy.matches.tolist() == [[0, 0], [1, 1]]
    assert gnn.matches.tolist() == [[0, 1], [1, 0]]
    gated = gnn_assignment(cost, max_cost=1.5)
    assert gated.matches.tolist() == [[0, 0]] and gated.unmatched_rows.tolist() == [1]


def test_observability():
    model = constant_velocity(2)
    assert model.observable
    from kinetrack.tracking import LinearGaussianModel

    velocity_only = LinearGaussianModel(F=model.F, Q=model.Q, H=np.hstack([np.zeros((2, 2)), np.eye(2)]), R=np.eye(2))
    assert not velocity_only.observable  # position cannot be recovered from velocity alone


def test_tracker_keeps_identities_through_a_crossing_and_accepts_empty_frames():
    tracker = MultiObjectTracker()
    ids = {}
    for t in range(20):
        boxes = np.array([[10.0 + 10 * t, 100, 30, 60], [210.0 - 10 * t, 100, 30, 60]])
        if t == 10:
            boxes = np.zeros((0, 4))
        for track in tracker.update(boxes):
            if track.state == "confirmed" and t > 3:
                side = "left" if track.velocity[0] > 0 else "right"
                ids.setdefault(side, set()).add(track.id)
    assert set(ids) == {"left", "right"} and all(len(v) == 1 for v in ids.values()), ids  # one identity per walker, through the crossing and the empty frame
    other = MultiObjectTracker()
    assert other.update(np.array([[0.0, 0, 10, 10]]))[0].id == 1  # identities are per tracker


def test_only_allowed_detections_start_tracks():
    tracker = MultiObjectTracker(TrackerConfig(min_hits=0))
    boxes = np.array([[10.0, 10, 20, 20], [100, 100, 20, 20]])
    assert [t.id for t in tracker.update(boxes, births=np.array([True, False]))] == [1]
    tracks = tracker.update(boxes + [2, 0, 0, 0], births=np.array([False, False]))  # the first still updates its track
    assert [(t.id, t.time_since_update) for t in tracks] == [(1, 0)]
    with pytest.raises(ValueError, match="births must have shape"):
        tracker.update(boxes, births=np.array([True]))


def test_tracker_rejects_bad_boxes():
    tracker = MultiObjectTracker()
    with pytest.raises(ValueError, match="boxes row 1 must be finite with positive width"):
        tracker.update(np.array([[0, 0, 10, 10], [0, 0, -1, 10.0]]))
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        tracker.update(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="association must be one of"):
        TrackerConfig(association="hungarian")


def test_mot_metrics_known_counts():
    gt = MotRecords.from_arrays([0, 0, 1, 1, 2, 2], [1, 2, 1, 2, 1, 2], [[0, 0, 10, 10], [50, 0, 10, 10]] * 3)
    perfect = mot_metrics(gt, gt)
    assert perfect.mota == 1 and perfect.idf1 == 1 and perfect.motp == 1 and perfect.id_switches == 0
    swapped = MotRecords.from_arrays([0, 0, 1, 1, 2, 2], [5, 6, 6, 5, 6, 5], gt.boxes)
    m = mot_metrics(gt, swapped)
    assert m.id_switches == 2 and m.mota == pytest.approx(1 - 2 / 6)
    empty = MotRecords.from_arrays(np.zeros(0), np.zeros(0), np.zeros((0, 4)))
    assert mot_metrics(gt, empty).false_negatives == 6
    assert iou_matrix(gt.boxes[:1], gt.boxes[:2]).tolist() == [[1.0, 0.0]]


@pytest.mark.real_data
def test_mot_metrics_reproduce_the_devkit_on_tud_campus(data_root):
    folder = data_root / "mot" / "TUD-Campus"
    m = mot_metrics(read_mot(folder / "gt.txt"), read_mot(folder / "cem_result.txt"))
    assert m.mota == pytest.approx(0.526, abs=0.001)  # official devkit: MOTA 52.6 %
    assert m.idf1 == pytest.approx(0.558, abs=0.005)  # IDF1 55.8 %


@pytest.mark.real_data
def test_tracker_on_tud_campus_beats_sort(data_root):
    folder = data_root / "mot" / "TUD-Campus"
    det, gt = read_mot(folder / "det.txt", strict=True), read_mot(folder / "gt.txt")
    m = mot_metrics(gt, track_records(det))
    assert m.mota >= 0.627  # SORT's published MOTA on the same detections
    assert m.mota >= 0.645 and m.idf1 >= 0.69  # recorded 2026-12-21: 64.9 %, 69.9 %, less a margin of 0.4 / 0.9 points
    sort = mot_metrics(gt, track_records(det, TrackerConfig(max_age=1, keep_confirmed=False)))  # SORT's own settings
    assert sort.mota == pytest.approx(0.632, abs=0.001) and sort.idf1 == pytest.approx(0.607, abs=0.001)  # the SORT re-implementation of benchmarks/_sort.py scores the same


def test_a_confirmed_track_missed_once_is_reported_at_its_next_detection():
    """keep_confirmed: a walker the detector misses for a frame keeps being reported when it is
    found again; with SORT's rule its streak restarts and it is hidden for min_hits - 1 frames."""
    boxes = [np.array([[10.0 + 4 * t, 50, 20, 40]]) for t in range(10)]
    boxes[5] = np.zeros((0, 4))  # missed at frame 5
    reported = {}
    for keep in (True, False):
        tracker = MultiObjectTracker(TrackerConfig(max_age=2, keep_confirmed=keep))
        reported[keep] = [any(t.state == "confirmed" for t in tracker.update(b)) for b in boxes]
    assert reported[True] == [True] * 5 + [False] + [True] * 4
    assert reported[False] == [True] * 5 + [False, False, False] + [True] * 2


def test_strict_reading_names_the_line(tmp_path):
    path = tmp_path / "det.txt"
    path.write_text("1,-1,0,0,10,10,0.9\n2,-1,0,0,10,10,0.9\n1,-1,5,5,10,10,0.9\n")
    with pytest.raises(ValueError, match="line 3: frame 1 comes after frame 2"):
        read_mot(path, strict=True)
    assert len(read_mot(path)) == 3  # ground truth may be in identity order
    path.write_text("1,-1,0,0,10,10,0.9\n1,-1,0,0,-4,10,0.9\n")
    with pytest.raises(ValueError, match="line 2: box .* positive width and height"):
        read_mot(path, strict=True)
