"""Stabilisation: every frame warped into the first one by the chained background
homographies, and the threshold that gives a target false-alarm rate on a null scene."""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from kinetrack import synth
from kinetrack.detection import MinimumDelayDetector, estimate_background
from kinetrack.flow import dense
from kinetrack.image import to_gray
from kinetrack.pipeline._config import PipelineConfig
from kinetrack.video import CorruptFrameWarning, VideoWriter, open_video

__all__ = ["StabilizationResult", "stabilize", "threshold_for_false_alarm_rate"]

NULL_FRAMES = 150  # frames of the null scene that calibrates a false-alarm rate
TAIL_FRACTION = 0.1  # the largest 10 % of null statistics fit the exponential tail


@dataclass(frozen=True, kw_only=True, eq=False)
class StabilizationResult:
    """Attributes
    ----------
    path : Path
        The stabilised video.
    homographies : ndarray, shape (T, 3, 3)
        Chain from frame 0 into each frame (the inverse warps each frame into frame 0).
    ok : ndarray, shape (T,), bool
        Whether the background fit into each frame succeeded (frame 0: True); a failed fit
        repeats the previous frame's chain.
    """

    path: Path
    homographies: np.ndarray
    ok: np.ndarray


def stabilize(source: Any, out: str | os.PathLike[str], *, flow_method: str = "fast", max_frames: int | None = None, progress: Any = None) -> StabilizationResult:
    """Write ``source`` warped into its first frame (REFERENCE.md sec. 2: the background
    homography from dense flow, chained ``H_{0->t} = H_{t-1->t} H_{0->t-1}``).

    Parameters
    ----------
    source : anything :func:`kinetrack.video.open_video` opens
    out : path-like
        Video file (``.mp4``), written atomically.
    flow_method : str
        Of :func:`kinetrack.flow.dense`.
    max_frames : int, optional
    progress : callable, optional
        Receives ``(frames done, total or None)``.

    Returns
    -------
    StabilizationResult
    """
    chains, oks = [], []
    with open_video(source) as video, VideoWriter(out, fps=video.fps) as writer, warnings.catch_warnings():
        warnings.simplefilter("ignore", CorruptFrameWarning)
        total = min(filter(None, (video.frame_count, max_frames)), default=None)
        previous, chain = None, np.eye(3)
        size = video.size
        for frame in video:
            if max_frames is not None and len(chains) >= max_frames:
                break
            gray = to_gray(frame.image)
            if gray.shape[::-1] != size:
                raise ValueError(f"frame {frame.index} is {gray.shape[1]}x{gray.shape[0]}; the video's frames are {size[0]}x{size[1]}")
            ok = True
            if previous is not None:
                background = estimate_background(previous, dense(previous, gray, method=flow_method))
                ok = background.ok
                chain = background.H @ chain
                chain /= chain[2, 2]
            previous = gray
            chains.append(chain.copy())
            oks.append(ok)
            writer.write(cv2.warpPerspective(frame.image, np.linalg.inv(chain), size, flags=cv2.INTER_LINEAR))
            if progress is not None:
                progress(len(chains), total)
    if not chains:
        raise ValueError(f"{video.description} delivered no frames (empty or unreadable video)")
    return StabilizationResult(path=Path(out), homographies=np.array(chains), ok=np.array(oks))


def threshold_for_false_alarm_rate(far: float, *, size: tuple[int, int], config: PipelineConfig | None = None, camera: str = "shake", frames: int = NULL_FRAMES, rng: int = 0) -> float:
    """The detector threshold b at which a scene with nothing moving gives at most ``far``
    false declarations per frame.

    The detector (its other settings unchanged, the threshold out of reach) runs on a synthetic
    null scene of the given size and camera motion: textured ground, no objects, sensor noise.
    Its per-frame statistic (the largest candidate log Lambda) has an empirical ``1 - far``
    quantile; below the resolution of the run, the largest ``TAIL_FRACTION`` of values are
    extrapolated with an exponential tail (peaks-over-threshold). Evidence is never spent on a
    declaration here, so the estimate errs on the side of a higher threshold.

    Parameters
    ----------
    far : float
        False declarations per frame, in (0, 1).
    size : (int, int)
        Frame size of the video the threshold is for.
    config : PipelineConfig, optional
        Its detector settings are used.
    camera : str
        Camera motion of the null scene (hand-held by default).
    frames : int
    rng : int

    Returns
    -------
    float
    """
    if not (isinstance(far, (int, float)) and 0 < far < 1):
        raise ValueError(f"far must be a false-alarm rate per frame in (0, 1); got {far!r}")
    detector_config = (config or PipelineConfig()).detector
    detector = MinimumDelayDetector(dataclasses.replace(detector_config, threshold=1e300))
    scene = synth.render(synth.SceneConfig(size=size, n_frames=frames, camera=camera, n_objects=0, rng=rng))
    statistics = np.array([detector.update(image).max_log_likelihood_ratio for image in scene.frames][1:])
    quantile = float(np.quantile(statistics, 1 - TAIL_FRACTION))
    if far >= TAIL_FRACTION:
        return max(float(np.quantile(statistics, 1 - far)), 1.0)
    excess = statistics[statistics > quantile] - quantile
    scale = float(excess.mean()) if excess.size else 0.0
    return max(quantile + scale * np.log(TAIL_FRACTION / far), 1.0)
