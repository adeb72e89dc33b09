"""Relative pose of two calibrated views against OpenCV (issue: components, item 5).

A synthetic two-view scene per seed: 300 points 5-15 m in front of a 640x480 camera (f = 520
px), view 2 rotated 3-10 degrees about a random axis and moved by a unit translation (mostly
sideways), Gaussian noise sigma = 0.5 px on both views' pixels, a fraction of view 2's pixels
replaced by uniform ones (outliers). Errors: the angle of ``R_est^T R``, and the angle between
the estimated and the true translation directions, degrees. Success: both below 1 and 3
degrees. Ours: ``find_essential`` (8-point samples, MAGSAC scoring, Levenberg-Marquardt on the
essential manifold, cheirality); OpenCV: ``findEssentialMat`` (5-point) at a 1.5 px threshold
then ``recoverPose``.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from benchmarks._harness import markdown_table, threads
from kinetrack.geometry import find_essential

K = np.array([[520.0, 0.0, 320.0], [0.0, 520.0, 240.0], [0.0, 0.0, 1.0]])
N_POINTS = 300
NOISE_PX = 0.5
OUTLIER_RATIOS = (0.2, 0.5)
SEEDS = 50
PEER_THRESHOLD_PX = 1.5


def scene(seed: int, outlier_ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    R, _ = cv2.Rodrigues(axis / np.linalg.norm(axis) * np.deg2rad(rng.uniform(3, 10)))
    t = rng.normal(size=3)
    t[2] = abs(t[2]) * 0.3
    t /= np.linalg.norm(t)
    X = np.column_stack([rng.uniform(-3, 3, N_POINTS), rng.uniform(-2, 2, N_POINTS), rng.uniform(5, 15, N_POINTS)])

    def pixels(P: np.ndarray) -> np.ndarray:
        p = P @ K.T
        return p[:, :2] / p[:, 2:]

    x1 = pixels(X) + rng.normal(0, NOISE_PX, (N_POINTS, 2))
    x2 = pixels(X @ R.T + t) + rng.normal(0, NOISE_PX, (N_POINTS, 2))
    bad = rng.random(N_POINTS) < outlier_ratio
    x2[bad] = rng.uniform([0, 0], [640, 480], (int(bad.sum()), 2))
    return x1, x2, R, t


def _errors(R_est, t_est, R, t) -> tuple[float, float]:
    if R_est is None:
        return float("inf"), float("inf")
    rotation = np.rad2deg(np.arccos(np.clip((np.trace(R_est.T @ R) - 1) / 2, -1, 1)))
    direction = np.ravel(t_est) / np.linalg.norm(t_est)
    return float(rotation), float(np.rad2deg(np.arccos(np.clip(direction @ t, -1, 1))))


def _methods():
    def ours(x1, x2, seed):
        result = find_essential(x1, x2, K, rng=seed)
        return result.R, result.t

    def opencv(method):
        def fit(x1, x2, seed):
            cv2.setRNGSeed(seed)
            E, mask = cv2.findEssentialMat(x1, x2, K, method=method, prob=0.999, threshold=PEER_THRESHOLD_PX)
            if E is None:
                return None, None
            _, R, t, _ = cv2.recoverPose(E[:3], x1, x2, K, mask=mask)
            return R, t

        return fit

    return {"kinetrack find_essential": ours, "cv2 RANSAC (5-point)": opencv(cv2.RANSAC), "cv2 USAC_MAGSAC": opencv(cv2.USAC_MAGSAC)}


def run() -> str:
    methods = _methods()
    rows = []
    with threads(1):
        for ratio in OUTLIER_RATIOS:
            stats = {name: ([], [], []) for name in methods}
            for seed in range(SEEDS):
                x1, x2, R, t = scene(seed, ratio)
                for name, fit in methods.items():  # interleaved: the machine's noise falls on all alike
                    start = time.perf_counter()
                    R_est, t_est = fit(x1, x2, seed)
                    seconds = time.perf_counter() - start
                    rotation, direction = _errors(R_est, t_est, R, t)
                    stats[name][0].append(rotation)
                    stats[name][1].append(direction)
                    stats[name][2].append(seconds)
            for name, (rotation, direction, seconds) in stats.items():
                rotation, direction = np.array(rotation), np.array(direction)
                success = float(np.mean((rotation < 1.0) & (direction < 3.0)))
                rows.append([f"{ratio:.0%}", name, f"{success:.2f}", f"{np.median(rotation):.3f}", f"{np.percentile(rotation, 90):.3f}", f"{np.median(direction):.2f}", f"{np.percentile(direction, 90):.2f}", f"{1000 * np.median(seconds):.1f}"])
    table = markdown_table(["outliers", "method", "success (R < 1 deg, t < 3 deg)", "median R error (deg)", "90th pct R error", "median t direction error (deg)", "90th pct t error", "median ms"], rows)
    return f"{N_POINTS} correspondences, noise {NOISE_PX} px on both views, {SEEDS} seeds per outlier ratio, one thread.\n\n{table}"
