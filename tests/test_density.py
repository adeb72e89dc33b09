"""Kernel density, mean shift and the appearance trackers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate

from kinetrack.density import KERNELS, bhattacharyya, estimate_bandwidth, get_kernel, kde, mean_shift, scott_bandwidth, silverman_bandwidth
from kinetrack.evaluation import sot_metrics
from kinetrack.tracking import CamShiftTracker, MeanShiftConfig, MeanShiftTracker


@pytest.mark.parametrize("name", sorted(KERNELS))
def test_each_kernel_integrates_to_one(name):
    kernel = get_kernel(name)
    one_d, _ = integrate.quad(lambda t: kernel(np.array([[t]]))[0], -10, 10, points=[-1, 1], limit=200)
    assert one_d == pytest.approx(1.0, abs=1e-6)
    # in 2-D, on a grid
    step = 0.01
    g = np.arange(-5, 5, step) + step / 2
    xx, yy = np.meshgrid(g, g)
    total = kernel(np.stack([xx, yy], axis=-1)).sum() * step * step
    assert total == pytest.approx(1.0, abs=2e-3)


@pytest.mark.parametrize("name", ["gaussian", "epanechnikov", "biweight"])
def test_kde_integrates_to_one_and_mean_shift_follows_its_gradient(name):
    rng = np.random.default_rng(0)
    samples = rng.normal(0, 1, (300, 2))
    h = 0.8
    g = np.linspace(-6, 6, 241)
    xx, yy = np.meshgrid(g, g)
    grid = np.column_stack([xx.ravel(), yy.ravel()])
    density = kde(samples, grid, bandwidth=h, kernel=name)
    assert density.sum() * (g[1] - g[0]) ** 2 == pytest.approx(1.0, abs=5e-3)
    # mean-shift vector m(x) - x is parallel to the KDE gradient (Comaniciu & Meer 2002, eq. 20)
    kernel = get_kernel(name)
    for x in (np.array([0.4, -0.3]), np.array([1.1, 0.7])):
        weights = kernel.shadow(((samples - x) ** 2).sum(axis=1) / h**2)
        shift = weights @ samples / weights.sum() - x
        eps = 1e-5
        grad = np.array([(kde(samples, (x + e)[None], bandwidth=h, kernel=name)[0] - kde(samples, (x - e)[None], bandwidth=h, kernel=name)[0]) / (2 * eps) for e in np.eye(2) * eps])
        cosine = shift @ grad / np.linalg.norm(shift) / np.linalg.norm(grad)
        assert cosine > 0.999


def test_kde_matches_the_closed_form_gaussian():
    x = np.array([[0.0], [2.0]])
    query = np.array([[1.0]])
    expected = np.exp(-0.5) / np.sqrt(2 * np.pi)
    assert kde(x, query, bandwidth=1.0)[0] == pytest.approx(expected)
    assert kde(x, query, bandwidth=1.0, weights=np.array([1.0, 0.0]))[0] == pytest.approx(expected)


def test_bandwidth_rules():
    x = np.random.default_rng(1).normal(0, 2.0, (1000, 1))
    assert scott_bandwidth(x) == pytest.approx(2.0 * 1000 ** (-1 / 5), rel=0.1)
    assert silverman_bandwidth(x) == pytest.approx(2.0 * (1000 * 3 / 4) ** (-1 / 5), rel=0.1)
    assert 0 < estimate_bandwidth(x, quantile=0.3) < 5


def test_modes_of_three_blobs_match_scikit_learn():
    from sklearn.cluster import MeanShift

    rng = np.random.default_rng(2)
    centres = np.array([[0.0, 0.0], [6.0, 6.0], [0.0, 8.0]])
    x = np.concatenate([rng.normal(c, 0.6, (1000, 2)) for c in centres])
    ours = mean_shift(x, bandwidth=1.0, bin_seeding=True)
    theirs = MeanShift(bandwidth=1.0, bin_seeding=True).fit(x)
    assert len(ours.modes) == len(theirs.cluster_centers_) == 3
    for mode in theirs.cluster_centers_:
        assert np.linalg.norm(ours.modes - mode, axis=1).min() < 0.05
    # same partition, up to the naming of the clusters
    pairs = {(a, b) for a, b in zip(ours.labels, theirs.labels_)}
    assert len(pairs) == 3


def test_bad_inputs_raise():
    x = np.zeros((10, 2))
    with pytest.raises(ValueError, match="bandwidth must be a positive number"):
        kde(x, x, bandwidth=0.0)
    with pytest.raises(ValueError, match="bandwidth must be a positive number"):
        mean_shift(x, bandwidth=-1.0)
    with pytest.raises(ValueError, match="kernel must be one of"):
        kde(x, x, bandwidth=1.0, kernel="triangle")
    with pytest.raises(ValueError, match="no shadow"):
        mean_shift(x, bandwidth=1.0, kernel="uniform")
    with pytest.raises(ValueError, match=r"shape \(N, d\)"):
        kde(np.zeros(5), x, bandwidth=1.0)


def test_bhattacharyya_bounds():
    p = np.array([0.2, 0.3, 0.5])
    assert bhattacharyya(p, p) == pytest.approx(1.0)
    assert bhattacharyya(np.array([0.5, 0.5, 0, 0]), np.array([0, 0, 0.5, 0.5])) == 0.0


def _scene(shift=(0, 0)):
    rng = np.random.default_rng(3)
    frame = np.full((160, 200, 3), 90, np.uint8)
    frame += rng.integers(0, 20, frame.shape, dtype=np.uint8)
    target = np.zeros((30, 40, 3), np.uint8)
    target[..., 0] = 200
    target[:, 20:, 2] = 220
    target[10:20] = (30, 200, 30)
    y, x = 60 + shift[1], 70 + shift[0]
    frame[y : y + 30, x : x + 40] = target
    return frame


@pytest.mark.parametrize("tracker", [MeanShiftTracker(), MeanShiftTracker(MeanShiftConfig(colour_space="hsv", adapt_scale=False)), CamShiftTracker()])
def test_a_translated_target_is_found_again(tracker):
    tracker.start(_scene(), (70, 60, 40, 30))
    state = tracker.update(_scene((7, -5)))
    centre = state.box[:2] + state.box[2:] / 2
    assert np.abs(centre - (97, 70)).max() < 3.0  # moved by (7, -5) from (90, 75)
    assert state.iterations <= 30 and not state.lost


def _two_tone(top, bottom):
    patch = np.zeros((30, 40, 3), np.uint8)
    patch[:15], patch[15:] = top, bottom
    return patch


def test_parts_tell_apart_targets_with_one_histogram():
    # the target (red over blue) moves 12 px right, over a decoy (blue over red) left where
    # it was: both have the same colour histogram, so one kernel sees nothing to climb, while
    # a 2 x 2 grid of kernels follows the layout (Hager et al. 2004)
    red, blue = (220, 30, 30), (30, 30, 220)
    first = np.full((160, 200, 3), 100, np.uint8)
    first[60:90, 70:110] = _two_tone(red, blue)
    second = np.full((160, 200, 3), 100, np.uint8)
    second[60:90, 70:110] = _two_tone(blue, red)
    second[60:90, 82:122] = _two_tone(red, blue)
    single, grid = MeanShiftTracker(MeanShiftConfig(parts=(1, 1), adapt_scale=False)), MeanShiftTracker(MeanShiftConfig(parts=(2, 2), adapt_scale=False))
    for tracker in (single, grid):
        tracker.start(first, (70, 60, 40, 30))
    assert abs(grid.update(second).box[0] - 82) < 3.0  # mean shift stops on steps < 0.5 px
    assert single.update(second).box[0] == pytest.approx(70.0, abs=0.5)


def test_parts_model_matches_itself_and_validates():
    frame = _scene()
    tracker = MeanShiftTracker(MeanShiftConfig(background_weighting=False, adapt_scale=False))
    tracker.start(frame, (70, 60, 40, 30))
    state = tracker.update(frame)
    assert state.similarity == pytest.approx(1.0) and np.allclose(state.box, (70, 60, 40, 30))
    with pytest.raises(ValueError, match=r"parts must be \(rows, cols\)"):
        MeanShiftConfig(parts=(0, 2))


def test_gain_compensation_undoes_a_darker_frame():
    # the whole second frame at half brightness: every colour lands in another bin, unless
    # the frame's brightness is first brought back to the model frame's
    darker = (_scene((7, -5)) * 0.5).astype(np.uint8)
    for compensate in (True, False):
        tracker = MeanShiftTracker(MeanShiftConfig(gain_compensation=compensate))
        tracker.start(_scene(), (70, 60, 40, 30))
        state = tracker.update(darker)
        centre = state.box[:2] + state.box[2:] / 2
        if compensate:
            assert np.abs(centre - (97, 70)).max() < 3.0 and state.similarity > 0.9
        else:
            assert state.lost


def test_loss_of_track_is_reported():
    tracker = MeanShiftTracker()
    tracker.start(_scene(), (70, 60, 40, 30))
    empty = np.full((160, 200, 3), 90, np.uint8)
    assert tracker.update(empty).lost


def test_tracker_rejects_bad_boxes():
    tracker = MeanShiftTracker()
    frame = _scene()
    with pytest.raises(ValueError, match="at least 4 px"):
        tracker.start(frame, (10, 10, 0, 10))
    with pytest.raises(ValueError, match="outside the 200x160 frame"):
        tracker.start(frame, (500, 10, 20, 20))
    with pytest.raises(RuntimeError, match="call start"):
        MeanShiftTracker().update(frame)
    with pytest.raises(ValueError, match="colour_space must be one of"):
        MeanShiftConfig(colour_space="lab")


def test_sot_metrics():
    truth = np.array([[0, 0, 10, 10], [10, 10, 10, 10], [0, 0, 10, 10.0]])
    predicted = np.array([[0, 0, 10, 10], [np.nan] * 4, [20, 20, 5, 5.0]])
    m = sot_metrics(predicted, truth)
    assert m.success_rate == pytest.approx(1 / 3) and m.mean_iou == pytest.approx(1 / 3) and m.n_frames == 3
    with pytest.raises(ValueError, match=r"shape \(T, 4\)"):
        sot_metrics(predicted[:2], truth)


@pytest.mark.real_data
def test_otb_car4_is_read_and_tracked(data_root):
    from kinetrack.datasets import read_otb

    sequence = read_otb(data_root / "sot" / "otb" / "Car4")
    assert len(sequence.frames) == len(sequence.boxes) == 659
    assert sequence.boxes[0].tolist() == [69.0, 50.0, 107.0, 87.0]  # 1-based 70, 51 in the file
    tracker = MeanShiftTracker()
    tracker.start(sequence.frames[0], sequence.boxes[0])
    boxes = [sequence.boxes[0]] + [tracker.update(sequence.frames[t]).box for t in range(1, len(sequence.frames))]
    metrics = sot_metrics(np.array(boxes), sequence.boxes)
    # recorded 2026-12: 0.91 and 0.70 (OpenCV's meanShift: 0.24 and 0.21); gated at the
    # recorded values less 0.05, so that a regression fails here, not only in the benchmark
    assert metrics.success_rate >= 0.91 - 0.05 and metrics.mean_iou >= 0.70 - 0.05, metrics


@pytest.mark.parametrize("name", ["epanechnikov", "gaussian", "biweight"])
@pytest.mark.parametrize(("color_space", "bins"), [("rgb", (16, 16, 16)), ("gray", (32,)), ("hsv", (12, 8, 4))])
def test_the_compiled_mean_shift_equals_the_numpy_loop(name, color_space, bins):
    """The compiled localisation (the built-in kernels) and the numpy loop (any other Kernel:
    here a subclass of the same one) give the same centre, similarity and iterations from the
    same start, frame after frame, and the same bin image."""
    from kinetrack.synth import SceneConfig, render
    from kinetrack.tracking._appearance import _template

    video = render(SceneConfig(size=(200, 150), n_frames=8, camera="pan", n_objects=1, start_frames=(0,), object_size=(50, 50), object_speed=(3.0, 3.0), rng=4))
    fast = MeanShiftTracker(MeanShiftConfig(kernel=name, colour_space=color_space, bins=bins))
    fast.start(video.frames[0], video.truth.boxes[0, 0])
    assert fast.update(video.frames[1]).similarity > 0.7  # it tracks
    numpy_kernel = type(name, (type(get_kernel(name)),), {})()  # the same kernel, not the built-in object: the numpy loop
    for t in range(2, 8):
        start, half = fast._centre, fast._half
        lo, hi, margin = fast._search_region(start, half)
        image, origin, width = fast._bin_image(video.frames[t], lo, hi, margin, fast._columns)
        reference = fast._columns[fast._bins(video.frames[t][int(origin[1]) + margin : int(origin[1]) + margin + 5, int(origin[0]) + margin : int(origin[0]) + margin + 5])]
        inner = image.reshape(-1, width)[margin : margin + 5, margin : margin + 5]
        assert (inner == reference).all()  # the compiled bin image is numpy's lookup
        template = _template(half, fast._grid, fast.kernel, width, fast._q.shape[1])
        bounds = (lo - origin, hi - 1 - origin)
        compiled = fast._localise(image, width, start - origin, template, bounds)
        fast.kernel, kernel = numpy_kernel, fast.kernel
        loop = fast._localise(image, width, start - origin, template, bounds)
        fast.kernel = kernel
        assert np.allclose(compiled[0], loop[0], atol=1e-9) and compiled[1] == pytest.approx(loop[1], abs=1e-12) and compiled[2] == loop[2]
        fast.update(video.frames[t])
