"""Rendering a synthetic scene and its ground truth.

Every surface is a plane layer: the ground texture maps into frame t by the camera homography
``H_t``; surface k's sprite maps by ``G_kt = T(p_k d_t) H_t A_kt``, where ``A_kt`` (a rotation
and a translation) places the sprite on the plane, and ``T(p_k d_t)`` adds the parallax of a
surface nearer than the ground (``d_t``: the image shift due to the camera's translation; p_k
is 0 for the objects, which rest on the ground). The true flow of a layer between frames t and
t + 1 is therefore the homography ``G_k,t+1 G_kt^-1`` applied to its pixels, exact to float
precision, and occlusion follows from the layers' depth order (later surfaces on top: object
parts in order, then the static structures). Dynamic textures (water, foliage) displace the
ground's texture without a rigid motion: their true flow is NaN.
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
from kinetrack.synth._camera import camera_trajectory, camera_translation
from kinetrack.synth._config import SceneConfig
from kinetrack.synth._texture import object_hues, silhouette, surface_texture
from kinetrack.video import VideoSource, from_frames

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
LIMB_SWING_RAD = np.deg2rad(25.0)  # an articulated figure's limbs swing this far either way
LIMB_PERIOD = 16.0  # frames per swing cycle
GROUP_SPREAD_RAD = np.deg2rad(8.0)  # a group's members head this much further out than their neighbour
GROUP_GAP_PX = 6.0
WATER_AMPLITUDE_PX = 1.5
FOLIAGE_AMPLITUDE_PX = 2.0
FLICKER_SIGMA = 0.08
DYNAMIC_EDGE = 0.15  # soft edge of a dynamic region, fraction of its radius


def _poses(n: int, c0: np.ndarray, theta0: float, heading: float, speed: float, turn: float, start: int, sprite_centre: np.ndarray) -> np.ndarray:
    """``(n, 3, 3)`` sprite-to-image transforms of an object at ``c0`` turned by ``theta0``,
    which from frame ``start`` on moves ``speed`` px a frame along ``heading``, both turning by
    ``turn`` a frame."""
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
    return poses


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
    """A surface: an object (or a part of one) or a static structure."""

    sprite: np.ndarray  # (h, w, 3) uint8
    alpha: np.ndarray  # (h, w) float32
    area: float  # mask pixels of the sprite itself
    poses: np.ndarray  # (T, 3, 3) sprite -> plane
    owner: int = 0  # the object's label (1-based); 0 for a structure (background)
    parallax: float = 0.0  # p: its image moves 1 + p times as far as the ground's under translation


@dataclass(frozen=True)
class _Dynamic:
    """A region of the ground whose texture changes without rigid motion."""

    kind: str  # "water", "foliage" or "flicker"
    centre: np.ndarray  # (2,) plane px
    radii: np.ndarray  # (2,)
    waves: np.ndarray  # water: (3, 5) rows (kx, ky, omega, phase, amplitude)
    fields: np.ndarray  # foliage: (4, gh, gw) float32 smooth noise (x cos, x sin, y cos, y sin)
    cell: float  # foliage: px per field cell
    omega: float  # foliage: sway rad/frame
    gains: np.ndarray  # flicker: (T,) brightness factor


class _Scene:
    """The scene's geometry and surfaces; renders frames and dense truth on demand."""

    def __init__(self, config: SceneConfig, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self.config = config
        self.width, self.height = config.size
        n = config.n_frames
        self.homographies = camera_trajectory(config.camera, n, config.size, config.camera_amplitude, rng)
        self.translations = camera_translation(self.homographies, config.camera, config.size)
        self.objects, self.start_frames = self._place_objects(rng, seed)
        self.objects += self._structures(np.random.default_rng([seed, 5]))
        self.origin, self.texture = self._ground(rng)
        self._noise = self._noise_plan(rng)
        self.dynamic = self._dynamic_regions(np.random.default_rng([seed, 9]))
        self.owners = np.array([0] + [o.owner for o in self.objects], np.uint8)  # surface label -> object label
        drift_phase = rng.uniform(0, 2 * np.pi)
        period = max(n, DRIFT_MIN_PERIOD)
        t = np.arange(n)
        self.gains = 1.0 + config.illumination_drift * np.sin(2 * np.pi * t / period + drift_phase)
        xs, ys = np.meshgrid(np.arange(self.width, dtype=np.float32), np.arange(self.height, dtype=np.float32))
        self._grid = np.stack([xs, ys], axis=-1)
        self._layer_cache: OrderedDict[int, list[_Layer | None]] = OrderedDict()

    # -- construction -------------------------------------------------------------------
    def _place_objects(self, rng: np.random.Generator, seed: int) -> tuple[list[_Object], np.ndarray]:
        config = self.config
        n, k_total = config.n_frames, config.n_objects
        hues = object_hues(rng, k_total)
        objects, starts = [], []
        leader: tuple | None = None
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
                c0, heading, start = self._in_view(rng, k, long_side)
            else:
                c0, heading, start = self._entering(rng, speed, reach)
            if config.group_size > 1 and k < k_total - config.entering:
                j = k % config.group_size
                if j == 0:
                    leader = (c0, heading, start, speed, turn, long_side)
                else:  # beside the leader, alternately either side, heading further out
                    lc0, lheading, start, speed, turn, llong = leader
                    side = 1 if j % 2 else -1
                    slot = (j + 1) // 2
                    normal = np.array([-math.sin(lheading), math.cos(lheading)])
                    c0 = lc0 + side * slot * (0.5 * (llong + long_side) + GROUP_GAP_PX) * normal
                    heading = lheading + side * slot * GROUP_SPREAD_RAD
            sprite_centre = np.array([(alpha.shape[1] - 1) / 2.0, (alpha.shape[0] - 1) / 2.0])
            poses = _poses(n, c0, theta0, heading, speed, turn, start, sprite_centre)
            objects.append(_Object(sprite=sprite, alpha=alpha, area=float((alpha > MASK_THRESHOLD).sum()), poses=poses, owner=k + 1))
            if k < config.articulated:
                objects += self._limbs(np.random.default_rng([seed, 3, k]), objects[-1], w, h, float(hues[k]), start)
            starts.append(start)
        return objects, np.array(starts, dtype=np.int64)

    def _in_view(self, rng: np.random.Generator, k: int, long_side: float) -> tuple[np.ndarray, float, int]:
        """Where object ``k`` of the view starts (centre, px), its heading (towards the centre,
        give or take HEADING_SPREAD_RAD) and the frame it starts to move."""
        config = self.config
        centre = np.array([(self.width - 1) / 2.0, (self.height - 1) / 2.0])
        margin = np.minimum(0.5 * long_side + 2.0, centre)
        c0 = rng.uniform(margin, 2 * centre - margin)
        to_centre = centre - c0
        heading = math.atan2(to_centre[1], to_centre[0]) + rng.uniform(-HEADING_SPREAD_RAD, HEADING_SPREAD_RAD)
        if config.start_frames is not None:
            return c0, heading, config.start_frames[k]
        lo, hi = config.start_range
        return c0, heading, int(min(rng.integers(lo, hi + 1), config.n_frames - 1))

    def _entering(self, rng: np.random.Generator, speed: float, reach: float) -> tuple[np.ndarray, float, int]:
        """Where an entering object starts (outside a random side, ``reach`` plus a few frames'
        travel from the border), its heading (inwards, give or take ENTRY_SPREAD_RAD) and its
        start (frame 0)."""
        side = int(rng.integers(4))  # left, right, top, bottom
        inward = [0.0, np.pi, np.pi / 2, -np.pi / 2][side]
        heading = inward + rng.uniform(-ENTRY_SPREAD_RAD, ENTRY_SPREAD_RAD)
        lead = speed * rng.uniform(2.0, max(3.0, 0.25 * self.config.n_frames))  # distance to the border
        along = rng.uniform(0.25, 0.75)
        offset = reach + lead
        c0 = {
            0: np.array([-offset, along * self.height]),
            1: np.array([self.width - 1 + offset, along * self.height]),
            2: np.array([along * self.width, -offset]),
            3: np.array([along * self.width, self.height - 1 + offset]),
        }[side]
        return c0, heading, 0

    def _limbs(self, rng: np.random.Generator, body: _Object, w: float, h: float, hue: float, start: int) -> list[_Object]:
        """Two limbs hanging from joints at the base of ``body``, swinging in opposition once it
        moves: parts with related but different motions."""
        n = self.config.n_frames
        rows, cols = body.alpha.shape
        lw, lh = max(0.22 * w, 4.0), max(0.55 * w, 6.0)
        alpha = silhouette(lw, lh, "box")
        top = np.array([(alpha.shape[1] - 1) / 2.0, 2.0])  # the limb's top centre, in its sprite
        swing = np.zeros(n)
        moving = np.arange(n) > start
        swing[moving] = LIMB_SWING_RAD * np.sin(2 * np.pi * (np.arange(n)[moving] - start) / LIMB_PERIOD)
        limbs = []
        for side in (-1.0, 1.0):
            sprite = surface_texture(rng, *alpha.shape, hue=hue, saturation=OBJECT_SATURATION, value=0.8 * OBJECT_VALUE, textured=self.config.appearance == "textured")
            joint = np.array([(cols - 1) / 2.0 + side * 0.25 * w, (rows - 1) / 2.0 + 0.4 * h])
            poses = np.empty((n, 3, 3))
            for t in range(n):
                c, s = math.cos(side * swing[t]), math.sin(side * swing[t])
                rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
                poses[t] = body.poses[t] @ _translation(*joint) @ rotation @ _translation(*(-top))
            limbs.append(_Object(sprite=sprite, alpha=alpha, area=float((alpha > MASK_THRESHOLD).sum()), poses=poses, owner=body.owner))
        return limbs

    def _structures(self, rng: np.random.Generator) -> list[_Object]:
        """Static upright surfaces nearer than the ground: walls, poles and boxes."""
        config, out = self.config, []
        n = config.n_frames
        short = min(self.width, self.height)
        for _ in range(config.structures):
            kind = str(rng.choice(["wall", "pole", "box"]))
            if kind == "pole":
                w, h = rng.uniform(0.04, 0.07) * self.width, rng.uniform(0.5, 0.9) * self.height
            elif kind == "wall":
                w, h = rng.uniform(0.2, 0.35) * self.width, rng.uniform(0.25, 0.5) * self.height
            else:
                w = h = rng.uniform(0.12, 0.22) * short
            alpha = silhouette(w, h, "box")
            sprite = surface_texture(rng, *alpha.shape, hue=float(rng.uniform(0, 360)), saturation=float(rng.uniform(0.1, 0.25)), value=float(rng.uniform(0.35, 0.7)))
            position = rng.uniform([0.1 * self.width, 0.1 * self.height], [0.9 * self.width, 0.9 * self.height])
            sprite_centre = np.array([(alpha.shape[1] - 1) / 2.0, (alpha.shape[0] - 1) / 2.0])
            pose = _translation(*(position - sprite_centre))
            out.append(_Object(sprite=sprite, alpha=alpha, area=float((alpha > MASK_THRESHOLD).sum()), poses=np.tile(pose, (n, 1, 1)), owner=0, parallax=float(rng.uniform(*config.parallax))))
        return out

    def _dynamic_regions(self, rng: np.random.Generator) -> list[_Dynamic]:
        n, out = self.config.n_frames, []
        for kind in self.config.dynamic_textures:
            centre = rng.uniform([0.2 * self.width, 0.2 * self.height], [0.8 * self.width, 0.8 * self.height])
            radii = rng.uniform([0.15 * self.width, 0.12 * self.height], [0.3 * self.width, 0.25 * self.height])
            angles = rng.uniform(0, 2 * np.pi, 3)
            wavelengths = rng.uniform(12.0, 30.0, 3)
            waves = np.column_stack([2 * np.pi / wavelengths * np.cos(angles), 2 * np.pi / wavelengths * np.sin(angles), rng.uniform(0.3, 0.6, 3), rng.uniform(0, 2 * np.pi, 3), np.full(3, WATER_AMPLITUDE_PX / 3)])
            cell = 10.0
            gh, gw = int(self.height / cell) + 4, int(self.width / cell) + 4
            fields = cv2.GaussianBlur(rng.standard_normal((4, gh, gw)).astype(np.float32).transpose(1, 2, 0), (0, 0), 1.0).transpose(2, 0, 1)
            fields = np.ascontiguousarray(fields / (np.abs(fields).max() + 1e-6))
            gains = 1.0 + np.clip(FLICKER_SIGMA * rng.standard_normal(n), -2.5 * FLICKER_SIGMA, 2.5 * FLICKER_SIGMA)
            out.append(_Dynamic(kind=kind, centre=centre, radii=radii, waves=waves, fields=fields, cell=cell, omega=float(2 * np.pi / rng.uniform(20, 40)), gains=gains))
        return out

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
        obj = self.objects[k]
        g = self.homographies[t] @ obj.poses[t]
        if obj.parallax:
            return _translation(*(obj.parallax * self.translations[t])) @ g
        return g

    def _plane_points(self, t: int) -> np.ndarray:
        """Frame t's pixel grid on the ground plane (frame 0's coordinates), (H, W, 2)."""
        return cv2.perspectiveTransform(self._grid.reshape(-1, 1, 2), np.linalg.inv(self.homographies[t])).reshape(self._grid.shape)

    def _dynamic_weight(self, region: _Dynamic, plane: np.ndarray) -> np.ndarray:
        """Where ``region`` is, in frame pixels given their ``plane`` points: 1 inside, a soft
        edge, 0 outside; float32 (H, W)."""
        e = np.sqrt(((plane[..., 0] - region.centre[0]) / region.radii[0]) ** 2 + ((plane[..., 1] - region.centre[1]) / region.radii[1]) ** 2)
        return np.clip((1.0 - e) / DYNAMIC_EDGE, 0.0, 1.0).astype(np.float32)

    def _dynamic_ground(self, image: np.ndarray, t: int) -> np.ndarray:
        """The ground image with its dynamic regions changed (water ripples and glints, swaying
        foliage, flicker)."""
        plane = self._plane_points(t)
        out = image.astype(np.float32)
        for region in self.dynamic:
            weight = self._dynamic_weight(region, plane)
            if not weight.any():
                continue
            if region.kind == "flicker":
                out *= (1.0 + weight * np.float32(region.gains[t] - 1.0))[..., None]
                continue
            if region.kind == "water":
                ux = np.zeros(weight.shape, np.float32)
                uy = np.zeros(weight.shape, np.float32)
                glint = np.zeros(weight.shape, np.float32)
                for kx, ky, omega, phase, amplitude in region.waves:
                    arg = kx * plane[..., 0] + ky * plane[..., 1] - omega * t + phase
                    norm = math.hypot(kx, ky)
                    ux += np.float32(amplitude * kx / norm) * np.sin(arg).astype(np.float32)
                    uy += np.float32(amplitude * ky / norm) * np.sin(arg).astype(np.float32)
                    glint += np.cos(arg).astype(np.float32)
                gain = 1.0 + weight * np.float32(0.06) * glint
            else:  # foliage
                gx = (plane[..., 0] / region.cell + 2).astype(np.float32)
                gy = (plane[..., 1] / region.cell + 2).astype(np.float32)
                c, s = math.cos(region.omega * t), math.sin(region.omega * t)
                f = [cv2.remap(field, gx, gy, cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT) for field in region.fields]
                ux = np.float32(FOLIAGE_AMPLITUDE_PX) * (f[0] * np.float32(c) + f[1] * np.float32(s))
                uy = np.float32(FOLIAGE_AMPLITUDE_PX) * (f[2] * np.float32(c) + f[3] * np.float32(s))
                gain = None
            mx = self._grid[..., 0] + weight * ux
            my = self._grid[..., 1] + weight * uy
            moved = cv2.remap(out, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
            out = moved if gain is None else moved * gain[..., None]
        np.clip(out, 0.0, 255.0, out=out)
        return np.rint(out).astype(np.uint8)

    def _nonrigid(self, t: int) -> np.ndarray:
        """Where frame t shows ground whose texture moves without a rigid motion (water, foliage)."""
        plane = self._plane_points(t)
        out = np.zeros((self.height, self.width), bool)
        for region in self.dynamic:
            if region.kind != "flicker":
                out |= self._dynamic_weight(region, plane) > 0
        return out

    def _blur(self, image: np.ndarray, motion: np.ndarray) -> np.ndarray:
        """``image`` blurred along ``motion`` (px per frame) over the shutter's fraction of it."""
        shift = self.config.motion_blur * np.asarray(motion, np.float64)
        length = float(np.hypot(*shift))
        if length < 1.0:
            return image
        size = int(math.ceil(length)) | 1
        kernel = np.zeros((size, size), np.float32)
        c = (size - 1) / 2.0
        direction = shift / length
        a = np.rint(c - direction * length / 2).astype(int)
        b = np.rint(c + direction * length / 2).astype(int)
        cv2.line(kernel, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), 1.0, 1, cv2.LINE_AA)
        kernel /= kernel.sum()
        return cv2.filter2D(image, -1, kernel, borderType=cv2.BORDER_REFLECT)

    def _motion_at(self, g0: np.ndarray, g1: np.ndarray, point: np.ndarray) -> np.ndarray:
        """Image motion between two plane-to-frame maps at ``point`` (plane/sprite coordinates)."""
        return _apply(g1, point[None])[0] - _apply(g0, point[None])[0]

    def _step(self, t: int) -> tuple[int, int]:
        """The frames whose motion blurs frame t: (t, t + 1), or (t - 1, t) for the last."""
        return (t, t + 1) if t + 1 < self.config.n_frames else (max(t - 1, 0), t)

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

    def surfaces(self, t: int) -> np.ndarray:
        """Which surface frame t shows at each pixel: 0 the ground, k + 1 surface k (object
        parts and structures, in drawing order); uint16 (H, W)."""
        labels = np.zeros((self.height, self.width), np.uint16)
        for k, layer in enumerate(self.layers(t)):
            if layer is not None:
                h, w = layer.alpha.shape
                region = labels[layer.y0 : layer.y0 + h, layer.x0 : layer.x0 + w]
                region[layer.alpha > MASK_THRESHOLD] = k + 1
        return labels

    def labels(self, t: int) -> np.ndarray:
        return self.owners[self.surfaces(t)]

    def frame(self, t: int) -> np.ndarray:
        to_frame = self.homographies[t] @ _translation(*self.origin)
        image = cv2.warpPerspective(self.texture, to_frame, (self.width, self.height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        if self.dynamic:
            image = self._dynamic_ground(image, t)
        blur = self.config.motion_blur > 0
        t0, t1 = self._step(t)
        if blur:
            centre = np.array([(self.width - 1) / 2.0, (self.height - 1) / 2.0])
            image = self._blur(image, self._motion_at(self.homographies[t0], self.homographies[t1], _apply(np.linalg.inv(self.homographies[t]), centre[None])[0]))
        for k, (obj, layer) in enumerate(zip(self.objects, self.layers(t))):
            if layer is None:
                continue
            h, w = layer.alpha.shape
            patch = cv2.warpPerspective(obj.sprite, layer.to_patch, (w, h), flags=cv2.INTER_LINEAR)
            alpha = layer.alpha
            if blur:
                middle = np.array([(obj.alpha.shape[1] - 1) / 2.0, (obj.alpha.shape[0] - 1) / 2.0])
                motion = self._motion_at(self._object_to_frame(k, t0), self._object_to_frame(k, t1), middle)
                patch, alpha = self._blur(patch, motion), self._blur(alpha, motion)
            alpha = alpha[..., None]
            region = image[layer.y0 : layer.y0 + h, layer.x0 : layer.x0 + w]
            blended = region.astype(np.float32) * (1.0 - alpha) + patch.astype(np.float32) * alpha
            region[...] = np.rint(blended).astype(np.uint8)
        gain = float(self.gains[t])
        if self._noise is None and gain == 1.0:
            return self._compress(image)
        out = image.astype(np.float32)
        if gain != 1.0:
            out *= np.float32(gain)
        if self._noise is not None:
            bank, which, offsets = self._noise
            oy, ox = offsets[t]
            out += bank[which[t], oy : oy + self.height, ox : ox + self.width]
        np.clip(out, 0.0, 255.0, out=out)
        return self._compress(np.rint(out, out=out).astype(np.uint8))

    def _compress(self, image: np.ndarray) -> np.ndarray:
        """A JPEG round trip at ``config.jpeg_quality`` (none when it is None)."""
        quality = self.config.jpeg_quality
        if quality is None:
            return image
        ok, data = cv2.imencode(".jpg", image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:  # pragma: no cover - OpenCV always encodes a uint8 RGB image
            raise RuntimeError("JPEG encoding failed")
        return np.ascontiguousarray(cv2.imdecode(data, cv2.IMREAD_COLOR)[..., ::-1])

    def flow(self, t: int) -> np.ndarray:
        grid = self._grid
        motion = self.homographies[t + 1] @ np.linalg.inv(self.homographies[t])
        flow = cv2.perspectiveTransform(grid.reshape(-1, 1, 2), motion).reshape(grid.shape) - grid
        labels0, labels1 = self.surfaces(t), self.surfaces(t + 1)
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
        if self.dynamic:  # water and foliage move, but not as a surface
            flow[self._nonrigid(t) & (labels0 == 0)] = np.nan
        return flow.astype(np.float32, copy=False)

    # -- truth that is kept in memory ---------------------------------------------------
    def summary(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Boxes (T, K, 4) (the union of an object's parts), visibility (T, K) and first
        visible frame (K,)."""
        n, k_total = self.config.n_frames, self.config.n_objects
        boxes = np.full((n, k_total, 4), np.nan)
        visibility = np.zeros((n, k_total))
        for t in range(n):
            visible = np.bincount(self.labels(t).ravel(), minlength=k_total + 1)[1:]
            expected = np.zeros(k_total)
            for k, layer in enumerate(self.layers(t)):
                owner = self.objects[k].owner
                if layer is None or owner == 0:
                    continue
                rows, cols = np.nonzero(layer.alpha > MASK_THRESHOLD)
                if len(rows) == 0:
                    continue
                box = np.array([layer.x0 + cols.min(), layer.y0 + rows.min(), layer.x0 + cols.max() + 1, layer.y0 + rows.max() + 1], np.float64)
                old = boxes[t, owner - 1]
                if np.isfinite(old[0]):
                    box = np.array([min(box[0], old[0]), min(box[1], old[1]), max(box[2], old[0] + old[2]), max(box[3], old[1] + old[3])])
                boxes[t, owner - 1] = (box[0], box[1], box[2] - box[0], box[3] - box[1])
                g = self._object_to_frame(k, t)
                centre = np.array([(self.objects[k].alpha.shape[1] - 1) / 2.0, (self.objects[k].alpha.shape[0] - 1) / 2.0, 1.0])
                w_c = (g / g[2, 2])[2] @ centre
                scale = abs(np.linalg.det(g / g[2, 2])) / w_c**3  # Jacobian determinant of a homography
                expected[owner - 1] += self.objects[k].area * scale  # parts overlapping at their joints count twice
            for k in np.flatnonzero(expected):
                visibility[t, k] = min(1.0, visible[k] / expected[k])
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

    def to_video_source(self, fps: float | None = None) -> VideoSource:
        """Its frames as a :class:`kinetrack.video.VideoSource` (what
        :func:`kinetrack.video.open_video` calls), at ``fps`` or the scene's."""
        return from_frames(self.frames, description=f"synthetic scene (seed {self.seed})", fps=fps or self.config.fps)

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


SceneConfig.renderer = staticmethod(render)  # SceneConfig.to_video_source renders with it
