"""Stabilisation: every frame warped into a reference plane (the first frame's, re-anchored
where the chain degenerates) by the chained background homographies, and the threshold that
gives a target false-alarm rate on a null scene."""

from __future__ import annotations

import dataclasses
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from kinetrack.detection import estimate_background
from kinetrack.detection import threshold_for_false_alarm_rate as detection_threshold
from kinetrack.flow import dense
from kinetrack.image import to_gray
from kinetrack.pipeline._config import PipelineConfig
from kinetrack.video import CorruptFrameWarning, VideoWriter, open_video

__all__ = ["Anchor", "PlaneChain", "StabilizationResult", "stabilize", "threshold_for_false_alarm_rate"]

NULL_FRAMES = 150  # frames of the null scene that calibrates a false-alarm rate (the detection function's default)
MIN_DEPTH_RATIO = 0.2  # the view's corners, in the plane, have homogeneous w within this factor of each other
MAX_AREA_RATIO = 16.0  # the view, in the plane, is at most this many times larger or smaller than the frame
MAX_EXTENT = 32.0  # and lies within this many frame sizes of the anchor's view


@dataclass(frozen=True, kw_only=True)
class Anchor:
    """A frame whose image plane became the reference plane of a :class:`PlaneChain`.

    Attributes
    ----------
    frame : int
        The frame's index.
    reason : str
        ``"start"`` for the first frame; otherwise why the chain into the previous plane was
        given up (``"horizon"``, ``"area"``, ``"extent"``, ``"not finite"``, or the caller's
        reason, e.g. ``"scene change"``).
    """

    frame: int
    reason: str


class PlaneChain:
    """The chained background homography ``H_{a->t}`` from a reference plane (the image plane
    of an anchor frame a) into the current frame t, re-anchored when it degenerates.

    ``H_{a->t} = H_{t-1->t} H_{a->t-1}`` (REFERENCE.md sec. 2). Chained over a turn, a long pan
    or a cut, the product sends the view towards the plane's horizon: its corners' homogeneous
    ``w`` change sign or nearly vanish, their images go to infinity, and anything that lives on
    the plane (a map, a stabilised video) becomes unbounded. Each step checks the view's
    corners in the reference plane and, when they are behind or near its horizon (the ``w`` of
    the corners differ by more than a factor 1 / MIN_DEPTH_RATIO or change sign), the view's
    area changed by more than MAX_AREA_RATIO, or it left a region MAX_EXTENT frame sizes
    around the anchor's view, the current frame becomes the new anchor: ``H`` restarts at the
    identity and :attr:`anchors` records where and why. As ``w`` is affine over the image,
    bounded corners bound every point of the view.

    Parameters
    ----------
    size : (int, int)
        Frame width and height.
    first : int
        Index of the first frame (the first anchor).

    Examples
    --------
    >>> chain = PlaneChain((640, 480))
    >>> shift = np.array([[1.0, 0, 5], [0, 1, 0], [0, 0, 1]])
    >>> chain.update(shift, 1)
    False
    >>> float(chain.H[0, 2])
    5.0
    >>> tilt = np.array([[1.0, 0, 0], [0, 1, 0], [0.01, 0, 1]])  # the horizon crosses the view
    >>> chain.update(tilt, 2), chain.anchors[-1]
    (True, Anchor(frame=2, reason='horizon'))
    """

    def __init__(self, size: tuple[int, int], first: int = 0) -> None:
        w, h = size
        if not (w >= 1 and h >= 1):
            raise ValueError(f"size must be (width, height) of at least 1 px; got {size!r}")
        self.size = (int(w), int(h))
        self._corners = np.array([[0.0, 0.0, 1.0], [w - 1.0, 0.0, 1.0], [w - 1.0, h - 1.0, 1.0], [0.0, h - 1.0, 1.0]]).T
        self.H = np.eye(3)
        """``H_{a->t}``, float64 (3, 3), ``H[2, 2] == 1``."""
        self.anchors: list[Anchor] = [Anchor(frame=int(first), reason="start")]
        """Every anchor so far, the first frame's included."""

    @property
    def anchor(self) -> int:
        """Index of the current anchor frame."""
        return self.anchors[-1].frame

    def reanchor(self, frame: int, reason: str) -> None:
        """Make ``frame`` the reference plane (a cut, a failed fit: the chain is broken)."""
        self.H = np.eye(3)
        self.anchors.append(Anchor(frame=int(frame), reason=reason))

    def update(self, step: np.ndarray, frame: int) -> bool:
        """Chain ``step`` (``H_{t-1->t}``) for ``frame`` t; True when the chain degenerated
        and ``frame`` became the new anchor.

        Returns
        -------
        bool
            True when the chain degenerated and was re-anchored on this frame.
        """
        H = np.asarray(step, dtype=np.float64) @ self.H
        reason = self._degenerate(H)
        if reason is not None:
            self.reanchor(frame, reason)
            return True
        self.H = H / H[2, 2]
        return False

    def to_plane(self, points: np.ndarray) -> np.ndarray:
        """``points`` (N, 2) of the current frame in the reference plane (N, 2)."""
        return cv2.perspectiveTransform(np.asarray(points, np.float64).reshape(-1, 1, 2), np.linalg.inv(self.H)).reshape(-1, 2)

    def _degenerate(self, H: np.ndarray) -> str | None:
        if not np.isfinite(H).all() or abs(H[2, 2]) < 1e-12:
            return "not finite"
        try:
            back = np.linalg.inv(H / H[2, 2]) @ self._corners  # the view's corners in the plane
        except np.linalg.LinAlgError:
            return "not finite"
        depth = back[2]
        if not (np.all(depth > 0) or np.all(depth < 0)) or np.abs(depth).min() < MIN_DEPTH_RATIO * np.abs(depth).max():
            return "horizon"
        xy = back[:2] / depth
        x, y = xy
        area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))  # shoelace
        w, h = self.size
        if not (w * h / MAX_AREA_RATIO <= area <= w * h * MAX_AREA_RATIO):
            return "area"
        if np.abs(x - w / 2).max() > MAX_EXTENT * w or np.abs(y - h / 2).max() > MAX_EXTENT * h:
            return "extent"
        return None


@dataclass(frozen=True, kw_only=True, eq=False)
class StabilizationResult:
    """Attributes
    ----------
    path : Path
        The stabilised video.
    homographies : ndarray, shape (T, 3, 3)
        Chain from the anchor frame into each frame (the inverse warps each frame into its
        anchor; :class:`PlaneChain`).
    fitted : ndarray, shape (T,), bool
        Whether the background fit into each frame succeeded (frame 0: True); a failed fit
        repeats the previous frame's chain. (Before #20 this array was ``ok``.)
    anchors : list of Anchor
        The reference planes: frame 0, then each frame where the chain degenerated.
    ok : bool
        Whether every frame's fit succeeded (the video is written either way).
    reason : str
        Why not ``ok`` ("" when it is): how many frames kept the previous frame's warp, and the
        first of them.
    """

    path: Path
    homographies: np.ndarray
    fitted: np.ndarray
    anchors: list[Anchor] = dataclasses.field(default_factory=list)

    @property
    def ok(self) -> bool:
        return bool(self.fitted.all())

    @property
    def reason(self) -> str:
        failed = np.flatnonzero(~self.fitted)
        if not len(failed):
            return ""
        return f"{len(failed)} of {len(self.fitted)} frames without a background fit kept the previous warp (the first: frame {int(failed[0])})"


def stabilize(source: Any, out: str | os.PathLike[str], *, flow_method: str = "fast", max_frames: int | None = None, progress: Any = None) -> StabilizationResult:
    """Write ``source`` warped into its first frame (REFERENCE.md sec. 2: the background
    homography from dense flow, chained ``H_{0->t} = H_{t-1->t} H_{0->t-1}``), or into the
    frame the chain was last re-anchored at where it degenerated (:class:`PlaneChain`; a turn,
    a long pan).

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
        previous, chain = None, None
        size = video.size
        for frame in video:
            if max_frames is not None and len(chains) >= max_frames:
                break
            gray = to_gray(frame.image)
            if gray.shape[::-1] != size:
                raise ValueError(f"frame {frame.index} is {gray.shape[1]}x{gray.shape[0]}; the video's frames are {size[0]}x{size[1]}")
            ok = True
            if chain is None:
                chain = PlaneChain(size, frame.index)
            else:
                background = estimate_background(previous, dense(previous, gray, method=flow_method))
                ok = background.ok
                chain.update(background.H, frame.index)
            previous = gray
            chains.append(chain.H.copy())
            oks.append(ok)
            writer.write(cv2.warpPerspective(frame.image, np.linalg.inv(chain.H), size, flags=cv2.INTER_LINEAR))
            if progress is not None:
                progress(len(chains), total)
    if not chains:
        raise ValueError(f"{video.description} delivered no frames (empty or unreadable video)")
    return StabilizationResult(path=Path(out), homographies=np.array(chains), fitted=np.array(oks, bool), anchors=list(chain.anchors))


def threshold_for_false_alarm_rate(far: float, *, size: tuple[int, int], config: PipelineConfig | None = None, camera: str = "shake", frames: int = NULL_FRAMES, rng: int = 0) -> float:
    """Deprecated home of :func:`kinetrack.detection.threshold_for_false_alarm_rate` (it
    calibrates the detector; ``config`` may be a :class:`PipelineConfig`, whose detector
    settings are used, as before)."""
    warnings.warn(
        "kinetrack.pipeline.threshold_for_false_alarm_rate is deprecated: use kinetrack.detection.threshold_for_false_alarm_rate "
        "(config=PipelineConfig.detector); the old name goes in the next release",
        DeprecationWarning,
        stacklevel=2,
    )
    detector = None if config is None else (config.detector if isinstance(config, PipelineConfig) else config)
    return detection_threshold(far, size=size, config=detector, camera=camera, frames=frames, rng=rng)
