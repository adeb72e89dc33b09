"""Applying, composing and chaining homographies (H&Z 2nd ed., ch. 2)."""

from __future__ import annotations

import cv2
import numpy as np

from kinetrack.geometry._checks import as_homography, as_points
from kinetrack.image import check_image

__all__ = ["chain_homographies", "compose", "invert", "normalize_homography", "warp_image", "warp_points"]

_INTERPOLATION = {"nearest": cv2.INTER_NEAREST, "linear": cv2.INTER_LINEAR, "cubic": cv2.INTER_CUBIC}
_BORDER = {"constant": cv2.BORDER_CONSTANT, "reflect": cv2.BORDER_REFLECT, "replicate": cv2.BORDER_REPLICATE}


def normalize_homography(H: np.ndarray) -> np.ndarray:
    """Scale ``H`` so that ``H[2, 2] == 1`` (left unscaled when ``H[2, 2]`` is ~0).

    Works on one matrix (3, 3) or a stack (..., 3, 3).
    """
    H = np.asarray(H, dtype=np.float64)
    scale = H[..., 2:3, 2:3]
    safe = np.abs(scale) > 1e-12 * np.abs(H).max(axis=(-2, -1), keepdims=True)
    return np.where(safe, H / np.where(safe, scale, 1.0), H)


def compose(*homographies: np.ndarray) -> np.ndarray:
    """The homography that applies ``homographies`` in the order given.

    ``compose(A, B)`` maps x to ``B(A(x))``, i.e. ``B @ A``, normalised.

    Examples
    --------
    >>> shift = np.array([[1, 0, 2], [0, 1, 0], [0, 0, 1.0]])
    >>> warp_points(compose(shift, shift), np.array([[0.0, 0.0]]))
    array([[4., 0.]])
    """
    if not homographies:
        return np.eye(3)
    out = np.eye(3)
    for i, H in enumerate(homographies):
        out = as_homography(H, f"homographies[{i}]") @ out
    return normalize_homography(out)


def invert(H: np.ndarray) -> np.ndarray:
    """The inverse homography, normalised; ``ValueError`` if ``H`` is singular."""
    H = as_homography(H)
    scale = np.abs(H).max()
    if scale == 0 or abs(np.linalg.det(H / scale)) < 1e-14:
        raise ValueError("H is singular and cannot be inverted")
    return normalize_homography(np.linalg.inv(H))


def warp_points(H: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map points by a homography: ``x' ~ H x``.

    Parameters
    ----------
    H : ndarray, shape (3, 3)
    points : ndarray, shape (N, 2)

    Returns
    -------
    ndarray, shape (N, 2), float64
        Points mapped to infinity come back as ``inf``/NaN.
    """
    H = as_homography(H)
    points = as_points(points, "points")
    mapped = points @ H[:2, :2].T + H[:2, 2]
    w = points @ H[2, :2] + H[2, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return mapped / w[:, None]


def warp_image(
    image: np.ndarray,
    H: np.ndarray,
    *,
    size: tuple[int, int] | None = None,
    interpolation: str = "linear",
    border: str = "constant",
) -> np.ndarray:
    """Resample ``image`` so that output pixel ``H x`` shows input pixel ``x``.

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, 3)
    H : ndarray, shape (3, 3)
        Maps input coordinates to output coordinates.
    size : (width, height), optional
        Output size; the input's by default.
    interpolation : {"nearest", "linear", "cubic"}
    border : {"constant", "reflect", "replicate"}
        How pixels outside the input are filled (constant: 0).

    Returns
    -------
    ndarray, same dtype as ``image``
    """
    image = check_image(image)
    H = as_homography(H)
    if interpolation not in _INTERPOLATION:
        raise ValueError(f"interpolation must be one of {sorted(_INTERPOLATION)}; got {interpolation!r}")
    if border not in _BORDER:
        raise ValueError(f"border must be one of {sorted(_BORDER)}; got {border!r}")
    size = (image.shape[1], image.shape[0]) if size is None else (int(size[0]), int(size[1]))
    if image.dtype == np.float64:
        image = image.astype(np.float32)
    return cv2.warpPerspective(image, H, size, flags=_INTERPOLATION[interpolation], borderMode=_BORDER[border])


def chain_homographies(pairwise: np.ndarray, *, reference: int = 0) -> np.ndarray:
    """Homographies into a reference frame from frame-to-frame ones (for stabilisation).

    Parameters
    ----------
    pairwise : ndarray, shape (T - 1, 3, 3)
        ``pairwise[t]`` maps frame t into frame t + 1.
    reference : int
        The frame everything is mapped into.

    Returns
    -------
    ndarray, shape (T, 3, 3)
        ``out[t]`` maps frame t into frame ``reference`` (``out[reference] = I``).

    Examples
    --------
    >>> shift = np.array([[1, 0, 1], [0, 1, 0], [0, 0, 1.0]])
    >>> chain_homographies(np.stack([shift, shift]))[2][0, 2]
    np.float64(-2.0)
    """
    pairwise = np.asarray(pairwise, dtype=np.float64)
    if pairwise.ndim != 3 or pairwise.shape[1:] != (3, 3):
        raise ValueError(f"pairwise must have shape (T - 1, 3, 3); got {pairwise.shape}")
    n = len(pairwise) + 1
    if not 0 <= reference < n:
        raise ValueError(f"reference must be a frame in [0, {n - 1}]; got {reference}")
    out = np.empty((n, 3, 3))
    out[reference] = np.eye(3)
    for t in range(reference + 1, n):  # frame t -> t-1 -> ... -> reference
        out[t] = normalize_homography(out[t - 1] @ np.linalg.inv(pairwise[t - 1]))
    for t in range(reference - 1, -1, -1):
        out[t] = normalize_homography(out[t + 1] @ pairwise[t])
    return out
