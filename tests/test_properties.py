"""Property-based tests (hypothesis): random valid inputs never crash and keep their invariants;
random invalid inputs give the documented error."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from kinetrack.detection import DetectorConfig, MinimumDelayDetector
from kinetrack.evaluation import iou_matrix
from kinetrack.flow import dense
from kinetrack.geometry import compose, find_homography, invert, warp_points
from kinetrack.image import sample_bilinear
from kinetrack.tracking import MeanShiftTracker, constant_velocity, kalman_predict, kalman_update

SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


def boxes(n: int):
    side = st.one_of(st.just(0.0), st.floats(0.01, 500))  # empty, or an area that does not underflow
    return st.lists(st.tuples(finite, finite, side, side), min_size=n, max_size=n).map(lambda rows: np.array(rows, np.float64).reshape(-1, 4))


# -- boxes -----------------------------------------------------------------------------------
@SETTINGS
@given(st.integers(1, 6).flatmap(boxes), st.integers(1, 6).flatmap(boxes))
def test_iou_is_in_0_1_and_symmetric(a, b):
    m = iou_matrix(a, b)
    assert m.shape == (len(a), len(b))
    assert np.all((m >= 0) & (m <= 1 + 1e-12))
    np.testing.assert_allclose(m, iou_matrix(b, a).T, atol=1e-12)
    diagonal = np.diag(iou_matrix(a, a))
    np.testing.assert_allclose(diagonal[(a[:, 2] > 0) & (a[:, 3] > 0)], 1.0)


# -- homographies ----------------------------------------------------------------------------
@st.composite
def homographies(draw):
    """Well-conditioned homographies: a similarity with a mild perspective part."""
    angle, scale = draw(st.floats(-np.pi, np.pi)), draw(st.floats(0.3, 3.0))
    tx, ty = draw(finite), draw(finite)
    px, py = draw(st.floats(-1e-3, 1e-3)), draw(st.floats(-1e-3, 1e-3))
    c, s = scale * np.cos(angle), scale * np.sin(angle)
    return np.array([[c, -s, tx], [s, c, ty], [px, py, 1.0]])


@SETTINGS
@given(homographies())
def test_a_homography_composed_with_its_inverse_is_the_identity(H):
    np.testing.assert_allclose(compose(H, invert(H)), np.eye(3), atol=1e-8)
    points = np.array([[0.0, 0.0], [100.0, 50.0], [-30.0, 80.0]])
    np.testing.assert_allclose(warp_points(invert(H), warp_points(H, points)), points, atol=1e-6)


@SETTINGS
@given(homographies(), st.integers(0, 2**31 - 1))
def test_find_homography_recovers_exact_correspondences(H, seed):
    rng = np.random.default_rng(seed)
    src = rng.uniform(0, 300, (40, 2))
    result = find_homography(src, warp_points(H, src), rng=seed)
    assert result.ok
    np.testing.assert_allclose(warp_points(result.H, src), warp_points(H, src), atol=1e-3 * (1 + np.abs(warp_points(H, src)).max()))


@SETTINGS
@given(st.sampled_from([(5, 3), (4,), (2, 2, 2)]))
def test_find_homography_names_bad_points(shape):
    with pytest.raises(ValueError, match="src"):
        find_homography(np.zeros(shape), np.zeros(shape))


@SETTINGS
@given(st.integers(0, 3), st.integers(0, 2**31 - 1))
def test_too_few_points_is_a_failed_estimate_not_an_error(n, seed):
    points = np.random.default_rng(seed).uniform(0, 100, (n, 2))
    result = find_homography(points, points + 1.0)
    assert not result.ok and result.reason


# -- Kalman ----------------------------------------------------------------------------------
@SETTINGS
@given(arrays(np.float64, 4, elements=finite), st.lists(arrays(np.float64, 2, elements=finite), min_size=1, max_size=8), st.floats(0.01, 10), st.floats(0.01, 10))
def test_kalman_covariances_stay_symmetric_positive_definite(x, measurements, q, r):
    model = constant_velocity(2, q=q, r=r)
    P = np.eye(4) * 10.0
    for z in measurements:
        x, P = kalman_predict(x, P, model)
        update = kalman_update(x[None], P[None], z[None], model)
        x, P = update.x[0], update.P[0]
        np.testing.assert_allclose(P, P.T, atol=1e-9)
        assert np.linalg.eigvalsh(P).min() > 0
        assert np.isfinite(x).all()


# -- sampling, flow, mean shift, the detector ------------------------------------------------
@SETTINGS
@given(st.integers(1, 40), st.integers(1, 40), st.integers(0, 70000), st.integers(0, 2**31 - 1))
def test_sample_bilinear_matches_pixels_and_stays_in_range(h, w, n, seed):
    rng = np.random.default_rng(seed)
    image = rng.random((h, w)).astype(np.float32)
    x, y = rng.uniform(-5, w + 5, n), rng.uniform(-5, h + 5, n)
    values = sample_bilinear(image, x, y)
    assert values.shape == (n,)
    assert np.all((values >= image.min() - 1e-6) & (values <= image.max() + 1e-6))
    ix, iy = rng.integers(0, w, 10), rng.integers(0, h, 10)
    np.testing.assert_allclose(sample_bilinear(image, ix, iy), image[iy, ix], atol=1e-6)


@SETTINGS
@given(st.integers(8, 64), st.integers(8, 64), st.integers(0, 2**31 - 1), st.booleans())
def test_dense_flow_of_any_image_is_finite_and_zero_for_the_same_image(h, w, seed, colour):
    rng = np.random.default_rng(seed)
    image = rng.integers(0, 256, (h, w, 3) if colour else (h, w), dtype=np.uint8)
    flow = dense(image, image)
    assert flow.shape == (h, w, 2) and flow.dtype == np.float32
    assert np.isfinite(flow).all() and np.abs(flow).max() < 0.5


@SETTINGS
@given(st.sampled_from([np.zeros((4, 5, 2)), np.zeros((0, 5)), np.zeros((4, 5), np.int32)]))
def test_dense_flow_names_bad_images(image):
    with pytest.raises((ValueError, TypeError), match="image0"):
        dense(image, image)


@SETTINGS
@given(st.integers(24, 80), st.integers(24, 80), st.integers(0, 2**31 - 1), st.data())
def test_mean_shift_keeps_its_box_in_the_image(h, w, seed, data):
    rng = np.random.default_rng(seed)
    frames = rng.integers(0, 256, (3, h, w, 3), dtype=np.uint8)
    bw, bh = data.draw(st.integers(4, w // 2)), data.draw(st.integers(4, h // 2))
    x, y = data.draw(st.integers(0, w - bw)), data.draw(st.integers(0, h - bh))
    tracker = MeanShiftTracker()
    tracker.start(frames[0], (x, y, bw, bh))
    for frame in frames[1:]:
        state = tracker.update(frame)
        bx, by, sw, sh = state.box
        assert np.isfinite(state.box).all() and sw > 0 and sh > 0
        assert 0 <= state.similarity <= 1 + 1e-9
        assert bx + sw > 0 and by + sh > 0 and bx < w and by < h  # overlaps the image


@SETTINGS
@given(st.integers(16, 72), st.integers(16, 72), st.integers(0, 2**31 - 1), st.integers(2, 6))
def test_the_same_frame_again_and_again_declares_nothing(h, w, seed, repeats):
    rng = np.random.default_rng(seed)
    frame = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    detector = MinimumDelayDetector(DetectorConfig(threshold=50.0))  # low: anything that accumulates shows
    for _ in range(repeats):
        state = detector.update(frame)
        assert state.declarations == [] and not state.scene_change


@SETTINGS
@given(st.sampled_from(["shape", "dtype", "size"]))
def test_the_detector_names_a_bad_frame(kind):
    detector = MinimumDelayDetector()
    detector.update(np.zeros((32, 48), np.uint8))
    bad = {"shape": np.zeros((32, 48, 2), np.uint8), "dtype": np.zeros((32, 48), np.int64), "size": np.zeros((30, 48), np.uint8)}[kind]
    with pytest.raises((ValueError, TypeError), match="frame"):
        detector.update(bad)
