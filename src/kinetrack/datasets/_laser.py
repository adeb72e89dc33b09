"""2-D laser scans with robot poses, in the ``.mat`` layout of the Intel Research Lab course
subset (``robotPose`` struct with x, y, h; ``laserScan{i}`` 2×N endpoints in the robot frame;
an optional third row of class labels in the semantic variant)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.io

__all__ = ["LaserScans", "read_laser_scans"]


@dataclass(frozen=True, kw_only=True, eq=False)
class LaserScans:
    """A sequence of planar laser scans.

    Attributes
    ----------
    poses : ndarray, shape (N, 3)
        Sensor pose per scan: x, y (metres) and heading (radians) in the world frame.
    scans : tuple of ndarray, each shape (n_i, 2)
        Scan endpoints in the sensor frame (metres).
    classes : tuple of ndarray, each shape (n_i,), int, or None
        Per-endpoint class label (1-based, as in the file) when the file carries one.
    """

    poses: np.ndarray
    scans: tuple[np.ndarray, ...]
    classes: tuple[np.ndarray, ...] | None = None

    def __len__(self) -> int:
        return len(self.scans)

    def world(self, i: int) -> np.ndarray:
        """Endpoints of scan i in the world frame, shape (n_i, 2)."""
        x, y, h = self.poses[i]
        c, s = np.cos(h), np.sin(h)
        p = self.scans[i]
        return np.column_stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]])


def read_laser_scans(path: str | os.PathLike[str]) -> LaserScans:
    """Read the Intel-style ``.mat`` file of poses and scans (with labels when present).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If it lacks ``robotPose`` or ``laserScan``, or their lengths disagree.

    Examples
    --------
    >>> from kinetrack.datasets import data_path, read_laser_scans   # doctest: +SKIP
    >>> scans = read_laser_scans(data_path("mapping/intel/sample_Intel_dataset.mat"))  # doctest: +SKIP
    >>> len(scans), scans.poses.shape  # doctest: +SKIP
    (743, (743, 3))
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"laser scan file not found: {path}")
    try:
        data = scipy.io.loadmat(path)
    except (ValueError, OSError) as error:
        raise ValueError(f"{path} is not a readable MATLAB .mat file: {error}") from None
    for key in ("robotPose", "laserScan"):
        if key not in data:
            raise ValueError(f"{path} has no {key!r} variable (found {sorted(k for k in data if not k.startswith('__'))})")
    pose = data["robotPose"][0, 0]
    poses = np.column_stack([np.asarray(pose[k], dtype=np.float64).ravel() for k in ("x", "y", "h")])
    cells = data["laserScan"].ravel()
    if len(cells) != len(poses):
        raise ValueError(f"{path}: {len(cells)} scans but {len(poses)} poses")
    scans, classes = [], []
    for i, cell in enumerate(cells):
        a = np.asarray(cell, dtype=np.float64)
        if a.ndim != 2 or a.shape[0] not in (2, 3):
            raise ValueError(f"{path}: laserScan{{{i + 1}}} must be 2×N or 3×N, got shape {a.shape}")
        scans.append(np.ascontiguousarray(a[:2].T))
        if a.shape[0] == 3:
            classes.append(a[2].astype(np.int64))
    labelled = len(classes) == len(scans)
    if not labelled and "globalLaserScan" in data:
        g = data["globalLaserScan"].ravel()
        if len(g) == len(scans) and all(np.asarray(c).shape[0] == 3 for c in g):
            classes = [np.asarray(c)[2].astype(np.int64) for c in g]
            labelled = True
    return LaserScans(poses=poses, scans=tuple(scans), classes=tuple(classes) if labelled else None)
