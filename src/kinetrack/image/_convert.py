"""Validation and conversion between the image types Kinetrack accepts."""

from __future__ import annotations

import numpy as np

__all__ = ["as_float", "as_uint8", "check_image", "to_gray"]

# ITU-R BT.601 luma weights, the ones OpenCV's RGB2GRAY uses.
_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def check_image(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Check that ``image`` follows the image convention and return it as an array.

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, 3)
        Gray or RGB, ``uint8`` or floating point in [0, 1].
    name : str
        The argument's name, used in the error message.

    Returns
    -------
    ndarray
        ``image`` itself (no copy).

    Raises
    ------
    TypeError
        If ``image`` is not an ndarray or has an unsupported dtype.
    ValueError
        If its shape is neither ``(H, W)`` nor ``(H, W, 3)``, or it is empty.

    Examples
    --------
    >>> check_image(np.zeros((4, 5, 3), np.uint8)).shape
    (4, 5, 3)
    >>> check_image(np.zeros((4, 5, 2)), "frame")
    Traceback (most recent call last):
    ...
    ValueError: frame must have shape (H, W) or (H, W, 3); got shape (4, 5, 2)
    """
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name} must be a numpy array; got {type(image).__name__}")
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"{name} must have shape (H, W) or (H, W, 3); got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"{name} must not be empty; got shape {image.shape}")
    if image.dtype != np.uint8 and not np.issubdtype(image.dtype, np.floating):
        raise TypeError(
            f"{name} has dtype={image.dtype}, which is not supported. "
            "Use uint8, or float32/float64 in [0, 1]."
        )
    return image


def as_float(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Return ``image`` as ``float32`` in [0, 1] (``uint8`` is divided by 255).

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, 3)
    name : str
        The argument's name, used in error messages.

    Returns
    -------
    ndarray, float32, same shape

    Examples
    --------
    >>> as_float(np.array([[0, 255]], np.uint8))
    array([[0., 1.]], dtype=float32)
    """
    image = check_image(image, name)
    if image.dtype == np.uint8:
        return image.astype(np.float32) * np.float32(1.0 / 255.0)
    return image.astype(np.float32, copy=False)


def as_uint8(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Return ``image`` as ``uint8`` (floats in [0, 1] are scaled, rounded and clipped).

    Examples
    --------
    >>> as_uint8(np.array([[0.0, 0.5, 1.2]], np.float32))
    array([[  0, 128, 255]], dtype=uint8)
    """
    image = check_image(image, name)
    if image.dtype == np.uint8:
        return image
    return np.clip(np.rint(image * 255.0), 0, 255).astype(np.uint8)


def to_gray(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Return the luma of an RGB image as ``float32`` in [0, 1]; gray input is converted only.

    Parameters
    ----------
    image : ndarray, shape (H, W) or (H, W, 3)

    Returns
    -------
    ndarray, shape (H, W), float32

    Notes
    -----
    ``Y = 0.299 R + 0.587 G + 0.114 B`` (ITU-R BT.601), as OpenCV's ``COLOR_RGB2GRAY``.

    Examples
    --------
    >>> float(to_gray(np.full((1, 1, 3), 255, np.uint8))[0, 0])
    1.0
    """
    image = as_float(image, name)
    if image.ndim == 2:
        return image
    return image @ _LUMA
