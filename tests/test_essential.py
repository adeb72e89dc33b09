"""Calibrated two views: the essential matrix, its four poses, cheirality, against a synthetic
scene with known pose and against OpenCV's findEssentialMat / recoverPose."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kinetrack.geometry import (
    decompose_essential,
    essential_from_pose,
    find_essential,
    triangulate_points,
)

K = np.array([[520.0, 0.0, 320.0], [0.0, 510.0, 240.0], [0.0, 0.0, 1.0]])


def _rotation(axis, degrees: float) -> np.ndarray:
    R, _ = cv2.Rodrigues(np.asarray(axis, np.float64) / np.linalg.norm(axis) * np.deg2rad(degrees))
    return R


def _angle(R1: np.ndarray, R2: np.ndarray) -> float:
    """Degrees of the rotation R1^T R2."""
    return float(np.rad2deg(np.arccos(np.clip((np.trace(R1.T @ R2) - 1) / 2, -1, 1))))


def _direction_error(t1: np.ndarray, t2: np.ndarray) -> float:
    t1, t2 = np.ravel(t1) / np.linalg.norm(t1), np.ravel(t2) / np.linalg.norm(t2)
    return float(np.rad2deg(np.arccos(np.clip(t1 @ t2, -1, 1))))


def _scene(seed: int, n: int = 300, outliers: float = 0.3, noise: float = 0.5):
    """Points in front of both cameras, their pixels in both views (noisy), a fraction of
    view 2's replaced by random pixels; R, t unit, and which are outliers."""
    rng = np.random.default_rng(seed)
    R = _rotation(rng.normal(size=3), rng.uniform(3, 10))
    t = rng.normal(size=3)
    t[2] = abs(t[2]) * 0.3  # mostly sideways: a camera moving along a street
    t /= np.linalg.norm(t)
    X = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(5, 15, n)])
    X2 = X @ R.T + t
    assert (X2[:, 2] > 0).all()

    def pixels(P):
        p = P @ K.T
        return p[:, :2] / p[:, 2:]

    x1 = pixels(X) + rng.normal(0, noise, (n, 2))
    x2 = pixels(X2) + rng.normal(0, noise, (n, 2))
    bad = rng.random(n) < outliers
    x2[bad] = rng.uniform([0, 0], [640, 480], (int(bad.sum()), 2))
    return x1, x2, R, t, bad


def test_essential_from_pose_has_the_essential_singular_values_and_decomposes_back():
    R, t = _rotation([0.2, 1.0, -0.3], 12.0), np.array([0.6, -0.2, 0.77])
    t /= np.linalg.norm(t)
    E = essential_from_pose(R, t)
    assert np.allclose(np.linalg.svd(E, compute_uv=False), [1, 1, 0], atol=1e-12)
    poses = decompose_essential(-3.0 * E)  # any scale and sign
    assert len(poses) == 4
    for Rk, tk in poses:
        assert np.allclose(Rk @ Rk.T, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(Rk), 1.0)
        assert np.isclose(np.linalg.norm(tk), 1.0)
        # each candidate explains E up to scale
        Ek = essential_from_pose(Rk, tk)
        assert min(np.linalg.norm(Ek - E), np.linalg.norm(Ek + E)) < 1e-9
    assert sum(np.allclose(Rk, R, atol=1e-9) and np.allclose(tk, t, atol=1e-9) for Rk, tk in poses) == 1


def test_triangulation_recovers_the_scene_and_only_the_true_pose_puts_it_in_front():
    rng = np.random.default_rng(3)
    R, t = _rotation([0.0, 1.0, 0.1], 8.0), np.array([1.0, 0.0, 0.1])
    X = np.column_stack([rng.uniform(-2, 2, 40), rng.uniform(-2, 2, 40), rng.uniform(4, 9, 40)])
    X2 = X @ R.T + t
    x1, x2 = X[:, :2] / X[:, 2:], X2[:, :2] / X2[:, 2:]
    Xh = triangulate_points(x1, x2, R, t)
    assert np.allclose(Xh[:, :3], X, atol=1e-9) and np.allclose(Xh[:, 3], 1.0)
    from kinetrack.geometry._epipolar import cheirality

    poses = decompose_essential(essential_from_pose(R, t / np.linalg.norm(t)))
    best, in_front, _ = cheirality(x1, x2, poses)
    assert np.allclose(poses[best][0], R, atol=1e-9) and in_front[best] == 40
    assert sorted(in_front.tolist())[:3] == [0, 0, 0]  # the twisted pair and the mirrored ones put every point behind a camera


def test_find_essential_recovers_the_pose_under_outliers_as_well_as_opencv():
    ours, theirs = [], []
    for seed in range(8):
        x1, x2, R, t, bad = _scene(seed)
        result = find_essential(x1, x2, K, rng=seed)
        assert result.ok, result.reason
        assert np.allclose(np.linalg.svd(result.E, compute_uv=False), [1, 1, 0], atol=1e-9)
        # the outliers are found: nearly all rejected (a random pixel can fall near its
        # epipolar line), every inlier kept
        assert result.inliers[bad].mean() < 0.1 and result.inliers[~bad].mean() > 0.98
        assert result.in_front >= 0.95 * result.n_inliers
        ours.append((_angle(result.R, R), _direction_error(result.t, t)))
        assert ours[-1][0] < 1.0 and ours[-1][1] < 3.0, ours[-1]
        # OpenCV on the same data: 5-point samples, MAGSAC++ (its most accurate), recoverPose
        E_cv, mask = cv2.findEssentialMat(x1, x2, K, method=cv2.USAC_MAGSAC, prob=0.999, threshold=1.5)
        _, R_cv, t_cv, _ = cv2.recoverPose(E_cv[:3], x1, x2, K, mask=mask)
        theirs.append((_angle(R_cv, R), _direction_error(t_cv, t)))
    ours, theirs = np.median(ours, axis=0), np.median(theirs, axis=0)
    # measured (2026-12-18): medians ours 0.20 / 0.45 degrees (rotation / translation direction), OpenCV 0.21 / 0.51
    assert (ours <= 1.5 * theirs).all(), (ours, theirs)


def test_find_essential_with_two_camera_matrices():
    x1, x2, R, t, _ = _scene(7, outliers=0.0, noise=0.0)
    K2 = np.array([[600.0, 0.0, 300.0], [0.0, 600.0, 250.0], [0.0, 0.0, 1.0]])
    # view 2's pixels as a camera with K2 would see them
    rays = np.column_stack([x2, np.ones(len(x2))]) @ np.linalg.inv(K).T
    p2 = rays @ K2.T
    result = find_essential(x1, p2[:, :2] / p2[:, 2:], K, K2=K2, rng=0)
    assert result.ok and _angle(result.R, R) < 1e-6 and _direction_error(result.t, t) < 1e-6


def test_find_essential_bad_input_is_named():
    x1, x2, *_ = _scene(8)
    with pytest.raises(ValueError, match="K must be"):
        find_essential(x1, x2, np.eye(2))
    with pytest.raises(ValueError, match="K must be"):
        find_essential(x1, x2, [[500.0, 0, 320], [5.0, 500, 240], [0, 0, 1]])
    with pytest.raises(ValueError, match="K2 must be"):
        find_essential(x1, x2, K, K2=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="x2"):
        find_essential(x1, x2[:, :1], K)
    few = find_essential(x1[:5], x2[:5], K)
    assert not few.ok and "at least 8" in few.reason and few.R is None
    with pytest.raises(ValueError, match="E must"):
        decompose_essential(np.zeros((3, 3)))
