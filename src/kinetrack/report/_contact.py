"""A contact sheet: a grid of frames with their boxes drawn, to see a sequence at a glance."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np

from kinetrack.image import as_uint8, check_image

__all__ = ["contact_sheet"]

STILL_COLOR = (200, 200, 200)
MOVING_COLOR = (40, 230, 60)
TEXT_COLOR = (255, 255, 255)
GAP_PX = 4


def contact_sheet(
    frames: Sequence[np.ndarray],
    indices: Sequence[int],
    *,
    boxes: np.ndarray | None = None,
    ids: np.ndarray | None = None,
    moving: np.ndarray | None = None,
    columns: int = 4,
    scale: float = 0.5,
) -> np.ndarray:
    """Tile the frames at ``indices`` into one RGB image, boxes drawn.

    Parameters
    ----------
    frames : sequence of ndarray, shape (H, W, 3)
        Indexable frames (a lazy sequence is fine: only ``indices`` are read).
    indices : sequence of int
        Frames to show, in order.
    boxes : ndarray, shape (T, K, 4), optional
        ``(x, y, w, h)`` per frame and object; NaN rows are not drawn.
    ids : ndarray, shape (K,), optional
        Labels written next to the boxes (default 1..K).
    moving : ndarray, shape (T, K) of bool, optional
        Boxes of moving objects are drawn green, the others grey.
    columns : int
        Tiles per row.
    scale : float
        Each tile's size relative to the frame.

    Returns
    -------
    ndarray, shape (rows * (h + gap) - gap, columns * (w + gap) - gap, 3), uint8
    """
    if len(indices) == 0:
        raise ValueError("indices must name at least one frame")
    if columns < 1 or not 0 < scale <= 4:
        raise ValueError(f"columns must be >= 1 and scale in (0, 4]; got {columns}, {scale}")
    tiles = []
    for t in indices:
        frame = as_uint8(check_image(frames[t], f"frames[{t}]"))
        if frame.ndim == 2:
            frame = np.repeat(frame[..., None], 3, axis=2)
        tile = cv2.resize(frame, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        if boxes is not None:
            for k, box in enumerate(boxes[t]):
                if np.isnan(box).any():
                    continue
                x, y, w, h = (v * scale for v in box)
                color = MOVING_COLOR if moving is not None and moving[t, k] else STILL_COLOR
                cv2.rectangle(tile, (round(x), round(y)), (round(x + w), round(y + h)), color, 1, cv2.LINE_AA)
                label = str(int(ids[k])) if ids is not None else str(k + 1)
                cv2.putText(tile, label, (round(x), max(10, round(y) - 3)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, color, 1, cv2.LINE_AA)
        cv2.putText(tile, f"t={t}", (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, TEXT_COLOR, 1, cv2.LINE_AA)
        tiles.append(tile)
    h, w = tiles[0].shape[:2]
    rows = math.ceil(len(tiles) / columns)
    ncols = min(columns, len(tiles))
    sheet = np.zeros((rows * (h + GAP_PX) - GAP_PX, ncols * (w + GAP_PX) - GAP_PX, 3), np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * (h + GAP_PX) : r * (h + GAP_PX) + h, c * (w + GAP_PX) : c * (w + GAP_PX) + w] = tile
    return sheet
