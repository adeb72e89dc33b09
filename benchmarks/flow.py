"""Dense optical flow and sparse point tracking against OpenCV and scikit-image (issue: flow).

Pairs: Middlebury Grove3, Sintel clean alley_1 and cave_2 (frames 2 -> 3), and a synthetic
640x480 pair from kinetrack.synth (camera shake, three objects). EPE over the valid pixels,
median time of 5 runs after a warm-up, one thread.
"""

from __future__ import annotations


import cv2
import numpy as np

from benchmarks._harness import markdown_table, measure, threads
from kinetrack.datasets import data_root, read_middlebury, read_sintel
from kinetrack.flow import dis, endpoint_error, lucas_kanade, opencv_dis, track_points, tvl1
from kinetrack.synth import SceneConfig, render

SLOW_REPEAT = 5  # scikit-image takes seconds per pair; the issue asks for >= 5 runs


def _pairs():
    video = render(SceneConfig(camera="shake", n_frames=2, noise=1.0, rng=3))
    truth = video.truth.flow(0)
    pairs = {"synthetic 640x480": (video.frames[0], video.frames[1], truth, np.isfinite(truth).all(axis=2))}
    try:
        root = data_root() / "flow"
    except FileNotFoundError:
        return pairs
    grove = read_middlebury(root / "middlebury" / "Grove3")
    pairs["Middlebury Grove3"] = (grove.image0, grove.image1, grove.flow, grove.valid)
    for scene in ("alley_1", "cave_2"):
        pair = read_sintel(root / "sintel" / "clean" / scene, 2)
        pairs[f"Sintel {scene}"] = (pair.image0, pair.image1, pair.flow, pair.valid)
    return pairs


def _methods():
    from skimage.registration import optical_flow_ilk, optical_flow_tvl1

    def cv2_dis(preset):
        engine = cv2.DISOpticalFlow_create(preset)
        return lambda a, b: engine.calc(a, b, None)

    def skimage(function):
        def run(a, b):
            v, u = function(a, b)
            return np.stack([u, v], axis=-1)
        return run

    return {
        "kinetrack fast (DIS)": (lambda a, b: dis(a, b), 5),
        "kinetrack accurate (TV-L1)": (lambda a, b: tvl1(a, b), SLOW_REPEAT),
        "kinetrack lk": (lambda a, b: lucas_kanade(a, b), 5),
        "kinetrack opencv (cv2 DIS FAST behind the API)": (lambda a, b: opencv_dis(a, b), 5),
        "cv2 DIS ULTRAFAST": (cv2_dis(cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST), 5),
        "cv2 DIS FAST": (cv2_dis(cv2.DISOPTICAL_FLOW_PRESET_FAST), 5),
        "cv2 DIS MEDIUM": (cv2_dis(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM), 5),
        "cv2 Farneback": (lambda a, b: cv2.calcOpticalFlowFarneback(a, b, None, 0.5, 3, 15, 3, 5, 1.2, 0), 5),
        "skimage optical_flow_ilk": (skimage(optical_flow_ilk), SLOW_REPEAT),
        "skimage optical_flow_tvl1": (skimage(optical_flow_tvl1), SLOW_REPEAT),
    }


def dense_table() -> tuple[str, str]:
    methods = _methods()
    rows, verdict = [], []
    for pair_name, (image0, image1, truth, valid) in _pairs().items():
        g0, g1 = cv2.cvtColor(image0, cv2.COLOR_RGB2GRAY), cv2.cvtColor(image1, cv2.COLOR_RGB2GRAY)
        results = {}
        for name, (method, repeat) in methods.items():
            flow = method(g0, g1)
            timing = measure(lambda: method(g0, g1), name=name, repeat=repeat, warmup=0)  # the EPE run above warmed it up
            results[name] = (endpoint_error(flow, truth, mask=valid), timing.median_ms)
            rows.append([pair_name, name, f"{results[name][0]:.3f}", timing.median_ms])
        if pair_name.startswith("synthetic"):
            continue  # the criteria are on the three real pairs; the synthetic rows are for reference
        ours, peer = results["kinetrack fast (DIS)"], results["cv2 DIS FAST"]
        verdict.append(
            f"- {pair_name}: fast EPE {ours[0]:.3f} vs 1.1 x DIS FAST {1.1 * peer[0]:.3f}, time {ours[1] / peer[1]:.2f} x DIS FAST (<= 4): "
            f"{'holds' if ours[0] <= 1.1 * peer[0] and ours[1] <= 4 * peer[1] else 'DOES NOT HOLD'}"
        )
        ours, peer = results["kinetrack accurate (TV-L1)"], results["skimage optical_flow_tvl1"]
        verdict.append(
            f"- {pair_name}: accurate EPE {ours[0]:.3f} vs scikit-image TV-L1 {peer[0]:.3f}, time {ours[1] / peer[1]:.2f} x (<= 0.5): "
            f"{'holds' if ours[0] <= peer[0] and ours[1] <= 0.5 * peer[1] else 'DOES NOT HOLD'}"
        )
    return markdown_table(["pair", "method", "EPE px", "median ms"], rows), "\n".join(verdict)


def sparse_table() -> str:
    video = render(SceneConfig(camera="shake", n_frames=2, noise=1.0, rng=3))
    a, b = video.frames[0], video.frames[1]
    truth = video.truth.flow(0)
    ga, gb = cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), cv2.cvtColor(b, cv2.COLOR_RGB2GRAY)
    corners = cv2.goodFeaturesToTrack(ga, 1000, 0.01, 5).reshape(-1, 2).astype(np.float64)
    expected = corners + cv2.remap(truth, corners[:, 0].astype(np.float32)[:, None], corners[:, 1].astype(np.float32)[:, None], cv2.INTER_LINEAR).reshape(-1, 2)
    known = np.isfinite(expected).all(axis=1)
    ours = track_points(a, b, corners)
    ours_time = measure(lambda: track_points(a, b, corners), name="ours", repeat=5)
    start_points = corners.astype(np.float32).reshape(-1, 1, 2)
    theirs, status, _ = cv2.calcOpticalFlowPyrLK(ga, gb, start_points, None, winSize=(21, 21), maxLevel=2)
    theirs_time = measure(lambda: cv2.calcOpticalFlowPyrLK(ga, gb, start_points, None, winSize=(21, 21), maxLevel=2), name="cv2", repeat=5)
    ok_ours, ok_cv = ours.status & known, (status.ravel() == 1) & known
    rows = [
        ["kinetrack track_points", len(corners), ours.status.mean(), np.median(np.linalg.norm(ours.points[ok_ours] - expected[ok_ours], axis=1)), ours_time.median_ms],
        ["cv2.calcOpticalFlowPyrLK", len(corners), float((status == 1).mean()), np.median(np.linalg.norm(theirs.reshape(-1, 2)[ok_cv] - expected[ok_cv], axis=1)), theirs_time.median_ms],
    ]
    verdict = (
        f"- median error {rows[0][3]:.4f} vs {rows[1][3]:.4f} px: {'holds' if rows[0][3] <= rows[1][3] else 'DOES NOT HOLD'}; "
        f"time {ours_time.median_ms / theirs_time.median_ms:.2f} x (<= 3): {'holds' if ours_time.median_ms <= 3 * theirs_time.median_ms else 'DOES NOT HOLD'}"
    )
    return markdown_table(["tracker (window 21, 3 levels)", "points", "tracked", "median error px", "median ms"], rows) + "\n\n" + verdict


def run() -> str:
    with threads(1):
        table, verdict = dense_table()
        sparse = sparse_table()
    return f"One thread.\n\n### Dense flow\n\n{table}\n\n{verdict}\n\n### Sparse: 1000 goodFeaturesToTrack corners, synthetic 640x480 pair\n\n{sparse}"
