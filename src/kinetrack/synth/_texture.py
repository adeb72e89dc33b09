"""Multi-scale colour textures and anti-aliased silhouettes for synthetic scenes.

Optical flow needs texture at several scales: band-limited noise octaves from 2 to 128 px
(Perlin-style value noise, cubic-interpolated) give gradients everywhere, and random sharp
shapes (discs, bars, lines) give corners and edges. Colours are drawn in HSV so that the
background (low saturation) and every object (saturated, hues spread by the golden angle) have
distinct colour distributions.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = ["GOLDEN_ANGLE_DEG", "object_hues", "silhouette", "surface_texture"]

GOLDEN_ANGLE_DEG = 137.50776405003785
OCTAVES_PX = (2, 4, 8, 16, 32, 64, 128)
OCTAVE_DECAY = 0.2  # weight of an octave grows as scale**decay: coarse shading dominates
SHAPE_DENSITY = 1.0 / 900.0  # random shapes per pixel of texture
ANTIALIAS_SIGMA = 0.6  # px; band-limits the sharp shapes before they are resampled
SUPERSAMPLING = 4  # for anti-aliased silhouettes


def _octave_noise(rng: np.random.Generator, height: int, width: int, channels: int) -> np.ndarray:
    """Sum of value-noise octaves, normalised per channel to zero mean and unit deviation."""
    out = np.zeros((height, width, channels), np.float32)
    for scale in OCTAVES_PX:
        if scale > 2 * max(height, width):
            break
        gh, gw = math.ceil(height / scale) + 3, math.ceil(width / scale) + 3
        grid = rng.standard_normal((gh, gw, channels), dtype=np.float32)
        up = cv2.resize(grid, (gw * scale, gh * scale), interpolation=cv2.INTER_CUBIC)
        up = up.reshape(gh * scale, gw * scale, channels)
        out += np.float32(scale**OCTAVE_DECAY) * up[scale : scale + height, scale : scale + width]
    out -= out.mean(axis=(0, 1))
    out /= out.std(axis=(0, 1)) + np.float32(1e-6)
    return out


def _shapes(rng: np.random.Generator, height: int, width: int, max_size: float) -> np.ndarray:
    """Random discs, bars and lines of random brightness in [-1, 1] on a zero field."""
    canvas = np.zeros((height, width), np.float32)
    count = max(1, int(height * width * SHAPE_DENSITY))
    for _ in range(count):
        kind = rng.integers(3)
        value = float(rng.uniform(-1.0, 1.0))
        x, y = int(rng.integers(width)), int(rng.integers(height))
        size = float(np.exp(rng.uniform(np.log(2.0), np.log(max(3.0, max_size)))))
        if kind == 0:
            cv2.circle(canvas, (x, y), max(1, int(size / 2)), value, -1, cv2.LINE_AA)
        elif kind == 1:
            angle = rng.uniform(0, 180)
            box = cv2.boxPoints(((x, y), (size, size * rng.uniform(0.2, 1.0)), angle))
            cv2.fillConvexPoly(canvas, np.round(box).astype(np.int32), value, cv2.LINE_AA)
        else:
            angle = rng.uniform(0, 2 * np.pi)
            end = (int(x + size * np.cos(angle)), int(y + size * np.sin(angle)))
            cv2.line(canvas, (x, y), end, value, int(rng.integers(1, 3)), cv2.LINE_AA)
    return canvas


def surface_texture(
    rng: np.random.Generator,
    height: int,
    width: int,
    *,
    hue: float,
    saturation: float,
    value: float,
    textured: bool = True,
) -> np.ndarray:
    """An RGB ``uint8`` texture of shape (height, width, 3) around a base HSV colour.

    Parameters
    ----------
    rng : Generator
    height, width : int
    hue : float
        Base hue in degrees.
    saturation, value : float
        Base saturation and value in [0, 1].
    textured : bool
        False gives an almost uniform surface (only a faint shading gradient).
    """
    noise = _octave_noise(rng, height, width, 3)
    if textured:
        shade = 0.16 * noise[..., 0] + 0.22 * _shapes(rng, height, width, max_size=min(height, width) / 3)
        sat_jitter, hue_jitter = 0.07 * noise[..., 1], 7.0 * noise[..., 2]
    else:
        shade = 0.03 * noise[..., 0]
        sat_jitter = hue_jitter = np.float32(0.0)
    hsv = np.empty((height, width, 3), np.float32)
    hsv[..., 0] = np.mod(hue + hue_jitter, 360.0)
    hsv[..., 1] = np.clip(saturation + sat_jitter, 0.0, 1.0)
    hsv[..., 2] = np.clip(value + shade, 0.04, 0.97)
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
    if textured:
        rgb = cv2.GaussianBlur(rgb, (0, 0), ANTIALIAS_SIGMA)
    return np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)


def object_hues(rng: np.random.Generator, count: int) -> np.ndarray:
    """``count`` hues (degrees) spread by the golden angle from a random start."""
    return np.mod(rng.uniform(0, 360) + GOLDEN_ANGLE_DEG * np.arange(count), 360.0)


def silhouette(width: float, height: float, kind: str) -> np.ndarray:
    """Anti-aliased alpha in [0, 1], float32, of an ellipse or a rounded box of the given size.

    The array has a 2-pixel transparent margin on each side, so its shape is
    ``(ceil(height) + 4, ceil(width) + 4)`` and the shape's centre is the array's centre.
    """
    rows, cols = math.ceil(height) + 4, math.ceil(width) + 4
    s = SUPERSAMPLING
    big = np.zeros((rows * s, cols * s), np.uint8)
    centre = ((cols * s - 1) / 2.0, (rows * s - 1) / 2.0)
    if kind == "ellipse":
        cv2.ellipse(big, (centre, (width * s, height * s), 0.0), 255, -1, cv2.LINE_AA)
    elif kind == "box":
        radius = 0.25 * min(width, height) * s
        x0, y0 = centre[0] - width * s / 2, centre[1] - height * s / 2
        x1, y1 = centre[0] + width * s / 2, centre[1] + height * s / 2
        corners = [(x0 + radius, y0 + radius), (x1 - radius, y0 + radius), (x1 - radius, y1 - radius), (x0 + radius, y1 - radius)]
        for cx, cy in corners:
            cv2.circle(big, (round(cx), round(cy)), round(radius), 255, -1, cv2.LINE_AA)
        cv2.rectangle(big, (round(x0 + radius), round(y0)), (round(x1 - radius), round(y1)), 255, -1)
        cv2.rectangle(big, (round(x0), round(y0 + radius)), (round(x1), round(y1 - radius)), 255, -1)
    else:
        raise ValueError(f"kind must be 'ellipse' or 'box'; got {kind!r}")
    alpha = cv2.resize(big, (cols, rows), interpolation=cv2.INTER_AREA)
    return alpha.astype(np.float32) / 255.0
