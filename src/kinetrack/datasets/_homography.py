"""The CMP "homogr" planar pairs (Lebeda, Matas & Chum, "Fixing the locally optimized
RANSAC", BMVC 2012), as used by the MAGSAC papers."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinetrack.video import read_image

__all__ = ["HOMOGRAPHY_PAIRS", "HomographyPair", "read_homography_pair"]

HOMOGRAPHY_PAIRS = ("adam", "boat", "city", "graf")
"""The pairs in the shared data folder (``homography/homogr``)."""


@dataclass(frozen=True, kw_only=True, eq=False)
class HomographyPair:
    """Two views of a plane with their ground-truth homography.

    Attributes
    ----------
    image_a, image_b : ndarray, shape (H, W, 3), uint8
    H_ba : ndarray, shape (3, 3)
        Ground truth mapping image B into image A: ``x_A ~ H_ba x_B``.
    tentative_a, tentative_b : ndarray, shape (M, 2)
        SIFT tentative matches (label 0 in the file), with outliers.
    true_a, true_b : ndarray, shape (K, 2)
        Hand-annotated correspondences (label 1), exact under ``H_ba``.
    """

    image_a: np.ndarray
    image_b: np.ndarray
    H_ba: np.ndarray
    tentative_a: np.ndarray
    tentative_b: np.ndarray
    true_a: np.ndarray
    true_b: np.ndarray


def read_homography_pair(folder: str | os.PathLike[str], name: str) -> HomographyPair:
    """Read pair ``name`` from a "homogr" folder (``<name>A.png``, ``<name>B.png``,
    ``<name>_model.txt``, ``<name>_pts.txt`` with rows ``x1 y1 1 x2 y2 1 label``, where
    ``(x1, y1)`` lies in A and ``(x2, y2)`` in B).

    Raises
    ------
    FileNotFoundError
        If a file of the pair is missing.
    ValueError
        If the model is not 3x3 or the points table is malformed.
    """
    folder = Path(folder)
    files = {key: folder / f"{name}{suffix}" for key, suffix in (("a", "A.png"), ("b", "B.png"), ("model", "_model.txt"), ("points", "_pts.txt"))}
    for path in files.values():
        if not path.is_file():
            raise FileNotFoundError(f"homography pair {name!r}: {path} is missing")
    H = np.loadtxt(files["model"], dtype=np.float64)
    if H.shape != (3, 3):
        raise ValueError(f"{files['model']} must hold a 3x3 matrix; got shape {H.shape}")
    table = np.loadtxt(files["points"], dtype=np.float64, ndmin=2)
    if table.shape[1] != 7:
        raise ValueError(f"{files['points']} must have 7 columns (x1 y1 1 x2 y2 1 label); got {table.shape[1]}")
    tentative, true = table[:, 6] == 0, table[:, 6] == 1
    return HomographyPair(
        image_a=read_image(files["a"]),
        image_b=read_image(files["b"]),
        H_ba=H / H[2, 2],
        tentative_a=table[tentative, 0:2].copy(),
        tentative_b=table[tentative, 3:5].copy(),
        true_a=table[true, 0:2].copy(),
        true_b=table[true, 3:5].copy(),
    )
