"""Threshold calibration of the minimum-delay detector on a synthetic null scene."""

from __future__ import annotations

import dataclasses

import numpy as np

from kinetrack import synth
from kinetrack.detection._detector import DetectorConfig, MinimumDelayDetector

__all__ = ["threshold_for_false_alarm_rate"]

NULL_FRAMES = 150  # frames of the null scene that calibrates a false-alarm rate
TAIL_FRACTION = 0.1  # the largest 10 % of null statistics fit the exponential tail


def threshold_for_false_alarm_rate(far: float, *, size: tuple[int, int], config: DetectorConfig | None = None, camera: str = "shake", frames: int = NULL_FRAMES, rng: int = 0) -> float:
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
    config : DetectorConfig, optional
        The detector's other settings (default: the defaults).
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
    if config is not None and not isinstance(config, DetectorConfig):
        raise TypeError(f"config must be a DetectorConfig; got {type(config).__name__}")
    detector = MinimumDelayDetector(dataclasses.replace(config or DetectorConfig(), threshold=1e300))
    scene = synth.render(synth.SceneConfig(size=size, n_frames=frames, camera=camera, n_objects=0, rng=rng))
    statistics = np.array([detector.update(image).max_log_likelihood_ratio for image in scene.frames][1:])
    quantile = float(np.quantile(statistics, 1 - TAIL_FRACTION))
    if far >= TAIL_FRACTION:
        return max(float(np.quantile(statistics, 1 - far)), 1.0)
    excess = statistics[statistics > quantile] - quantile
    scale = float(excess.mean()) if excess.size else 0.0
    return max(quantile + scale * np.log(TAIL_FRACTION / far), 1.0)
