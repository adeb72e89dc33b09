"""GP maps on the Intel Research Lab scans against the log-odds grid, the per-cell semantic
grid, a k-nearest-neighbour classifier and scikit-learn's GaussianProcessClassifier on a
2000-point subsample (issue: continuous Gaussian-process maps); the tile pattern in the GP
map's variance, measured (:func:`_tile_seams`) and drawn (``mapping_variance.png``, the sparse
split's map)."""

from __future__ import annotations

import time
import tracemalloc
from pathlib import Path

import cv2
import numpy as np

from benchmarks._harness import markdown_table, threads
from kinetrack.datasets import data_root, read_laser_scans
from kinetrack.mapping import LogOddsGrid, OccupancyMap, SemanticGrid, SemanticMap, scans_to_samples
from kinetrack.video import write_image

TEST_SPACING = 0.3  # free test points every 0.3 m along the held-out rays
SUBSAMPLE = 2000
RENDER_RESOLUTION = 0.05  # m, the rasters the tile pattern is measured and drawn on
VARIANCE_PNG = Path(__file__).with_name("mapping_variance.png")
VARIANCE_WINDOW = (10.0, 20.0)  # m from the map's lower-left corner, along x and y: the window drawn


def _nll(p, y):
    p = np.clip(p, 1e-3, 1 - 1e-3)
    return float(-np.mean(np.where(y, np.log(p), np.log(1 - p))))


def _timed(fn):
    tracemalloc.start()
    t = time.perf_counter()
    out = fn()
    seconds = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return out, seconds, peak


def _occupancy_rows(scans, train, test):
    from sklearn.gaussian_process import GaussianProcessClassifier
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel
    from sklearn.metrics import roc_auc_score
    from sklearn.neighbors import KNeighborsClassifier

    S = scans_to_samples(scans.poses, scans.scans, free_spacing=TEST_SPACING)
    tr, te = S.subset(train[S.scan]), S.subset(test[S.scan])
    y = te.occupied
    origins = scans.poses[tr.scan[tr.occupied], :2]
    methods = {
        "GP OccupancyMap": lambda: OccupancyMap().fit(tr.points, tr.occupied),
        "log-odds grid 0.1 m": lambda: LogOddsGrid(resolution=0.1).integrate(origins, tr.points[tr.occupied]),
        "k-NN (25, distance)": lambda: KNeighborsClassifier(25, weights="distance").fit(tr.points, tr.occupied),
        f"sklearn GPC ({SUBSAMPLE} pts)": lambda: GaussianProcessClassifier(
            ConstantKernel(1.0) * RBF(0.5), random_state=0
        ).fit(*_subsample(tr.points, tr.occupied)),
    }
    rows, seams = [], None
    for name, fit in methods.items():
        model, fit_s, fit_mb = _timed(fit)
        t = time.perf_counter()
        p = model.predict(te.points)[0] if hasattr(model, "integrate") or hasattr(model, "n_tiles") else model.predict_proba(te.points)[:, 1]
        pred_s = time.perf_counter() - t
        rows.append([name, f"{roc_auc_score(y, p):.4f}", f"{np.mean((p > 0.5) == y):.4f}", f"{_nll(p, y):.4f}", fit_s, pred_s, fit_mb])
        if isinstance(model, OccupancyMap):
            seams = _tile_seams(model)
    return rows, len(tr), len(te), seams


def _tile_seams(model: OccupancyMap) -> tuple[float, np.ndarray]:
    """How strongly the tile grid shows in the map's variance: the mean step of the log
    variance between neighbouring pixels of the map rendered at RENDER_RESOLUTION, across the
    lines where a tile's fusion band (``margin / 2`` either side of its border) begins or ends
    (within a pixel), over the mean step elsewhere (both axes); 1 when the tiles do not show.
    Also the log variance raster."""
    raster = model.render(resolution=RENDER_RESOLUTION)
    log_var = np.log(raster.variance)
    T, blend = model.tile_size, 0.5 * model.margin
    on, off = [], []
    for axis, origin in ((1, raster.bounds[0]), (0, raster.bounds[1])):  # bounds: xmin, ymin, xmax, ymax; rows from ymin
        steps = np.abs(np.diff(log_var, axis=axis))
        between = origin + (np.arange(steps.shape[axis]) + 1.0) * raster.resolution  # between pixel j and j + 1
        phase = np.mod(between, T)
        edge = (np.abs(phase - blend) < 0.5 * raster.resolution) | (np.abs(phase - (T - blend)) < 0.5 * raster.resolution)
        mean_step = steps.mean(axis=1 - axis)
        on.append(mean_step[edge])
        off.append(mean_step[~edge])
    return float(np.concatenate(on).mean() / np.concatenate(off).mean()), log_var


def _draw_variance(log_var: np.ndarray) -> None:
    """The log variance raster in the VARIANCE_WINDOW (10 m x 10 m: rooms, a corridor, 20 x 20
    tiles), false colour, north up, each pixel drawn 2 x 2, in VARIANCE_PNG."""
    a, b = (round(v / RENDER_RESOLUTION) for v in VARIANCE_WINDOW)
    window = log_var[a:b, a:b]
    scaled = (255 * (window - window.min()) / max(float(np.ptp(window)), 1e-12)).astype(np.uint8)
    image = cv2.applyColorMap(scaled[::-1], cv2.COLORMAP_VIRIDIS)[..., ::-1]
    write_image(VARIANCE_PNG, cv2.resize(image, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST))


def _subsample(x, y, n=SUBSAMPLE, rng=0):
    pick = np.random.default_rng(rng).choice(len(x), min(n, len(x)), replace=False)
    return x[pick], y[pick]


def _semantic_rows(scans, train, test):
    from sklearn.gaussian_process import GaussianProcessClassifier
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel
    from sklearn.neighbors import KNeighborsClassifier

    S = scans_to_samples(scans.poses, scans.scans, free_spacing=None, classes=scans.classes)
    labels = S.classes - 1
    tr, te = train[S.scan], test[S.scan]
    k = int(labels.max()) + 1
    methods = {
        "GP SemanticMap": lambda: SemanticMap(k).fit(S.points[tr], labels[tr]),
        "semantic grid 0.1 m": lambda: SemanticGrid(k, resolution=0.1).fit(S.points[tr], labels[tr]),
        "k-NN (25, distance)": lambda: KNeighborsClassifier(25, weights="distance").fit(S.points[tr], labels[tr]),
        f"sklearn GPC ({SUBSAMPLE} pts)": lambda: GaussianProcessClassifier(
            ConstantKernel(1.0) * RBF(0.5), random_state=0
        ).fit(*_subsample(S.points[tr], labels[tr])),
    }
    rows = []
    for name, fit in methods.items():
        model, fit_s, fit_mb = _timed(fit)
        t = time.perf_counter()
        p = model.predict_proba(S.points[te]) if hasattr(model, "predict_proba") else model.predict(S.points[te])[0]
        pred_s = time.perf_counter() - t
        if p.shape[1] != k:  # sklearn drops classes absent from its subsample
            full = np.zeros((len(p), k))
            full[:, model.classes_] = p
            p = full
        truth = labels[te]
        nll = float(-np.mean(np.log(np.clip(p[np.arange(len(p)), truth], 1e-3, 1.0))))
        rows.append([name, f"{np.mean(p.argmax(1) == truth):.4f}", f"{nll:.4f}", fit_s, pred_s, fit_mb])
    return rows, int(tr.sum()), int(te.sum())


def _scale_rows(scans):
    S = scans_to_samples(scans.poses, scans.scans, free_spacing=TEST_SPACING)
    last = len(scans) - 1
    head = S.subset(S.scan < last)
    tail = S.subset(S.scan == last)
    m, fit_s, fit_mb = _timed(lambda: OccupancyMap().fit(S.points, S.occupied))
    raster, render_s, render_mb = _timed(lambda: m.render(resolution=0.05))
    m2 = OccupancyMap().fit(head.points, head.occupied)
    started = time.perf_counter()  # not traced: its peak is not reported, and tracing slowed it by a quarter
    m2.update(tail.points, tail.occupied)
    update_s = time.perf_counter() - started
    return [
        ["samples (743 scans, free every 0.3 m)", len(S)],
        ["endpoints", int(S.occupied.sum())],
        ["tiles / pooled cells", f"{m.n_tiles} / {m.n_cells}"],
        ["fit s (peak MiB traced)", f"{fit_s:.1f} ({fit_mb:.0f})"],
        [f"render at 0.05 m, {raster.probability.shape[1]}x{raster.probability.shape[0]} s (peak MiB)", f"{render_s:.1f} ({render_mb:.0f})"],
        ["update with one scan s", f"{update_s:.2f}"],
    ]


def run() -> str:
    root = data_root()
    scans = read_laser_scans(root / "mapping/intel/sample_Intel_dataset.mat")
    semantic = read_laser_scans(root / "mapping/intel/sample_Intel_dataset_semantic.mat")
    idx = np.arange(len(scans))
    test = idx % 10 == 0
    parts = []
    with threads(1):
        for name, train in (("dense: train on scans with index % 10 != 0", idx % 10 != 0), ("sparse: train on scans with index % 10 == 5", idx % 10 == 5)):
            rows, ntr, nte, (seam_ratio, log_var) = _occupancy_rows(scans, train, test)
            parts.append(f"**Occupancy, {name}** ({ntr} training samples; test: {nte} samples of the scans with index % 10 == 0, endpoints occupied, free every {TEST_SPACING} m)\n\n"
                         + markdown_table(["method", "AUC", "accuracy", "NLL", "fit s", "predict s", "fit peak MiB"], rows)
                         + f"\n\nTile pattern in the GP map's variance (rendered at {RENDER_RESOLUTION} m): its step across the edges of the tiles' fusion bands is {seam_ratio:.2f}x its step elsewhere (1: the tiles do not show).")
        _draw_variance(log_var)  # the sparse split's, where the tiles showed most
        parts.append(f"The sparse split's GP map, log variance over a 10 m x 10 m window (dark: known; yellow: the prior's; the tiles are 1 m): `{VARIANCE_PNG.name}`\n\n![GP map variance]({VARIANCE_PNG.name})")
        rows, ntr, nte = _semantic_rows(semantic, idx % 10 != 0, test)
        parts.append(f"**Semantic, 6 classes** ({ntr} training endpoints, {nte} held-out endpoints)\n\n"
                     + markdown_table(["method", "accuracy", "NLL", "fit s", "predict s", "fit peak MiB"], rows))
        parts.append("**Scale: all 743 scans**\n\n" + markdown_table(["quantity", "value"], _scale_rows(scans)))
    return "One thread (BLAS pinned). Peak memory is what `tracemalloc` traces (numpy buffers included).\n\n" + "\n\n".join(parts)


if __name__ == "__main__":
    print(run())
