"""Flow error measures, consistency, and the Middlebury colour coding (Baker et al., "A
database and evaluation methodology for optical flow", IJCV 2011)."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["angular_error", "check_flow", "endpoint_error", "flow_to_colour", "forward_backward_error"]


def check_flow(flow: np.ndarray, name: str = "flow") -> np.ndarray:
    """``flow`` as a float32 (H, W, 2) array; ValueError otherwise."""
    flow = np.asarray(flow)
    if flow.ndim != 3 or flow.shape[2] != 2 or flow.shape[0] == 0 or flow.shape[1] == 0:
        raise ValueError(f"{name} must have shape (H, W, 2); got {flow.shape}")
    return flow.astype(np.float32, copy=False)


def _valid(flow: np.ndarray, truth: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    if flow.shape != truth.shape:
        raise ValueError(f"flow and truth must have the same shape; got {flow.shape} and {truth.shape}")
    valid = np.isfinite(flow).all(axis=2) & np.isfinite(truth).all(axis=2)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != flow.shape[:2]:
            raise ValueError(f"mask must have shape {flow.shape[:2]}; got {mask.shape}")
        valid &= mask
    return valid


def endpoint_error(flow: np.ndarray, truth: np.ndarray, *, mask: np.ndarray | None = None) -> float:
    """Mean ``||flow - truth||`` over pixels where both are known (and ``mask`` is True).

    Examples
    --------
    >>> truth = np.zeros((2, 2, 2), np.float32)
    >>> endpoint_error(truth + [3.0, 4.0], truth)
    5.0
    """
    flow, truth = check_flow(flow), check_flow(truth, "truth")
    valid = _valid(flow, truth, mask)
    if not valid.any():
        raise ValueError("no pixel has both a known flow and a known truth")
    return float(np.linalg.norm(flow[valid] - truth[valid], axis=1).mean())


def angular_error(flow: np.ndarray, truth: np.ndarray, *, mask: np.ndarray | None = None) -> float:
    """Mean angle (degrees) between ``(u, v, 1)`` and ``(u_gt, v_gt, 1)`` (Barron et al. 1994)."""
    flow, truth = check_flow(flow), check_flow(truth, "truth")
    valid = _valid(flow, truth, mask)
    if not valid.any():
        raise ValueError("no pixel has both a known flow and a known truth")
    f, g = flow[valid].astype(np.float64), truth[valid].astype(np.float64)
    cosine = (f * g).sum(axis=1) + 1.0
    cosine /= np.sqrt((f * f).sum(axis=1) + 1.0) * np.sqrt((g * g).sum(axis=1) + 1.0)
    return float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))).mean())


def forward_backward_error(flow01: np.ndarray, flow10: np.ndarray) -> np.ndarray:
    """``||f01(x) + f10(x + f01(x))||`` per pixel, shape (H, W); NaN where x + f01(x) leaves
    the image. Large values flag occlusions and wrong flow."""
    flow01, flow10 = check_flow(flow01, "flow01"), check_flow(flow10, "flow10")
    if flow01.shape != flow10.shape:
        raise ValueError(f"flow01 and flow10 must have the same shape; got {flow01.shape} and {flow10.shape}")
    h, w = flow01.shape[:2]
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    mx, my = xs + flow01[..., 0], ys + flow01[..., 1]
    back = cv2.remap(flow10, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    error = np.linalg.norm(flow01 + back, axis=2)
    error[(mx < 0) | (mx > w - 1) | (my < 0) | (my > h - 1)] = np.nan
    return error


def _color_wheel() -> np.ndarray:
    """The Middlebury colour wheel: 55 hues through red, yellow, green, cyan, blue, magenta."""
    segments = [(15, (255, 0, 0), (255, 255, 0)), (6, (255, 255, 0), (0, 255, 0)), (4, (0, 255, 0), (0, 255, 255)),
                (11, (0, 255, 255), (0, 0, 255)), (13, (0, 0, 255), (255, 0, 255)), (6, (255, 0, 255), (255, 0, 0))]
    rows = []
    for n, start, end in segments:
        t = np.arange(n)[:, None] / n
        rows.append((1 - t) * np.array(start) + t * np.array(end))
    return np.concatenate(rows) / 255.0


_WHEEL = _color_wheel()


def flow_to_colour(flow: np.ndarray, *, max_motion: float | None = None) -> np.ndarray:
    """Middlebury colour coding: hue = direction, saturation = magnitude (white = still).

    Parameters
    ----------
    flow : ndarray, shape (H, W, 2)
    max_motion : float, optional
        Magnitude shown fully saturated (default: the largest in ``flow``).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8 RGB; unknown flow is black.
    """
    flow = check_flow(flow)
    known = np.isfinite(flow).all(axis=2)
    u, v = np.where(known, flow[..., 0], 0.0), np.where(known, flow[..., 1], 0.0)
    magnitude = np.hypot(u, v)
    scale = max_motion if max_motion is not None else float(magnitude.max())
    if scale <= 0:
        scale = 1.0
    radius = np.minimum(magnitude / scale, 1.0)
    angle = np.arctan2(-v, -u) / np.pi  # in [-1, 1]
    position = (angle + 1) / 2 * (len(_WHEEL) - 1)
    k0 = np.floor(position).astype(int)
    k1 = (k0 + 1) % len(_WHEEL)
    t = (position - k0)[..., None]
    color = (1 - t) * _WHEEL[k0] + t * _WHEEL[k1]
    color = 1 - radius[..., None] * (1 - color)
    out = np.round(255 * color).astype(np.uint8)
    out[~known] = 0
    return out
