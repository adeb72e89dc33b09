"""OpenCV's dense inverse search (``cv2.DISOpticalFlow``) behind the package's flow
conventions: the method of :func:`kinetrack.flow.dis` at half its time. Not the detector's
default: its flow changes the detector's declarations (``DetectorConfig.flow_method``)."""

from __future__ import annotations

import threading

import cv2
import numpy as np

__all__ = ["PRESETS", "opencv_dis_flow"]

PRESETS = {"ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST, "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST, "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM}

_engines = threading.local()  # one engine per thread and preset: an engine keeps buffers between calls


def _engine(preset: str) -> cv2.DISOpticalFlow:
    engines = getattr(_engines, "by_preset", None)
    if engines is None:
        engines = _engines.by_preset = {}
    if preset not in engines:
        engines[preset] = cv2.DISOpticalFlow_create(PRESETS[preset])
    return engines[preset]


def opencv_dis_flow(g0: np.ndarray, g1: np.ndarray, preset: str) -> np.ndarray:
    """Flow from ``g0`` to ``g1`` (float32 luma in [0, 255], same shape) by OpenCV's DIS with
    ``preset``; the images are rounded to 8 bits, which OpenCV's DIS takes."""
    a = np.clip(g0 + 0.5, 0, 255).astype(np.uint8)
    b = np.clip(g1 + 0.5, 0, 255).astype(np.uint8)
    return _engine(preset).calc(a, b, None)
