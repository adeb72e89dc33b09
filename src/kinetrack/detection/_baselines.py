"""Baselines with the detector's interface, for honest comparison (REFERENCE.md sec. 5):
stabilised frame differencing and OpenCV's MOG2 on stabilised frames, each with k-frame
persistence. They share the minimum-delay detector's background motion, border handling,
regions and object following; only the evidence differs (a foreground mask that must persist
k frames, instead of accumulated residual log-likelihood ratios)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from kinetrack.detection._background import estimate_background
from kinetrack.detection._detector import Declaration, DetectorState, flow_options
from kinetrack.detection._regions import (
    BORDER_MARGIN_PX,
    FollowedObject,
    candidate_regions,
    extend_to_border,
    follow_objects,
    reported_boxes,
)
from kinetrack.flow import dense
from kinetrack.image import check_image, to_gray

__all__ = ["BaselineConfig", "FrameDifferenceDetector", "Mog2Detector"]

MAD_TO_SIGMA = 1.4826
MIN_DIFFERENCE = 4.0 / 255.0  # grey levels below which a difference is never foreground
CLOSE_PX = 9  # foreground fragments of one object (edges, texture) are joined by a closing this wide


def _clean(foreground: np.ndarray) -> np.ndarray:
    """Open 3x3 (speckle), then close CLOSE_PX (join an object's fragments)."""
    mask = cv2.morphologyEx(foreground.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((CLOSE_PX, CLOSE_PX), np.uint8)).astype(bool)


@dataclass(frozen=True, kw_only=True)
class BaselineConfig:
    """Settings of the baselines.

    Parameters
    ----------
    persistence : int
        k: a pixel is evidence when it has been foreground in k consecutive frames (along the
        background warps); a region of such pixels is declared at once. The baselines' knob,
        as b is the detector's.
    k_sigma : float
        Frame differencing: foreground where the stabilised difference exceeds this many robust
        standard deviations of the frame's differences.
    history, var_threshold : int, float
        MOG2's history length and Mahalanobis threshold (OpenCV's defaults: 500, 16).
    min_area : int
    flow_method : str
        For the background homography (the same as the detector's).
    """

    persistence: int = 3
    k_sigma: float = 3.0
    history: int = 500
    var_threshold: float = 16.0
    min_area: int = 30
    flow_method: str = "fast"

    def __post_init__(self) -> None:
        if not (isinstance(self.persistence, int) and self.persistence >= 1):
            raise ValueError(f"persistence must be a positive int; got {self.persistence!r}")
        if not self.k_sigma > 0:
            raise ValueError(f"k_sigma must be positive; got {self.k_sigma!r}")
        if not (isinstance(self.min_area, int) and self.min_area >= 1):
            raise ValueError(f"min_area must be a positive int; got {self.min_area!r}")


class _PersistenceDetector:
    """Shared loop: background motion, a foreground mask per frame, persistence, regions."""

    def __init__(self, config: BaselineConfig | None = None) -> None:
        self.config = BaselineConfig() if config is None else config
        self._frame = -1
        self._previous: np.ndarray | None = None
        self._count: np.ndarray | None = None
        self._objects: list[FollowedObject] = []
        self._size: tuple[int, int] | None = None
        self._flow_options: dict[str, int] = {}  # of :func:`kinetrack.flow.dense` at the frames' width (:func:`flow_options`)

    def _foreground(self, gray: np.ndarray, image: np.ndarray, H: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def update(self, frame: np.ndarray, *, elapsed: int = 1) -> DetectorState:
        """Process the next frame (as :meth:`MinimumDelayDetector.update`, ``elapsed`` too).

        Returns
        -------
        DetectorState
            As :meth:`MinimumDelayDetector.update`'s: the declarations of this frame and the
            followed objects' boxes (K, 4).
        """
        if isinstance(elapsed, bool) or not isinstance(elapsed, (int, np.integer)) or elapsed < 1:
            raise ValueError(f"elapsed must be an integer >= 1 (source frames since the previous one); got {elapsed!r}")
        image = check_image(frame, "frame")
        gray = to_gray(image)
        h, w = gray.shape
        if self._size is None:
            self._size = (w, h)
            self._flow_options = flow_options(self.config.flow_method, w)
        elif (w, h) != self._size:
            raise ValueError(f"frame must be {self._size[0]}x{self._size[1]} like the first; got {w}x{h}")
        self._frame = 0 if self._frame < 0 else self._frame + int(elapsed)
        config = self.config
        if self._previous is None:
            self._previous = gray
            self._count = np.zeros((h, w), np.float32)
            self._start(image)
            return DetectorState(frame=self._frame, background=None, candidates=0, max_log_likelihood_ratio=0.0)
        flow = dense(self._previous, gray, method=config.flow_method, **self._flow_options)
        background = estimate_background(self._previous, flow)
        foreground = self._foreground(gray, image, background.H)
        m = BORDER_MARGIN_PX
        foreground[:m], foreground[-m:], foreground[:, :m], foreground[:, -m:] = False, False, False, False
        self._previous = gray
        carried = cv2.warpPerspective(self._count, background.H, (w, h), flags=cv2.INTER_NEAREST)
        count = np.where(foreground, carried + 1, 0).astype(np.float32)
        self._objects, declared, inside = follow_objects(self._objects, flow, foreground, config.min_area)
        count[declared] = 0
        self._count = count
        declarations, best, candidates = [], 0.0, 0
        for x0, y0, x1, y1, region in candidate_regions(count >= config.persistence, declared, inside, config.min_area, count):
            candidates += 1
            persisted = float(count[y0:y1, x0:x1][region].mean())
            best = max(best, persisted)
            obj = FollowedObject.tight(region, x0, y0)
            obj.shift = np.zeros(2)  # the mask is already in frame t
            full = np.zeros((h, w), bool)
            obj.paste(full)
            declarations.append(Declaration(frame=self._frame, change_frame=self._frame - config.persistence + 1, box=extend_to_border(obj.box(1), (w, h)), mask=full, log_likelihood_ratio=persisted))
            self._objects.append(obj)
            count[y0:y1, x0:x1][region] = 0
        objects = reported_boxes(self._objects, 1, (w, h))
        return DetectorState(frame=self._frame, background=background, candidates=candidates, max_log_likelihood_ratio=best, declarations=declarations, objects=objects)

    def _start(self, image: np.ndarray) -> None:
        pass


class FrameDifferenceDetector(_PersistenceDetector):
    """Stabilised frame differencing with k-frame persistence.

    Foreground: ``|I_t - I_{t-1}(H^-1 x)| > k_sigma * 1.4826 * MAD`` (the previous frame warped
    into this one by the background homography), opened 3x3 and closed ``CLOSE_PX`` wide.

    Examples
    --------
    >>> from kinetrack.synth import SceneConfig, render
    >>> video = render(SceneConfig(size=(160, 120), n_frames=12, n_objects=1, start_frames=(3,), rng=1))
    >>> detector = FrameDifferenceDetector()
    >>> frames = [d.frame for image in video.frames for d in detector.update(image).declarations]
    >>> 3 < frames[0] <= 3 + 2 + detector.config.persistence
    True
    """

    def _foreground(self, gray: np.ndarray, image: np.ndarray, H: np.ndarray) -> np.ndarray:
        h, w = gray.shape
        warped = cv2.warpPerspective(self._previous, H, (w, h), flags=cv2.INTER_LINEAR, borderValue=np.nan)
        difference = np.abs(gray - warped)
        valid = np.isfinite(difference)
        sigma = MAD_TO_SIGMA * float(np.median(difference[valid])) if valid.any() else 0.0
        return _clean(valid & (np.nan_to_num(difference) > max(self.config.k_sigma * sigma, MIN_DIFFERENCE)))


class Mog2Detector(_PersistenceDetector):
    """OpenCV's MOG2 background subtractor (Zivkovic 2004) on stabilised frames, with k-frame
    persistence.

    Each frame is warped into frame 0 by the chained background homographies, given to MOG2,
    and its foreground (shadows excluded) warped back. Parts of the view never seen in frame 0's
    plane are outside MOG2's canvas and never foreground.
    """

    def _start(self, image: np.ndarray) -> None:
        self._chain = np.eye(3)
        self._mog = cv2.createBackgroundSubtractorMOG2(history=self.config.history, varThreshold=self.config.var_threshold, detectShadows=True)
        self._mog.apply(cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR))

    def _foreground(self, gray: np.ndarray, image: np.ndarray, H: np.ndarray) -> np.ndarray:
        h, w = gray.shape
        self._chain = H @ self._chain
        self._chain /= self._chain[2, 2]
        stable = cv2.warpPerspective(np.ascontiguousarray(image), np.linalg.inv(self._chain), (w, h), flags=cv2.INTER_LINEAR)
        mask = self._mog.apply(cv2.cvtColor(stable, cv2.COLOR_RGB2BGR))
        back = cv2.warpPerspective(mask, self._chain, (w, h), flags=cv2.INTER_NEAREST)
        return _clean(back == 255)
