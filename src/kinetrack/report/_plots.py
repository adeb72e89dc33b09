"""Plots written as PNG without touching matplotlib's global backend."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from kinetrack._files import atomic_path

__all__ = ["plot_statistics"]


def plot_statistics(statistics: np.ndarray, threshold: float, path: str | os.PathLike[str], *, declarations: list[int] | None = None, title: str = "detection statistic") -> Path:
    """The detection statistic per frame against its threshold, declarations marked.

    Parameters
    ----------
    statistics : ndarray, shape (T,)
    threshold : float
    path : path-like
        PNG written atomically.
    declarations : list of int, optional
        Frames at which objects were declared.
    """
    statistics = np.asarray(statistics, dtype=np.float64)
    figure = Figure(figsize=(8, 3), dpi=100)
    FigureCanvasAgg(figure)
    figure.subplots_adjust(left=0.08, right=0.98, bottom=0.16, top=0.9)  # fixed margins: tight_layout took 0.2 s a plot
    axes = figure.add_subplot(1, 1, 1)
    axes.plot(np.arange(len(statistics)), np.maximum(statistics, 1e-1), lw=1.2, label="max log Λ of the candidates")
    axes.axhline(threshold, color="tab:red", lw=1, ls="--", label=f"threshold b = {threshold:g}")
    for frame in declarations or []:
        axes.axvline(frame, color="tab:green", lw=0.8, alpha=0.7)
    axes.set_yscale("log")
    axes.set_xlabel("frame")
    axes.set_title(title)
    axes.legend(loc="upper left", fontsize=8)
    path = Path(path)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png")
    return path
