"""Public optical-flow functions: input checks and method dispatch."""

from __future__ import annotations

import numpy as np

from kinetrack.flow._dis import dis_flow
from kinetrack.flow._lk import TrackedPoints, lk_dense, lk_sparse
from kinetrack.flow._opencv import PRESETS, opencv_dis_flow
from kinetrack.flow._tvl1 import tvl1_flow
from kinetrack.image import to_gray

__all__ = ["METHODS", "dense", "dis", "lucas_kanade", "opencv_dis", "track_points", "tvl1"]


def _gray_pair(image0: np.ndarray, image1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both images as float32 luma in [0, 255], same shape, finite."""
    g0, g1 = to_gray(image0, "image0"), to_gray(image1, "image1")
    if g0.shape != g1.shape:
        raise ValueError(f"image0 and image1 must have the same size; got {g0.shape[::-1]} and {g1.shape[::-1]} (width, height)")
    for name, g in (("image0", g0), ("image1", g1)):
        if not np.isfinite(g).all():
            raise ValueError(f"{name} contains NaN or inf")
    if min(g0.shape) < 8:
        raise ValueError(f"images must be at least 8x8 pixels; got {g0.shape[1]}x{g0.shape[0]}")
    return g0 * np.float32(255.0), g1 * np.float32(255.0)


def dis(
    image0: np.ndarray,
    image1: np.ndarray,
    *,
    finest_scale: int = 2,
    patch_size: int = 8,
    patch_stride: int = 4,
    iterations: int = 16,
    refine_iterations: int = 2,
    smoothness: float = 0.1,
) -> np.ndarray:
    """Dense inverse search optical flow (Kroeger et al., ECCV 2016).

    Parameters
    ----------
    image0, image1 : ndarray, shape (H, W) or (H, W, 3)
        Gray or RGB, uint8 or float in [0, 1].
    finest_scale : int
        Pyramid level of the last estimate (2: a quarter of the resolution, then upsampled).
    patch_size, patch_stride : int
        Side of the square patches and spacing of the patch grid, px.
    iterations : int
        Inverse-compositional Gauss-Newton steps per patch.
    refine_iterations : int
        Fixed-point steps of the variational refinement per level (0: none).
    smoothness : float
        Weight of the robust smoothness term of the refinement.

    Returns
    -------
    ndarray, shape (H, W, 2), float32
        ``I1(x + flow(x)) ≈ I0(x)``.

    Notes
    -----
    The defaults follow OpenCV's DISOpticalFlow "FAST" preset (finest scale 2, patch 8,
    stride 4, 16 iterations); the refinement settings were chosen on the Middlebury Grove3 and
    Sintel alley_1/cave_2 pairs of ``benchmarks/flow.py``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> import cv2
    >>> image = cv2.GaussianBlur(rng.random((240, 320)).astype(np.float32), (0, 0), 2.0)
    >>> moved = np.roll(image, 2, axis=1)  # everything moves 2 px to the right
    >>> flow = dis(image, moved)
    >>> bool(np.abs(np.median(flow.reshape(-1, 2), axis=0) - (2, 0)).max() < 0.1)
    True
    """
    g0, g1 = _gray_pair(image0, image1)
    for name, value in (("finest_scale", finest_scale), ("iterations", iterations), ("refine_iterations", refine_iterations)):
        if not (isinstance(value, int) and value >= 0):
            raise ValueError(f"{name} must be a non-negative int; got {value!r}")
    if not (isinstance(patch_size, int) and patch_size >= 3 and isinstance(patch_stride, int) and 1 <= patch_stride <= patch_size):
        raise ValueError(f"patch_size must be an int >= 3 and patch_stride an int in [1, patch_size]; got {patch_size!r}, {patch_stride!r}")
    return dis_flow(g0, g1, finest_scale=finest_scale, patch_size=patch_size, patch_stride=patch_stride, iterations=iterations, refine_iterations=refine_iterations, smoothness=smoothness)


def lucas_kanade(image0: np.ndarray, image1: np.ndarray, *, radius: int = 7, levels: int = 4, iterations: int = 3) -> np.ndarray:
    """Dense pyramidal Lucas-Kanade: per pixel, the least-squares flow of a
    ``(2 radius + 1)^2`` window (REFERENCE.md sec. 1), coarse to fine with warping.

    Parameters
    ----------
    image0, image1 : ndarray, shape (H, W) or (H, W, 3)
    radius : int
        Half-size of the window, px.
    levels : int
        Pyramid levels (each halves the size).
    iterations : int
        Warps per level.

    Returns
    -------
    ndarray, shape (H, W, 2), float32
    """
    g0, g1 = _gray_pair(image0, image1)
    if not (isinstance(radius, int) and radius >= 1 and isinstance(levels, int) and levels >= 1 and isinstance(iterations, int) and iterations >= 1):
        raise ValueError(f"radius, levels and iterations must be positive ints; got {radius!r}, {levels!r}, {iterations!r}")
    return lk_dense(g0, g1, radius=radius, levels=levels, iterations=iterations)


def tvl1(
    image0: np.ndarray,
    image1: np.ndarray,
    *,
    attachment: float = 30.0,
    tightness: float = 0.3,
    warps: int = 5,
    iterations: int = 20,
    median: bool = True,
) -> np.ndarray:
    """TV-L1 optical flow: total variation regularisation with a robust L1 data term
    (Zach, Pock & Bischof 2007; Wedel et al. 2009), coarse to fine with warping.

    Parameters
    ----------
    image0, image1 : ndarray, shape (H, W) or (H, W, 3)
    attachment : float
        lambda, the weight of the data term (intensities in [0, 1]); higher follows the
        images more closely, lower smooths more.
    tightness : float
        theta, the coupling of the auxiliary field to the flow.
    warps : int
        Re-linearisations per pyramid level.
    iterations : int
        Thresholding/projection steps per warp.
    median : bool
        5x5 median filter of the flow after each warp (Wedel et al. 2009).

    Returns
    -------
    ndarray, shape (H, W, 2), float32

    Notes
    -----
    The defaults were chosen on the Middlebury Grove3 and Sintel alley_1/cave_2 pairs of
    ``benchmarks/flow.py`` (lambda = 15, scikit-image's default, under-fits the large motions
    of cave_2).
    """
    g0, g1 = _gray_pair(image0, image1)
    for name, value in (("warps", warps), ("iterations", iterations)):
        if not (isinstance(value, int) and value >= 1):
            raise ValueError(f"{name} must be a positive int; got {value!r}")
    if not (attachment > 0 and tightness > 0):
        raise ValueError(f"attachment and tightness must be positive; got {attachment!r}, {tightness!r}")
    scale = np.float32(1.0 / 255.0)
    return tvl1_flow(g0 * scale, g1 * scale, attachment=attachment, tightness=tightness, warps=warps, iterations=iterations, median=median)


def opencv_dis(image0: np.ndarray, image1: np.ndarray, *, preset: str = "fast") -> np.ndarray:
    """Dense inverse search optical flow (Kroeger et al., ECCV 2016) by OpenCV's
    ``cv2.DISOpticalFlow``: the method of :func:`dis`, about twice as fast at the same
    accuracy (``benchmarks/flow.py``: EPE 1.115 against 1.146 on Middlebury Grove3 with
    the "fast" preset, in half the time). The images are rounded to 8 bits.

    Parameters
    ----------
    image0, image1 : ndarray, shape (H, W) or (H, W, 3)
        Gray or RGB, uint8 or float in [0, 1].
    preset : {"ultrafast", "fast", "medium"}
        OpenCV's presets ("fast": finest scale 2, patch 8, stride 4, 16 descent iterations,
        5 variational refinement iterations).

    Returns
    -------
    ndarray, shape (H, W, 2), float32
        ``I1(x + flow(x)) ≈ I0(x)``.

    Examples
    --------
    A texture shifted 2 px down, as :func:`dis` finds it:

    >>> import cv2
    >>> texture = cv2.GaussianBlur(np.random.default_rng(1).random((240, 320)).astype(np.float32), (0, 0), 2.0)
    >>> shifted = np.roll(texture, 2, axis=0)
    >>> [(np.median(f.reshape(-1, 2), axis=0).round(1) + 0.0).tolist() for f in (opencv_dis(texture, shifted), dis(texture, shifted))]
    [[0.0, 2.0], [0.0, 2.0]]
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}; got {preset!r}")
    g0, g1 = _gray_pair(image0, image1)
    return opencv_dis_flow(g0, g1, preset)


METHODS = {"fast": dis, "opencv": opencv_dis, "accurate": tvl1, "lk": lucas_kanade}


def dense(image0: np.ndarray, image1: np.ndarray, *, method: str = "fast", **options: object) -> np.ndarray:
    """Dense optical flow from ``image0`` to ``image1``.

    Parameters
    ----------
    image0, image1 : ndarray, shape (H, W) or (H, W, 3)
    method : {"fast", "opencv", "accurate", "lk"}
        "fast": :func:`dis` (dense inverse search); "opencv": :func:`opencv_dis` (the same
        method by OpenCV, twice as fast); "accurate": :func:`tvl1`; "lk": :func:`lucas_kanade`.
    **options
        Keyword options of the chosen method.

    Returns
    -------
    ndarray, shape (H, W, 2), float32
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}; got {method!r}")
    return METHODS[method](image0, image1, **options)


def track_points(
    image0: np.ndarray,
    image1: np.ndarray,
    points: np.ndarray,
    *,
    window: int = 21,
    levels: int = 3,
    iterations: int = 30,
    epsilon: float = 0.01,
) -> TrackedPoints:
    """Track points from ``image0`` to ``image1`` by pyramidal iterative Lucas-Kanade.

    Parameters
    ----------
    image0, image1 : ndarray, shape (H, W) or (H, W, 3)
    points : ndarray, shape (N, 2)
        ``(x, y)`` in ``image0``.
    window : int
        Odd side of the tracking window, px.
    levels : int
        Pyramid levels.
    iterations : int
        Gauss-Newton steps per level at most.
    epsilon : float
        A point stops iterating when its step is below this, px.

    Returns
    -------
    TrackedPoints
        ``status`` False where the structure tensor's smaller eigenvalue says the window
        cannot be tracked (aperture problem) or the point leaves the image.
    """
    g0, g1 = _gray_pair(image0, image1)
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or not np.isfinite(points).all():
        raise ValueError(f"points must be a finite array of shape (N, 2); got shape {points.shape}")
    if not (isinstance(window, int) and window >= 3 and window % 2 == 1):
        raise ValueError(f"window must be an odd int >= 3; got {window!r}")
    if not (isinstance(levels, int) and levels >= 1 and isinstance(iterations, int) and iterations >= 1):
        raise ValueError(f"levels and iterations must be positive ints; got {levels!r}, {iterations!r}")
    return lk_sparse(g0, g1, points, window=window, levels=levels, iterations=iterations, epsilon=epsilon)
