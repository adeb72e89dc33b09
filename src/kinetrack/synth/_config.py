"""The description of a synthetic scene."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

__all__ = ["APPEARANCES", "CAMERA_MOTIONS", "DYNAMIC_TEXTURES", "SceneConfig"]

CAMERA_MOTIONS = ("static", "pan", "shake", "zoom", "orbit", "track")
DYNAMIC_TEXTURES = ("water", "foliage", "flicker")
APPEARANCES = ("textured", "flat")
MAX_OBJECTS = 255  # label images are 8-bit
MIN_SIDE = 32
DEFAULT_OBJECT_SIZE = (1 / 12, 1 / 5)  # of the frame's short side


def _check_range(name: str, value: tuple[float, float], *, low: float, integer: bool = False) -> None:
    if not (isinstance(value, tuple) and len(value) == 2):
        raise TypeError(f"{name} must be a (min, max) tuple; got {value!r}")
    lo, hi = value
    if integer and not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise TypeError(f"{name} must hold two ints; got {value!r}")
    if not (low <= lo <= hi):
        raise ValueError(f"{name} must satisfy {low} <= min <= max; got {value!r}")


@dataclass(frozen=True, kw_only=True)
class SceneConfig:
    """A synthetic scene: a textured ground plane seen by a moving camera, and objects on it.

    Every object rests on the plane until its start frame, so until then it is part of the
    static scene; then it moves with a constant speed along a gently turning path. Objects that
    *enter* move from the first frame and start outside the view. All sizes and speeds are in
    pixels of frame 0 (the plane's coordinates).

    Parameters
    ----------
    size : (int, int)
        ``(width, height)`` of the frames.
    n_frames : int
        Number of frames, >= 2.
    fps : float
        Frame rate reported to readers and written to videos.
    camera : {"static", "pan", "shake", "zoom", "orbit", "track"}
        Camera motion: still; a rotation about the vertical axis (the view slides sideways);
        hand-held jitter (smooth random translation, rotation and scale); zoom-in about the
        centre; an orbit (in-plane rotation with a changing perspective tilt); a translation
        parallel to the ground (a dolly: 2 px/frame sideways with a 3 px bob), the camera
        that shows ``structures`` in parallax.
    camera_amplitude : float
        Scales the camera motion (1: about 2 px/frame for "pan", 4 px of jitter for "shake").
    n_objects : int
        Number of objects, 0 to 255.
    object_size : (float, float), optional
        Range of an object's long side in pixels; the short side is 0.5 to 1 times it.
        Default: 1/12 to 1/5 of the frame's short side (40 to 96 px at 640x480); see
        :attr:`object_size_range`.
    object_speed : (float, float)
        Range of speeds in pixels per frame once an object moves.
    appearance : {"textured", "flat"}
        Object surfaces with multi-scale texture (optical flow needs it) or of uniform colour.
    start_frames : tuple of int, optional
        Start frame of each object that does not enter, in ``[0, n_frames - 1]``
        (``n_frames - 1``: never moves); length ``n_objects - entering``. Drawn uniformly from
        ``start_range`` when omitted.
    start_range : (int, int)
        Range of the drawn start frames (clipped to ``n_frames - 1``).
    entering : int
        How many of the objects (the last ones) enter the view from outside instead.
    noise : float
        Standard deviation of the Gaussian sensor noise, in grey levels (0 to 255).
    illumination_drift : float
        Amplitude of a slow global gain change: frame t is scaled by
        ``1 + illumination_drift * sin(2 pi t / P + phi)`` with a random phase and a period P of
        ``max(n_frames, 60)`` frames (0.05: brightness within ±5 % of its mean level).
    structures : int
        Static surfaces standing nearer to the camera than the ground (walls, poles, boxes:
        upright textured rectangles, each on its own plane), drawn over everything else. Under
        a translating camera ("shake", "track") a surface's image moves ``1 + p`` times as far
        as the ground's, p drawn from ``parallax`` (the depth ratio ground / surface minus 1):
        parallax, which no single homography explains. They are background: label 0.
    parallax : (float, float)
        Range of p.
    dynamic_textures : tuple of str
        Regions of the ground (soft ellipses fixed on it) whose texture changes without
        anything moving as an object: "water" (travelling ripples displace the texture by up to
        1.5 px and glints modulate its brightness), "foliage" (a smooth random field sways the
        texture by up to 2 px), "flicker" (its brightness jumps randomly, 8 % per frame). Their
        true flow is NaN for water and foliage (no rigid motion), the ground's for flicker.
    articulated : int
        How many of the objects that do not enter (the first ones) are articulated figures: a
        body and two limbs that swing about joints at its base (25 degrees either way, a
        16-frame cycle) once it moves. All three parts carry the object's label.
    group_size : int
        The objects that do not enter come in groups of this many: the same start frame and
        speed, side by side, headings 16 degrees apart, so that they separate as they go.
    motion_blur : float
        Fraction of the frame interval the shutter is open: each surface is blurred along its
        own motion by this fraction of its displacement per frame (0: none). Masks and boxes
        are the surfaces' geometric footprints.
    jpeg_quality : int, optional
        Each frame goes through a JPEG round trip at this quality (1-100; lossy compression's
        blocks and ringing).
    rng : int, Generator or None
        Seed. ``None`` draws a fresh one (recorded in the rendered video as ``seed``). A
        ``Generator`` gives its next seed, which the configuration keeps (an int), so that it
        stays reproducible from what is saved with it (DESIGN.md: every random function takes
        ``rng`` the same way).

    Examples
    --------
    >>> SceneConfig(camera="pan", n_objects=2, rng=3).size
    (640, 480)
    >>> SceneConfig(camera="crane")
    Traceback (most recent call last):
    ...
    ValueError: camera must be one of ('static', 'pan', 'shake', 'zoom', 'orbit', 'track'); got 'crane'
    """

    size: tuple[int, int] = (640, 480)
    n_frames: int = 60
    fps: float = 30.0
    camera: Literal["static", "pan", "shake", "zoom", "orbit"] = "static"
    camera_amplitude: float = 1.0
    n_objects: int = 3
    object_size: tuple[float, float] | None = None
    object_speed: tuple[float, float] = (1.0, 3.0)
    appearance: Literal["textured", "flat"] = "textured"
    start_frames: tuple[int, ...] | None = None
    start_range: tuple[int, int] = (10, 30)
    entering: int = 0
    noise: float = 2.0
    illumination_drift: float = 0.02
    structures: int = 0
    parallax: tuple[float, float] = (0.3, 1.0)
    dynamic_textures: tuple[str, ...] = ()
    articulated: int = 0
    group_size: int = 1
    motion_blur: float = 0.0
    jpeg_quality: int | None = None
    rng: int | None = 0
    renderer: ClassVar[Callable[..., Any]]  # kinetrack.synth.render, set by _render (not a field)

    def to_video_source(self, fps: float | None = None):
        """The scene rendered (:func:`kinetrack.synth.render`), as a
        :class:`kinetrack.video.VideoSource` (what :func:`kinetrack.video.open_video` calls)."""
        # the renderer registers itself when kinetrack.synth is imported (_render imports this
        # module, not the other way round: no import cycle)
        return SceneConfig.renderer(self).to_video_source(fps)

    @property
    def object_size_range(self) -> tuple[float, float]:
        """``object_size``, or its default for this frame size."""
        if self.object_size is not None:
            return self.object_size
        short = min(self.size)
        return (DEFAULT_OBJECT_SIZE[0] * short, DEFAULT_OBJECT_SIZE[1] * short)

    def __post_init__(self) -> None:
        if not (isinstance(self.size, tuple) and len(self.size) == 2 and all(isinstance(v, int) for v in self.size)):
            raise TypeError(f"size must be a (width, height) tuple of ints; got {self.size!r}")
        if min(self.size) < MIN_SIDE:
            raise ValueError(f"size must be at least {MIN_SIDE}x{MIN_SIDE}; got {self.size[0]}x{self.size[1]}")
        if not isinstance(self.n_frames, int) or self.n_frames < 2:
            raise ValueError(f"n_frames must be an int >= 2; got {self.n_frames!r}")
        if not self.fps > 0:
            raise ValueError(f"fps must be positive; got {self.fps!r}")
        if self.camera not in CAMERA_MOTIONS:
            raise ValueError(f"camera must be one of {CAMERA_MOTIONS}; got {self.camera!r}")
        if not self.camera_amplitude >= 0:
            raise ValueError(f"camera_amplitude must be >= 0; got {self.camera_amplitude!r}")
        if not isinstance(self.n_objects, int) or not 0 <= self.n_objects <= MAX_OBJECTS:
            raise ValueError(f"n_objects must be an int in [0, {MAX_OBJECTS}]; got {self.n_objects!r}")
        if self.object_size is not None:
            _check_range("object_size", self.object_size, low=4.0)
            if self.object_size[1] > min(self.size):
                raise ValueError(f"object_size max {self.object_size[1]} must not exceed the frame's short side {min(self.size)}")
        _check_range("object_speed", self.object_speed, low=0.0)
        if self.appearance not in APPEARANCES:
            raise ValueError(f"appearance must be one of {APPEARANCES}; got {self.appearance!r}")
        if not isinstance(self.entering, int) or not 0 <= self.entering <= self.n_objects:
            raise ValueError(f"entering must be an int in [0, n_objects={self.n_objects}]; got {self.entering!r}")
        if self.entering and self.object_speed[0] <= 0:
            raise ValueError(f"entering objects need a positive speed; object_speed is {self.object_speed!r}")
        _check_range("start_range", self.start_range, low=0, integer=True)
        if self.start_frames is not None:
            expected = self.n_objects - self.entering
            if not isinstance(self.start_frames, tuple) or len(self.start_frames) != expected:
                raise ValueError(f"start_frames must be a tuple of {expected} ints (n_objects - entering); got {self.start_frames!r}")
            for value in self.start_frames:
                if not isinstance(value, int) or not 0 <= value <= self.n_frames - 1:
                    raise ValueError(f"start_frames must lie in [0, n_frames - 1 = {self.n_frames - 1}]; got {self.start_frames!r}")
        if not 0 <= self.noise <= 255:
            raise ValueError(f"noise must be a standard deviation in [0, 255] grey levels; got {self.noise!r}")
        if not 0 <= self.illumination_drift < 1:
            raise ValueError(f"illumination_drift must be in [0, 1); got {self.illumination_drift!r}")
        if not isinstance(self.structures, int) or not 0 <= self.structures <= MAX_OBJECTS:
            raise ValueError(f"structures must be an int in [0, {MAX_OBJECTS}]; got {self.structures!r}")
        _check_range("parallax", self.parallax, low=0.0)
        if not isinstance(self.dynamic_textures, tuple) or any(kind not in DYNAMIC_TEXTURES for kind in self.dynamic_textures):
            raise ValueError(f"dynamic_textures must be a tuple of {DYNAMIC_TEXTURES}; got {self.dynamic_textures!r}")
        if not isinstance(self.articulated, int) or not 0 <= self.articulated <= self.n_objects - self.entering:
            raise ValueError(f"articulated must be an int in [0, n_objects - entering = {self.n_objects - self.entering}]; got {self.articulated!r}")
        if not isinstance(self.group_size, int) or self.group_size < 1:
            raise ValueError(f"group_size must be a positive int; got {self.group_size!r}")
        if not 0 <= self.motion_blur <= 1:
            raise ValueError(f"motion_blur must be a fraction of the frame interval in [0, 1]; got {self.motion_blur!r}")
        if self.jpeg_quality is not None and (not isinstance(self.jpeg_quality, int) or not 1 <= self.jpeg_quality <= 100):
            raise ValueError(f"jpeg_quality must be an int in [1, 100] or None; got {self.jpeg_quality!r}")
        if isinstance(self.rng, np.random.Generator):
            object.__setattr__(self, "rng", int(self.rng.integers(1 << 31)))  # the seed it draws, kept
        if self.rng is not None and (not isinstance(self.rng, (int, np.integer)) or isinstance(self.rng, bool) or self.rng < 0):
            raise TypeError(f"rng must be a non-negative int seed, a numpy Generator or None; got {self.rng!r}")
        if isinstance(self.rng, np.integer):
            object.__setattr__(self, "rng", int(self.rng))
