"""Map pictures: probability and variance side by side."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from kinetrack._files import atomic_path

__all__ = ["plot_map"]


def plot_map(raster, path: str | os.PathLike[str], *, title: str = "map", class_names=None, y_down: bool = False, unit: str = "m") -> Path:
    """Write a :class:`kinetrack.mapping.MapRaster` as a PNG: occupancy probability (or the most
    probable class, shaded by its probability) on the left, the predictive variance on the
    right, north up, axes in world units.

    Parameters
    ----------
    raster : MapRaster
    path : path-like
        PNG, written atomically.
    title : str
    class_names : sequence of str, optional
        Legend for a semantic map.
    y_down : bool
        Draw y growing downwards (image planes) instead of north up.
    unit : str
        Axis unit.
    """
    extent = (raster.bounds[0], raster.bounds[2], raster.bounds[1], raster.bounds[3])
    origin = "upper" if y_down else "lower"
    if y_down:
        extent = (extent[0], extent[1], extent[3], extent[2])
    figure = Figure(figsize=(12, 5.5), dpi=100)
    FigureCanvasAgg(figure)
    figure.subplots_adjust(left=0.06, right=0.98, bottom=0.1, top=0.93, wspace=0.18)  # fixed margins: tight_layout took 0.2 s a plot
    left, right = figure.add_subplot(1, 2, 1), figure.add_subplot(1, 2, 2)
    p = raster.probability
    if p.ndim == 2:
        image = left.imshow(p, origin=origin, extent=extent, cmap="gray_r", vmin=0, vmax=1)
        figure.colorbar(image, ax=left, shrink=0.8, label="p(occupied)")
    else:
        k = p.shape[2]
        colours = np.array([[0.12, 0.47, 0.71], [1.0, 0.5, 0.05], [0.17, 0.63, 0.17], [0.84, 0.15, 0.16], [0.58, 0.4, 0.74], [0.55, 0.34, 0.29], [0.89, 0.47, 0.76], [0.5, 0.5, 0.5]])
        colours = np.vstack([colours] * (k // len(colours) + 1))[:k]
        best = p.argmax(2)
        shade = (p.max(2) - 1.0 / k) / (1 - 1.0 / k)
        rgb = 1.0 - shade[..., None] * (1.0 - colours[best])
        left.imshow(rgb, origin=origin, extent=extent)
        names = class_names or [f"class {i}" for i in range(k)]
        handles = [left.plot([], [], "s", color=colours[i], label=names[i])[0] for i in range(k)]
        left.legend(handles=handles, loc="lower right", fontsize=7)
    left.set_title(f"{title}: probability")
    image = right.imshow(raster.variance, origin=origin, extent=extent, cmap="viridis")
    figure.colorbar(image, ax=right, shrink=0.8, label="latent variance")
    right.set_title("uncertainty")
    for axes in (left, right):
        axes.set_xlabel(f"x ({unit})")
        axes.set_ylabel(f"y ({unit})")
    path = Path(path)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png")
    return path
