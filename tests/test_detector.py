"""The minimum-delay detector on synthetic scenes with known motion onsets."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from kinetrack.detection import (
    BaselineConfig,
    DetectorConfig,
    FrameDifferenceDetector,
    MinimumDelayDetector,
    Mog2Detector,
    estimate_background,
)
from kinetrack.evaluation import iou_matrix
from kinetrack.flow import dense
from kinetrack.image import to_gray
from kinetrack.synth import SceneConfig, render


def test_background_homography_matches_the_camera():
    video = render(SceneConfig(camera="orbit", n_frames=6, n_objects=0, noise=1.0, rng=1))
    truth = video.truth.homographies[5] @ np.linalg.inv(video.truth.homographies[4])
    gray = to_gray(video.frames[4])
    motion = estimate_background(gray, dense(video.frames[4], video.frames[5]))
    assert motion.ok and motion.inlier_ratio > 0.8
    corners = np.array([[0, 0, 1], [639, 0, 1], [639, 479, 1], [0, 479, 1.0]]).T
    a, b = motion.H @ corners, truth @ corners
    assert np.abs(a[:2] / a[2] - b[:2] / b[2]).max() < 0.5


@pytest.mark.parametrize("shape", [(480, 640), (477, 641), (20, 13), (9, 9)])
def test_the_structure_tensor_sums_at_the_samples_are_a_box_filters(shape):
    from kinetrack.detection._background import _sample_window_sums

    values = np.random.default_rng(3).random(shape).astype(np.float32)
    ys, xs = np.mgrid[4 : shape[0] : 8, 4 : shape[1] : 8]
    expected = cv2.boxFilter(values, -1, (7, 7), normalize=False, borderType=cv2.BORDER_REFLECT_101)[ys, xs]
    assert np.allclose(_sample_window_sums(values, 7, 8), expected, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="window"):
        _sample_window_sums(values, 9, 8)


def test_objects_are_declared_soon_after_they_start_and_still_ones_never():
    video = render(SceneConfig(camera="static", n_frames=40, n_objects=3, start_frames=(15, 39, 39), rng=2))
    detector = MinimumDelayDetector()
    declarations = []
    for frame in video.frames:
        declarations += detector.update(frame).declarations
    assert len(declarations) == 1
    (declared,) = declarations
    assert 15 < declared.frame <= 18  # the first moving flow is 15 -> 16
    assert abs(declared.change_frame - 15) <= 1
    overlap = iou_matrix(declared.box[None], video.truth.boxes[declared.frame, :1])[0, 0]
    assert overlap >= 0.5
    assert declared.mask.shape == (480, 640) and declared.mask.any()


def test_frames_dropped_between_updates_keep_the_frame_numbers_of_the_source():
    """Every other frame given with ``elapsed=2`` (a live reader that dropped the others): the
    declaration and its change frame are in the source's frame numbers, where the full-rate
    run puts them."""
    video = render(SceneConfig(camera="static", n_frames=40, n_objects=3, start_frames=(15, 39, 39), rng=2))
    detector = MinimumDelayDetector()
    declarations = [d for t in range(0, 40, 2) for d in detector.update(video.frames[t], elapsed=2).declarations]
    assert len(declarations) == 1
    (declared,) = declarations
    assert declared.frame % 2 == 0 and 15 < declared.frame <= 20
    assert abs(declared.change_frame - 15) <= 2
    with pytest.raises(ValueError, match="elapsed must be an integer >= 1"):
        detector.update(video.frames[0], elapsed=0)


def _states(detector, frames, upcoming):
    out = []
    for t, frame in enumerate(frames):
        state = detector.update(frame, upcoming=upcoming(t))
        out.append((state.max_log_likelihood_ratio, state.candidates, [(d.frame, d.change_frame, d.box.tolist(), d.mask.sum()) for d in state.declarations], np.asarray(state.objects).tolist()))
    return out


@pytest.mark.parametrize("config", [DetectorConfig(), DetectorConfig(background_cells=8)], ids=["motion ahead", "flow ahead"])
def test_the_motion_measured_ahead_on_a_worker_changes_nothing(config):
    """``update(upcoming=)`` measures the next pair's motion on a worker thread (only the flow
    where the background's field needs this frame's objects): every state is the one of the
    plain run, and a next call given another frame than the one announced measures its own."""
    video = render(SceneConfig(size=(320, 240), camera="shake", n_frames=16, n_objects=2, start_frames=(4, 9), rng=3))
    frames = list(video.frames)
    plain = _states(MinimumDelayDetector(config), frames, lambda t: None)
    assert any(s[2] for s in plain)  # something to compare: declarations
    ahead = _states(MinimumDelayDetector(config), frames, lambda t: frames[t + 1] if t + 1 < len(frames) else None)
    assert ahead == plain
    # announced a copy, given the original (or the other way round): not the same array, so
    # the worker's result is dropped and the frame's own motion measured; the states agree
    wrong = _states(MinimumDelayDetector(config), frames, lambda t: frames[t + 1].copy() if t + 1 < len(frames) and t % 3 == 0 else None)
    assert wrong == plain


def test_nothing_is_declared_where_it_is_ignored():
    """An ``ignore`` mask over the whole path of the one mover: no declaration; the same mask
    moved off its path changes nothing; a mask of another shape is refused."""
    video = render(SceneConfig(camera="static", n_frames=30, n_objects=3, start_frames=(12, 29, 29), rng=2))
    path = np.zeros((480, 640), bool)
    for x, y, w, h in video.truth.boxes[:, 0]:
        path[max(int(y) - 8, 0) : int(y + h) + 8, max(int(x) - 8, 0) : int(x + w) + 8] = True
    found = {}
    for name, ignore in (("path", path), ("elsewhere", np.roll(path, 320, axis=1) & ~path)):
        detector = MinimumDelayDetector(ignore=ignore)
        found[name] = [d for frame in video.frames for d in detector.update(frame).declarations]
    assert found["path"] == []
    assert len(found["elsewhere"]) == 1
    assert iou_matrix(found["elsewhere"][0].box[None], video.truth.boxes[found["elsewhere"][0].frame, :1])[0, 0] >= 0.5
    with pytest.raises(ValueError, match="ignore must have the frames' shape"):
        MinimumDelayDetector(ignore=np.zeros((10, 10), bool)).update(video.frames[0])
    with pytest.raises(ValueError, match="ignore must be a boolean array"):
        MinimumDelayDetector(ignore=np.zeros((480, 640)))


def test_a_working_width_reports_at_the_full_resolution():
    """A 640x480 video worked at 480x360 (4/3 full-resolution px per working px): the object is declared at about the same frame as at
    the full resolution, its box and mask are in full-resolution pixels on the object, and the
    background's homography maps full-resolution pixels as the camera did."""
    video = render(SceneConfig(camera="pan", n_frames=30, n_objects=1, start_frames=(10,), rng=2))
    full, half = MinimumDelayDetector(), MinimumDelayDetector(DetectorConfig(working_width=480))
    found = {"full": [], "half": []}
    for t, frame in enumerate(video.frames):
        for name, detector in (("full", full), ("half", half)):
            state = detector.update(frame)
            found[name] += state.declarations
            if name == "half" and t == 20:  # the camera pans
                truth = video.truth.homographies[20] @ np.linalg.inv(video.truth.homographies[19])
                corners = np.array([[0, 0, 1], [639, 0, 1], [639, 479, 1], [0, 479, 1.0]]).T
                a, b = state.background.H @ corners, truth @ corners
                assert np.abs(a[:2] / a[2] - b[:2] / b[2]).max() < 1.0
    assert len(found["half"]) == len(found["full"]) == 1
    (declared,) = found["half"]
    assert abs(declared.frame - found["full"][0].frame) <= 2
    assert declared.mask.shape == (480, 640)
    assert iou_matrix(declared.box[None], video.truth.boxes[declared.frame, :1])[0, 0] >= 0.5
    with pytest.raises(ValueError, match="working_width must be None"):
        DetectorConfig(working_width=8)


def test_a_moving_camera_over_a_static_scene_declares_nothing():
    video = render(SceneConfig(camera="shake", n_frames=300, n_objects=3, start_frames=(299, 299, 299), rng=4))
    detector = MinimumDelayDetector()
    peak = 0.0
    for frame in video.frames:
        state = detector.update(frame)
        assert not state.declarations, f"false declaration at frame {state.frame}"
        peak = max(peak, state.max_log_likelihood_ratio)
    # the evidence alone: recorded 2026-12, 2021 with a 16 px border band, 3520 with the 8 px
    # band (shake's misregistration next to the border); the regions that reach b there are
    # refused by the motion-support check (their own motion explains nothing)
    assert peak < 1.5 * detector.config.threshold


@pytest.mark.parametrize("make", [FrameDifferenceDetector, Mog2Detector])
def test_baselines_declare_a_mover_after_k_frames_and_follow_it(make):
    video = render(SceneConfig(size=(320, 240), camera="static", n_frames=30, n_objects=1, start_frames=(10,), object_speed=(3.0, 3.0), rng=5))
    k = 4
    detector = make(BaselineConfig(persistence=k))
    declarations, followed = [], []
    for frame in video.frames:
        state = detector.update(frame)
        declarations += state.declarations
        followed.append(len(state.objects))
    assert declarations, "the moving object was never declared"
    first = declarations[0]
    assert 10 + k - 1 <= first.frame <= 10 + k + 4 and first.change_frame == first.frame - k + 1
    assert max(followed[first.frame :]) >= 1  # the declared object is followed afterwards


def test_the_baselines_persistence_is_their_knob():
    video = render(SceneConfig(size=(320, 240), camera="shake", n_frames=25, n_objects=1, start_frames=(8,), rng=6))
    frames = [video.frames[t] for t in range(25)]
    first = []
    for k in (1, 5):
        detector = FrameDifferenceDetector(BaselineConfig(persistence=k))
        found = [d.frame for f in frames for d in detector.update(f).declarations]
        first.append(found[0] if found else 99)
    assert first[0] < first[1]  # longer persistence, later declaration
    with pytest.raises(ValueError, match="persistence must be a positive int"):
        BaselineConfig(persistence=0)


def test_bad_input():
    detector = MinimumDelayDetector()
    detector.update(np.zeros((48, 64), np.uint8))
    with pytest.raises(ValueError, match="frame must be 64x48 like the first"):
        detector.update(np.zeros((40, 64), np.uint8))
    broken = np.full((48, 64, 3), 0.5, np.float32)
    broken[10, 10, 1] = np.nan
    with pytest.raises(ValueError, match="frame contains NaN or inf"):
        detector.update(broken)
    detector.update(np.full((48, 64, 3), 0.5, np.float32))  # a float frame in [0, 1] is taken
    with pytest.raises(ValueError, match="threshold must be positive"):
        DetectorConfig(threshold=0)
    for frames in (-1, 1.5, "2"):
        with pytest.raises(ValueError, match="confirm must be an int >= 0"):
            DetectorConfig(confirm=frames)
    assert DetectorConfig(confirm=True).confirm == 1  # a config of before: on, one frame
    for memory in (-1, 2.5, True):
        with pytest.raises(ValueError, match="part_memory must be an int >= 0"):
            DetectorConfig(part_memory=memory)
    for memory in (-1, 2.5, True):
        with pytest.raises(ValueError, match="follow_memory must be an int >= 0"):
            DetectorConfig(follow_memory=memory)


def test_a_bad_frame_given_ahead_fails_at_its_own_call():
    """``update(upcoming=)`` prepares the next frame ahead; a frame that cannot be taken fails
    when it is given itself, so that the frame before it is processed."""
    frames = [np.full((48, 64), 0.5, np.float32) for _ in range(3)]
    frames[2] = frames[2].copy()
    frames[2][5, 5] = np.inf
    detector = MinimumDelayDetector()
    detector.update(frames[0], upcoming=frames[1])
    assert detector.update(frames[1], upcoming=frames[2]).frame == 1
    with pytest.raises(ValueError, match="frame contains NaN or inf"):
        detector.update(frames[2])


def test_detection_metrics_protocol():
    from kinetrack.evaluation import detection_metrics

    truth = np.tile(np.array([[[0.0, 0, 10, 10], [50, 50, 10, 10]]]), (30, 1, 1))
    onsets = np.array([5, 29])  # the second object never moves
    frames = np.array([3, 8, 9, 12])
    boxes = np.array([[0, 0, 10, 10], [0, 0, 10, 10], [0, 0, 10, 10], [50, 50, 10, 10.0]])
    m = detection_metrics(frames, boxes, truth, onsets)
    # frame 3: before the onset (false alarm); 8: correct, delay 3; 9: a second declaration (false
    # alarm); 12: the never-moving object (false alarm)
    assert m.correct == 1 and m.false_alarms == 3 and m.delays[0] == 3 and np.isnan(m.delays[1])
    assert m.far == pytest.approx(0.75) and m.detection_rate == 1.0
    missed = detection_metrics(np.zeros(0), np.zeros((0, 4)), truth, onsets)
    assert missed.delays[0] == 25 and missed.detection_rate == 0.0  # a miss costs its visible frames


@pytest.mark.real_data
def test_change_datasets_are_read(data_root):
    from kinetrack.datasets import read_cdnet, read_davis

    davis = read_davis(data_root / "change" / "davis2016" / "car-shadow")
    assert len(davis.frames) == len(davis.labels) == 40 and davis.frames[0].shape == (480, 854, 3)
    assert set(np.unique(davis.labels[0])) <= {0, 255} and (davis.labels[0] == 255).any()
    cdnet = read_cdnet(data_root / "change" / "cdnet2014" / "highway")
    assert len(cdnet.frames) == 1700 and cdnet.evaluated == (469, 1699)
    assert cdnet.frames[0].shape == (240, 320, 3)
    train = read_davis(data_root / "change" / "davis2016-train" / "bear")  # the train layout: video.mp4
    assert len(train.frames) == len(train.labels) == 82
    last, first = train.frames[81], train.frames[0]  # going back reopens the video
    assert last.shape == first.shape == train.labels[77].shape + (3,) and train.labels[77].ndim == 2
    np.testing.assert_array_equal(first, train.frames[0])


@pytest.mark.real_data
def test_every_dev_set_video_runs_through_the_detector_on_its_largest_object(data_root, monkeypatch):
    """Regression (DAVIS-train bear): a region of more than 32767 pixels crashed the detector
    in cv2.remap (sampling the previous frame under a region's motion). Bear's first 12 frames
    hold such a region; its declared mask is smaller since the brightness refinement."""
    from kinetrack.datasets import read_davis
    from kinetrack.detection import _detector

    train = read_davis(data_root / "change" / "davis2016-train" / "bear")
    assert (train.labels[10] > 0).sum() > 32767
    sampled = []
    motion_support = _detector.motion_support

    def spy(now, *args):
        sampled.append(int(now.sum()))
        return motion_support(now, *args)

    monkeypatch.setattr(_detector, "motion_support", spy)
    detector = MinimumDelayDetector()
    declared = [d for t in range(12) for d in detector.update(train.frames[t]).declarations]
    assert max(sampled) > 32767
    assert declared


def test_a_box_reaching_the_border_band_goes_on_to_the_edge():
    from kinetrack.detection._regions import BORDER_MARGIN_PX, extend_to_border

    size = (640, 480)
    inside = np.array([100.0, 100.0, 50.0, 40.0])
    assert np.array_equal(extend_to_border(inside, size), inside)
    top = np.array([216.0, BORDER_MARGIN_PX + 1.0, 35.0, 13.0])  # an object entering from the top
    assert np.allclose(extend_to_border(top, size), [216.0, 0.0, 35.0, BORDER_MARGIN_PX + 14.0])
    near = 640 - BORDER_MARGIN_PX - 25.0 - 2.0  # its right side 2 px short of the band
    corner = np.array([near, 480 - BORDER_MARGIN_PX - 27.0, 25.0, 25.0])
    assert np.allclose(extend_to_border(corner, size), [corner[0], corner[1], 640 - corner[0], 480 - corner[1]])
    gone = np.array([-60.0, -80.0, 47.0, 33.0])  # carried out of the view by its flow
    x, y, w, h = extend_to_border(gone, size)
    assert x >= 0 and y >= 0 and w >= 1 and h >= 1 and x + w <= 640 and y + h <= 480


def test_the_brightness_residual_propagates_the_warps_uncertainty():
    """A static textured scene that the warp misplaces by sigma_w scores about 1 per pixel
    (chi-square, 1 degree of freedom); an object displaced by 1 px scores far above the drift."""
    from kinetrack.detection._evidence import brightness_difference, photometric_residual
    from kinetrack.detection._regions import BORDER_MARGIN_PX

    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(rng.uniform(0, 1, (240, 320)).astype(np.float32), (0, 0), 1.0)
    shifted = cv2.warpAffine(texture, np.float32([[1, 0, 0.3], [0, 1, 0]]), (320, 240), borderMode=cv2.BORDER_REFLECT)
    config = DetectorConfig()
    noise = lambda: rng.normal(0, 2 / 255, texture.shape).astype(np.float32)
    score = lambda now, before: photometric_residual(*brightness_difference(now, before, np.eye(3), config.min_intensity_sigma), np.float32(0.3**2), config.saturation, BORDER_MARGIN_PX)
    still = score(texture + noise(), shifted + noise())
    inner = (slice(20, -20), slice(20, -20))
    assert 0.3 < np.median(still[inner]) < 1.5
    assert np.mean(still[inner] - config.photometric_drift) < 0  # the evidence drains
    moved = texture.copy()
    moved[100:140, 150:190] = texture[100:140, 149:189]  # a 40 px patch moved right by 1 px
    scored = score(moved + noise(), texture + noise())
    # about (d / sigma_w)^2 cos^2 = 11 cos^2 where the texture is strong
    assert np.mean(scored[102:138, 152:188]) > 2 * config.photometric_drift
    assert np.median(scored[102:138, 152:188]) > config.photometric_drift
    m = BORDER_MARGIN_PX
    assert (scored[:m] == 0).all() and (scored[:, -m:] == 0).all()  # the border band
    assert (scored[m:2 * m] != 0).any()


def test_a_region_is_declared_only_if_its_own_motion_explains_the_image():
    """The motion support of a patch that moved by 3 px is large; that of a static patch with
    a flow error claiming 3 px (what DIS does on fine texture at large displacements) is
    negative: the background explains its brightness better."""
    from kinetrack.detection._evidence import brightness_difference, motion_support

    rng = np.random.default_rng(1)
    texture = cv2.GaussianBlur(rng.uniform(0, 1, (240, 320)).astype(np.float32), (0, 0), 1.5)
    moved = texture.copy()
    moved[100:140, 153:193] = texture[100:140, 150:190]  # a 40 px patch moved right by 3 px
    config = DetectorConfig()
    region = np.zeros(texture.shape, bool)
    region[100:140, 153:193] = True
    diff, _, sigma_n = brightness_difference(moved, texture, np.eye(3), config.min_intensity_sigma)
    assert motion_support(region, np.array([3.0, 0.0]), moved, texture, diff, max(sigma_n, 2 / 255)) > 10
    diff, _, sigma_n = brightness_difference(texture, texture, np.eye(3), config.min_intensity_sigma)
    assert motion_support(region, np.array([3.0, 0.0]), texture, texture, diff, 2 / 255) < -10


def test_a_followed_object_does_not_spread_through_noise():
    """Strong residual at 12 % of the background's pixels (noise) must not let a followed
    object's mask grow frame after frame (on CDnet highway one took the whole road); a dense
    strong region next to it (the rest of an entering object) is still taken in."""
    from kinetrack.detection._regions import FollowedObject, follow_objects

    rng = np.random.default_rng(0)
    flow = np.zeros((200, 200, 2), np.float32)
    objects = [FollowedObject(np.ones((20, 20), bool), 90, 90)]
    for _ in range(30):
        strong = rng.random((200, 200)) < 0.12
        strong[90:110, 90:110] = True
        objects, _, _ = follow_objects(objects, flow, strong, 30)
    assert len(objects) == 1 and objects[0].mask.sum() < 2 * 400
    strong = np.zeros((200, 200), bool)
    strong[90:110, 90:130] = True  # 20 px more of it, dense
    for _ in range(10):
        objects, _, _ = follow_objects(objects, flow, strong, 30)
    assert objects[0].mask.sum() >= 0.9 * 800


def _follow_half_marked(memory: int, frames: int, rest_flow: float | None = None) -> list:
    """A 40 x 20 px object moving 2 px/frame to the right over a still background, whose
    residual marks only its left half (its right half pauses, or is flat); ``rest_flow``: strong
    residual over the right half too, with that flow (px/frame), sparse (every third column:
    not dense enough for the mask to grow over it, :func:`_follow`)."""
    from kinetrack.detection._regions import FollowedObject, follow_objects

    shape = (120, 200)
    predicted = np.zeros((*shape, 2), np.float32)
    objects = [FollowedObject(np.ones((20, 40), bool), 40, 50, shift=np.array([2.0, 0.0]))]
    x = 40
    for _ in range(frames):
        x += 2
        flow = np.zeros((*shape, 2), np.float32)
        flow[50:70, x - 2 : x + 18, 0] = 2.0  # the left half's flow, where it was
        strong = np.zeros(shape, bool)
        strong[50:70, x : x + 20] = True
        if rest_flow is not None:
            flow[50:70, x + 18 : x + 38, 0] = rest_flow
            strong[50:70, x + 20 : x + 40 : 3] = True
        objects, declared, _ = follow_objects(objects, flow, strong, 30, predicted, None, memory)
        assert len(objects) == 1
    return objects


def test_a_followed_part_its_residual_no_longer_marks_stays_for_the_memory_and_no_longer():
    # DetectorConfig.follow_memory: the quiet half is carried with the object, then dropped
    for memory in (3, 6):
        (kept,) = _follow_half_marked(memory, memory)
        x0, y0, x1, y1 = kept.bounds
        assert kept.mask.sum() >= 0.95 * 800 and x1 - x0 >= 40  # both halves, moved with it
        assert x0 == 40 + 2 * memory - 1  # where the object is (give or take the growth band)
        (dropped,) = _follow_half_marked(memory, memory + 1)
        assert dropped.mask.sum() < 0.6 * 800
    (none,) = _follow_half_marked(0, 1)  # without memory: the residual alone (the old rule)
    assert none.mask.sum() < 0.6 * 800


def _part_zone_after_the_leg_paused(part_memory: int, frames: int) -> tuple[bool, bool]:
    """A 20 x 40 px object (a body, and a leg below it) moving 2 px/frame to the right; after 5
    frames its residual marks only the body (the leg paused), for ``frames`` frames. Whether
    the leg's place below the body is, then, inside the object's part zone, and whether a
    place as far above it is."""
    from kinetrack.detection._regions import FollowedObject, follow_objects

    shape = (160, 240)
    objects = [FollowedObject(np.ones((40, 20), bool), 40, 50)]
    x, inside = 40, None
    for t in range(5 + frames):
        x += 2
        rows = slice(50, 90) if t < 5 else slice(50, 70)
        flow = np.zeros((*shape, 2), np.float32)
        flow[rows, x - 2 : x + 18, 0] = 2.0
        strong = np.zeros(shape, bool)
        strong[rows, x : x + 20] = True
        objects, _, inside = follow_objects(objects, flow, strong, 30, np.zeros((*shape, 2), np.float32), None, 0, part_memory)
        assert len(objects) == 1
    assert objects[0].bounds[3] <= 71  # the mask is the body's alone
    return bool(inside[85, x + 10]), bool(inside[35, x + 10])


def test_a_followed_objects_part_zone_remembers_where_its_parts_reached_for_the_memory():
    # DetectorConfig.part_memory: evidence where the paused leg was (and swings out again) is
    # still the object's part, carried with it, for part_memory frames and no longer
    assert _part_zone_after_the_leg_paused(15, 10) == (True, False)  # where the leg was; not above
    assert _part_zone_after_the_leg_paused(15, 16) == (False, False)  # forgotten
    assert _part_zone_after_the_leg_paused(0, 1) == (False, False)  # without memory: the body's zone alone


def test_a_quiet_part_is_marked_again_only_by_residual_moving_with_its_object():
    # the half moves again with the object: marked, kept however long; another mover crossing
    # it (moving the other way) does not renew it. Measured: how much of the right half's
    # pixels between the residual's columns (which only the memory can keep) is in the mask.
    def between_columns(obj, frames):
        x = 40 + 2 * frames
        canvas = np.zeros((120, 200), bool)
        obj.paste(canvas)
        right = canvas[50:70, x + 20 : x + 40].copy()
        right[:, ::3] = False
        return right.sum() / (20 * 13)

    (renewed,) = _follow_half_marked(3, 12, rest_flow=2.0)
    assert between_columns(renewed, 12) > 0.9
    (crossed,) = _follow_half_marked(3, 12, rest_flow=-3.0)
    assert between_columns(crossed, 12) < 0.1


def test_two_overlapping_followed_objects_share_their_pixels_by_motion():
    """Two followed masks that overlap but move apart (not merged) each keep the pixels whose
    flow moves with them, not all they grew over (vtest.avi: one box over a walker and its
    neighbours); an object that would keep too little keeps its mask; a lost one takes no
    part."""
    from kinetrack.detection._regions import FollowedObject, share_contested

    flow = np.zeros((60, 100, 2), np.float32)
    flow[:, :45, 0] = 3.0  # the left mover
    flow[:, 45:, 0] = -2.0  # the right one
    flow[:, 45:, 1] = 0.5
    left = FollowedObject(np.ones((20, 40), bool), 10, 20)  # columns 10-49
    right = FollowedObject(np.ones((20, 40), bool), 40, 20)  # columns 40-79: 40-49 held by both
    share_contested([left, right], flow, 30)
    assert left.bounds == (10, 20, 45, 40) and left.mask.all()
    assert right.bounds == (45, 20, 80, 40) and right.mask.all()
    small = FollowedObject(np.ones((20, 8), bool), 42, 20)  # columns 42-49: moves with the right half's flow
    other = FollowedObject(np.ones((20, 40), bool), 10, 20)
    share_contested([other, small], flow, 200)  # small would keep 5 x 20 < 200 px: keeps its 160
    assert small.mask.sum() == 160 and other.bounds == (10, 20, 45, 40)
    lost = FollowedObject(np.ones((20, 40), bool), 40, 20, lost=3)
    again = FollowedObject(np.ones((20, 40), bool), 10, 20)
    share_contested([again, lost], flow, 30)
    assert again.bounds == (10, 20, 50, 40) and lost.bounds == (40, 20, 80, 40)


def test_a_mover_that_walked_off_from_a_followed_object_is_dropped_from_its_mask():
    """A piece of a followed mask far from its main piece that moves otherwise has left the
    object (two walkers merged while they overlapped walk apart); a far piece moving with it
    (a bus's ends, its flat middle leaving no residual), a far speck, or a piece nearby stay."""
    from kinetrack.detection._regions import FollowedObject, drop_departed

    def two_pieces(gap: int, second: int = 30) -> FollowedObject:
        mask = np.zeros((40, 30 + gap + second), bool)
        mask[:, :30] = True  # the main piece, 1200 px
        mask[5:35, 30 + gap :] = True  # the other, 30 px high
        return FollowedObject(mask, 10, 10)

    flow = np.zeros((80, 200, 2), np.float32)
    predicted = np.zeros_like(flow)
    flow[10:50, 10:40, 0] = 3.0  # the main piece's motion

    def after(gap: int, motion: float, second: int = 30) -> tuple[int, int, int, int]:
        f = flow.copy()
        f[10:50, 40 + gap : 40 + gap + second, 0] = motion
        obj = two_pieces(gap, second)
        drop_departed(obj, f, predicted, 30)
        return obj.bounds

    assert after(40, -1.0) == (10, 10, 40, 50)  # far, moving otherwise: gone
    assert after(40, 3.2) == (10, 10, 110, 50)  # far, moving with it (within 25 % + 0.5 px)
    assert after(10, -1.0) == (10, 10, 80, 50)  # near (a third of its width): a part, kept
    assert after(40, -1.0, second=4) == (10, 10, 84, 50)  # a far speck (120 px, < 20 %): kept
    lost = two_pieces(40)
    lost.lost = 2
    drop_departed(lost, flow, predicted, 30)
    assert lost.bounds == (10, 10, 110, 50)


def test_a_car_in_the_next_lane_is_not_a_part_of_the_followed_one_through_the_flows_halo():
    """Two cars move alike, side by side, over textured static ground that dense flow smooths
    their motion into (its halo): by the flow the ground between them moves with them and the
    second is the first's part (CDnet highway: the next lane's car never declared); by the
    brightness, where the texture tells the motions apart, it is not. Over ground that moves
    with them (one object whose residual broke where it is flat) it still is."""
    from kinetrack.detection._regions import FollowedObject, same_motion

    rng = np.random.default_rng(3)
    previous = cv2.GaussianBlur(rng.random((80, 120)).astype(np.float32), (3, 3), 0)
    shift = np.array([0.0, 2.0])  # both move 2 px down
    gray = previous.copy()
    gray[22:42, 20:40] = previous[20:40, 20:40]
    gray[22:42, 52:72] = previous[20:40, 52:72]
    flow = np.zeros((80, 120, 2))
    flow[15:50, 15:80, 1] = 2.0  # the halo spans the gap between them
    predicted = np.zeros_like(flow)
    car = FollowedObject(np.ones((20, 20), bool), 20, 20, shift=shift.copy())
    beside = np.zeros((80, 120), bool)
    beside[20:40, 52:72] = True
    sigma_n = 0.01
    assert same_motion(beside, shift, [car], flow, predicted, 0.3) == 0  # the flow alone: a part
    assert same_motion(beside, shift, [car], flow, predicted, 0.3, (gray, previous, gray - previous, sigma_n)) is None
    gray[22:42, 40:52] = previous[20:40, 40:52]  # the gap moves with them: one object
    assert same_motion(beside, shift, [car], flow, predicted, 0.3, (gray, previous, gray - previous, sigma_n)) == 0


def test_a_region_sliding_out_of_the_view_is_leaving():
    from kinetrack.detection._regions import leaving_view

    region = np.zeros((100, 200), bool)
    region[40:60, 30:50] = True  # 30 px from the left edge, the band is 16 (+3) px
    assert leaving_view(region, np.array([-12.0, 0.0]), 16)  # wholly in the band within 3 frames
    assert not leaving_view(region, np.array([-5.0, 0.0]), 16)  # not yet
    assert not leaving_view(region, np.array([12.0, 0.0]), 16)  # moving in
    region[:] = False
    region[40:60, 5:25] = True  # entering from the left
    assert not leaving_view(region, np.array([3.0, 0.0]), 16)
    region[:] = False
    region[40:60, 17:60] = True  # at the band, leaving slowly: in view for many frames yet
    assert not leaving_view(region, np.array([-1.5, 0.0]), 16)
    assert leaving_view(region.T, np.array([0.0, -20.0]), 16)  # the same at the top, fast


def test_same_frame_parts_are_grouped_whatever_their_order():
    """A weak piece next to the object's far end joins the object once the pieces between
    them have (the first version grouped in one pass, strongest first, and declared it apart)."""
    from kinetrack.detection._regions import group_parts

    def piece(score, x0, x1):
        return (score, x0, 0, x1, 10, np.ones((10, x1 - x0), bool))

    groups = group_parts([piece(100, 200, 300), piece(50, 110, 150), piece(10, 160, 200)], (10, 400))
    assert len(groups) == 1 and len(groups[0]) == 3
    assert len(group_parts([piece(100, 200, 300), piece(50, 0, 40)], (10, 400))) == 2  # far apart: two


@pytest.mark.parametrize("camera", ["static", "pan"])
def test_a_slow_small_object_is_declared(camera):
    """1 px/frame, 30 px across: dense flow smooths it to a third of its motion; the brightness
    residual sees it (at 0.66 px/frame the same object's evidence levels off near 2400 < b)."""
    video = render(SceneConfig(camera=camera, n_frames=40, n_objects=1, start_frames=(10,), object_speed=(0.9, 1.1), object_size=(28.0, 32.0), rng=5))
    detector = MinimumDelayDetector()
    declarations = [d for frame in video.frames for d in detector.update(frame).declarations]
    assert len(declarations) == 1
    (declared,) = declarations
    assert declared.frame <= 10 + 8
    assert iou_matrix(declared.box[None], video.truth.boxes[declared.frame, :1])[0, 0] >= 0.5


def test_fast_large_objects_are_declared_once_each():
    """The followed mask of a fast object lags behind it, so evidence at its leading edge lies
    just outside it: a part of the followed object, not a new one (without that rule this
    scene of the benchmark's suite gave two fragment declarations)."""
    video = render(SceneConfig(camera="pan", n_frames=90, n_objects=3, start_frames=(32, 18, 89), object_speed=(3.0, 6.0), object_size=(80.0, 120.0), rng=582040510))
    detector = MinimumDelayDetector()
    declarations = [d for frame in video.frames for d in detector.update(frame).declarations]
    assert len(declarations) == 2
    for d, k in zip(declarations, (1, 0)):  # object 1 starts first
        assert iou_matrix(d.box[None], video.truth.boxes[d.frame, k : k + 1])[0, 0] >= 0.5


def test_pieces_of_one_object_declared_in_the_same_frame_are_one_declaration():
    from kinetrack.detection._regions import group_parts

    def region(x0, y0, w, h):
        return (float(w * h), x0, y0, x0 + w, y0 + h, np.ones((h, w), bool))

    big, piece, far = region(100, 100, 100, 80), region(205, 120, 15, 30), region(400, 300, 30, 30)
    groups = group_parts([big, piece, far], (480, 640))
    assert [[r[1] for r in g] for g in groups] == [[100, 205], [400]]
    # the piece is a part only of an object it lies next to
    assert len(group_parts([big, region(240, 120, 15, 30)], (480, 640))) == 2


def _flat_square_scene(object_rgb, background_rgb, *, seed_rows=slice(55, 80)):
    """A 40 x 40 flat square on a textured ground, and a seed marking only part of its edge
    (what the residual of a flat-coloured object leaves)."""
    rng = np.random.default_rng(3)
    image = np.clip(np.array(background_rgb, np.float32) + rng.normal(0, 6, (160, 200, 3)), 0, 255).astype(np.uint8)
    image[50:90, 70:110] = object_rgb
    seed = np.zeros((160, 200), bool)
    seed[seed_rows, 68:73] = True  # a strip across the left edge
    seed[seed_rows, 107:112] = True  # and the right edge
    truth = np.zeros_like(seed)
    truth[50:90, 70:110] = True
    return image, seed, truth


def test_colour_refines_a_flat_object_from_its_edges():
    """The residual marks a flat square's edges only; GrabCut from that seed recovers the
    square, and does so whatever state OpenCV's global random generator is in."""
    from kinetrack.detection._refine import refine_with_colour

    image, seed, truth = _flat_square_scene((200, 40, 40), (120, 125, 118))
    refined = refine_with_colour(image, seed)
    assert refined is not None
    seed_iou = (seed & truth).sum() / (seed | truth).sum()
    refined_iou = (refined & truth).sum() / (refined | truth).sum()
    assert seed_iou < 0.3 and refined_iou > 0.9
    cv2.setRNGSeed(12345)
    again = refine_with_colour(image, seed)
    assert np.array_equal(again, refined)


def test_a_large_window_is_refined_at_fewer_pixels_with_the_same_object():
    """The flat-square scene scaled 4x (a 160 x 160 object, a window of 90 000 px): GrabCut
    runs on REFINE_MAX_PX pixels and the object scaled back is the square, as at full size."""
    from kinetrack.detection import _refine

    image, seed, truth = _flat_square_scene((200, 40, 40), (120, 125, 118))
    image, seed, truth = (cv2.resize(a.astype(np.uint8), (800, 640), interpolation=cv2.INTER_NEAREST) for a in (image, seed, truth))
    seed, truth = seed.astype(bool), truth.astype(bool)
    calls = []
    original = _refine._grabcut

    def counted(image, labels, hull):
        calls.append(labels.size)
        return original(image, labels, hull)

    _refine._grabcut = counted
    try:
        refined = _refine.refine_with_colour(image, seed)
    finally:
        _refine._grabcut = original
    assert calls and max(calls) <= 1.01 * _refine.REFINE_MAX_PX
    assert refined is not None and (refined & truth).sum() / (refined | truth).sum() > 0.9


def test_colour_is_not_believed_where_it_does_not_separate_the_object():
    """An object of the ground's own colour (DAVIS's grey cars on a grey road): the seed stands."""
    from kinetrack.detection._refine import refine_with_colour

    image, seed, _ = _flat_square_scene((120, 125, 118), (120, 125, 118))
    assert refine_with_colour(image, seed) is None


def test_a_flat_coloured_object_is_declared_with_its_whole_box():
    """This scene of the benchmark's suite (shake, flat colours): without colour refinement the
    second mover's first box covered its upper half (IoU 0.42) and its lower half was declared
    apart three frames later (recorded 2026-12)."""
    video = render(SceneConfig(camera="shake", n_frames=90, n_objects=3, start_frames=(37, 56, 89), appearance="flat", rng=569496245))
    detector = MinimumDelayDetector()
    declarations = [d for t in range(62) for d in detector.update(video.frames[t]).declarations]
    assert len(declarations) == 2
    for d in declarations:
        assert iou_matrix(d.box[None], np.nan_to_num(video.truth.boxes[d.frame]))[0].max() >= 0.5


def test_colour_takes_an_entering_object_to_the_image_edge():
    """An object entering at the top: its residual is zeroed in the border band, so the seed
    holds only the strip below it; the refinement goes on to the edge, where its colour is."""
    from kinetrack.detection._refine import refine_with_colour

    rng = np.random.default_rng(4)
    image = np.clip(120 + rng.normal(0, 6, (160, 200, 3)), 0, 255).astype(np.uint8)
    image[0:22, 70:120] = (40, 60, 210)
    seed = np.zeros((160, 200), bool)
    seed[16:27, 72:118] = True  # outside a 16 px band: the object's lower rows and what it now covers
    refined = refine_with_colour(image, seed, band=16)
    assert refined is not None
    truth = np.zeros_like(seed)
    truth[0:22, 70:120] = True
    assert (refined & truth).sum() / (refined | truth).sum() > 0.85
    assert refine_with_colour(image, seed) is None  # without the band, the hull misses the object


def test_an_object_larger_than_opencvs_map_limit_is_declared():
    """Regression (DAVIS bear): a region of more than 32767 pixels went to ``cv2.remap`` as a
    1 x N map, which OpenCV refuses; any large mover crashed the detector."""
    scene = render(SceneConfig(size=(320, 240), n_frames=14, n_objects=1, object_size=(225.0, 235.0), object_speed=(3.0, 3.0), start_frames=(3,), rng=2))
    assert (scene.truth.masks(6) > 0).sum() > 32767
    detector = MinimumDelayDetector()
    declared = [d for image in scene.frames for d in detector.update(image).declarations]
    assert declared and declared[0].mask.sum() > 10000


def test_a_scene_change_resets_the_evidence():
    first = render(SceneConfig(size=(160, 120), n_frames=12, n_objects=0, camera="shake", rng=1))
    second = render(SceneConfig(size=(160, 120), n_frames=12, n_objects=0, camera="shake", rng=2))
    detector = MinimumDelayDetector()
    states = [detector.update(image) for image in list(first.frames) + list(second.frames)]
    assert [s.frame for s in states if s.scene_change] == [12]
    assert all(not s.declarations for s in states)
    assert MinimumDelayDetector(DetectorConfig(scene_change_ratio=float("inf"), scene_change_fraction=1.0)).config.scene_change_ratio == float("inf")
    with pytest.raises(ValueError, match="scene_change_ratio must be a number > 1"):
        DetectorConfig(scene_change_ratio=0.5)


def test_motion_label_objects_that_last_a_moment_can_be_left_out():
    """CDnet's protocol: an object is a moving-label component linked over frames; a piece that
    lasts one frame (two cars' components splitting and merging) is an object unless
    ``min_frames`` asks for more."""
    from kinetrack.evaluation import motion_label_metrics

    labels = [np.zeros((40, 60), np.uint8) for _ in range(8)]
    for t in range(2, 8):
        labels[t][10:20, 5 + 3 * t : 15 + 3 * t] = 255  # a car, 6 frames
    labels[4][25:35, 40:50] = 255  # a piece, 1 frame
    frames, boxes = np.array([3]), np.array([[14.0, 10, 10, 10]])
    everything = motion_label_metrics(frames, boxes, labels)
    lasting = motion_label_metrics(frames, boxes, labels, min_frames=3)
    assert (everything.objects, everything.recalled) == (2, 1)
    assert (lasting.objects, lasting.recalled) == (1, 1) and lasting.recall == 1.0
    with pytest.raises(ValueError, match="min_frames must be a positive int"):
        motion_label_metrics(frames, boxes, labels, min_frames=0)


def test_followed_boxes_are_scored_against_the_labels():
    """``followed_box_metrics`` and ``follow_iou``: the detector's followed boxes over a rendered
    scene sit on their objects (purity and IoU high, none empty, none holding both movers); the
    same boxes grown three times their size around their centres score lower on both; a list
    of boxes whose length is not the video's is refused."""
    from kinetrack.evaluation import annotated_object_metrics, followed_box_metrics

    scene = render(SceneConfig(size=(320, 240), n_frames=40, n_objects=2, rng=3))
    detector = MinimumDelayDetector()
    objects, frames, boxes = [], [], []
    for t, image in enumerate(scene.frames):
        state = detector.update(image)
        objects.append(state.objects)
        frames += [t] * len(state.declarations)
        boxes += [d.box for d in state.declarations]
    labels = [np.where(scene.truth.labels(t) > 0, 255, 0).astype(np.uint8) for t in range(40)]
    first = [(scene.truth.labels(t) == 1).astype(np.uint8) for t in range(40)]
    tight = followed_box_metrics(objects, labels)
    followed = annotated_object_metrics(np.array(frames), np.array(boxes).reshape(-1, 4), first, objects=objects)
    assert tight.boxes > 20 and tight.purity > 0.7 and tight.empty == 0.0 and tight.merged == 0.0
    assert followed.declared and followed.follow_iou > 0.7
    grown = [np.column_stack([b[:, :2] - b[:, 2:], 3 * b[:, 2:]]) if len(b) else b for b in objects]
    loose = followed_box_metrics(grown, labels)
    assert loose.purity < tight.purity - 0.3
    assert annotated_object_metrics(np.array(frames), np.array(boxes).reshape(-1, 4), first, objects=grown).follow_iou < followed.follow_iou - 0.3
    assert np.isnan(annotated_object_metrics(np.array(frames), np.array(boxes).reshape(-1, 4), first).follow_iou)
    with pytest.raises(ValueError, match="objects must hold one array of boxes per frame"):
        followed_box_metrics(objects[:-1], labels)
    with pytest.raises(ValueError, match="objects must hold one array of boxes per frame"):
        annotated_object_metrics(np.array(frames), np.array(boxes).reshape(-1, 4), first, objects=objects[:-1])


def _patch_frames(offsets):
    """A textured 50 x 50 patch at ``130 + offsets[t]`` px over a still textured scene."""
    rng = np.random.default_rng(4)
    scene = cv2.GaussianBlur(rng.random((240, 320)).astype(np.float32), (0, 0), 1.5)
    patch = np.clip((cv2.GaussianBlur(rng.random((50, 50)).astype(np.float32), (0, 0), 1.0) - 0.5) * 3 + 0.5, 0, 1)
    frames = []
    for x in offsets:
        frame = scene.copy()
        frame[95:145, 130 + x : 180 + x] = patch
        frames.append(frame)
    return frames


def test_a_found_object_whose_motion_does_not_persist_is_not_declared():
    """``motion_change``: a patch shaking back and forth by 6 px (a leaf, a glint) has a residual
    in every frame but no motion of its own from one frame to the next; a patch moving on at
    1-2 px per frame has one. Without the check the shaking patch is declared too."""
    shaking = _patch_frames([6 * (t % 2) for t in range(30)])
    steady = _patch_frames([3 * t // 2 for t in range(30)])

    def declared(frames, **settings):
        detector = MinimumDelayDetector(DetectorConfig(**settings))
        return [d.frame for frame in frames for d in detector.update(frame).declarations]

    assert declared(shaking) == []
    assert len(declared(shaking, motion_change=float("inf"))) == 1
    assert len(declared(steady)) == 1
    with pytest.raises(ValueError, match="motion_change"):
        DetectorConfig(motion_change=0)


def test_the_detector_takes_rng_as_every_random_function_does(monkeypatch):
    from kinetrack.detection import _detector as detector_module

    assert DetectorConfig().rng == 0 and DetectorConfig(rng=None).rng is None
    drawn = DetectorConfig(rng=np.random.default_rng(5)).rng
    assert drawn == DetectorConfig(rng=np.random.default_rng(5)).rng and isinstance(drawn, int)  # the seed the Generator draws
    with pytest.raises(TypeError, match="rng must be a non-negative int seed"):
        DetectorConfig(rng=-1)
    seen = []
    real = detector_module.estimate_background

    def recording(*args, rng=None):
        seen.append(rng)
        return real(*args, rng=rng)

    monkeypatch.setattr(detector_module, "estimate_background", recording)
    detector = MinimumDelayDetector(DetectorConfig(rng=7))
    for frame in render(SceneConfig(size=(96, 72), n_frames=3, n_objects=0, rng=1)).frames:
        detector.update(frame)
    assert seen == [7, 7]  # one robust fit per frame pair, seeded as asked


def test_brightness_refinement_in_a_window_is_the_frame_s():
    """A textured square moving 3 px right over a still textured background, and the halo a
    blurred flow marks around it: cut by brightness, the square (x 33-52 in frame t). The seed
    given in a window, tight or with empty rows and columns around it, gives the mask that the
    whole-frame form gives, where it is. A second square leaving the view at the right border is
    refused by both forms (part of it has no brightness in the other frame)."""
    from kinetrack.detection._refine import refine_window_with_brightness, refine_with_brightness

    rng = np.random.default_rng(0)
    previous = cv2.GaussianBlur(rng.random((60, 80)).astype(np.float32), (0, 0), 1.0)
    gray = previous.copy()
    gray[20:40, 33:53] = previous[20:40, 30:50]
    gradient2 = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8) ** 2 + cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8) ** 2
    args = (gray, previous, gray - previous, gradient2, 0.01, 0.1, 30)
    shift = np.array([3.0, 0.0])
    halo = np.zeros((60, 80), bool)
    halo[10:50, 20:60] = True
    whole = refine_with_brightness(halo, shift, *args)
    ys, xs = np.nonzero(whole)
    assert (xs.min(), xs.max()) == (33, 52) and 19 <= ys.min() <= 20 and 39 <= ys.max() <= 40
    padded = np.zeros((50, 50), bool)
    padded[5:45, 5:45] = True  # the halo, with 5 empty rows and columns around it
    for seed, x0, y0 in ((halo[10:50, 20:60], 20, 10), (padded, 15, 5)):
        mask, x, y = refine_window_with_brightness(seed, x0, y0, shift, *args)
        pasted = np.zeros_like(halo)
        pasted[y : y + mask.shape[0], x : x + mask.shape[1]] = mask
        assert mask[0].any() and mask[:, 0].any() and mask[-1].any() and mask[:, -1].any()  # cropped to its pixels
        assert np.array_equal(pasted, whole)
    gray[20:40, 66:80] = previous[20:40, 60:74]  # a second square, leaving the view at 6 px/frame
    gradient2 = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3, scale=1 / 8) ** 2 + cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3, scale=1 / 8) ** 2
    args = (gray, previous, gray - previous, gradient2, 0.01, 0.1, 30)
    edge = np.zeros((60, 80), bool)
    edge[15:45, 56:80] = True
    leaving = np.array([6.0, 0.0])
    assert refine_with_brightness(edge, leaving, *args) is None
    assert refine_window_with_brightness(edge[15:45, 56:80], 56, 15, leaving, *args) is None
