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
    """Write a rendered scene with its ground truth.

    Parameters
    ----------
    video : SyntheticVideo
    folder : path-like
        Created if missing; see :mod:`kinetrack.datasets` for the layout (``frames/``,
        ``gt/gt.txt``, ``masks/``, ``flow/``, ``truth.json``, optional ``video.mp4``).
    mp4 : bool
        Also write the frames as ``video.mp4``.
    flow : bool
        Write the true flow fields (2.4 MB each at 640x480).
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame.

    Returns
    -------
    Path
        The folder. ``truth.json`` is written last, so a folder that has it is complete.
    """
    if not isinstance(video, SyntheticVideo):
        raise TypeError(f"video must be a SyntheticVideo (from kinetrack.synth.render); got {type(video).__name__}")
    return write_synthetic(folder, video.frames, video.truth, config=dataclasses.asdict(video.config), seed=video.seed, fps=video.config.fps, mp4=mp4, flow=flow, progress=progress)
