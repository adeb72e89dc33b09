"""Writing a rendered scene to a folder that :func:`kinetrack.datasets.read_synthetic` reads
(the format is :func:`kinetrack.datasets.write_synthetic`'s)."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path

from kinetrack.datasets import write_synthetic
from kinetrack.synth._render import SyntheticVideo

__all__ = ["save"]


def save(
    video: SyntheticVideo,
    folder: str | os.PathLike[str],
    *,
    mp4: bool = False,
    flow: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write a rendered scene with its ground truth (:func:`kinetrack.datasets.write_synthetic`:
    ``frames/``, ``masks/``, ``flow/``, ``gt/gt.txt``, ``truth.json`` last, optional
    ``video.mp4``), its settings and seed with it.

    Parameters
    ----------
    video : SyntheticVideo
    folder : path-like
    mp4, flow, progress
        As :func:`kinetrack.datasets.write_synthetic`.

    Returns
    -------
    Path
        The folder.
    """
    if not isinstance(video, SyntheticVideo):
        raise TypeError(f"video must be a SyntheticVideo (from kinetrack.synth.render); got {type(video).__name__}")
    return write_synthetic(folder, video.frames, video.truth, config=dataclasses.asdict(video.config), seed=video.seed, fps=video.config.fps, mp4=mp4, flow=flow, progress=progress)
