"""Where nothing is declared (a mask) and named zones reported on each event, as the users of
Motion and Frigate set them up: from a black-and-white image, or polygons in a TOML file."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from kinetrack._files import read_toml
from kinetrack.video import read_image

__all__ = ["Zones", "mask_of", "read_mask", "read_zones"]


def _polygon(points: Any, what: str) -> np.ndarray:
    array = np.asarray(points, dtype=np.float64) if isinstance(points, (list, tuple, np.ndarray)) else np.zeros(0)
    if array.ndim != 2 or array.shape[1] != 2 or len(array) < 3 or not np.isfinite(array).all():
        raise ValueError(f"{what} must be a polygon: a list of at least 3 [x, y] points; got {points!r}")
    return array


def _fill(polygons: list[np.ndarray], size: tuple[int, int]) -> np.ndarray:
    width, height = size
    canvas = np.zeros((height, width), np.uint8)
    for polygon in polygons:
        cv2.fillPoly(canvas, [np.rint(polygon).astype(np.int32)], 1)
    return canvas.astype(bool)


@dataclass(frozen=True)
class Zones:
    """Named polygons of the view, ``(x, y)`` pixel corners; an event reports each zone its
    mask overlaps.

    Examples
    --------
    >>> zones = Zones({"door": [[0, 0], [10, 0], [10, 10], [0, 10]], "road": [[20, 0], [40, 0], [40, 30]]})
    >>> mask = np.zeros((30, 40), bool); mask[2:5, 2:5] = True
    >>> zones.of(mask)
    ['door']
    """

    polygons: dict[str, Any]

    def __post_init__(self) -> None:
        if not isinstance(self.polygons, dict):
            raise TypeError(f"zones must be a mapping of name to polygon; got {type(self.polygons).__name__}")
        checked = {str(name): _polygon(points, f"zone {name!r}") for name, points in self.polygons.items()}
        object.__setattr__(self, "polygons", checked)
        object.__setattr__(self, "_masks", {})

    def of(self, mask: np.ndarray) -> list[str]:
        """The names of the zones that ``mask`` (H, W, bool: an event's) overlaps, in order."""
        size = (mask.shape[1], mask.shape[0])
        masks = self._masks.setdefault(size, {name: _fill([polygon], size) for name, polygon in self.polygons.items()})
        return [name for name, zone in masks.items() if (zone & mask).any()]


def read_mask(path: str | os.PathLike[str], size: tuple[int, int]) -> np.ndarray:
    """Where nothing is declared, from an image of the view: black (below half intensity) is
    masked, white is watched, as in Motion's mask files. An image of another size is scaled to
    ``size`` (width, height).

    Returns
    -------
    ndarray, shape (H, W), bool
        True where nothing is declared.
    """
    image = read_image(path, colour=False)
    width, height = size
    if image.shape != (height, width):
        image = cv2.resize(image, (width, height), interpolation=cv2.INTER_NEAREST)
    return image < 128


def read_zones(path: str | os.PathLike[str]) -> tuple[Zones, list[np.ndarray]]:
    """The ``[zones]`` table (``name = [[x, y], ...]``) and the ``[mask]`` table's
    ``polygons = [[[x, y], ...], ...]`` (where nothing is declared) of a TOML file; the
    pipeline's own sections in it are left to :func:`kinetrack.pipeline.resolve_config`.

    Returns
    -------
    zones : Zones
    mask : list of ndarray, shape (N, 2)
        The mask's polygons (none when the file has no ``[mask]``); :func:`mask_of` fills them.
    """
    table = read_toml(path)
    zones = table.get("zones", {})
    if not isinstance(zones, dict):
        raise ValueError(f"[zones] in {path} must be a table of name = polygon")
    mask = table.get("mask", {})
    if not isinstance(mask, dict) or set(mask) - {"polygons"}:
        raise ValueError(f"[mask] in {path} takes one key, polygons = [[[x, y], ...], ...]; got {mask!r}")
    polygons = [_polygon(p, f"[mask] polygon {k + 1} in {path}") for k, p in enumerate(mask.get("polygons", []))]
    return Zones(zones), polygons


def mask_of(polygons: list[np.ndarray], size: tuple[int, int]) -> np.ndarray:
    """The pixels (H, W, bool) inside any of ``polygons`` in a view of ``size`` (width, height)."""
    return _fill(polygons, size)
