"""Kalman filtering against filterpy; the multi-object tracker against SORT on TUD-Campus and on a
synthetic MOT suite (issue: tracking; #22 item 7)."""

from __future__ import annotations

import numpy as np

from benchmarks._harness import markdown_table, measure, threads
from benchmarks._sort import sort_records
from kinetrack.datasets import data_root, read_mot
from kinetrack.evaluation import mot_metrics
from kinetrack.tracking import (
    KalmanFilter,
    TrackerConfig,
    constant_velocity,
    kalman_filter,
    kalman_predict,
    kalman_update,
    rts_smoother,
    track_records,
)

STEPS = 200
TRACKS = 1000
BATCH_STEPS = 20


def _filterpy_filter(model):
    from filterpy.kalman import KalmanFilter as PeerFilter

    kf = PeerFilter(dim_x=model.dim_state, dim_z=model.dim_measurement)
    kf.F, kf.Q, kf.H, kf.R = model.F, model.Q, model.H, model.R
    kf.x, kf.P = np.zeros((model.dim_state, 1)), np.eye(model.dim_state) * 10
    return kf


def filters() -> str:
    from filterpy.kalman import rts_smoother as peer_smoother

    model = constant_velocity(2, q=0.5, r=2.0)
    rng = np.random.default_rng(0)
    zs = rng.normal(size=(STEPS, 2)).cumsum(axis=0)
    n = model.dim_state

    def ours_one():
        kf = KalmanFilter(model, np.zeros(n), np.eye(n) * 10)
        for z in zs:
            kf.predict().update(z)

    def peer_one():
        kf = _filterpy_filter(model)
        for z in zs:
            kf.predict()
            kf.update(z)

    batch_z = rng.normal(size=(BATCH_STEPS, TRACKS, 2))
    x0, P0 = np.zeros((TRACKS, n)), np.broadcast_to(np.eye(n) * 10, (TRACKS, n, n)).copy()

    def ours_batch():
        x, P = x0, P0
        for z in batch_z:
            x, P = kalman_predict(x, P, model)
            update = kalman_update(x, P, z, model)
            x, P = update.x, update.P

    peers = [_filterpy_filter(model) for _ in range(TRACKS)]  # built once, outside the timing

    def peer_batch():
        for z in batch_z:
            for kf, zi in zip(peers, z):
                kf.predict()
                kf.update(zi)

    filtered = kalman_filter(zs, model, np.zeros(n), np.eye(n) * 10)
    Fs, Qs = [model.F] * STEPS, [model.Q] * STEPS
    xs, Ps = filtered.x[..., None], filtered.P

    rows = []
    for label, ours, peer, steps in (
        (f"one track, {STEPS} steps", ours_one, peer_one, STEPS),
        (f"{TRACKS} tracks batched, {BATCH_STEPS} steps", ours_batch, peer_batch, TRACKS * BATCH_STEPS),
        (f"RTS smoother, {STEPS} steps", lambda: rts_smoother(filtered, model), lambda: peer_smoother(xs, Ps, Fs, Qs), STEPS),
    ):
        a, b = measure(ours, name="ours", repeat=5), measure(peer, name="filterpy", repeat=5)
        rows.append([label, 1e3 * a.median_ms / steps, 1e3 * b.median_ms / steps, b.median_ms / a.median_ms])
    return markdown_table(["case", "kinetrack us per track-step", "filterpy us per track-step", "speed-up"], rows)


MOT_SEEDS = 6  # sequences per crowd size and detector regime


def synthetic_mot() -> str:
    """Ours (defaults, and SORT's settings) against the SORT re-implementation on the synthetic
    MOT suite (``benchmarks/_mot_synth.py``): mean MOTA / IDF1 over MOT_SEEDS sequences per crowd
    size and detector regime."""
    from benchmarks._mot_synth import CROWDS, FRAMES, REGIMES, sequence
    from benchmarks._sort import sort_records

    trackers = {
        "kinetrack (defaults)": track_records,
        "kinetrack, SORT's settings (max_age=1, keep_confirmed=False)": lambda d: track_records(d, TrackerConfig(max_age=1, keep_confirmed=False)),
        "SORT (benchmarks/_sort.py)": sort_records,
    }
    rows = []
    for regime in REGIMES:
        for crowd in CROWDS:
            data = [sequence(crowd, seed, regime) for seed in range(MOT_SEEDS)]
            for name, run in trackers.items():
                ms = [mot_metrics(gt, run(det)) for gt, det in data]
                rows.append([regime.name, crowd, name, 100 * np.mean([m.mota for m in ms]), 100 * np.mean([m.idf1 for m in ms]), sum(m.id_switches for m in ms)])
    return (
        f"{FRAMES} frames at 640x480 per sequence, a static camera, {MOT_SEEDS} sequences per row (walkers 30-80 px at 1-4 px/frame "
        "crossing and occluding one another, a third entering); the detector misses an object with the regime's rate, more "
        "often when it is partly hidden, adds false positives and box noise (`benchmarks/_mot_synth.py`).\n\n"
        + markdown_table(["detector regime", "walkers", "tracker", "MOTA %", "IDF1 %", "IDSW (all sequences)"], rows)
    )


def tracker() -> str:
    try:
        folder = data_root() / "mot" / "TUD-Campus"
    except FileNotFoundError as error:
        return f"(TUD-Campus skipped: {error})"
    det, gt = read_mot(folder / "det.txt", strict=True), read_mot(folder / "gt.txt")
    frames = int(det.frames.max()) + 1
    timing = measure(lambda: track_records(det), name="tracker", repeat=5)
    m = mot_metrics(gt, track_records(det))
    as_sort = mot_metrics(gt, track_records(det, TrackerConfig(max_age=1, keep_confirmed=False)))
    peer = mot_metrics(gt, sort_records(det))
    cem = mot_metrics(gt, read_mot(folder / "cem_result.txt"))
    rows = [
        ["kinetrack MultiObjectTracker (defaults)", 100 * m.mota, 100 * m.idf1, m.id_switches, m.false_positives, m.false_negatives, frames * 1e3 / timing.median_ms],
        ["kinetrack, SORT's settings (max_age=1, keep_confirmed=False)", 100 * as_sort.mota, 100 * as_sort.idf1, as_sort.id_switches, as_sort.false_positives, as_sort.false_negatives, "-"],
        ["SORT re-implemented (benchmarks/_sort.py)", 100 * peer.mota, 100 * peer.idf1, peer.id_switches, peer.false_positives, peer.false_negatives, "-"],
        ["SORT, published (Bewley et al. 2016)", 62.7, "-", "-", "-", "-", "-"],
        ["CEM output, scored by our mot_metrics (devkit: 52.6)", 100 * cem.mota, 100 * cem.idf1, cem.id_switches, cem.false_positives, cem.false_negatives, "-"],
    ]
    return markdown_table(["tracker", "MOTA %", "IDF1 %", "IDSW", "FP", "FN", "frames/s"], rows)


def run() -> str:
    with threads(1):
        return (
            f"One thread.\n\n### Filtering\n\n{filters()}\n\n### TUD-Campus (71 frames, public detections)\n\n{tracker()}\n\n"
            f"### Synthetic MOT suite\n\n{synthetic_mot()}"
        )
