"""Odd real-video conditions, each built as a video: the run must reach the end with a complete
``run.json``, and a cut, a fade or an exposure jump must reset the evidence, not declare the
frame (a declaration storm)."""

from __future__ import annotations

import json
import tracemalloc

import cv2
import numpy as np
import pytest

from kinetrack.detection import DetectorConfig, MinimumDelayDetector
from kinetrack.pipeline import Pipeline, resolve_config
from kinetrack.synth import SceneConfig, render
from kinetrack.video import write_image

QUIET = {"output.overlay": False, "output.report": False}
N = 40  # frames of the base scene
CHANGE = 20  # the frame at which the condition strikes


def _scene(rng: int = 3, n: int = N, size=(320, 240), **kw) -> list[np.ndarray]:
    """A hand-held camera over textured ground, one object moving from frame 5."""
    return [np.array(f) for f in _video(rng, n, size, **kw).frames][:n]


def _video(rng: int = 3, n: int = N, size=(320, 240), **kw):
    return render(SceneConfig(size=size, n_frames=max(n, 6), camera="shake", n_objects=1, start_frames=(5,), rng=rng, **kw))


def _on_movers(result, boxes_at, min_iou: float = 0.3) -> list[int]:
    """Frames of the declarations that are not on a true mover (IoU below ``min_iou`` with
    every true box of their frame); ``boxes_at(t)`` gives the true boxes (K, 4) of frame t."""
    from kinetrack.evaluation import iou_matrix

    wrong = []
    for e in result.events:
        truth = np.nan_to_num(np.asarray(boxes_at(e.frame), np.float64).reshape(-1, 4))
        if not len(truth) or iou_matrix(e.box[None], truth).max() < min_iou:
            wrong.append(e.frame)
    return wrong


def _run(frames, tmp_path, *, suffix=".png", config=None):
    folder = tmp_path / "frames"
    folder.mkdir(parents=True)
    for i, frame in enumerate(frames):
        if frame.dtype == np.uint16:  # write_image takes the image convention: 16-bit goes through OpenCV
            cv2.imwrite(str(folder / f"{i:05d}{suffix}"), frame if frame.ndim == 2 else frame[..., ::-1])
        else:
            write_image(folder / f"{i:05d}{suffix}", frame)
    out = tmp_path / "out"
    result = Pipeline(config or resolve_config(overrides=QUIET)).run(folder, out, progress=False)
    meta = json.loads((out / "run.json").read_text())
    assert meta["complete"] and meta["error"] is None and meta["frames"] == len(frames)
    return result, meta


def _declared_at(result) -> list[int]:
    return [e.frame for e in result.events]


def test_a_scene_cut_resets_the_evidence_and_re_anchors_the_plane(tmp_path):
    first, second = _video(3), _video(8)
    frames = [np.array(f) for f in first.frames][:CHANGE] + [np.array(f) for f in second.frames][CHANGE:]
    result, meta = _run(frames, tmp_path)
    assert {"frame": CHANGE, "reason": "scene change"} in meta["anchors"]
    # what is declared is the first scene's mover, then the second's (moving when the cut comes)
    assert _on_movers(result, lambda t: (first if t < CHANGE else second).truth.boxes[t]) == []
    assert CHANGE not in _declared_at(result) and len(result.events) <= 3


def test_a_fade_to_black_and_back_declares_no_storm(tmp_path):
    frames = _scene(3)
    gains = np.ones(N)
    gains[CHANGE - 6 : CHANGE + 1] = np.linspace(1, 0, 7)
    gains[CHANGE : CHANGE + 7] = np.linspace(0, 1, 7)
    faded = [np.clip(f * g, 0, 255).astype(np.uint8) for f, g in zip(frames, gains)]
    result, _ = _run(faded, tmp_path)
    assert _on_movers(result, lambda t: _video(3).truth.boxes[t]) == []
    assert len(result.events) <= 2  # the mover, and again after the black frames at most


def test_an_exposure_jump_is_explained_by_a_gain_not_declared(tmp_path):
    frames = _scene(3)
    jumped = frames[:CHANGE] + [np.clip(f * 1.5, 0, 255).astype(np.uint8) for f in frames[CHANGE:]]
    result, _ = _run(jumped, tmp_path)
    assert _on_movers(result, lambda t: _video(3).truth.boxes[t]) == []
    assert len(result.events) <= 2


def test_a_camera_bump_of_30_px_declares_no_storm(tmp_path):
    wide = _video(3, size=(400, 320))  # the frames are 320x240 windows of it
    jolt = {CHANGE: 30, CHANGE + 1: 30}  # jolted 30 px down and right for two frames, then back
    frames = [np.array(f)[40 + jolt.get(i, 0) : 280 + jolt.get(i, 0), 40 + jolt.get(i, 0) : 360 + jolt.get(i, 0)] for i, f in enumerate(wide.frames)]
    result, _ = _run(frames, tmp_path)
    truth = lambda t: wide.truth.boxes[t] - np.array([40 + jolt.get(t, 0), 40 + jolt.get(t, 0), 0, 0])  # noqa: E731
    assert _on_movers(result, truth) == []
    assert len(result.events) <= 2


def _rotating_camera(n: int, degrees: float, size=(320, 240), rng: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    """A camera turning about its vertical axis by ``degrees`` in all, inside a textured
    cylinder: frame-to-frame motion is the rotation's homography ``K R K^-1`` exactly, and the
    chain from frame 0 degenerates before 90 degrees (the first view's plane is seen edge on)."""
    w, h = size
    f = float(w)
    generator = np.random.default_rng(rng)
    circumference = int(2 * np.pi * f)
    noise = generator.random((h // 4 + 8, circumference // 4 + 8)).astype(np.float32)
    panorama = cv2.resize(noise, (circumference + 32, h + 32), interpolation=cv2.INTER_CUBIC)
    panorama = cv2.GaussianBlur(panorama, (0, 0), 1.0) * 0.6 + generator.random((h + 32, circumference + 32)).astype(np.float32) * 0.4
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    rays = np.stack([(xs - (w - 1) / 2) / f, (ys - (h - 1) / 2) / f, np.ones_like(xs)], axis=-1)
    frames = []
    for theta in np.deg2rad(np.linspace(0, degrees, n)):
        c, s = np.cos(theta), np.sin(theta)
        dx, dz = c * rays[..., 0] + s * rays[..., 2], -s * rays[..., 0] + c * rays[..., 2]
        azimuth = np.arctan2(dx, dz) % (2 * np.pi)
        height = rays[..., 1] / np.hypot(dx, dz)
        mx = (azimuth * f + 16).astype(np.float32)
        my = (height * f + (h - 1) / 2 + 16).astype(np.float32)
        gray = cv2.remap(panorama, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        frames.append(np.repeat((np.clip(gray, 0, 1) * 255).astype(np.uint8)[..., None], 3, axis=2))
    return frames, np.deg2rad(degrees / (n - 1))


def test_a_90_degree_pan_re_anchors_the_plane_and_keeps_the_map_bounded(tmp_path):
    frames, _ = _rotating_camera(40, 90.0)
    result, meta = _run(frames, tmp_path, config=resolve_config(overrides=QUIET | {"mapping.every": 1}))
    reasons = [a["reason"] for a in meta["anchors"]]
    assert reasons[0] == "start" and len(reasons) >= 2, reasons  # the chain degenerated and was re-anchored
    assert np.isfinite(result.homographies).all()
    # every chain stays a bounded view of its anchor's plane
    corners = np.array([[0.0, 0.0, 1.0], [319.0, 239.0, 1.0]])
    back = corners @ np.linalg.inv(result.homographies).transpose(0, 2, 1)
    assert (back[..., 2] > 0).all() or (back[..., 2] < 0).all()
    assert np.abs(back[..., :2] / back[..., 2:]).max() < 40 * 320
    assert len(result.events) == 0  # a static world


def test_a_full_frame_mover_covering_the_lens_declares_no_storm(tmp_path):
    frames = _scene(3)
    plate = render(SceneConfig(size=(320, 240), n_frames=2, n_objects=0, rng=11)).frames[0]
    covered = list(frames)
    for i, offset in zip(range(CHANGE, CHANGE + 10), (240, 160, 80, 0, 0, 0, 0, 80, 160, 240)):
        image = frames[i].copy()  # the plate slides in from the right, covers the lens, and back
        image[:, offset:] = plate[:, : 320 - offset]
        covered[i] = image
    result, _ = _run(covered, tmp_path)
    assert sum(CHANGE <= f <= CHANGE + 12 for f in _declared_at(result)) <= 2, _declared_at(result)


def test_a_16x16_video_runs_to_the_end(tmp_path):
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (16, 16, 3), dtype=np.uint8) for _ in range(8)]
    result, meta = _run(frames, tmp_path)
    assert result.frames == 8 and meta["frames"] == 8


@pytest.mark.slow
def test_a_3840x2160_video_runs_with_bounded_memory_and_the_map_of_its_view(tmp_path):
    small = _scene(3, n=4, size=(320, 240))
    frames = [cv2.resize(f, (3840, 2160), interpolation=cv2.INTER_LINEAR) for f in small]
    tracemalloc.start()
    try:
        result, _ = _run(frames, tmp_path / "4k")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert result.frames == 4
    frame_bytes = 3840 * 2160 * 4  # one float32 plane
    assert peak < 60 * frame_bytes, peak / frame_bytes  # a bounded number of full-size planes, not per frame
    # the map's scale follows the frame (MapConfig.for_width): the same view, the same tiles
    # (at 100 px per unit, 960 of them took 99 s to fit)
    assert result.config.mapping.pixels_per_unit == 600.0 and result.config.mapping.spacing == 60.0
    small_result, _ = _run([cv2.resize(f, (640, 360), interpolation=cv2.INTER_AREA) for f in frames], tmp_path / "640")
    assert abs(result.occupancy.n_tiles - small_result.occupancy.n_tiles) <= 0.1 * small_result.occupancy.n_tiles, (result.occupancy.n_tiles, small_result.occupancy.n_tiles)


def test_a_single_frame_runs_and_declares_nothing(tmp_path):
    result, meta = _run(_scene(3, n=2)[:1], tmp_path)
    assert result.frames == 1 and result.events == [] and meta["anchors"] == [{"frame": 0, "reason": "start"}]


def test_constant_frames_declare_nothing(tmp_path):
    frames = [np.full((120, 160, 3), 128, np.uint8)] * 10
    result, _ = _run(frames, tmp_path)
    assert result.events == []


def test_grayscale_and_16_bit_frames_are_read(tmp_path):
    frames = _scene(3, n=20)
    gray = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    result, _ = _run(gray, tmp_path / "gray")
    deep = [f.astype(np.uint16) * 257 for f in gray]
    deep_result, _ = _run(deep, tmp_path / "deep")
    assert deep_result.frames == result.frames == 20
    assert [e.frame for e in deep_result.events] == [e.frame for e in result.events]  # the same pixels, to 8 bits


def test_feeding_the_same_frame_twice_declares_nothing():
    frame = _scene(3, n=2)[0]
    detector = MinimumDelayDetector(DetectorConfig())
    states = [detector.update(frame) for _ in range(12)]
    assert all(not s.declarations for s in states) and not any(s.scene_change for s in states)
