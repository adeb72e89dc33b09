"""The detector on the kinds of scene that real video holds and one plane does not: movers side
by side, an articulated mover, an object that stops and goes on, 3-D structure in parallax, water;
and the pieces that handle them (followed objects kept while lost, parts merged by their motion,
the background field, motion segmentation)."""

from __future__ import annotations

import warnings

import cv2
import numpy as np
import pytest

from kinetrack.detection import DetectorConfig, MinimumDelayDetector
from kinetrack.detection._background import background_field, fit_epipole, focus_of_expansion, parallax_field
from kinetrack.detection._evidence import (
    MAX_LOCAL_SCALE,
    PreChangeStatistics,
    local_scale,
    select_quantiles,
)
from kinetrack.detection._regions import (
    FollowedObject,
    group_parts,
    joined,
    large_components,
    merge_overlapping,
    same_motion,
    segment_by_motion,
    split_movers,
)
from kinetrack.evaluation import detection_metrics, iou_matrix
from kinetrack.synth import SceneConfig, render

SIZE = (320, 240)
PATCH = 40
# frames as wide as the detector's settings were chosen at: its flow's finest level is a
# quarter of the resolution there (``flow_options``), each DIS patch spanning 32 px, most of a
# PATCH, so the flow blurs a patch's motion into the halo around it that the brightness tools
# remove (at SIZE the flow is estimated at half the resolution and its halo is half as wide)
WIDE = (640, 480)


def _texture(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    return cv2.GaussianBlur(rng.uniform(0, 1, shape).astype(np.float32), (0, 0), 1.5)


def _patches(paths, n_frames: int, seed: int = 0, size: tuple[int, int] = SIZE) -> tuple[list[np.ndarray], np.ndarray]:
    """A still camera over a textured ground of ``size`` (width, height) and textured square
    patches, patch k at ``paths[k](t)`` (its top-left corner, px) in frame t: the frames and
    the true boxes (T, K, 4)."""
    rng = np.random.default_rng(seed)
    w, h = size
    ground = _texture(rng, (h, w))
    patches = [0.5 * _texture(rng, (PATCH, PATCH)) + 0.5 * rng.uniform(0.2, 0.8) for _ in paths]
    frames, boxes = [], []
    for t in range(n_frames):
        frame = ground.copy()
        for patch, path in zip(patches, paths):
            M = np.float32([[1, 0, path(t)[0]], [0, 1, path(t)[1]]])
            inside = cv2.warpAffine(np.ones_like(patch), M, (w, h))
            frame = frame * (1 - inside) + cv2.warpAffine(patch, M, (w, h)) * inside
        frames.append(np.clip(frame + rng.normal(0, 1 / 255, frame.shape), 0, 1).astype(np.float32))
        boxes.append([[*path(t), PATCH, PATCH] for path in paths])
    return frames, np.array(boxes, float)


def _declarations(frames, config: DetectorConfig | None = None):
    detector = MinimumDelayDetector(config)
    return [d for frame in frames for d in detector.update(frame).declarations]


def test_movers_side_by_side_with_different_motions_are_two():
    """Two patches 4 px apart, one going up and one going down: two declarations, each on its
    own mover (vtest.avi's walkers side by side). At the default b = 5000 they come a frame
    later than at 2500 and each box reaches some 10 px over the 4 px gap into the other mover
    (IoU 0.09 with it, 0.58-0.62 with its own); at 2500 they did not touch it (0.50-0.72)."""
    frames, boxes = _patches([lambda t: (120.0, 100 - 1.5 * max(t - 5, 0)), lambda t: (164.0, 100 + 1.5 * max(t - 5, 0))], 40)
    for config in (None, DetectorConfig(threshold=2500.0)):
        declarations = _declarations(frames, config)
        assert len(declarations) == 2
        overlaps = np.array([iou_matrix(d.box[None], boxes[d.frame])[0] for d in declarations])
        assert set(overlaps.argmax(axis=1)) == {0, 1}  # one on each
        assert (overlaps.max(axis=1) >= 0.4).all() and (np.sort(overlaps, axis=1)[:, 0] < 0.2).all()  # each on its own mover
        if config is not None:
            assert ((overlaps > 0).sum(axis=1) == 1).all()  # not touching the other at all


def test_the_first_box_is_the_object_not_the_flows_halo():
    """A patch moving 8 px/frame: dense flow blurs its motion into a halo around it; the
    brightness of its own warp does not (``brightness_refinement``), so the box it is declared
    with is its own, and it is followed from there, not declared again."""
    frames, boxes = _patches([lambda t: (100.0 + 8.0 * max(t - 5, 0), 100.0)], 30, size=WIDE)

    def overlap(d):
        return float(iou_matrix(d.box[None], boxes[d.frame])[0, 0])

    sharp = _declarations(frames)
    blurred = _declarations(frames, DetectorConfig(brightness_refinement=False))
    assert len(sharp) == 1
    assert overlap(sharp[0]) >= 0.7
    assert overlap(blurred[0]) < overlap(sharp[0]) - 0.1


def test_followed_by_brightness_a_box_stays_on_its_object():
    """Followed by its residual, an object's mask keeps the trail behind it and its box slides
    off it; cut by its own warp's brightness every frame (``follow_by_brightness``) it stays."""
    frames, boxes = _patches([lambda t: (60.0 + 6.0 * max(t - 5, 0), 100.0)], 36, size=WIDE)

    def overlaps(config):
        detector = MinimumDelayDetector(config)
        states = [detector.update(frame) for frame in frames]
        return np.array([iou_matrix(s.objects[:1], boxes[t])[0, 0] for t, s in enumerate(states) if len(s.objects)])

    sharp, trailing = overlaps(DetectorConfig(follow_by_brightness=True, follow_by_match=False)), overlaps(DetectorConfig(follow_by_brightness=False, follow_by_match=False))
    assert len(sharp) >= 28 and sharp.min() >= 0.7
    assert trailing.min() < 0.5  # what it fixes


def _followed_overlaps(frames, boxes, config: DetectorConfig) -> tuple[np.ndarray, int]:
    """The IoU of the first followed object's box with the first patch's, in each frame where
    one is followed, and how many declarations there were."""
    detector = MinimumDelayDetector(config)
    states = [detector.update(frame) for frame in frames]
    ious = np.array([iou_matrix(s.objects[:1], boxes[t, :1])[0, 0] for t, s in enumerate(states) if len(s.objects)])
    return ious, sum(len(s.declarations) for s in states)


def test_followed_by_its_brightness_match_a_box_keeps_up_with_its_object():
    """Moved by the median flow of its mask, which also holds the trail the residual marks, a
    followed object falls behind its patch (10 px/frame) and the patch is declared again;
    moved by the shift its brightness matches (``follow_by_match``) it keeps up, and is
    declared once. (Declared at once, ``confirm`` = 0: held back, the pieces the lagging mask
    leaves join it before they are declared, and the lag shows in its box alone. The mask is not
    cut by brightness, ``follow_by_brightness``, which keeps the box on its patch too.)"""
    frames, boxes = _patches([lambda t: (40.0 + 10.0 * max(t - 5, 0), 100.0)], 30)
    matched, declared = _followed_overlaps(frames, boxes, DetectorConfig(follow_by_match=True, follow_by_brightness=False, confirm=0))
    lagging, declared_lagging = _followed_overlaps(frames, boxes, DetectorConfig(follow_by_match=False, follow_by_brightness=False, confirm=0))
    assert declared == 1
    assert len(matched) >= 22 and matched.min() >= 0.4
    assert declared_lagging > 1 and lagging.min() < 0.2  # what it fixes


def test_a_shaking_followed_object_moves_by_its_own_last_motion():
    """A patch that jerks (8 px/frame every other frame, still in between; a shaking camera's
    objects do): its mask is moved by the motion it made into the frame its mask is in, which
    its brightness confirms, not by the flow of the next frame (one frame off, 8 px wrong
    each time). The mask is not cut by brightness (``follow_by_brightness``), which would hide
    the drift."""
    frames, boxes = _patches([lambda t: (60.0 + 8.0 * (max(t - 5, 0) // 2) + 8.0 * (max(t - 5, 0) % 2), 100.0)], 30, size=WIDE)
    matched, declared = _followed_overlaps(frames, boxes, DetectorConfig(follow_by_match=True, follow_by_brightness=False))
    drifting, _ = _followed_overlaps(frames, boxes, DetectorConfig(follow_by_match=False, follow_by_brightness=False))
    assert declared == 1
    assert len(matched) >= 10 and matched.min() >= 0.45  # reported in the frames it moves into
    # what it fixes: by the next frame's flow, its box slides off it (at its worst 0.25-0.35 in
    # three seeds, against 0.49-0.73 matched; 2026-12-25)
    assert drifting.min() < matched.min() - 0.2


def test_a_flat_object_keeps_its_flow_where_brightness_cannot_tell():
    """Over a flat template every shift matches alike: the first guess (its flow) stands."""
    from kinetrack.detection._regions import matched_shift

    rng = np.random.default_rng(1)
    previous = _texture(rng, (80, 100))
    previous[20:50, 30:60] = 0.5
    gray = previous.copy()
    obj = FollowedObject(np.zeros((30, 30), bool), 30, 20)
    obj.mask[8:22, 8:22] = True  # well inside the flat square
    assert matched_shift(obj, (np.array([2.0, -1.0]), np.array([0.0, 0.0])), previous, gray, 0.01).tolist() == [2.0, -1.0]


def _stop_and_go(t: int) -> tuple[float, float]:
    if t < 5:
        return 60.0, 100.0
    if t < 25:
        return 60.0 + 2 * (t - 5), 100.0
    if t < 40:
        return 100.0, 100.0  # still for 15 frames
    return 100.0 + 2 * (t - 40), 100.0


def test_an_object_that_stops_and_goes_on_is_declared_once(monkeypatch):
    """It is the same object where it stopped: kept (unreported) while no residual marks it,
    and taken up again when it moves. Without the lost objects it is declared a second time."""
    frames, boxes = _patches([_stop_and_go], 60)
    declarations = _declarations(frames)
    assert len(declarations) == 1
    assert iou_matrix(declarations[0].box[None], boxes[declarations[0].frame])[0, 0] >= 0.5
    detector = MinimumDelayDetector()
    reported = [len(detector.update(frame).objects) for frame in frames]
    assert reported[20] == 1 and reported[35] == 0 and reported[50] == 1  # no box while it stands still
    import kinetrack.detection._regions as regions

    monkeypatch.setattr(regions, "LOST_FRAMES", 0)
    assert len(_declarations(frames)) == 2


def test_an_articulated_mover_is_one_declaration():
    """A body with two swinging limbs (the synthetic suite's articulated figure): one declaration
    each, on the figure, over its whole walk."""
    for seed in range(2):
        video = render(SceneConfig(size=SIZE, n_frames=60, camera="static", n_objects=1, articulated=1, start_range=(10, 20), rng=seed))
        detector = MinimumDelayDetector()
        frames, boxes = [], []
        for t in range(60):
            for d in detector.update(video.frames[t]).declarations:
                frames.append(t)
                boxes.append(d.box)
        m = detection_metrics(frames, boxes, video.truth.boxes, video.truth.onsets)
        assert (len(frames), m.correct, m.false_alarms) == (1, 1, 0)


def test_a_dynamic_texture_of_foliage_and_flicker_is_never_declared():
    for camera in ("static", "shake"):
        video = render(SceneConfig(size=SIZE, n_frames=50, camera=camera, n_objects=1, start_frames=(49,), dynamic_textures=("foliage", "flicker"), rng=1))
        assert _declarations([video.frames[t] for t in range(49)]) == []


@pytest.mark.xfail(strict=True, reason="issue 18: travelling ripples are coherent motion to the residual: all 3 seeds are declared, 9 times (2026-12-25, the flow at half the resolution of these 320x240 frames, flow_options; at a quarter, before, 3 times in 2 seeds; the same scene at 640x480, 7 times in 3); per-pixel pre-change statistics (prechange_frames=20, off: see DetectorConfig) leave 3 in 2 seeds")
def test_water_is_never_declared():
    declared = 0
    for seed in range(3):
        video = render(SceneConfig(size=SIZE, n_frames=50, camera="static", n_objects=1, start_frames=(49,), dynamic_textures=("water",), rng=seed))
        declared += len(_declarations([video.frames[t] for t in range(49)]))
    assert declared == 0


@pytest.mark.xfail(strict=True, reason="issue 18: a surface nearer than the ground is declared under a translating camera: one homography does not explain it, and plane + parallax (DetectorConfig.parallax) does not either: a compact structure's parallax along the epipolar line is, in two frames, a mover's motion along it")
def test_static_structure_in_parallax_is_never_declared():
    declared = 0
    for seed in range(2):
        video = render(SceneConfig(size=SIZE, n_frames=50, camera="track", n_objects=1, start_frames=(49,), structures=4, rng=seed))
        declared += len(_declarations([video.frames[t] for t in range(49)]))
    assert declared == 0


def test_a_group_side_by_side_is_followed_as_two_objects():
    """Two movers side by side (6 px apart, headings 8 degrees apart, the same speed): their
    motions agree within the flow's accuracy and the flow's halo fills the gap, so that their
    evidence is one region; the gap's brightness is the background's, and they are declared
    apart (``split_by_brightness``) and followed apart (their kin keeps them from merging).
    Without the split, 4 of 6 seeds gave one declaration and one box (2026-12-25); with it,
    1 of 6 (seed 3)."""
    from kinetrack.evaluation import followed_box_metrics

    for seed in range(3):
        video = render(SceneConfig(size=SIZE, n_frames=60, n_objects=2, group_size=2, rng=seed))
        detector = MinimumDelayDetector()
        states = [detector.update(image) for image in video.frames]
        labels = [np.where(video.truth.labels(t) > 0, 255, 0).astype(np.uint8) for t in range(60)]
        assert sum(len(s.declarations) for s in states) == 2
        assert followed_box_metrics([s.objects for s in states], labels).merged < 0.2


def _forward_camera(seed: int, mover: bool, n_frames: int = 30) -> tuple[list[np.ndarray], list[np.ndarray | None]]:
    """A camera moving forwards (0.4 units a frame, 1.5 above the ground, focal length 200 px,
    horizon at row 100) down a flat grey road with lane dashes, towards a textured wall 40
    units away: the ground and the wall are two planes, which no homography explains together,
    and the dashes (the road's only texture) show their parallax. With ``mover``, a textured
    36 px patch crosses the road from frame 5 at 4 px/frame. The frames (rendered at twice the
    size, then averaged down) and the patch's box in each (None before it appears)."""
    rng = np.random.default_rng(seed)
    w, h = SIZE
    f, cx, cy, height, wall_at = 200.0, w / 2, 100.0, 1.5, 40.0
    per_unit = 40.0  # ground texture: X in [-8, 8], Z in [0, 50]
    ground = (0.35 + 0.03 * cv2.GaussianBlur(rng.standard_normal((2000, 640)).astype(np.float32), (0, 0), 2.0)).astype(np.float32)
    dashes = np.mod(np.arange(2000) / per_unit, 9.0) < 3.0
    for lane in (-1.75, 1.75):
        ground[dashes, int((lane + 8 - 0.08) * per_unit) : int((lane + 8 + 0.08) * per_unit)] = 0.9
    ground = cv2.GaussianBlur(ground, (0, 0), 1.0)
    wall = cv2.GaussianBlur(rng.random((500, 1400)).astype(np.float32), (0, 0), 3.0)
    wall = (wall - wall.min()) / (wall.max() - wall.min()) * 0.8 + 0.1
    u, v = np.meshgrid((np.arange(2 * w) + 0.5) / 2 - 0.5, (np.arange(2 * h) + 0.5) / 2 - 0.5)
    rx, ry = (u - cx) / f, (v - cy) / f
    with np.errstate(divide="ignore"):
        depth = np.where(ry > 1e-6, height / np.maximum(ry, 1e-6), np.inf)  # of the ground seen at each pixel
    patch = cv2.GaussianBlur(rng.random((36, 36)).astype(np.float32), (0, 0), 1.0)
    frames, boxes = [], []
    for t in range(n_frames):
        z, to_wall = 0.4 * t, wall_at - 0.4 * t
        on_ground = depth < to_wall
        map_x = np.where(on_ground, (rx * depth + 8) * per_unit, (rx * to_wall + 35) * 20.0).astype(np.float32)
        map_y = np.where(on_ground, (z + depth) * per_unit, (ry * to_wall + 22) * 20.0).astype(np.float32)
        image = np.where(on_ground, cv2.remap(ground, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT), cv2.remap(wall, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT))
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
        box = None
        if mover and t >= 5:
            x = 40 + 4 * (t - 5)
            image[140:176, x : x + 36] = patch
            box = np.array([x, 140, 36, 36], np.float64)
        frames.append(np.clip(image + rng.normal(0, 0.005, image.shape), 0, 1).astype(np.float32))
        boxes.append(box)
    return frames, boxes


def test_a_focus_of_expansion_is_the_scene_s_not_a_mover_s():
    """A camera moving forwards over a road: the road's residuals leave the focus of expansion
    (sign +1), backwards they head for it (-1); a camera moving sideways has its epipole at
    infinity, and a mover coming nearer, whose residuals also leave a point, fills a disc a
    fraction of the view wide: no focus either way."""
    rng = np.random.default_rng(3)
    road = np.column_stack([rng.uniform(0, 320, 800), rng.uniform(110, 240, 800)])
    parallax = (road - [150.0, 95.0]) * (0.003 * (road[:, 1:] - 95.0))
    noise = rng.normal(0, 0.05, road.shape)
    forwards = focus_of_expansion(road, parallax + noise, 0.05, SIZE)
    assert forwards is not None and np.abs(forwards.point - [150.0, 95.0]).max() < 2.0 and forwards.sign == 1.0
    assert forwards.across < 0.2  # the flow's error, not the parallax
    backwards = focus_of_expansion(road, -parallax + noise, 0.05, SIZE)
    assert backwards is not None and backwards.sign == -1.0
    assert focus_of_expansion(road, np.tile([1.0, 0.0], (800, 1)) * (0.01 * (road[:, 1:] - 95.0)) + noise, 0.05, SIZE) is None
    near = np.hypot(*(road - [250.0, 180.0]).T) < 30  # a mover 60 px wide coming nearer
    growing = np.where(near[:, None], 0.1 * (road - [250.0, 180.0]), 0.0)
    assert focus_of_expansion(road, growing + noise, 0.05, SIZE) is None
    assert focus_of_expansion(road, (road - [500.0, 95.0]) * 0.01 + noise, 0.05, SIZE) is None  # out of view


def test_under_a_camera_moving_forwards_the_road_is_not_declared():
    """The road's lane dashes move as the road's parallax, along the lines from the focus of
    expansion, as the road around them does (``parallax_check``): over six seeds no
    declaration on the static scene, 13 without the check."""
    with_check = sum(len(_declarations(_forward_camera(seed, mover=False)[0])) for seed in range(6))
    without = sum(len(_declarations(_forward_camera(seed, mover=False)[0], DetectorConfig(parallax_check=False))) for seed in range(6))
    assert with_check == 0 and without >= 10, (with_check, without)


def test_under_a_camera_moving_forwards_a_mover_crossing_the_road_is_declared():
    """A patch crossing the road moves across the lines from the focus of expansion: it is
    declared (its box, grown by three frames of its motion, is met) within ten frames of its
    appearance in every seed."""
    for seed in range(3):
        frames, boxes = _forward_camera(seed, mover=True)
        met = [d.frame for d in _declarations(frames) if boxes[d.frame] is not None and iou_matrix(d.box[None], (boxes[d.frame] + [-12, -12, 24, 24])[None])[0, 0] > 0]
        assert met and met[0] <= 15, (seed, met)


def _pole_in_parallax(seed: int, n_frames: int = 30) -> tuple[list[np.ndarray], np.ndarray]:
    """A camera panning 2 px/frame over textured ground, a pale pole (8 px wide, 180 tall)
    nearer than the ground (it crosses the view at 5 px/frame: parallax) and a textured patch
    walking up at 2 px/frame from frame 5: the frames and the patch's true box in each."""
    rng = np.random.default_rng(seed)
    w, h = SIZE
    ground = _texture(rng, (h, w + 2 * n_frames + 8))
    patch = 0.5 * _texture(rng, (PATCH, PATCH)) + 0.4
    columns = np.arange(w, dtype=np.float32)
    frames, boxes = [], []
    for t in range(n_frames):
        frame = cv2.warpAffine(ground, np.float32([[1, 0, -2.0 * t], [0, 1, 0]]), (w, h), flags=cv2.INTER_LINEAR)
        pole = np.broadcast_to(np.clip(1 - np.abs(columns - (250 - 5.0 * t)) / 4.0, 0, 1), (h, w)).copy()
        pole[:20], pole[200:] = 0, 0
        frame = frame * (1 - pole) + 0.95 * pole
        x, y = 60.0, 150.0 - 2.0 * max(t - 5, 0)
        frame[int(y) : int(y) + PATCH, int(x) : int(x) + PATCH] = patch
        frames.append(np.clip(frame + rng.normal(0, 1 / 255, frame.shape), 0, 1).astype(np.float32))
        boxes.append([x, y, PATCH, PATCH])
    return frames, np.array(boxes)


def test_a_pole_in_parallax_is_an_edge_not_a_mover():
    """By the aperture problem, a one-dimensional structure (a pole) that the background's
    homography misplaces shows only a displacement along its gradient, which is all its
    residual is (``aperture_check``): not declared, while the textured mover beside it is,
    once. Without the check the pole is declared at frame 3."""
    for seed in range(3):
        frames, boxes = _pole_in_parallax(seed)
        declarations = _declarations(frames)
        assert len(declarations) == 1
        assert iou_matrix(declarations[0].box[None], boxes[declarations[0].frame][None])[0, 0] >= 0.5
    unchecked = _declarations(frames, DetectorConfig(aperture_check=False))
    assert len(unchecked) == 2
    assert min(d.box[2] / d.box[3] for d in unchecked) < 0.2  # the pole: a tall, thin box


def test_a_refused_edge_is_followed_unannounced_then_forgotten():
    """A refused edge is followed for REFUSED_FRAMES frames, so that its evidence is not found
    again at once, never reported among the objects, then forgotten (and the pole found and
    refused again); with or without confirmation."""
    from kinetrack.detection._detector import REFUSED_FRAMES

    frames, _ = _pole_in_parallax(0)
    for config in (DetectorConfig(), DetectorConfig(confirm=0)):
        detector = MinimumDelayDetector(config)
        seen: dict[int, int] = {}  # frames each refused edge was followed
        kept = []  # ... each kept alive, so that no id is reused
        for frame in frames:
            state = detector.update(frame)
            for o in detector._objects:
                if o.pending is not None and not o.pending.declares:
                    seen[id(o.pending)] = seen.get(id(o.pending), 0) + 1
                    kept.append(o.pending)
            assert all(box[2] / box[3] > 0.3 for box in state.objects)  # never the pole's tall, thin box
        assert len(seen) >= 2 and max(seen.values()) == REFUSED_FRAMES  # forgotten in time, then found and refused again


def test_under_a_still_camera_a_pole_that_moves_is_a_mover():
    """A still camera misplaces no edge: a pale bar crossing the view side on (a walker far
    away, whose mask is its two outlines) is declared, however one-dimensional."""
    rng = np.random.default_rng(4)
    w, h = SIZE
    ground = _texture(rng, (h, w))
    columns = np.arange(w, dtype=np.float32)
    frames = []
    for t in range(30):
        bar = np.broadcast_to(np.clip(1 - np.abs(columns - (60 + 3.0 * max(t - 5, 0))) / 4.0, 0, 1), (h, w)).copy()
        bar[:60], bar[180:] = 0, 0
        frames.append(np.clip(ground * (1 - bar) + 0.95 * bar + rng.normal(0, 1 / 255, (h, w)), 0, 1).astype(np.float32))
    declarations = _declarations(frames)
    assert len(declarations) == 1
    x, y, bw, bh = declarations[0].box
    assert bw / bh < 0.3 and 50 <= y <= 70  # the bar


def test_a_part_that_moves_with_a_followed_object_is_that_object():
    h, w = 100, 200
    predicted = np.zeros((h, w, 2), np.float32)
    flow = predicted.copy()
    flow[40:60, 50:80] = (3.0, 0.0)
    followed = FollowedObject(np.ones((20, 20), bool), 50, 40, shift=np.array([3.0, 0.0]))
    near = np.zeros((h, w), bool)
    near[40:60, 72:80] = True  # just right of it
    assert same_motion(near, np.array([2.8, 0.2]), [followed], flow, predicted, 0.3) == 0
    assert same_motion(near, np.array([-3.0, 0.0]), [followed], flow, predicted, 0.3) is None  # the other way: another mover
    far = np.zeros((h, w), bool)
    far[40:60, 150:160] = True
    assert same_motion(far, np.array([3.0, 0.0]), [followed], flow, predicted, 0.3) is None  # same motion, far away


def test_a_mover_behind_a_gap_of_background_is_not_a_part():
    """A car following another in its lane (CDnet highway): the same motion and near, but the
    road between them moves like the background; where the gap moves with them (a flat part of
    one object whose residual broke), the two are one."""
    h, w = 100, 200
    predicted = np.zeros((h, w, 2), np.float32)
    flow = predicted.copy()
    flow[40:60, 50:70] = (3.0, 0.0)  # the followed object
    flow[40:60, 84:100] = (3.0, 0.0)  # the region, 14 px behind a gap of road
    followed = FollowedObject(np.ones((20, 20), bool), 50, 40, shift=np.array([3.0, 0.0]))
    region = np.zeros((h, w), bool)
    region[40:60, 84:100] = True
    assert joined(region, followed, np.array([3.0, 0.0]), flow, predicted, 0.3) is False
    assert same_motion(region, np.array([3.0, 0.0]), [followed], flow, predicted, 0.3) is None
    flow[40:60, 70:84] = (2.9, 0.1)  # the gap moves with them: one object
    assert joined(region, followed, np.array([3.0, 0.0]), flow, predicted, 0.3) is True
    assert same_motion(region, np.array([3.0, 0.0]), [followed], flow, predicted, 0.3) == 0
    flow[40:60, 50:100] = (0.1, 0.0)  # motion within the flow's noise: the flow cannot tell, nearness decides
    assert joined(region, followed, np.array([0.1, 0.0]), flow, predicted, 0.3) is True


def test_followed_objects_that_cross_stay_two():
    """Two followed masks that overlap (one mover passing in front of another) are merged only
    when they move alike."""
    predicted = np.zeros((100, 100, 2), np.float32)
    a = FollowedObject(np.ones((20, 20), bool), 40, 40, shift=np.array([3.0, 0.0]))
    b = FollowedObject(np.ones((20, 20), bool), 45, 42, shift=np.array([-3.0, 0.0]))
    assert len(merge_overlapping([a, b], predicted)) == 2
    assert len(merge_overlapping([a, b])) == 1  # by overlap alone (the baselines, without flow)
    c = FollowedObject(np.ones((20, 20), bool), 45, 42, shift=np.array([2.6, 0.3]))
    assert len(merge_overlapping([a, c], predicted)) == 1


def test_one_region_holding_two_walkers_is_two_movers():
    """Two walkers whose evidence trails joined into one region: pieces with different motions,
    or the same motion behind a gap of background, are two movers; pieces of one object (the
    gap between them moving with them) are one; specks go with the nearest."""
    h, w = 100, 200
    predicted = np.zeros((h, w, 2), np.float32)
    flow = predicted.copy()
    now = np.zeros((h, w), bool)
    now[30:70, 40:60] = True
    now[30:70, 100:120] = True
    now[50:52, 64:66] = True  # a speck beside the first
    flow[30:70, 40:60] = (2.0, 0.0)
    flow[30:70, 100:120] = (-2.0, 0.0)  # the other way
    movers = split_movers(now, flow, predicted, 0.3, 30)
    assert len(movers) == 2 and sum(m.sum() for m in movers) == now.sum()
    assert any(m[50, 64] and m[50, 45] for m in movers)
    flow[30:70, 100:120] = (2.0, 0.0)  # the same way, road between them
    assert len(split_movers(now, flow, predicted, 0.3, 30)) == 2
    flow[30:70, 40:120] = (2.0, 0.0)  # what lies between moves with them: one object
    (one,) = split_movers(now, flow, predicted, 0.3, 30)
    assert (one == now).all()


def test_movers_side_by_side_are_split_by_the_gap_their_brightness_shows():
    """Two textured movers 6 px apart with the same motion, their brightness-cut masks touching
    through a 2 px neck: the flow (its halo over the gap) cannot tell them apart, the gap's
    brightness can (it is the static background's), so they are two movers; where the gap
    moves with them (one object with a waist), one. Without the erosion (``neck=0``) the
    mask is one piece, and one mover."""
    rng = np.random.default_rng(3)
    previous = cv2.GaussianBlur(rng.random((80, 110)).astype(np.float32), (0, 0), 1.0)
    now = np.zeros((80, 110), bool)
    now[20:60, 20:50] = True
    now[20:60, 56:86] = True
    now[38:40, 50:56] = True  # the neck the brightness cut left between them
    flow = np.zeros((80, 110, 2), np.float32)
    flow[15:65, 15:91] = (2.0, 0.0)  # the halo fills the gap
    predicted = np.zeros_like(flow)
    apart = previous.copy()
    apart[20:60, 22:50] = previous[20:60, 20:48]  # both move 2 px to the right, the gap stays
    apart[20:60, 58:86] = previous[20:60, 56:84]
    together = previous.copy()
    together[20:60, 22:86] = previous[20:60, 20:84]  # the gap moves with them: one object
    for gray, expected in ((apart, 2), (together, 1)):
        brightness = (gray, previous, gray - previous, 0.01)
        movers = split_movers(now, flow, predicted, 0.3, 30, brightness, growth=1, neck=2)
        assert len(movers) == expected
        assert (np.sum(movers, axis=0) == now).all()  # every pixel of the mask with exactly one mover
    left, right = split_movers(now, flow, predicted, 0.3, 30, (apart, previous, apart - previous, 0.01), growth=1, neck=2)
    assert left[30, 30] and right[30, 70] and not left[30, 70] and not right[30, 30]
    assert len(split_movers(now, flow, predicted, 0.3, 30, (apart, previous, apart - previous, 0.01), growth=1)) == 1


def test_three_movers_in_a_row_are_three():
    """Three textured movers in a row with static gaps between them: the hull of the outer two
    holds the middle one, which moves with them; it is left out of their bridge
    (``joined(exclude=)``), so that the outer two are not one mover through it."""
    rng = np.random.default_rng(4)
    previous = cv2.GaussianBlur(rng.random((60, 150)).astype(np.float32), (0, 0), 1.0)
    gray = previous.copy()
    now = np.zeros((60, 150), bool)
    for x0 in (20, 60, 100):
        now[15:45, x0 : x0 + 30] = True
        gray[15:45, x0 + 2 : x0 + 30] = previous[15:45, x0 : x0 + 28]  # each moves 2 px right, the gaps stay
    flow = np.zeros((60, 150, 2), np.float32)
    flow[10:50, 15:135] = (2.0, 0.0)
    movers = split_movers(now, flow, np.zeros_like(flow), 0.3, 30, (gray, previous, gray - previous, 0.01), growth=1)
    assert len(movers) == 3
    assert sorted(int(np.nonzero(m)[1].min()) for m in movers) == [20, 60, 100]


def test_prechange_statistics_learn_a_restless_point_and_keep_a_still_one():
    """A point whose residual is persistently 5x the model's (water) learns it and stops
    gaining evidence; a still point keeps the model's variance; a mover crossing a point for
    three frames moves its mean by about a factor 2 (CLIP); a followed object's points learn
    nothing; carrying moves the statistics with the view."""
    rng = np.random.default_rng(0)
    stats = PreChangeStatistics((20, 20), expected=3.0, frames=20)
    y = rng.chisquare(3, (20, 20)).astype(np.float32)
    restless = np.zeros((20, 20), bool)
    restless[:, :10] = True
    for _ in range(60):
        y = rng.chisquare(3, (20, 20)).astype(np.float32)
        y[restless] *= 5
        stats.learn(y, np.zeros((20, 20), bool))
    assert 3.5 < np.median(stats.mean[restless]) / 3.0 < 6.5
    assert np.median(stats.mean[~restless]) < 3.6
    y = np.full((20, 20), 15.0, np.float32)
    assert np.median(stats.normalise(y)[restless]) < 5  # below the drift of 6: no evidence
    assert np.median(stats.normalise(y)[~restless]) > 14
    crossed = PreChangeStatistics((4, 4), expected=3.0, frames=20)
    for _ in range(3):
        crossed.learn(np.full((4, 4), 100.0, np.float32), np.zeros((4, 4), bool))
    assert (crossed.mean < 7.0).all()  # x2.14: (1 + 2/6)(1 + 2/7)(1 + 2/8)
    covered = PreChangeStatistics((4, 4), expected=3.0, frames=20)
    covered.learn(np.full((4, 4), 100.0, np.float32), np.ones((4, 4), bool))
    assert (covered.mean == 3.0).all()
    shift = np.array([[1, 0, 5], [0, 1, 0], [0, 0, 1]], np.float64)  # the view moves 5 px right
    seen = np.ones((20, 20), bool)
    seen[:, :5] = False
    stats.carry(shift, seen)
    assert np.median(stats.mean[:, 6:14]) > 10 and np.median(stats.mean[:, 16:]) < 3.6
    assert (stats.mean[:, :5] == 3.0).all()


def test_the_background_field_takes_a_smooth_flow_and_leaves_a_compact_mover():
    """A ground plane's parallax (residual growing linearly down the view) is background; a
    40 x 40 px mover in it is not absorbed; followed objects are left out of the fit."""
    h, w = 240, 320
    ys = np.mgrid[0:h, 0:w][0].astype(np.float32)
    vectors = np.zeros((h, w, 2), np.float32)
    vectors[..., 0] = 2.0 * ys / h  # 0 at the top, 2 px at the bottom
    vectors[100:140, 140:180] += (0.0, 4.0)  # a mover
    field = background_field(vectors, np.zeros((h, w), bool), 8, shrink=0.3)
    ground = np.zeros((h, w), bool)
    ground[20:-20, 20:-20] = True  # within half a cell of the border the field is held, not extrapolated
    ground[90:150, 130:190] = False
    assert np.abs(field - vectors)[ground].max() < 0.3 + 0.3  # the shrink, and a cell's step of the ramp
    assert np.abs(field[110:130, 150:170, 1]).max() < 0.5  # the mover stays a residual
    assert background_field(np.zeros((h, w, 2), np.float32) + 0.05, np.zeros((h, w), bool), 8, shrink=0.3) is None  # below the flow's accuracy
    assert background_field(vectors, np.zeros((h, w), bool), 0) is None
    followed = np.zeros((h, w), bool)
    followed[:, :160] = True  # a followed object over the left half: no cell there is measured
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "mean of an empty slice" was the symptom
        field = background_field(vectors, followed, 8, shrink=0.3)
    assert np.isfinite(field).all() and np.abs(field[:, :80]).max() == 0.0  # no field where nothing around was seen
    assert np.abs(field - vectors)[20:-20, 200:-20].max() < 0.6


def test_motion_segmentation_cuts_the_uncovered_background_away():
    """The evidence of a mover also holds the ground it uncovered, where the flow is the
    background's: cut away; the mover's pixels that the region missed are taken in."""
    h, w = 120, 200
    flow = np.zeros((h, w, 2), np.float32)
    flow[40:80, 100:140] = (3.0, 0.0)  # the mover
    region = np.zeros((h, w), bool)
    region[40:80, 70:130] = True  # its trail behind it and most of it
    mask, shift = segment_by_motion(region, flow, np.zeros_like(flow), 0.3, 30)
    assert np.allclose(shift, (3.0, 0.0))
    expected = np.zeros((h, w), bool)
    expected[40:80, 100:140] = True
    assert np.array_equal(mask, expected)


def test_the_new_options_are_checked():
    with pytest.raises(ValueError, match="background_cells"):
        DetectorConfig(background_cells=-1)
    with pytest.raises(ValueError, match="local_cells"):
        DetectorConfig(local_cells=2.5)


def test_a_confirmed_declaration_comes_confirm_frames_later_on_its_object():
    """With ``confirm`` = k, an object is declared k frames after the one its evidence reached
    the threshold in, if its residual marks it in each: a mover is declared as at once, k
    frames later, with its box carried on by its motion (3 px/frame here)."""
    frames, boxes = _patches([lambda t: (60.0 + 3.0 * max(t - 5, 0), 100.0)], 30)
    now = _declarations(frames, DetectorConfig(confirm=0))
    assert len(now) == 1
    for k in (1, 2, 3):
        confirmed = _declarations(frames, DetectorConfig(confirm=k))
        assert len(confirmed) == 1 and confirmed[0].frame == now[0].frame + k
        assert iou_matrix(confirmed[0].box[None], boxes[confirmed[0].frame])[0, 0] >= 0.6
        assert confirmed[0].mask.shape == frames[0].shape[:2]
    assert DetectorConfig().confirm == 2


def test_what_its_residual_does_not_mark_in_the_frames_after_is_not_confirmed():
    """A patch that stops in the frame after the one it would have been declared in (a
    moment's motion, as water's glints are): declared at once without ``confirm``, never with
    it."""
    moving, _ = _patches([lambda t: (60.0 + 3.0 * max(t - 5, 0), 100.0)], 30)
    k = _declarations(moving, DetectorConfig(confirm=0))[0].frame
    frames, _ = _patches([lambda t: (60.0 + 3.0 * max(min(t, k) - 5, 0), 100.0)], 30)
    assert [d.frame for d in _declarations(frames, DetectorConfig(confirm=0))] == [k]
    assert _declarations(frames, DetectorConfig(confirm=1)) == []
    assert _declarations(frames) == []


def test_a_duplicated_frame_while_an_object_is_pending_only_delays_it():
    """A frame delivered twice (a webcam's dropped frame, 25 -> 30 frames/s conversion) marks
    no residual anywhere: a pending object waits a frame, it is not dropped."""
    frames, boxes = _patches([lambda t: (60.0 + 3.0 * max(t - 5, 0), 100.0)], 30)
    found = _declarations(frames, DetectorConfig(confirm=0))[0].frame
    repeated = frames[: found + 1] + [frames[found]] + frames[found + 1 :]
    (d,) = _declarations(repeated)
    assert d.frame == found + DetectorConfig().confirm + 1
    assert iou_matrix(d.box[None], boxes[d.frame - 1])[0, 0] >= 0.6  # the source frame it shows


def test_a_part_that_joins_a_pending_object_leaves_it_pending():
    """Two patches side by side, one going up and one down, at b = 2500: a part of the second
    found the frame after it joins it (its mask grows), and it is still declared when
    confirmed (it used to be followed but never declared: the part's union dropped its
    pending declaration)."""
    frames, boxes = _patches([lambda t: (120.0, 100 - 1.5 * max(t - 5, 0)), lambda t: (164.0, 100 + 1.5 * max(t - 5, 0))], 12)
    for k in (1, 2):
        declarations = _declarations(frames, DetectorConfig(threshold=2500.0, confirm=k))
        assert len(declarations) == 2, (k, [(d.frame, d.box) for d in declarations])
        overlaps = np.array([iou_matrix(d.box[None], boxes[d.frame])[0] for d in declarations])
        assert set(overlaps.argmax(axis=1)) == {0, 1}


def _plane_and_parallax(rng, n=600, translation=(0.3, 0.1, 0.2)):
    """Static points of a scene with depth seen by a camera (f = 300 px, 320 x 240) that
    translates by ``translation``: each point's position H(x) under the homography of the plane
    Z = 10 (the plane's own points have no parallax), its residual x' - H(x), and the epipole
    in frame t + 1 (K t: the image of the first camera's centre)."""
    K = np.array([[300.0, 0, 160], [0, 300, 120], [0, 0, 1]])
    X = np.column_stack([rng.uniform(-6, 6, n), rng.uniform(-4, 4, n), rng.uniform(5, 30, n)])
    t = np.asarray(translation)
    x1 = (K @ X.T).T
    x2 = (K @ (X + t).T).T
    x1, x2 = x1[:, :2] / x1[:, 2:], x2[:, :2] / x2[:, 2:]
    normal, depth = np.array([0.0, 0, 1]), 10.0
    H = K @ (np.eye(3) + np.outer(t, normal) / depth) @ np.linalg.inv(K)
    mapped = (H @ np.column_stack([x1, np.ones(n)]).T).T
    mapped = mapped[:, :2] / mapped[:, 2:]
    epipole = K @ t
    return mapped, x2 - mapped, epipole / np.linalg.norm(epipole)


def test_the_epipole_of_plane_and_parallax_is_found_through_outliers():
    """Residuals after the plane's homography point at the epipole (Irani & Anandan): found with
    30 % of the residuals random (movers, flow errors); a camera translating across the view
    has its epipole at infinity in the translation's direction; residuals of noise show no
    parallax (None)."""
    rng = np.random.default_rng(1)
    points, residuals, truth = _plane_and_parallax(rng)
    residuals = residuals + rng.normal(0, 0.05, residuals.shape)
    wrong = rng.random(len(points)) < 0.3
    residuals[wrong] = rng.normal(0, 3.0, (wrong.sum(), 2))
    e = fit_epipole(points, residuals, 0.05)
    assert np.abs(e[:2] / e[2] - truth[:2] / truth[2]).max() < 3.0  # px, the epipole at (610, 270)
    points, residuals, truth = _plane_and_parallax(rng, translation=(0.3, 0.0, 0.0))  # across the view: at infinity
    e = fit_epipole(points, residuals + rng.normal(0, 0.02, residuals.shape), 0.02)
    assert abs(e[2]) < 1e-3 * np.linalg.norm(e[:2]) and abs(e[1] / e[0]) < 1e-2
    assert fit_epipole(points, rng.normal(0, 0.05, residuals.shape), 0.05) is None  # no parallax
    with pytest.raises(ValueError, match="same length"):
        fit_epipole(points, residuals[:-1], 0.05)


def test_the_parallax_field_keeps_only_motion_along_the_epipolar_lines():
    """A static scene's residual after the homography is its parallax, along the lines through
    the epipole; a mover's motion across them must stay evidence."""
    h, w = 60, 80
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    points = np.stack([xs, ys], axis=-1)
    epipole = np.array([40.0, 30.0, 1.0])  # a camera moving forward: lines through the centre
    radial = points - [40.0, 30.0]
    across = np.stack([-radial[..., 1], radial[..., 0]], axis=-1)
    assert np.allclose(parallax_field(0.1 * radial, epipole, points), 0.1 * radial, atol=1e-4)
    assert np.abs(parallax_field(0.1 * across, epipole, points)).max() < 1e-4


def test_the_local_scale_learns_a_noisy_place_from_its_neighbours_and_leaves_a_mover():
    """The pre-change mean of a normalised residual, per place: a band of heavy noise (the near
    ground of a moving camera) is learned as such, a quiet place stays at 1, a compact mover
    in the quiet part is an outlier to its block, and a place is never more than
    MAX_LOCAL_SCALE times the model (more is a mover)."""
    rng = np.random.default_rng(0)
    h, w = 240, 320
    y = rng.chisquare(1, (h, w)).astype(np.float32)
    y[160:] *= 3.0  # the noisy band: mean 3
    y[40:80, 60:100] = 50.0  # a mover
    scale = local_scale(y, 1.0, 8, np.zeros((h, w), bool))
    assert 2.4 < np.median(scale[190:]) < 3.6
    assert np.median(scale[:100]) < 1.3 and scale[40:80, 60:100].max() < 1.5
    huge = local_scale(np.full((h, w), 100.0, np.float32), 1.0, 8, np.zeros((h, w), bool))
    assert huge.max() == MAX_LOCAL_SCALE
    left_out = np.zeros((h, w), bool)
    left_out[160:] = True
    assert np.median(local_scale(y, 1.0, 8, left_out)[190:]) < 1.5  # what is left out is not learned


def _local_scale_by_loops(y, expected, cells, exclude):
    """local_scale as its docstring says it, cell by cell (the reference of the vectorised one)."""
    h, w = y.shape
    step = max(h, w) / cells
    gh, gw = max(round(h / step), 1), max(round(w / step), 1)
    ys, xs = np.linspace(0, h, gh + 1).astype(int), np.linspace(0, w, gw + 1).astype(int)
    grid = np.full((gh, gw), np.nan)
    for i in range(gh):
        for j in range(gw):
            block = (slice(ys[i], ys[i + 1], 2), slice(xs[j], xs[j + 1], 2))
            keep = ~exclude[block]
            if keep.size and keep.sum() >= 0.25 * keep.size:
                grid[i, j] = float(y[block][keep].mean()) / expected
    smooth = np.ones((gh, gw), np.float32)
    for i in range(gh):
        for j in range(gw):
            around = grid[max(i - 1, 0) : i + 2, max(j - 1, 0) : j + 2]
            if np.isfinite(around).any():
                smooth[i, j] = np.median(around[np.isfinite(around)])
    return np.clip(cv2.resize(smooth, (w, h), interpolation=cv2.INTER_LINEAR), 1.0, MAX_LOCAL_SCALE)


@pytest.mark.parametrize(("shape", "cells"), [((240, 320), 8), ((480, 854), 8), ((97, 131), 3), ((5, 7), 8), ((1, 1), 1)])
def test_the_local_scale_is_the_mean_per_cell_then_the_median_per_block(shape, cells):
    rng = np.random.default_rng(1)
    y = (rng.chisquare(1, shape) * rng.uniform(0.5, 6.0, shape)).astype(np.float32)
    exclude = rng.random(shape) < 0.3
    exclude[: shape[0] // 3] |= rng.random((shape[0] // 3, shape[1])) < 0.7  # cells with too little left
    assert np.allclose(local_scale(y, 1.0, cells, exclude), _local_scale_by_loops(y, 1.0, cells, exclude), rtol=1e-5)


def _quantile_cases():
    rng = np.random.default_rng(4)
    n = 307_200
    ties = np.zeros(n, np.float32)
    ties[: n // 3] = rng.random(n // 3)
    return {
        "rayleigh": rng.rayleigh(1.0, n).astype(np.float32).reshape(480, 640),
        "rounded": (np.round(rng.rayleigh(1.0, n) * 4) / 4).astype(np.float32),  # many ties
        "mostly zero": ties,
        "heavy tail": (rng.standard_cauchy(n) ** 2).astype(np.float64),
        "sorted": np.sort(rng.random(100_003)),  # a strided sample of sorted values
        "small": rng.random(1000).astype(np.float32),  # below SELECT_MIN_SIZE: np.quantile itself
    }


@pytest.mark.parametrize("case", list(_quantile_cases()))
@pytest.mark.parametrize("quantiles", [(0.5, 0.9), (0.25,), (0.0, 1.0), (0.999, 0.001), (0.3, 0.3)])
def test_selected_quantiles_are_numpys_bit_for_bit(case, quantiles):
    values = _quantile_cases()[case]
    assert select_quantiles(values, quantiles) == np.quantile(values, quantiles).tolist()


def test_selected_quantiles_of_values_with_nan_are_numpys():
    values = np.random.default_rng(0).random(100_000)
    values[5] = np.nan
    assert np.isnan(select_quantiles(values, (0.5,))).all()
    with pytest.raises(ValueError, match="quantiles must each be in"):
        select_quantiles(values, (0.5, 1.5))


@pytest.mark.parametrize("density", [0.01, 0.3, 0.7, 1.0])
@pytest.mark.parametrize("min_area", [1, 30])
def test_large_components_are_opencvs_components_with_their_statistics(density, min_area):
    rng = np.random.default_rng(2)
    mask = cv2.dilate((rng.random((120, 161)) < density / 4).astype(np.uint8), np.ones((2, 2), np.uint8)).astype(bool)
    mask |= rng.random(mask.shape) < density / 2  # specks too
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    got_labels, large = large_components(mask, min_area)
    assert np.array_equal(got_labels, labels)
    assert large == [(k, tuple(int(v) for v in stats[k, :4])) for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= min_area]


def test_pieces_of_one_object_found_together_are_grouped_by_their_motion():
    """A bus whose flat side leaves no residual: its front and back reach the threshold in the
    same frame, far apart; the pixels between them move with them, so they are one object.
    The same two pieces with background between them (two cars in a lane), moving apart, or
    in a view that all moves with them (a background the homography lost), are two."""
    h, w = 100, 300
    predicted = np.zeros((h, w, 2), np.float32)
    flow = predicted.copy()
    flow[30:70, 20:280] = (6.0, 0.0)  # the bus
    front, back = np.zeros((40, 40), bool), np.zeros((40, 40), bool)
    front[:], back[:] = True, True
    regions = [(5000.0, 240, 30, 280, 70, front), (4000.0, 20, 30, 60, 70, back)]
    motion = (flow, predicted, 0.3)
    assert len(group_parts(regions, (h, w), motion)) == 1
    assert len(group_parts(regions, (h, w))) == 2  # nearness alone: too far apart
    two_cars = flow.copy()
    two_cars[30:70, 60:240] = 0.0  # road between them
    assert len(group_parts(regions, (h, w), (two_cars, predicted, 0.3))) == 2
    apart = flow.copy()
    apart[30:70, 20:60] = (-6.0, 0.0)
    assert len(group_parts(regions, (h, w), (apart, predicted, 0.3))) == 2
    everywhere = np.zeros_like(flow) + np.float32(6.0) * np.array([1, 0], np.float32)  # the view around moves so too:
    assert len(group_parts(regions, (h, w), (everywhere, predicted, 0.3))) == 2  # the background's model is wrong there


def test_a_mask_that_fills_its_window_is_no_colour_separation():
    """The colour overlap of a mask with an empty outside (or inside) is 1: nothing is told
    from anything (it was NaN, which compared false and let a window-filling GrabCut mask
    through as a refinement)."""
    from kinetrack.detection._refine import _colour_overlap

    window = np.random.default_rng(0).integers(0, 256, (20, 30, 3), dtype=np.uint8)
    assert _colour_overlap(window, np.ones((20, 30), bool)) == 1.0
    assert _colour_overlap(window, np.zeros((20, 30), bool)) == 1.0
    half = np.zeros((20, 30), bool)
    half[:, :15] = True
    window[:, :15], window[:, 15:] = (250, 10, 10), (10, 10, 250)
    assert _colour_overlap(window, half) < 0.01  # red inside, blue outside: told apart
