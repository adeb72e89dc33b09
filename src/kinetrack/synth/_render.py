"""Rendering a synthetic scene and its ground truth.

Every surface is a plane layer: the ground texture maps into frame t by the camera homography
``H_t``; object k's sprite maps by ``G_kt = H_t A_kt``, where ``A_kt`` (a rotation and a
translation) places the sprite on the plane. The true flow of a layer between frames t and
t + 1 is therefore the homography ``G_k,t+1 G_kt^-1`` applied to its pixels, exact to float
precision, and occlusion follows from the layers' depth order (later objects on top).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import overload

import cv2
import numpy as np

from kinetrack.datasets import GroundTruth
from kinetrack.synth._camera import camera_trajectory
from kinetrack.synth._config import SceneConfig
from kinetrack.synth._texture import object_hues, silhouette, surface_texture

__all__ = ["SyntheticVideo", "render"]

BACKGROUND_SATURATION = 0.12  # low, so every object's colours differ from the ground's
BACKGROUND_VALUE = 0.5
OBJECT_SATURATION = 0.75
OBJECT_VALUE = 0.62
MAX_TURN_RAD = 0.01  # per frame, either way
HEADING_SPREAD_RAD = np.deg2rad(60.0)  # objects head towards the frame centre, give or take this
ENTRY_SPREAD_RAD = np.deg2rad(30.0)
MASK_THRESHOLD = 0.5  # alpha above which a pixel belongs to an object's mask
TEXTURE_MARGIN_PX = 16
MAX_TEXTURE_PIXELS = 40_000_000
NOISE_BANKS = 4
NOISE_MARGIN_PX = 32
LAYER_CACHE = 4
DRIFT_MIN_PERIOD = 60  # frames; the gain completes at most one cycle per video


def _translation(x: float, y: float) -> np.ndarray:
    return np.array([[1.0, 0.0, x], [0.0, 1.0, y], [0.0, 0.0, 1.0]])


def _apply(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map points (N, 2) by the homography h (3, 3)."""
    mapped = points @ h[:, :2].T + h[:, 2]
    return mapped[:, :2] / mapped[:, 2:3]


@dataclass(frozen=True)
class _Layer:
    """An object's warped alpha in frame t, inside the box ``[x0, x0 + w) x [y0, y0 + h)``."""

    x0: int
    y0: int
    alpha: np.ndarray  # (h, w) float32
    to_patch: np.ndarray  # sprite -> patch homography


@dataclass(frozen=True)
class _Object:
    sprite: np.ndarray  # (h, w, 3) uint8
    alpha: np.ndarray  # (h, w) float32
    area: float  # mask pixels of the sprite itself
    poses: np.ndarray  # (T, 3, 3) sprite -> plane


class _Scene:
    """The scene's geometry and surfaces; renders frames and dense truth on demand."""

    def __init__(self, config: SceneConfig, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self.config = config
        self.width, self.height = config.size
        n = config.n_frames
        self.homographies = camera_trajectory(config.camera, n, config.size, config.camera_amplitude, rng)
        self.objects, self.start_frames = self._place_objects(rng)
        self.origin, self.texture = self._ground(rng)
        self._noise = self._noise_plan(rng)
        drift_phase = rng.uniform(0, 2 * np.pi)
        period = max(n, DRIFT_MIN_PERIOD)
        t = np.arange(n)
        self.gains = 1.0 + config.illumination_drift * np.sin(2 * np.pi * t / period + drift_phase)
        xs, ys = np.meshgrid(np.arange(self.width, dtype=np.float32), np.arange(self.height, dtype=np.float32))
        self._grid = np.stack([xs, ys], axis=-1)
        self._layer_cache: OrderedDict[int, list[_Layer | None]] = OrderedDict()

    # -- construction -------------------------------------------------------------------
    def _place_objects(self, rng: np.random.Generator) -> tuple[list[_Object], np.ndarray]:
        config = self.config
        n, k_total = config.n_frames, config.n_objects
        hues = object_hues(rng, k_total)
        objects, starts = [], []
        centre = np.array([(self.width - 1) / 2.0, (self.height - 1) / 2.0])
        for k in range(k_total):
            long_side = rng.uniform(*config.object_size_range)
            w, h = long_side, long_side * rng.uniform(0.5, 1.0)
            alpha = silhouette(w, h, str(rng.choice(["ellipse", "box"])))
            sprite = surface_texture(
                rng, *alpha.shape, hue=float(hues[k]), saturation=OBJECT_SATURATION,
                value=OBJECT_VALUE, textured=config.appearance == "textured",
            )
            speed = rng.uniform(*config.object_speed)
            turn = rng.uniform(-MAX_TURN_RAD, MAX_TURN_RAD)
            theta0 = rng.uniform(0, np.pi)
            reach = 0.5 * math.hypot(w, h) + 2.0
            if k < k_total - config.entering:
                margin = np.minimum(0.5 * long_side + 2.0, centre)
                c0 = rng.uniform(margin, 2 * centre - margin)
                to_centre = centre - c0
                heading = math.atan2(to_centre[1], to_centre[0]) + rng.uniform(-HEADING_SPREAD_RAD, HEADING_SPREAD_RAD)
                if config.start_frames is not None:
                    start = config.start_frames[k]
                else:
                    lo, hi = config.start_range
                    start = int(min(rng.integers(lo, hi + 1), n - 1))
            else:
                side = int(rng.integers(4))  # left, right, top, bottom
                inward = [0.0, np.pi, np.pi / 2, -np.pi / 2][side]
                heading = inward + rng.uniform(-ENTRY_SPREAD_RAD, ENTRY_SPREAD_RAD)
                lead = speed * rng.uniform(2.0, max(3.0, 0.25 * n))  # distance to the border
                along = rng.uniform(0.25, 0.75)
                offset = reach + lead
                c0 = {
                    0: np.array([-offset, along * self.height]),
                    1: np.array([self.width - 1 + offset, along * self.height]),
                    2: np.array([along * self.width, -offset]),
                    3: np.array([along * self.width, self.height - 1 + offset]),
                }[side]
                start = 0
            sprite_centre = np.array([(alpha.shape[1] - 1) / 2.0, (alpha.shape[0] - 1) / 2.0])
            poses = np.empty((n, 3, 3))
            position, angle, direction = c0.astype(np.float64), theta0, heading
            for t in range(n):
                if t > start:
                    position = position + speed * np.array([math.cos(direction), math.sin(direction)])
                    angle += turn
                    direction += turn
                c, s = math.cos(angle), math.sin(angle)
                rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
                poses[t] = _translation(*position) @ rotation @ _translation(*(-sprite_centre))
            objects.append(_Object(sprite=sprite, alpha=alpha, area=float((alpha > MASK_THRESHOLD).sum()), poses=poses))
            starts.append(start)
        return objects, np.array(starts, dtype=np.int64)

    def _ground(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The ground texture covering every frame's footprint on the plane."""
        w, h = self.width - 1, self.height - 1
        border = np.array([[0, 0], [w / 2, 0], [w, 0], [w, h / 2], [w, h], [w / 2, h], [0, h], [0, h / 2]], float)
        footprint = np.concatenate([_apply(np.linalg.inv(H), border) for H in self.homographies])
        if not np.isfinite(footprint).all():
            raise ValueError("the camera sees the horizon: reduce camera_amplitude")
        lo = np.floor(footprint.min(axis=0)) - TEXTURE_MARGIN_PX
        hi = np.ceil(footprint.max(axis=0)) + TEXTURE_MARGIN_PX
        tex_w, tex_h = (int(v) for v in hi - lo + 1)
        if tex_w * tex_h > MAX_TEXTURE_PIXELS:
            raise ValueError(
                f"the camera sweeps {tex_w}x{tex_h} px of ground; reduce n_frames or camera_amplitude"
            )
        hue = rng.uniform(20.0, 50.0)  # earth tones
        texture = surface_texture(rng, tex_h, tex_w, hue=hue, saturation=BACKGROUND_SATURATION, value=BACKGROUND_VALUE)
        return lo, texture

    def _noise_plan(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """A bank of Gaussian fields and, per frame, which one and at which offset to use.

        Drawing 0.9 million normals costs about 9 ms, too slow for 100 frames/s; windows at
        random offsets into a few independent fields are independent enough for sensor noise.
        """
        if self.config.noise == 0:
            return None
        n = self.config.n_frames
        shape = (NOISE_BANKS, self.height + NOISE_MARGIN_PX, self.width + NOISE_MARGIN_PX, 3)
        bank = rng.standard_normal(shape, dtype=np.float32) * np.float32(self.config.noise)
        which = rng.integers(NOISE_BANKS, size=n)
        offsets = rng.integers(NOISE_MARGIN_PX + 1, size=(n, 2))
        return bank, which, offsets

    # -- per frame ----------------------------------------------------------------------
    def _object_to_frame(self, k: int, t: int) -> np.ndarray:
        return self.homographies[t] @ self.objects[k].poses[t]

    def layers(self, t: int) -> list[_Layer | None]:
        """Each object's warped alpha in frame t (None when out of view)."""
        if t in self._layer_cache:
            self._layer_cache.move_to_end(t)
            return self._layer_cache[t]
        out: list[_Layer | None] = []
        for k, obj in enumerate(self.objects):
            g = self._object_to_frame(k, t)
            rows, cols = obj.alpha.shape
            corners = _apply(g, np.array([[0, 0], [cols - 1, 0], [cols - 1, rows - 1], [0, rows - 1]], float))
            x0 = max(int(np.floor(corners[:, 0].min())) - 1, 0)
            y0 = max(int(np.floor(corners[:, 1].min())) - 1, 0)
            x1 = min(int(np.ceil(corners[:, 0].max())) + 1, self.width - 1)
            y1 = min(int(np.ceil(corners[:, 1].max())) + 1, self.height - 1)
            if x1 < x0 or y1 < y0:
                out.append(None)
                continue
            to_patch = _translation(-x0, -y0) @ g
            alpha = cv2.warpPerspective(obj.alpha, to_patch, (x1 - x0 + 1, y1 - y0 + 1), flags=cv2.INTER_LINEAR)
            out.append(_Layer(x0=x0, y0=y0, alpha=alpha, to_patch=to_patch))
        self._layer_cache[t] = out
        if len(self._layer_cache) > LAYER_CACHE:
            self._layer_cache.popitem(last=False)
        return out

    def labels(self, t: int) -> np.ndarray:
        labels = np.zeros((self.height, self.width), np.uint8)
        for k, layer in enumerate(self.layers(t)):
            if layer is not None:
                h, w = layer.alpha.shape
                region = labels[layer.y0 : layer.y0 + h, layer.x0 : layer.x0 + w]
                region[layer.alpha > MASK_THRESHOLD] = k + 1
        return labels

    def frame(self, t: int) -> np.ndarray:
        to_frame = self.homographies[t] @ _translation(*self.origin)
        image = cv2.warpPerspective(self.texture, to_frame, (self.width, self.height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        for obj, layer in zip(self.objects, self.layers(t)):
            if layer is None:
                continue
            h, w = layer.alpha.shape
            patch = cv2.warpPerspective(obj.sprite, layer.to_patch, (w, h), flags=cv2.INTER_LINEAR)
            alpha = layer.alpha[..., None]
            region = image[layer.y0 : layer.y0 + h, layer.x0 : layer.x0 + w]
            blended = region.astype(np.float32) * (1.0 - alpha) + patch.astype(np.float32) * alpha
            region[...] = np.rint(blended).astype(np.uint8)
        gain = float(self.gains[t])
        if self._noise is None and gain == 1.0:
            return image
        out = image.astype(np.float32)
        if gain != 1.0:
            out *= np.float32(gain)
        if self._noise is not None:
            bank, which, offsets = self._noise
            oy, ox = offsets[t]
            out += bank[which[t], oy : oy + self.height, ox : ox + self.width]
        np.clip(out, 0.0, 255.0, out=out)
        return np.rint(out, out=out).astype(np.uint8)

    def flow(self, t: int) -> np.ndarray:
        grid = self._grid
        motion = self.homographies[t + 1] @ np.linalg.inv(self.homographies[t])
        flow = cv2.perspectiveTransform(grid.reshape(-1, 1, 2), motion).reshape(grid.shape) - grid
        labels0, labels1 = self.labels(t), self.labels(t + 1)
        for k, layer in enumerate(self.layers(t)):
            if layer is None:
                continue
            h, w = layer.alpha.shape
            window = (slice(layer.y0, layer.y0 + h), slice(layer.x0, layer.x0 + w))
            mine = labels0[window] == k + 1
            motion = self._object_to_frame(k, t + 1) @ np.linalg.inv(self._object_to_frame(k, t))
            points = grid[window][mine]
            flow[window][mine] = cv2.perspectiveTransform(points.reshape(-1, 1, 2), motion).reshape(-1, 2) - points
        # a point is hidden in t + 1 when another surface covers where it lands
        target = grid + flow
        seen = cv2.remap(labels1, target, None, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        tx, ty = target[..., 0], target[..., 1]
        inside = (tx > -0.5) & (tx < self.width - 0.5) & (ty > -0.5) & (ty < self.height - 0.5)
        flow[inside & (seen != labels0)] = np.nan
        return flow.astype(np.float32, copy=False)

    # -- truth that is kept in memory ---------------------------------------------------
    def summary(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Boxes (T, K, 4), visibility (T, K) and first visible frame (K,)."""
        n, k_total = self.config.n_frames, len(self.objects)
        boxes = np.full((n, k_total, 4), np.nan)
        visibility = np.zeros((n, k_total))
        for t in range(n):
            visible = np.bincount(self.labels(t).ravel(), minlength=k_total + 1)[1:]
            for k, layer in enumerate(self.layers(t)):
                if layer is None:
                    continue
                rows, cols = np.nonzero(layer.alpha > MASK_THRESHOLD)
                if len(rows) == 0:
                    continue
                boxes[t, k] = (layer.x0 + cols.min(), layer.y0 + rows.min(), cols.max() - cols.min() + 1, rows.max() - rows.min() + 1)
                g = self._object_to_frame(k, t)
                centre = np.array([(self.objects[k].alpha.shape[1] - 1) / 2.0, (self.objects[k].alpha.shape[0] - 1) / 2.0, 1.0])
                w_c = (g / g[2, 2])[2] @ centre
                scale = abs(np.linalg.det(g / g[2, 2])) / w_c**3  # Jacobian determinant of a homography
                visibility[t, k] = min(1.0, visible[k] / (self.objects[k].area * scale))
        seen = ~np.isnan(boxes[..., 0])
        first_visible = np.where(seen.any(axis=0), seen.argmax(axis=0), -1)
        return boxes, np.round(visibility, 6), first_visible.astype(np.int64)


class _RenderedFrames(Sequence[np.ndarray]):
    """The frames of a scene, rendered on access (a 640x480 frame takes a few ms)."""

    def __init__(self, scene: _Scene) -> None:
        self._scene = scene

    def __len__(self) -> int:
        return self._scene.config.n_frames

    @overload
    def __getitem__(self, index: int) -> np.ndarray: ...

    @overload
    def __getitem__(self, index: slice) -> list[np.ndarray]: ...

    def __getitem__(self, index: int | slice) -> np.ndarray | list[np.ndarray]:
        if isinstance(index, slice):
            return [self._scene.frame(t) for t in range(len(self))[index]]
        n = len(self)
        if not -n <= index < n:
            raise IndexError(f"frame index {index} out of range for {n} frames")
        return self._scene.frame(index % n)


class SyntheticVideo:
    """A rendered synthetic scene: frames and complete ground truth.

    Frames and dense fields are rendered on access, so memory does not grow with the number
    of frames; the same index always gives the same image.

    Attributes
    ----------
    config : SceneConfig
    seed : int
        The seed used (``config.rng``, or the one drawn when that is None).
    frames : sequence of ndarray, shape (H, W, 3), uint8, RGB
    truth : kinetrack.datasets.GroundTruth
        Homographies, boxes, visibility, identities, start frames, and the per-frame flow and
        labels through ``truth.flow(t)``, ``truth.labels(t)``, ``truth.masks(t)``.
    """

    def __init__(self, config: SceneConfig, seed: int) -> None:
        self.config = config
        self.seed = seed
        scene = _Scene(config, seed)
        boxes, visibility, first_visible = scene.summary()
        self.frames: Sequence[np.ndarray] = _RenderedFrames(scene)
        self.truth = GroundTruth(
            size=config.size,
            homographies=scene.homographies,
            boxes=boxes,
            visibility=visibility,
            ids=np.arange(1, config.n_objects + 1, dtype=np.int64),
            start_frames=scene.start_frames,
            first_visible=first_visible,
            dense=scene,
        )

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self) -> Iterator[np.ndarray]:
        return iter(self.frames)

    def __repr__(self) -> str:
        c = self.config
        return f"<SyntheticVideo {c.size[0]}x{c.size[1]}, {c.n_frames} frames, camera {c.camera!r}, {c.n_objects} objects, seed {self.seed}>"


def render(config: SceneConfig | None = None) -> SyntheticVideo:
    """Render a synthetic scene with complete ground truth.

    Parameters
    ----------
    config : SceneConfig, optional
        The scene; the default configuration when omitted (640x480, 60 frames, static camera,
        three textured objects starting to move between frames 10 and 30).

    Returns
    -------
    SyntheticVideo
        Lazy frames (``uint8`` RGB) and ``truth``: plane-to-frame homographies, dense flow
        t -> t+1 (NaN where a point is hidden in t+1), label images and masks, boxes,
        identities, visibility, motion start frames.

    Notes
    -----
    The true flow is exact because every surface is planar: pixel x of a layer moves to
    ``G_{t+1} G_t^{-1} x`` (Hartley & Zisserman, 2nd ed., sec. 2.3; a homography maps a plane
    to an image). Render speed: see ``benchmarks/RESULTS.md``.

    Examples
    --------
    >>> video = render(SceneConfig(size=(160, 120), n_frames=12, n_objects=2, start_range=(3, 5)))
    >>> video.frames[0].shape, video.frames[0].dtype
    ((120, 160, 3), dtype('uint8'))
    >>> video.truth.flow(0).shape
    (120, 160, 2)
    >>> bool(((video.truth.start_frames >= 3) & (video.truth.start_frames <= 5)).all())
    True
    """
    config = SceneConfig() if config is None else config
    if not isinstance(config, SceneConfig):
        raise TypeError(f"config must be a SceneConfig; got {type(config).__name__}")
    seed = config.rng if config.rng is not None else int(np.random.SeedSequence().generate_state(1)[0])
    return SyntheticVideo(config, seed)
