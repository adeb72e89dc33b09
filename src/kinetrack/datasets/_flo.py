"""Middlebury ``.flo`` optical-flow files (Baker et al., "A Database and Evaluation
Methodology for Optical Flow", IJCV 2011, appendix)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from kinetrack._files import atomic_path

__all__ = ["read_flo", "write_flo"]

FLO_TAG = np.float32(202021.25)  # the bytes "PIEH" read as a little-endian float32
FLO_UNKNOWN = np.float32(1e10)
FLO_UNKNOWN_THRESHOLD = 1e9  # |component| above this means "unknown" (Middlebury)
_MAX_SIDE = 1 << 16


def read_flo(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a ``.flo`` file.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    ndarray, shape (H, W, 2), float32
        ``flow[..., 0] = dx``, ``flow[..., 1] = dy``; unknown vectors (either component above
        1e9 in magnitude) are NaN in both components.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If the tag, the size or the length is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"flow file not found: {path}")
    data = path.read_bytes()
    if len(data) < 12:
        raise ValueError(f"{path} is too short to be a .flo file ({len(data)} bytes)")
    tag = np.frombuffer(data, "<f4", 1, 0)[0]
    if tag != FLO_TAG:
        raise ValueError(f"{path} is not a .flo file: tag {tag!r}, expected {FLO_TAG}")
    width, height = (int(v) for v in np.frombuffer(data, "<i4", 2, 4))
    if not (0 < width < _MAX_SIDE and 0 < height < _MAX_SIDE):
        raise ValueError(f"{path}: implausible size {width}x{height}")
    expected = 12 + 8 * width * height
    if len(data) != expected:
        raise ValueError(f"{path}: {len(data)} bytes, expected {expected} for {width}x{height}")
    flow = np.frombuffer(data, "<f4", 2 * width * height, 12).reshape(height, width, 2).astype(np.float32)
    unknown = (np.abs(flow) > FLO_UNKNOWN_THRESHOLD).any(axis=2) | ~np.isfinite(flow).all(axis=2)
    flow[unknown] = np.nan
    return flow


def write_flo(path: str | os.PathLike[str], flow: np.ndarray) -> Path:
    """Write ``flow`` (shape (H, W, 2)) as a ``.flo`` file, atomically; NaN becomes 1e10.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "f.flo"
    >>> flow = np.zeros((2, 3, 2), np.float32); flow[0, 0] = np.nan
    >>> _ = write_flo(path, flow)
    >>> back = read_flo(path)
    >>> back.shape, bool(np.isnan(back[0, 0]).all()), float(back[1, 2, 0])
    ((2, 3, 2), True, 0.0)
    """
    flow = np.asarray(flow)
    if flow.ndim != 3 or flow.shape[2] != 2 or flow.shape[0] == 0 or flow.shape[1] == 0:
        raise ValueError(f"flow must have shape (H, W, 2); got {flow.shape}")
    out = flow.astype("<f4")
    out[~np.isfinite(out).all(axis=2)] = FLO_UNKNOWN
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as stream:
        stream.write(FLO_TAG.astype("<f4").tobytes())
        stream.write(np.array([flow.shape[1], flow.shape[0]], "<i4").tobytes())
        stream.write(out.tobytes())
    return path
