"""Writing a rendered scene to a folder that :func:`kinetrack.datasets.read_synthetic` reads."""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from pathlib import Path

from kinetrack._files import atomic_path
from kinetrack.datasets import write_flo, write_mot
from kinetrack.datasets._synthetic import FLOW_PATTERN, FRAME_PATTERN, TRUTH_FORMAT, TRUTH_VERSION
from kinetrack.synth._render import SyntheticVideo
from kinetrack.video import VideoWriter, write_image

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
    folder = Path(folder)
    truth = video.truth
    n = truth.n_frames
    writer = VideoWriter(folder / "video.mp4", fps=video.config.fps) if mp4 else None
    try:
        for t in range(n):
            image = video.frames[t]
            write_image(folder / "frames" / FRAME_PATTERN.format(t), image)
            write_image(folder / "masks" / FRAME_PATTERN.format(t), truth.labels(t))
            if flow and t < n - 1:
                write_flo(folder / "flow" / FLOW_PATTERN.format(t), truth.flow(t))
            if writer is not None:
                writer.write(image)
            if progress is not None:
                progress(t + 1, n)
    finally:
        if writer is not None:
            writer.close()
    write_mot(folder / "gt" / "gt.txt", truth.to_mot())
    meta = {
        "format": TRUTH_FORMAT,
        "version": TRUTH_VERSION,
        "config": dataclasses.asdict(video.config),
        "seed": video.seed,
        "fps": video.config.fps,
        "truth": truth.to_json(),
    }
    with atomic_path(folder / "truth.json") as tmp:
        tmp.write_text(json.dumps(meta))
    return folder
