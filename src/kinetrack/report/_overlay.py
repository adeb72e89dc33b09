"""Drawing a run's state on its frames: masks, boxes, ids and the detection statistic."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

__all__ = ["draw_overlay", "thumbnail", "track_colour"]

STAT_PANEL_PX = 48  # height of the statistic strip at the bottom of the frame
STAT_HISTORY = 150  # frames of the statistic shown
MASK_ALPHA = 0.45
NEW_COLOR = (255, 60, 40)


def track_colour(track_id: int) -> tuple[int, int, int]:
    """A stable, distinct RGB colour per id (golden-angle hues)."""
    hue = int((track_id * 137.508) % 360) // 2
    rgb = cv2.cvtColor(np.uint8([[[hue, 220, 255]]]), cv2.COLOR_HSV2RGB)[0, 0]
    return int(rgb[0]), int(rgb[1]), int(rgb[2])


def draw_overlay(
    image: np.ndarray,
    *,
    boxes: np.ndarray,
    ids: Sequence[int],
    masks: Sequence[np.ndarray] = (),
    statistics: Sequence[float] = (),
    threshold: float | None = None,
    label: str = "",
) -> np.ndarray:
    """A copy of ``image`` with the run's state drawn on it.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8, RGB
    boxes : ndarray, shape (K, 4)
        ``(x, y, w, h)`` of the tracks in this frame.
    ids : sequence of int, length K
        Their ids (colour and label).
    masks : sequence of ndarray (H, W), bool
        Masks of objects declared in this frame, tinted.
    statistics : sequence of float
        The detection statistic so far: its last frames are drawn as a strip at the bottom,
        on a log scale, against ``threshold``.
    threshold : float, optional
    label : str
        Text in the top-left corner (e.g. the frame number).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
    """
    canvas = np.ascontiguousarray(image, dtype=np.uint8).copy()
    for mask in masks:
        canvas[mask] = (MASK_ALPHA * np.array(NEW_COLOR) + (1 - MASK_ALPHA) * canvas[mask]).astype(np.uint8)
    for box, track_id in zip(np.asarray(boxes).reshape(-1, 4), ids):
        x, y, w, h = (int(round(v)) for v in box)
        color = track_colour(int(track_id))
        cv2.rectangle(canvas, (x, y), (x + w, y + h), color, 2)
        cv2.putText(canvas, str(track_id), (x + 2, max(y - 4, 12)), cv2.FONT_HERSHEY_SIMPLEX, 0.5, color, 1, cv2.LINE_AA)
    if label:
        cv2.putText(canvas, label, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    if len(statistics) and threshold is not None:
        _statistic_strip(canvas, np.asarray(statistics[-STAT_HISTORY:], dtype=np.float64), threshold)
    return canvas


def _statistic_strip(canvas: np.ndarray, values: np.ndarray, threshold: float) -> None:
    h, w = canvas.shape[:2]
    top = h - STAT_PANEL_PX
    canvas[top:] = (0.4 * canvas[top:]).astype(np.uint8)
    low, high = 0.0, max(np.log10(threshold) + 1.0, 1.0)

    def y_of(v: np.ndarray) -> np.ndarray:
        level = np.clip((np.log10(np.maximum(v, 1.0)) - low) / (high - low), 0, 1)
        return (h - 4 - level * (STAT_PANEL_PX - 8)).astype(np.int32)

    ty = int(y_of(np.array([threshold]))[0])
    cv2.line(canvas, (0, ty), (w - 1, ty), (255, 80, 80), 1)
    xs = np.linspace(0, w - 1, STAT_HISTORY).astype(np.int32)[-len(values):]
    points = np.column_stack([xs, y_of(values)]).reshape(-1, 1, 2)
    cv2.polylines(canvas, [points], False, (120, 220, 255), 1, cv2.LINE_AA)
    cv2.putText(canvas, f"log L {values[-1]:.0f} / b {threshold:g}", (6, top + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)


def thumbnail(image: np.ndarray, box: np.ndarray, mask: np.ndarray | None = None, *, size: int = 160) -> np.ndarray:
    """A square crop around ``box`` (twice its size), mask tinted, resized to ``size`` px.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
    box : ndarray, shape (4,)
    mask : ndarray, shape (H, W), bool, optional
    size : int

    Returns
    -------
    ndarray, shape (size, size, 3), uint8
    """
    canvas = np.ascontiguousarray(image, dtype=np.uint8).copy()
    if mask is not None:
        canvas[mask] = (MASK_ALPHA * np.array(NEW_COLOR) + (1 - MASK_ALPHA) * canvas[mask]).astype(np.uint8)
    x, y, w, h = (float(v) for v in box)
    side = max(w, h) * 2.0
    cx, cy = x + w / 2, y + h / 2
    H, W = canvas.shape[:2]
    x0, y0 = int(max(cx - side / 2, 0)), int(max(cy - side / 2, 0))
    x1, y1 = int(min(cx + side / 2, W)), int(min(cy + side / 2, H))
    crop = canvas[y0:max(y1, y0 + 1), x0:max(x1, x0 + 1)]
    cv2.rectangle(crop, (int(x - x0), int(y - y0)), (int(x - x0 + w), int(y - y0 + h)), NEW_COLOR, 1)
    return cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA)
