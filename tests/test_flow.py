"""Optical flow: known motions, invariants, bad input, real-data regression bounds."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kinetrack.datasets import read_middlebury, read_sintel
from kinetrack.flow import angular_error, dense, endpoint_error, flow_to_colour, forward_backward_error, track_points
from kinetrack.geometry import warp_image

MARGIN = 24  # px ignored at the borders, where a warp uncovers unknown content


def _texture(shape=(240, 320), seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    fine = cv2.GaussianBlur(rng.random(shape).astype(np.float32), (0, 0), 1.5)
    coarse = cv2.resize(rng.random((shape[0] // 16, shape[1] // 16)).astype(np.float32), shape[::-1], interpolation=cv2.INTER_CUBIC)
    image = 0.6 * fine / fine.max() + 0.4 * coarse
    return np.clip(image, 0, 1).astype(np.float32)


def _warp_pair(H: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """image1 = image0 seen through H (I1(H x) = I0(x)), and the true flow H x - x."""
    image0 = _texture()
    h, w = image0.shape
    image1 = warp_image(image0, H, interpolation="cubic", border="reflect")
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    q = np.stack([xs, ys, np.ones_like(xs)], axis=-1) @ H.T
    truth = (q[..., :2] / q[..., 2:] - np.stack([xs, ys], axis=-1)).astype(np.float32)
    return image0, image1, truth


def _inner(flow: np.ndarray) -> np.ndarray:
    return flow[MARGIN:-MARGIN, MARGIN:-MARGIN]


@pytest.mark.parametrize("method", ["fast", "opencv", "accurate", "lk"])
def test_zero_motion_gives_zero_flow(method):
    image = _texture()
    flow = dense(image, image, method=method)
    assert flow.dtype == np.float32 and flow.shape == image.shape + (2,)
    assert np.abs(flow).max() < 1e-3


@pytest.mark.parametrize("method", ["fast", "opencv", "accurate", "lk"])
@pytest.mark.parametrize(
    "H",
    [
        np.array([[1, 0, 2.5], [0, 1, -1.5], [0, 0, 1.0]]),  # translation
        np.array([[1.02, 0.01, -2.0], [-0.015, 0.99, 1.0], [0, 0, 1.0]]),  # affine
        np.array([[1.01, 0.005, -1.0], [0.004, 1.0, 0.5], [2e-5, 1e-5, 1.0]]),  # homography
    ],
    ids=["translation", "affine", "homography"],
)
def test_known_warps_are_recovered(method, H):
    image0, image1, truth = _warp_pair(H)
    flow = dense(image0, image1, method=method)
    assert endpoint_error(_inner(flow), _inner(truth)) < 0.1


def test_gray_and_rgb_float32_and_float64_agree():
    image0, image1, _ = _warp_pair(np.array([[1, 0, 1.5], [0, 1, 0.5], [0, 0, 1.0]]))
    gray = dense(image0, image1)
    rgb = dense(np.repeat(image0[..., None], 3, axis=2), np.repeat(image1[..., None], 3, axis=2))
    double = dense(image0.astype(np.float64), image1.astype(np.float64))
    assert np.abs(gray - rgb).max() < 1e-3
    assert np.abs(gray - double).max() < 1e-3


def test_bad_input_names_the_argument():
    image = _texture((32, 32))
    with pytest.raises(ValueError, match="image0 and image1 must have the same size"):
        dense(image, image[:, :20])
    with pytest.raises(ValueError, match="image1 must not be empty"):
        dense(image, np.zeros((0, 32), np.float32))
    bad = image.copy()
    bad[3, 3] = np.nan
    with pytest.raises(ValueError, match="image1 contains NaN"):
        dense(image, bad)
    with pytest.raises(ValueError, match="method must be one of"):
        dense(image, image, method="horn")
    with pytest.raises(ValueError, match="preset must be one of"):
        dense(image, image, method="opencv", preset="slow")
    with pytest.raises(ValueError, match=r"points must be a finite array of shape \(N, 2\)"):
        track_points(image, image, np.zeros((3, 3)))


def test_track_points_follows_a_known_warp_and_flags_the_aperture_problem():
    H = np.array([[1.01, 0.0, 3.3], [0.0, 1.01, -2.2], [0, 0, 1.0]])
    image0, image1, truth = _warp_pair(H)
    corners = cv2.goodFeaturesToTrack((image0 * 255).astype(np.uint8), 200, 0.01, 8).reshape(-1, 2).astype(np.float64)
    corners = corners[(corners > MARGIN).all(axis=1) & (corners[:, 0] < 320 - MARGIN) & (corners[:, 1] < 240 - MARGIN)]
    result = track_points(image0, image1, corners)
    expected = corners + cv2.remap(truth, corners[:, 0].astype(np.float32)[:, None], corners[:, 1].astype(np.float32)[:, None], cv2.INTER_LINEAR).reshape(-1, 2)
    assert result.status.mean() > 0.95
    assert np.median(np.linalg.norm(result.points[result.status] - expected[result.status], axis=1)) < 0.05
    flat = np.full((60, 60), 0.5, np.float32)
    flat[:, 30:] = 0.8  # a vertical edge: only the normal flow is observable
    edge = track_points(flat, flat, np.array([[30.0, 30.0], [10.0, 10.0]]))
    assert not edge.status.any()


def test_metrics_and_colour_coding():
    truth = np.zeros((4, 4, 2), np.float32)
    flow = truth.copy()
    flow[..., 0] = 1.0
    assert endpoint_error(flow, truth) == pytest.approx(1.0)
    assert angular_error(flow, truth) == pytest.approx(45.0)
    truth[0, 0] = np.nan
    assert endpoint_error(flow, truth) == pytest.approx(1.0)  # unknown truth is skipped
    assert np.nanmax(forward_backward_error(flow, -flow)) < 1e-6
    colours = flow_to_colour(np.stack([np.cos(np.linspace(0, 6, 16)), np.sin(np.linspace(0, 6, 16))], -1).reshape(4, 4, 2).astype(np.float32))
    assert colours.shape == (4, 4, 3) and colours.dtype == np.uint8 and len(np.unique(colours.reshape(-1, 3), axis=0)) > 8
    assert (flow_to_colour(np.zeros((2, 2, 2), np.float32)) == 255).all()  # still is white


@pytest.mark.real_data
@pytest.mark.parametrize("method", ["fast", "opencv"])
def test_grove3_epe_stays_below_its_recorded_bound(data_root, method):
    pair = read_middlebury(data_root / "flow" / "middlebury" / "Grove3")
    assert endpoint_error(dense(pair.image0, pair.image1, method=method), pair.flow, mask=pair.valid) < 1.20  # recorded 2026-12: fast 1.15, opencv 1.12


def test_the_two_dis_implementations_agree():
    """Ours and OpenCV's dense inverse search are one method: on a known warp their flows
    differ by less than either's error."""
    image0, image1, _ = _warp_pair(np.array([[1.01, 0.005, -1.0], [0.004, 1.0, 0.5], [2e-5, 1e-5, 1.0]]))
    ours, theirs = dense(image0, image1, method="fast"), dense(image0, image1, method="opencv")
    assert endpoint_error(_inner(ours), _inner(theirs)) < 0.1


@pytest.mark.real_data
def test_sintel_pairs_are_read(data_root):
    pair = read_sintel(data_root / "flow" / "sintel" / "clean" / "alley_1", 2)
    assert pair.image0.shape == (436, 1024, 3) and pair.flow.shape == (436, 1024, 2)
    assert 0.9 < pair.valid.mean() <= 1.0 and pair.occluded.any()
    assert endpoint_error(dense(pair.image0, pair.image1), pair.flow, mask=pair.valid) < 0.6  # recorded: 0.53
