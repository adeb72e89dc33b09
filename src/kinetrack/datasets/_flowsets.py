"""Optical-flow benchmark pairs: Middlebury (``frame10.png``, ``frame11.png``, ``flow10.flo``)
and MPI-Sintel (``frame_%04d.png``, ``gt/frame_%04d.flo``, ``gt/invalid``, ``gt/occlusions``)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinetrack.datasets._flo import read_flo
from kinetrack.video import read_image

__all__ = ["FlowPair", "read_middlebury", "read_sintel"]


@dataclass(frozen=True, kw_only=True, eq=False)
class FlowPair:
    """Two frames and the true flow from the first to the second.

    Attributes
    ----------
    image0, image1 : ndarray, shape (H, W, 3), uint8
    flow : ndarray, shape (H, W, 2), float32
        NaN where unknown.
    valid : ndarray, shape (H, W), bool
        Pixels to score (known flow, not marked invalid).
    occluded : ndarray, shape (H, W), bool
        Pixels occluded in the second frame (all False when the dataset does not say).
    """

    image0: np.ndarray
    image1: np.ndarray
    flow: np.ndarray
    valid: np.ndarray
    occluded: np.ndarray


def _need(path: Path) -> Path:
    if not path.is_file():
        raise FileNotFoundError(f"flow pair file missing: {path}")
    return path


def read_middlebury(folder: str | os.PathLike[str]) -> FlowPair:
    """Read a Middlebury "other" sequence folder with ground truth (e.g. ``Grove3``)."""
    folder = Path(folder)
    flow = read_flo(_need(folder / "flow10.flo"))
    valid = np.isfinite(flow).all(axis=2)
    return FlowPair(image0=read_image(_need(folder / "frame10.png")), image1=read_image(_need(folder / "frame11.png")), flow=flow, valid=valid, occluded=np.zeros_like(valid))


def read_sintel(folder: str | os.PathLike[str], frame: int) -> FlowPair:
    """Read frames ``frame`` and ``frame + 1`` of an MPI-Sintel scene folder and its truth."""
    folder = Path(folder)
    name = f"frame_{frame:04d}"
    flow = read_flo(_need(folder / "gt" / f"{name}.flo"))
    valid = np.isfinite(flow).all(axis=2)
    invalid = folder / "gt" / "invalid" / f"{name}.png"
    if invalid.is_file():
        valid &= read_image(invalid, colour=False) == 0
    occlusions = folder / "gt" / "occlusions" / f"{name}.png"
    occluded = read_image(occlusions, colour=False) > 0 if occlusions.is_file() else np.zeros_like(valid)
    return FlowPair(
        image0=read_image(_need(folder / f"{name}.png")),
        image1=read_image(_need(folder / f"frame_{frame + 1:04d}.png")),
        flow=flow,
        valid=valid,
        occluded=occluded,
    )
