"""Camera trajectories: smooth sequences of plane-to-frame homographies with ``H_0 = I``."""

from __future__ import annotations

import numpy as np

__all__ = ["camera_trajectory", "camera_translation"]

PAN_PX_PER_FRAME = 2.0  # image shift at the centre for amplitude 1
SHAKE_PX = 4.0
SHAKE_DEG = 0.4
SHAKE_SCALE = 0.006
SHAKE_FREQUENCIES = (0.03, 0.25)  # cycles per frame
ZOOM_PER_FRAME = 0.004
ORBIT_RAD_PER_FRAME = 0.004
ORBIT_TILT = 0.12  # perspective term at the frame's border for amplitude 1
TRACK_PX_PER_FRAME = 2.0  # a translating camera: the ground slides this fast at amplitude 1
TRACK_BOB_PX = 3.0  # and bobs up and down by this much
TRACK_BOB_PERIOD = 40.0  # frames


def _about(centre: tuple[float, float], matrix: np.ndarray) -> np.ndarray:
    """``matrix`` applied about ``centre`` instead of the origin."""
    c = np.array([[1.0, 0.0, centre[0]], [0.0, 1.0, centre[1]], [0.0, 0.0, 1.0]])
    c_inv = np.array([[1.0, 0.0, -centre[0]], [0.0, 1.0, -centre[1]], [0.0, 0.0, 1.0]])
    return c @ matrix @ c_inv


def _smooth_signal(rng: np.random.Generator, t: np.ndarray, components: int = 3) -> np.ndarray:
    """A sum of sinusoids with random frequencies and phases, zero at t = 0, peak about 1."""
    out = np.zeros_like(t)
    for _ in range(components):
        freq = rng.uniform(*SHAKE_FREQUENCIES)
        phase = rng.uniform(0, 2 * np.pi)
        out += np.sin(2 * np.pi * freq * t + phase) - np.sin(phase)
    return out / components


def camera_trajectory(
    motion: str, n_frames: int, size: tuple[int, int], amplitude: float, rng: np.random.Generator
) -> np.ndarray:
    """Homographies ``H_t`` (plane -> frame t), shape (n_frames, 3, 3), ``H_0 = I``.

    Notes
    -----
    "pan" is a pure rotation about the camera's vertical axis, ``H = K R_y(theta) K^-1``
    (H&Z 8.4.2, the homography of a rotating camera), with focal length equal to the width.
    "track" translates the camera parallel to the ground (a dolly shot): the ground's image
    slides, and surfaces nearer than the ground slide faster (:func:`camera_translation`).
    """
    width, height = size
    centre = ((width - 1) / 2.0, (height - 1) / 2.0)
    t = np.arange(n_frames, dtype=np.float64)
    out = np.tile(np.eye(3), (n_frames, 1, 1))
    if motion == "static" or amplitude == 0:
        return out
    if motion == "pan":
        focal = float(width)
        k = np.array([[focal, 0, centre[0]], [0, focal, centre[1]], [0, 0, 1.0]])
        k_inv = np.linalg.inv(k)
        direction = rng.choice([-1.0, 1.0])
        for i, theta in enumerate(direction * amplitude * PAN_PX_PER_FRAME / focal * t):
            c, s = np.cos(theta), np.sin(theta)
            out[i] = k @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ k_inv
    elif motion == "shake":
        dx, dy = (amplitude * SHAKE_PX * _smooth_signal(rng, t) for _ in range(2))
        angle = np.deg2rad(amplitude * SHAKE_DEG) * _smooth_signal(rng, t)
        scale = 1.0 + amplitude * SHAKE_SCALE * _smooth_signal(rng, t)
        for i in range(n_frames):
            c, s = scale[i] * np.cos(angle[i]), scale[i] * np.sin(angle[i])
            out[i] = _about(centre, np.array([[c, -s, dx[i]], [s, c, dy[i]], [0, 0, 1.0]]))
    elif motion == "track":
        for i, (dx, dy) in enumerate(_track(n_frames, amplitude, rng)):
            out[i] = np.array([[1.0, 0, dx], [0, 1.0, dy], [0, 0, 1.0]])
    elif motion == "zoom":
        for i, scale in enumerate((1.0 + amplitude * ZOOM_PER_FRAME) ** t):
            out[i] = _about(centre, np.diag([scale, scale, 1.0]))
    elif motion == "orbit":
        reach = float(max(width, height))
        for i, phi in enumerate(amplitude * ORBIT_RAD_PER_FRAME * t):
            c, s = np.cos(phi), np.sin(phi)
            p = amplitude * ORBIT_TILT / reach * np.array([np.sin(8 * phi), 1 - np.cos(8 * phi)])
            out[i] = _about(centre, np.array([[c, -s, 0], [s, c, 0], [p[0], p[1], 1.0]]))
    else:
        raise ValueError(f"unknown camera motion {motion!r}")
    return out / out[:, 2:3, 2:3]


def _track(n_frames: int, amplitude: float, rng: np.random.Generator) -> np.ndarray:
    """The image shift (n_frames, 2) of the ground under the "track" camera."""
    t = np.arange(n_frames, dtype=np.float64)
    direction = rng.choice([-1.0, 1.0])
    bob = TRACK_BOB_PX * np.sin(2 * np.pi * t / TRACK_BOB_PERIOD)
    return amplitude * np.column_stack([direction * TRACK_PX_PER_FRAME * t, bob])


def camera_translation(homographies: np.ndarray, motion: str, size: tuple[int, int]) -> np.ndarray:
    """The part of each frame's image motion of the ground that comes from the camera's
    translation, shape (n_frames, 2) px: what a surface nearer than the ground multiplies (its
    image moves by ``(1 + p) d_t`` for a parallax p: depth ratio ground / surface minus 1).

    A rotating or zooming camera ("pan", "zoom", "orbit", "static") has none: every depth moves
    alike. "shake" and "track" translate: the shift of the frame's centre, rotation and scale
    about the centre taken out.
    """
    n = len(homographies)
    if motion not in ("shake", "track"):
        return np.zeros((n, 2))
    width, height = size
    centre = np.array([(width - 1) / 2.0, (height - 1) / 2.0, 1.0])
    mapped = homographies @ centre
    return mapped[:, :2] / mapped[:, 2:3] - centre[:2]
