"""From laser scans to labelled training samples for a map."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["LaserSamples", "scans_to_samples"]


@dataclass(frozen=True, eq=False)
class LaserSamples:
    """Labelled map samples.

    Attributes
    ----------
    points : ndarray, shape (n, 2)
        World coordinates (metres).
    occupied : ndarray, shape (n,), bool
        True for scan endpoints, False for points sampled along the rays.
    scan : ndarray, shape (n,), int
        Index of the scan each sample came from.
    classes : ndarray, shape (n,), int, or None
        The endpoint's class where classes were given; -1 for free samples.
    """

    points: np.ndarray
    occupied: np.ndarray
    scan: np.ndarray
    classes: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, mask) -> LaserSamples:
        """The samples where ``mask`` (n,) is true."""
        mask = np.asarray(mask)
        return LaserSamples(
            self.points[mask], self.occupied[mask], self.scan[mask], None if self.classes is None else self.classes[mask]
        )


def scans_to_samples(
    poses,
    scans: Sequence[np.ndarray],
    *,
    free_spacing: float | None = 0.3,
    free_margin: float = 0.1,
    classes: Sequence[np.ndarray] | None = None,
    max_range: float | None = None,
) -> LaserSamples:
    """Turn scans into samples: each endpoint occupied, points along each ray free.

    Parameters
    ----------
    poses : ndarray, shape (N, 3)
        Sensor pose per scan (x, y, heading) in the world frame.
    scans : sequence of ndarray, each shape (n_i, 2)
        Endpoints in the sensor frame.
    free_spacing : float or None
        Free samples at distances ``k * free_spacing`` (k = 1, 2, ...) from the sensor along each
        ray, up to ``range - free_margin``; None gives endpoints only.
    free_margin : float
        How far short of the endpoint the free samples stop, so that a free sample never
        falls on the surface that was hit.
    classes : sequence of ndarray, each shape (n_i,), optional
        Endpoint class labels, carried into ``LaserSamples.classes``.
    max_range : float, optional
        Endpoints farther than this are treated as "no return": their ray gives free samples up
        to ``max_range`` and no occupied sample.

    Returns
    -------
    LaserSamples

    Examples
    --------
    >>> import numpy as np
    >>> s = scans_to_samples(np.zeros((1, 3)), [np.array([[1.0, 0.0]])], free_spacing=0.3)
    >>> s.points.round(2).tolist(), s.occupied.tolist()
    ([[1.0, 0.0], [0.3, 0.0], [0.6, 0.0], [0.9, 0.0]], [True, False, False, False])
    """
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3) (x, y, heading), got {poses.shape}")
    if len(scans) != len(poses):
        raise ValueError(f"scans must hold one array per pose ({len(poses)}), got {len(scans)}")
    if classes is not None and len(classes) != len(scans):
        raise ValueError(f"classes must hold one array per scan ({len(scans)}), got {len(classes)}")
    if free_spacing is not None and not free_spacing > 0:
        raise ValueError(f"free_spacing must be positive or None, got {free_spacing!r}")
    if free_margin < 0:
        raise ValueError(f"free_margin must be >= 0, got {free_margin!r}")
    pts, occ, idx, cls = [], [], [], []
    for i, (pose, scan) in enumerate(zip(poses, scans)):
        scan = np.asarray(scan, dtype=np.float64)
        if scan.ndim != 2 or scan.shape[1] != 2:
            raise ValueError(f"scans[{i}] must have shape (n, 2), got {scan.shape}")
        x, y, h = pose
        c, s = np.cos(h), np.sin(h)
        world = np.column_stack([x + c * scan[:, 0] - s * scan[:, 1], y + s * scan[:, 0] + c * scan[:, 1]])
        rng_ = np.hypot(scan[:, 0], scan[:, 1])
        hit = np.ones(len(scan), bool) if max_range is None else rng_ <= max_range
        pts.append(world[hit])
        occ.append(np.ones(int(hit.sum()), bool))
        idx.append(np.full(int(hit.sum()), i))
        if classes is not None:
            cls.append(np.asarray(classes[i], dtype=np.int64)[hit])
        if free_spacing is None:
            continue
        reach = np.where(hit, rng_ - free_margin, rng_ if max_range is None else max_range)
        counts = np.maximum(np.floor(reach / free_spacing + 1e-9).astype(np.int64), 0)
        if counts.sum() == 0:
            continue
        ray = np.repeat(np.arange(len(scan)), counts)
        k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + 1
        t = k * free_spacing / np.maximum(rng_[ray], 1e-12)
        free = np.column_stack([x + t * (world[ray, 0] - x), y + t * (world[ray, 1] - y)])
        pts.append(free)
        occ.append(np.zeros(len(free), bool))
        idx.append(np.full(len(free), i))
        if classes is not None:
            cls.append(np.full(len(free), -1))
    if not pts:
        return LaserSamples(np.zeros((0, 2)), np.zeros(0, bool), np.zeros(0, np.int64), None if classes is None else np.zeros(0, np.int64))
    return LaserSamples(
        np.concatenate(pts), np.concatenate(occ), np.concatenate(idx), np.concatenate(cls) if classes is not None else None
    )
