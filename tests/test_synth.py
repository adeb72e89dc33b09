"""The synthetic scenes' ground truth is right: checked against the rendered pixels."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kinetrack.datasets import read_mot, read_synthetic
from kinetrack.synth import CAMERA_MOTIONS, SceneConfig, SyntheticVideo, render, save

CLEAN = dict(noise=0.0, illumination_drift=0.0)


def _warp_back(frame1: np.ndarray, flow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frame t+1 sampled at x + flow(x), and the pixels whose correspondence is in view."""
    h, w = flow.shape[:2]
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    mx, my = xs + flow[..., 0], ys + flow[..., 1]
    valid = np.isfinite(flow).all(axis=2) & (mx >= 0) & (mx <= w - 1) & (my >= 0) & (my <= h - 1)
    warped = cv2.remap(frame1, np.nan_to_num(mx), np.nan_to_num(my), cv2.INTER_LINEAR)
    return warped.astype(np.float32), valid


@pytest.fixture(scope="module", params=CAMERA_MOTIONS)
def clean_video(request) -> SyntheticVideo:
    return render(SceneConfig(camera=request.param, n_frames=24, n_objects=4, entering=1, start_range=(2, 8), rng=7, **CLEAN))


def test_warping_back_by_the_true_flow_reproduces_the_frame(clean_video):
    for t in range(0, clean_video.truth.n_frames - 1, 3):
        warped, valid = _warp_back(clean_video.frames[t + 1], clean_video.truth.flow(t))
        error = np.abs(warped - clean_video.frames[t].astype(np.float32)).mean(axis=2)[valid]
        assert valid.mean() > 0.9
        assert error.mean() < 2.0, f"t={t}: mean absolute error {error.mean():.2f} grey levels"


def test_background_flow_follows_the_homographies(clean_video):
    truth = clean_video.truth
    h, w = truth.size[1], truth.size[0]
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    points = np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])
    for t in range(0, truth.n_frames - 1, 5):
        motion = truth.homographies[t + 1] @ np.linalg.inv(truth.homographies[t])
        mapped = motion @ points
        expected = (mapped[:2] / mapped[2]).T.reshape(h, w, 2) - np.stack([xs, ys], axis=-1)
        background = truth.labels(t) == 0
        flow = truth.flow(t)
        ok = background & np.isfinite(flow).all(axis=2)
        assert ok.mean() > 0.5
        assert np.abs(flow[ok] - expected[ok]).max() < 0.01


def test_homographies_start_at_identity_and_move_unless_static(clean_video):
    truth = clean_video.truth
    assert np.allclose(truth.homographies[0], np.eye(3))
    assert np.allclose(truth.homographies[:, 2, 2], 1.0)
    moved = np.abs(truth.homographies[-1] - np.eye(3)).max()
    assert (moved == 0) == (clean_video.config.camera == "static")


def test_objects_are_still_before_their_start_frame_and_move_after():
    config = SceneConfig(n_frames=30, n_objects=1, start_frames=(12,), rng=3, **CLEAN)
    truth = render(config).truth
    masks = [truth.masks(t)[0] for t in range(truth.n_frames)]
    for t in range(1, 13):
        assert np.array_equal(masks[t], masks[0]), f"object moved before its start, at frame {t}"
    for t in range(13, 30):
        assert not np.array_equal(masks[t], masks[t - 1]), f"object did not move at frame {t}"
    on_object = truth.labels(11) == truth.ids[0]
    assert np.abs(truth.flow(11)[on_object]).max() == 0
    assert np.linalg.norm(truth.flow(12)[on_object & np.isfinite(truth.flow(12)).all(axis=2)], axis=1).min() > 0.5


def test_start_frames_with_many_objects_and_boxes_are_amodal():
    config = SceneConfig(n_frames=40, n_objects=6, start_range=(5, 30), rng=11)
    truth = render(config).truth
    for k, start in enumerate(truth.start_frames):
        boxes = truth.boxes[: start + 1, k]
        assert np.array_equal(boxes, np.repeat(boxes[:1], len(boxes), axis=0)), "box moved before start"
        after = truth.boxes[start + 1 :, k]
        assert np.nanmax(np.abs(after - boxes[0])) > 0  # it goes somewhere
    assert ((truth.visibility >= 0) & (truth.visibility <= 1)).all()


def test_entering_objects_are_out_of_view_first_then_moving():
    config = SceneConfig(n_frames=40, n_objects=3, entering=3, object_speed=(2.0, 3.0), rng=5)
    truth = render(config).truth
    assert (truth.start_frames == 0).all()
    for k in range(3):
        first = truth.first_visible[k]
        assert first > 0, "an entering object must start out of view"
        assert np.isnan(truth.boxes[:first, k]).all() and (truth.visibility[:first, k] == 0).all()
        assert truth.onsets[k] == first
    assert (truth.first_visible < 40).all()


def test_visibility_is_one_for_a_lone_object_in_view():
    truth = render(SceneConfig(n_frames=5, n_objects=1, start_frames=(4,), rng=2)).truth
    assert np.all(np.abs(truth.visibility[:, 0] - 1) < 0.03)


def test_noise_has_the_configured_deviation():
    clean = render(SceneConfig(n_frames=3, noise=0, illumination_drift=0, rng=4))
    noisy = render(SceneConfig(n_frames=3, noise=3.0, illumination_drift=0, rng=4))
    difference = noisy.frames[1].astype(float) - clean.frames[1].astype(float)
    assert abs(difference.std() - 3.0) < 0.15
    assert abs(difference.mean()) < 0.1


def test_illumination_drift_changes_brightness_only_slowly():
    drift = 0.1
    video = render(SceneConfig(n_frames=60, n_objects=0, illumination_drift=drift, noise=0, rng=1))
    steady = render(SceneConfig(n_frames=60, n_objects=0, illumination_drift=0, noise=0, rng=1))
    frames = range(0, 60, 6)
    gain = np.array([video.frames[t].mean() / steady.frames[t].mean() for t in frames])
    assert np.abs(gain - 1).max() > drift / 2  # it drifts ...
    assert np.abs(gain - 1).max() < drift + 0.005  # ... within its amplitude ...
    assert np.abs(np.diff(gain)).max() < 2 * np.pi * drift * 6 / 60 + 0.005  # ... and slowly


def test_rendering_is_deterministic_and_order_independent():
    config = SceneConfig(size=(160, 120), n_frames=10, rng=9)
    a, b = render(config), render(config)
    assert np.array_equal(a.frames[7], b.frames[7])
    late_first = b.frames[9], b.frames[2]
    assert np.array_equal(late_first[1], a.frames[2]) and np.array_equal(late_first[0], a.frames[9])
    other = render(SceneConfig(size=(160, 120), n_frames=10, rng=10))
    assert not np.array_equal(a.frames[0], other.frames[0])
    assert render(SceneConfig(size=(160, 120), n_frames=2, rng=None)).seed >= 0


def _hs_histogram(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    hist = cv2.calcHist([hsv], [0, 1], mask.astype(np.uint8), [18, 8], [0, 180, 0, 256]).ravel()
    return hist / hist.sum()


def test_objects_differ_in_colour_from_the_background_and_each_other():
    video = render(SceneConfig(n_frames=2, n_objects=5, rng=21))
    frame, labels = video.frames[0], video.truth.labels(0)
    hists = [_hs_histogram(frame, labels == 0)] + [_hs_histogram(frame, labels == i) for i in video.truth.ids]
    for i in range(len(hists)):
        for j in range(i + 1, len(hists)):
            overlap = np.sqrt(hists[i] * hists[j]).sum()  # Bhattacharyya coefficient
            assert overlap < 0.5, f"layers {i} and {j} have similar colours (BC={overlap:.2f})"


@pytest.mark.parametrize("step", [1, 4])
def test_texture_at_several_scales(step):
    frame = render(SceneConfig(n_frames=2, n_objects=0, noise=0, rng=0)).frames[0]
    gray = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY).astype(np.float32)
    if step > 1:
        gray = cv2.resize(gray, None, fx=1 / step, fy=1 / step, interpolation=cv2.INTER_AREA)
    gx, gy = cv2.Sobel(gray, cv2.CV_32F, 1, 0), cv2.Sobel(gray, cv2.CV_32F, 0, 1)
    # smaller eigenvalue of the structure tensor over 15x15 windows (REFERENCE.md 1)
    a, b, c = (cv2.boxFilter(v, -1, (15, 15)) for v in (gx * gx, gx * gy, gy * gy))
    smallest = 0.5 * (a + c - np.sqrt((a - c) ** 2 + 4 * b * b))
    assert np.mean(smallest > 1.0) > 0.95


def test_save_then_read_back_gives_equal_truth(tmp_path):
    video = render(SceneConfig(size=(96, 64), n_frames=6, n_objects=3, entering=1, object_size=(10, 30), start_range=(1, 3), rng=8))
    save(video, tmp_path / "scene", mp4=True)
    back = read_synthetic(tmp_path / "scene")
    truth, other = video.truth, back.truth
    for name in ("homographies", "boxes", "visibility", "ids", "start_frames", "first_visible"):
        assert np.array_equal(getattr(truth, name), getattr(other, name), equal_nan=True), name
    assert other.size == truth.size and back.seed == video.seed and back.config["n_frames"] == 6
    for t in range(truth.n_frames):
        assert np.array_equal(back.frames[t], video.frames[t])
        assert np.array_equal(other.labels(t), truth.labels(t))
    for t in range(truth.n_frames - 1):
        assert np.array_equal(other.flow(t), truth.flow(t), equal_nan=True)
    gt = read_mot(tmp_path / "scene" / "gt" / "gt.txt")
    expected = truth.to_mot()
    assert np.array_equal(gt.frames, expected.frames) and np.array_equal(gt.ids, expected.ids)
    assert np.array_equal(gt.boxes, expected.boxes) and np.array_equal(gt.extra, expected.extra)
    assert (tmp_path / "scene" / "video.mp4").is_file()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(camera="dolly"), "camera must be one of"),
        (dict(n_frames=1), "n_frames"),
        (dict(size=(16, 16)), "size must be at least"),
        (dict(n_objects=2, start_frames=(3,)), "start_frames must be a tuple of 2"),
        (dict(n_frames=10, n_objects=1, start_frames=(10,)), r"start_frames must lie in \[0, n_frames - 1 = 9\]"),
        (dict(object_size=(50, 20)), "object_size"),
        (dict(entering=1, object_speed=(0.0, 1.0)), "entering objects need a positive speed"),
        (dict(noise=-1), "noise"),
    ],
)
def test_config_errors_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SceneConfig(**kwargs)


def test_config_takes_a_generator_as_rng_and_keeps_the_seed_it_draws():
    # as every random function does (DESIGN.md); the configuration stays reproducible
    a = SceneConfig(size=(64, 48), n_frames=3, n_objects=1, rng=np.random.default_rng(5))
    b = SceneConfig(size=(64, 48), n_frames=3, n_objects=1, rng=np.random.default_rng(5))
    assert isinstance(a.rng, int) and a == b
    assert np.array_equal(render(a).frames[2], render(b).frames[2])
    assert SceneConfig(n_objects=1, rng=np.int64(3)).rng == 3
    with pytest.raises(TypeError, match="rng must be"):
        SceneConfig(rng=1.5)  # type: ignore[arg-type]


# -- the realistic nuisances ---------------------------------------------------------------
@pytest.fixture(scope="module")
def parallax_video() -> SyntheticVideo:
    return render(SceneConfig(camera="track", structures=4, parallax=(0.5, 1.0), n_frames=16, n_objects=2, start_frames=(2, 4), rng=3, **CLEAN))


def test_structures_are_background_in_parallax_and_their_flow_is_exact(parallax_video):
    truth = parallax_video.truth
    scene = truth.dense
    for t in range(0, truth.n_frames - 1, 4):
        warped, valid = _warp_back(parallax_video.frames[t + 1], truth.flow(t))
        error = np.abs(warped - parallax_video.frames[t].astype(np.float32)).mean(axis=2)[valid]
        assert valid.mean() > 0.85 and error.mean() < 2.0, (t, error.mean())
    t = 8
    surfaces, flow = scene.surfaces(t), truth.flow(t)
    ground_shift = scene.translations[t + 1] - scene.translations[t]
    assert np.hypot(*ground_shift) > 1.0
    structures = [k for k, o in enumerate(scene.objects) if o.owner == 0]
    assert len(structures) == 4
    for k in structures:
        on = (surfaces == k + 1) & np.isfinite(flow).all(axis=2)
        if on.sum() < 50:
            continue
        assert (truth.labels(t)[on] == 0).all()  # background, not an object
        p = scene.objects[k].parallax
        np.testing.assert_allclose(np.median(flow[on], axis=0), (1 + p) * ground_shift, atol=0.05)  # nearer: faster


def test_water_and_foliage_change_the_texture_where_flow_is_unknown():
    video = render(SceneConfig(camera="static", dynamic_textures=("water", "foliage", "flicker"), n_objects=0, n_frames=6, rng=2, **CLEAN))
    truth, scene = video.truth, video.truth.dense
    unknown = np.isnan(truth.flow(2)).any(axis=2)
    change = np.abs(video.frames[3].astype(np.float32) - video.frames[2].astype(np.float32)).mean(axis=2)
    nonrigid = scene._nonrigid(2)
    assert unknown[nonrigid].all() and not unknown[~nonrigid].any()
    assert change[nonrigid].mean() > 1.0  # the texture moves there (soft edges included)
    weight = scene._dynamic_weight(scene.dynamic[2], scene._plane_points(2))
    flicker = (weight > 0.99) & ~nonrigid
    gains = scene.dynamic[2].gains
    for t in (1, 3, 5):  # the flickering region's brightness follows its gains, with a known flow
        ratio = video.frames[t][flicker].astype(np.float64).sum() / video.frames[0][flicker].astype(np.float64).sum()
        assert abs(ratio - gains[t] / gains[0]) < 0.01, (t, ratio, gains[t] / gains[0])
    assert change[~nonrigid & (weight == 0)].max() < 1.0  # the rest is still
    assert not truth.labels(2).any() and (truth.onsets < 0).all()


def test_an_articulated_figure_is_one_object_whose_parts_move_differently():
    video = render(SceneConfig(camera="static", articulated=1, n_objects=1, start_frames=(2,), object_size=(60.0, 80.0), n_frames=12, rng=4, **CLEAN))
    truth, scene = video.truth, video.truth.dense
    assert len(scene.objects) == 3 and {o.owner for o in scene.objects} == {1}
    t = 7
    surfaces, flow = scene.surfaces(t), truth.flow(t)
    motions = [np.median(flow[(surfaces == k + 1) & np.isfinite(flow).all(axis=2)], axis=0) for k in range(3)]
    assert np.linalg.norm(motions[1] - motions[0]) > 0.3 and np.linalg.norm(motions[2] - motions[1]) > 0.3
    ys, xs = np.nonzero(truth.labels(t) == 1)
    x, y, w, h = truth.boxes[t, 0]
    assert xs.min() >= x - 1 and xs.max() <= x + w and ys.min() >= y - 1 and ys.max() <= y + h  # the box holds every part
    warped, valid = _warp_back(video.frames[t + 1], flow)
    assert np.abs(warped - video.frames[t].astype(np.float32)).mean(axis=2)[valid].mean() < 2.0


def test_a_group_starts_side_by_side_and_separates():
    video = render(SceneConfig(camera="static", group_size=3, n_objects=3, start_frames=(5, 20, 30), object_speed=(2.0, 2.0), n_frames=60, rng=6, **CLEAN))
    truth = video.truth
    assert (truth.start_frames == 5).all()  # the leader's start
    centres = truth.boxes[..., :2] + truth.boxes[..., 2:] / 2
    gaps = lambda t: np.linalg.norm(centres[t, 1:] - centres[t, :1], axis=1)  # noqa: E731
    assert gaps(5).max() < 120 and (gaps(59) > gaps(5) + 5).all()


def test_compression_and_motion_blur_change_the_pixels_not_the_truth():
    base = dict(camera="pan", n_objects=2, start_frames=(1, 2), object_speed=(5.0, 5.0), n_frames=6, rng=9)
    plain, jpeg, blurred = (render(SceneConfig(**base, **extra)) for extra in ({}, {"jpeg_quality": 60}, {"motion_blur": 1.0}))
    np.testing.assert_array_equal(np.nan_to_num(plain.truth.boxes), np.nan_to_num(jpeg.truth.boxes))
    np.testing.assert_array_equal(np.nan_to_num(plain.truth.boxes), np.nan_to_num(blurred.truth.boxes))
    difference = np.abs(jpeg.frames[3].astype(np.float32) - plain.frames[3].astype(np.float32))
    assert 0.5 < difference.mean() < 8.0
    np.testing.assert_array_equal(jpeg.frames[3], jpeg.frames[3])  # deterministic

    def sharpness(image):
        return float(np.abs(cv2.Sobel(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float32), cv2.CV_32F, 1, 0)).mean())

    assert sharpness(blurred.frames[3]) < 0.9 * sharpness(plain.frames[3])  # a horizontal pan blurs along x


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(dynamic_textures=("lava",)), "dynamic_textures must be a tuple of"),
        (dict(n_objects=2, articulated=3), "articulated must be an int in"),
        (dict(group_size=0), "group_size must be a positive int"),
        (dict(motion_blur=2.0), "motion_blur"),
        (dict(jpeg_quality=0), "jpeg_quality"),
        (dict(structures=-1), "structures"),
    ],
)
def test_nuisance_settings_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SceneConfig(**kwargs)
