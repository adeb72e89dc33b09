"""Robust homography estimation against OpenCV and scikit-image (issue: geometry).

(a) Synthetic: 1000 correspondences over 640x480, a random homography (rotation, scale,
translation, perspective), Gaussian noise sigma = 1 px on the inliers' ``dst`` coordinates,
outliers uniform over the image; 20 %, 50 %, 80 % outliers, 100 seeds each. Error of a
method on a seed: median over the true inliers of ``||H_est x - H_true x||`` (px); success:
that error < 1 px.
(b) The four CMP "homogr" pairs: the SIFT tentative matches (label 0) in, the mean transfer
error of the hand-annotated true correspondences (label 1) out. Ours over 20 seeds (median and
worst), OpenCV's USAC is deterministic.
"""

from __future__ import annotations

import os
import time

import cv2
import numpy as np

from benchmarks._harness import markdown_table, threads
from kinetrack.datasets import data_root, read_homography_pair
from kinetrack.geometry import HomographyModel, find_homography, homography_dlt, warp_points

N_POINTS = 1000
NOISE_PX = 1.0
OUTLIER_RATIOS = (0.2, 0.5, 0.8)
SEEDS = 100
REAL_SEEDS = 20
PEER_THRESHOLD_PX = 3.0  # OpenCV's default ransacReprojThreshold; ours: sigma = 1 gives 3.03 px
SIZE = (640, 480)


def scene(seed: int, outlier_ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    angle, scale = rng.uniform(-0.2, 0.2), rng.uniform(0.8, 1.2)
    H = np.array([
        [scale * np.cos(angle), -scale * np.sin(angle), rng.uniform(-50, 50)],
        [scale * np.sin(angle), scale * np.cos(angle), rng.uniform(-50, 50)],
        [rng.uniform(-2e-4, 2e-4), rng.uniform(-2e-4, 2e-4), 1.0],
    ])
    src = rng.uniform((0, 0), SIZE, (N_POINTS, 2))
    dst = warp_points(H, src) + rng.normal(0.0, NOISE_PX, (N_POINTS, 2))
    outliers = np.arange(N_POINTS) < int(outlier_ratio * N_POINTS)
    dst[outliers] = rng.uniform((0, 0), SIZE, (int(outliers.sum()), 2))
    return src, dst, H, ~outliers


def _methods():
    from skimage.measure import ransac as sk_ransac
    from skimage.transform import ProjectiveTransform

    def skimage(src, dst, seed):
        model, inliers = sk_ransac((src, dst), ProjectiveTransform, min_samples=4, residual_threshold=PEER_THRESHOLD_PX, max_trials=2000, rng=seed)
        return (None if model is None else model.params), inliers

    def opencv(flag):
        def run(src, dst, seed):
            H, mask = cv2.findHomography(src, dst, flag, PEER_THRESHOLD_PX)
            return H, (None if mask is None else mask.ravel().astype(bool))
        return run

    def ours(method):
        def run(src, dst, seed):
            result = find_homography(src, dst, method=method, sigma=1.0, rng=seed)
            return result.H, result.inliers
        return run

    return {
        "kinetrack magsac": ours("magsac"),
        "kinetrack lo-ransac": ours("lo-ransac"),
        "kinetrack ransac": ours("ransac"),
        "cv2 RANSAC": opencv(cv2.RANSAC),
        "cv2 USAC_MAGSAC": opencv(cv2.USAC_MAGSAC),
        "cv2 USAC_ACCURATE": opencv(cv2.USAC_ACCURATE),
        "skimage ransac": skimage,
    }


def _error(H_est, H, src) -> float:
    if H_est is None or not np.isfinite(H_est).all():
        return np.inf
    return float(np.median(np.linalg.norm(warp_points(H_est, src) - warp_points(H, src), axis=1)))


def synthetic(methods, summary: dict) -> str:
    rows = []
    for ratio in OUTLIER_RATIOS:
        data = [scene(seed, ratio) for seed in range(SEEDS)]
        for name, method in methods.items():
            errors, times, recall, precision = [], [], [], []
            for seed, (src, dst, H, truth) in enumerate(data):
                start = time.perf_counter()
                H_est, inliers = method(src, dst, seed)
                times.append(1e3 * (time.perf_counter() - start))
                errors.append(_error(H_est, H, src[truth]))
                if inliers is not None and inliers.any():
                    recall.append((inliers & truth).sum() / truth.sum())
                    precision.append((inliers & truth).sum() / inliers.sum())
            errors = np.array(errors)
            ok = errors < 1.0
            summary[(ratio, name)] = (float(np.median(errors)), int(ok.sum()), float(np.median(times)))
            rows.append([f"{ratio:.0%}", name, f"{ok.sum()}/{SEEDS}", f"{np.median(errors):.4f}", f"{np.mean(errors[ok]):.4f}" if ok.any() else "-",
                         float(np.mean(recall)), float(np.mean(precision)), float(np.median(times))])
        # reference: least squares (normalised DLT + Gauss-Newton on the transfer error, the
        # maximum-likelihood fit here) on the *true* inliers, which no estimator can know
        oracle = []
        for src, dst, H, truth in data:
            model = HomographyModel(src, dst)
            start = model.T_dst @ homography_dlt(src[truth], dst[truth]) @ np.linalg.inv(model.T_src)
            oracle.append(_error(model.to_matrix(model.polish(start / start[2, 2], truth)), H, src[truth]))
        rows.append([f"{ratio:.0%}", "oracle: least squares on the true inliers", "-", f"{np.median(oracle):.4f}", f"{np.mean(oracle):.4f}", 1.0, 1.0, "-"])
    return markdown_table(["outliers", "method", "success", "median error px", "mean error px (successes)", "inlier recall", "inlier precision", "median ms"], rows)


def real(methods, summary: dict) -> str:
    try:
        root = data_root() / "homography" / "homogr"
    except FileNotFoundError as error:
        return f"(real pairs skipped: {error})"
    rows = []
    for name in ("adam", "city", "boat", "graf"):
        pair = read_homography_pair(root, name)
        src, dst = pair.tentative_b, pair.tentative_a  # the model maps B -> A
        for method_name, method in methods.items():
            seeds = range(REAL_SEEDS) if method_name.startswith(("kinetrack", "skimage")) else range(1)
            errors = []
            for seed in seeds:
                H_est, _ = method(src, dst, seed)
                errors.append(np.inf if H_est is None else float(np.linalg.norm(warp_points(H_est, pair.true_b) - pair.true_a, axis=1).mean()))
            summary[(name, method_name)] = (float(np.median(errors)), float(np.max(errors)))
            rows.append([name, method_name, len(src), f"{np.median(errors):.3f}", f"{np.max(errors):.3f}"])
    return markdown_table(["pair", "method", "tentative matches", "mean error px (median over seeds)", "worst seed"], rows)


SPEED_PASSES = 9  # interleaved passes of the speed comparison (the machine is noisy)
SPEED_METHODS = ("kinetrack magsac", "cv2 RANSAC", "cv2 USAC_MAGSAC")


def speed(methods, summary: dict) -> str:
    """The time of the default ``find_homography`` against OpenCV's RANSAC and USAC_MAGSAC at
    1000 correspondences and 50 % outliers, interleaved: each pass times every method over the
    same 100 scenes (its median), the methods' order rotating from pass to pass; the table
    gives the median over the passes, and the ratios are the medians of the passes' ratios."""
    data = [scene(seed, 0.5) for seed in range(SEEDS)]
    per_pass: dict = {name: [] for name in SPEED_METHODS}
    for p in range(SPEED_PASSES):
        order = SPEED_METHODS[p % 3 :] + SPEED_METHODS[: p % 3]
        for name in order:
            times = []
            for seed, (src, dst, _, _) in enumerate(data):
                start = time.perf_counter()
                methods[name](src, dst, seed)
                times.append(1e3 * (time.perf_counter() - start))
            per_pass[name].append(float(np.median(times)))
    ours = np.array(per_pass["kinetrack magsac"])
    rows = []
    for name in SPEED_METHODS:
        ratio = float(np.median(ours / np.array(per_pass[name])))
        summary[("speed", name)] = (float(np.median(per_pass[name])), ratio)
        rows.append([name, f"{np.median(per_pass[name]):.2f}", f"{min(per_pass[name]):.2f}-{max(per_pass[name]):.2f}", f"{ratio:.2f}"])
    return markdown_table(["method", "median ms (median of the passes)", "range over the passes", "ours / it (median of the passes' ratios)"], rows)


def verdict(summary: dict) -> str:
    """The issue's acceptance criteria, computed from this run."""
    ours, peer = summary[(0.5, "kinetrack magsac")], summary[(0.5, "cv2 USAC_MAGSAC")]
    lines = [
        f"- 50 % outliers, median error: ours {ours[0]:.4f} px vs USAC_MAGSAC {peer[0]:.4f} px: {'holds' if ours[0] <= peer[0] else 'DOES NOT HOLD'}",
        f"- 80 % outliers, successes: ours {summary[(0.8, 'kinetrack magsac')][1]}/{SEEDS} (needs >= 99): {'holds' if summary[(0.8, 'kinetrack magsac')][1] >= 99 else 'DOES NOT HOLD'}",
    ]
    to_ransac, to_magsac = summary[("speed", "cv2 RANSAC")][1], summary[("speed", "cv2 USAC_MAGSAC")][1]
    lines.append(f"- 50 % outliers, time (interleaved): ours {summary[('speed', 'kinetrack magsac')][0]:.2f} ms = {to_ransac:.2f} x cv2 RANSAC (needs <= 1), "
                 f"{to_magsac:.2f} x USAC_MAGSAC (needs <= 1.5): {'holds' if to_ransac <= 1 and to_magsac <= 1.5 else 'DOES NOT HOLD'}")
    for name in ("adam", "city", "boat", "graf"):
        if (name, "kinetrack magsac") not in summary:
            continue
        mine, theirs = summary[(name, "kinetrack magsac")][0], summary[(name, "cv2 USAC_MAGSAC")][0]
        lines.append(f"- {name}: ours {mine:.3f} px (median over seeds) vs USAC_MAGSAC {theirs:.3f} + 0.05: {'holds' if mine <= theirs + 0.05 else 'DOES NOT HOLD'}")
    return "\n".join(lines)


def run() -> str:
    methods = _methods()
    summary: dict = {}
    with threads(1):
        synthetic_table = synthetic(methods, summary)
        speed_table = speed(methods, summary)
        real_table = real(methods, summary)
    return (
        f"One thread for every library (OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, cv2.setNumThreads(1)). "
        f"Peers use a {PEER_THRESHOLD_PX} px threshold, ours sigma = 1 px (3.03 px).\n\n"
        f"### Synthetic, {N_POINTS} correspondences, noise {NOISE_PX} px, {SEEDS} seeds\n\n{synthetic_table}\n\n"
        f"### Speed, 50 % outliers, interleaved ({SPEED_PASSES} passes over the {SEEDS} scenes)\n\n{speed_table}\n\n"
        f"### CMP homogr pairs (error on the annotated true correspondences)\n\n{real_table}\n\n"
        f"### Acceptance criteria\n\n{verdict(summary)}"
    )
