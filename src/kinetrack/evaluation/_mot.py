"""Multi-object tracking metrics: CLEAR MOT (Bernardin & Stiefelhagen, "Evaluating multiple
object tracking performance: the CLEAR MOT metrics", JIVP 2008, as the MOTChallenge devkit
computes them) and the identity measures IDF1/IDP/IDR (Ristani et al., "Performance measures
and a data set for multi-target, multi-camera tracking", ECCV workshops 2016)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy import optimize

from kinetrack._deprecation import renamed_keyword
from kinetrack.datasets import MotRecords
from kinetrack.evaluation._boxes import iou_matrix

__all__ = ["MotMetrics", "mot_metrics"]

MOSTLY_TRACKED = 0.8  # fraction of its frames a trajectory must be tracked to count as mostly tracked
MOSTLY_LOST = 0.2


@dataclass(frozen=True, kw_only=True)
class MotMetrics:
    """Scores of a tracker output against ground truth (ratios in [0, 1], MOTA can be < 0).

    Attributes
    ----------
    mota : float
        ``1 - (FN + FP + IDSW) / num_gt``.
    motp : float
        Mean IoU of the matched pairs.
    idf1, idp, idr : float
        Identity F1, precision and recall.
    num_gt, num_hypotheses : int
        Boxes in the ground truth and in the hypothesis.
    true_positives, false_positives, false_negatives, id_switches, fragmentations : int
    mostly_tracked, partially_tracked, mostly_lost : int
        Ground-truth trajectories tracked for >= 80 %, between, and <= 20 % of their frames.
    num_objects, num_frames : int
    """

    mota: float
    motp: float
    idf1: float
    idp: float
    idr: float
    num_gt: int
    num_hypotheses: int
    true_positives: int
    false_positives: int
    false_negatives: int
    id_switches: int
    fragmentations: int
    mostly_tracked: int
    partially_tracked: int
    mostly_lost: int
    num_objects: int
    num_frames: int

    def as_dict(self) -> dict[str, float | int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def _check(records: MotRecords, name: str) -> None:
    if not isinstance(records, MotRecords):
        raise TypeError(f"{name} must be MotRecords (kinetrack.datasets.read_mot); got {type(records).__name__}")
    if (records.boxes[:, 2:] <= 0).any() or not np.isfinite(records.boxes).all():
        row = int(np.flatnonzero((records.boxes[:, 2:] <= 0).any(axis=1) | ~np.isfinite(records.boxes).all(axis=1))[0])
        raise ValueError(f"{name} row {row} has a box with non-positive or non-finite size: {records.boxes[row].tolist()}")
    for frame in np.unique(records.frames):
        ids = records.ids[records.frames == frame]
        if len(np.unique(ids)) != len(ids):
            raise ValueError(f"{name} has the same id twice in frame {frame} (0-based)")


def _frame_matches(overlaps: np.ndarray, g_ids: np.ndarray, h_ids: np.ndarray, previous: dict[int, int], min_iou: float) -> list[tuple[int, int]]:
    """One frame's matches ``(gt row, hypothesis row)``: the previous frame's (``previous``,
    gt id to hypothesis id) that still overlap by ``min_iou``, then the Hungarian algorithm on
    1 - IoU over the boxes left."""
    good = overlaps >= min_iou
    matches: list[tuple[int, int]] = []
    used_g, used_h = set(), set()
    h_position = {int(h): j for j, h in enumerate(h_ids)}
    for gi, g in enumerate(g_ids):  # keep last frame's matches that are still valid
        h = previous.get(int(g))
        if h is not None and h in h_position and good[gi, h_position[h]] and h_position[h] not in used_h:
            matches.append((gi, h_position[h]))
            used_g.add(gi)
            used_h.add(h_position[h])
    free_g = [i for i in range(len(g_ids)) if i not in used_g]
    free_h = [j for j in range(len(h_ids)) if j not in used_h]
    if free_g and free_h:
        sub = overlaps[np.ix_(free_g, free_h)]
        cost = np.where(sub >= min_iou, 1.0 - sub, 2.0 * (min(sub.shape) + 1))
        rows, cols = optimize.linear_sum_assignment(cost)
        matches += [(free_g[r], free_h[c]) for r, c in zip(rows, cols) if sub[r, c] >= min_iou]
    return matches


def _identity_true_positives(overlap_counts: np.ndarray) -> float:
    """IDTP: the frames of overlap of the one-to-one matching of whole trajectories that has
    the most (``overlap_counts``: gt by hypothesis, frames in which the pair overlaps)."""
    if not overlap_counts.size:
        return 0.0
    rows, cols = optimize.linear_sum_assignment(overlap_counts, maximize=True)
    return float(overlap_counts[rows, cols].sum())


def _coverage(present: np.ndarray, tracked: np.ndarray) -> tuple[int, int, int, int]:
    """Fragmentations and the mostly tracked, partially tracked and mostly lost objects, from
    ``(frames, objects)`` masks of where each is present and where it is matched."""
    fragmentations, mt, pt, ml = 0, 0, 0, 0
    for i in range(present.shape[1]):
        life = np.flatnonzero(present[:, i])
        hit = tracked[life, i]
        ratio = hit.mean() if len(life) else 0.0
        mt += ratio >= MOSTLY_TRACKED
        ml += ratio <= MOSTLY_LOST
        pt += MOSTLY_LOST < ratio < MOSTLY_TRACKED
        if hit.any():
            first, stop = np.flatnonzero(hit)[[0, -1]]
            fragmentations += int((np.diff(hit[first : stop + 1].astype(int)) == -1).sum())
    return fragmentations, int(mt), int(pt), int(ml)


def mot_metrics(gt: MotRecords, hypothesis: MotRecords, *, min_iou: float = 0.5, iou: float | None = None) -> MotMetrics:
    """CLEAR MOT and identity metrics of ``hypothesis`` against ``gt``.

    Parameters
    ----------
    gt, hypothesis : MotRecords
        Boxes with identities, e.g. from :func:`kinetrack.datasets.read_mot`.
    min_iou : float
        Minimum overlap of a match.
    iou : float, optional
        Deprecated spelling of ``min_iou``.

    Returns
    -------
    MotMetrics

    Notes
    -----
    Per frame, as the MOTChallenge devkit: a match of the previous frame is kept while its IoU
    stays >= ``min_iou``; the remaining boxes are matched by the Hungarian algorithm on 1 - IoU. An
    identity switch is counted when a ground-truth object is matched to another hypothesis than
    at its last match. IDF1 matches whole trajectories one to one so as to maximise the frames
    in which a matched pair overlaps (IDTP).

    Examples
    --------
    >>> gt = MotRecords.from_arrays([0, 1, 2], [1, 1, 1], [[0, 0, 10, 10]] * 3)
    >>> hyp = MotRecords.from_arrays([0, 1, 2], [7, 7, 8], [[1, 0, 10, 10]] * 3)
    >>> m = mot_metrics(gt, hyp)
    >>> round(m.mota, 3), m.id_switches, round(m.idf1, 3)
    (0.667, 1, 0.667)
    """
    _check(gt, "gt")
    _check(hypothesis, "hypothesis")
    min_iou = renamed_keyword("mot_metrics", "iou", "min_iou", iou, min_iou, 0.5)
    if not 0 < min_iou <= 1:
        raise ValueError(f"min_iou must be in (0, 1]; got {min_iou!r}")
    frames = np.union1d(gt.frames, hypothesis.frames)
    gt_ids, hyp_ids = np.unique(gt.ids), np.unique(hypothesis.ids)
    gt_index = {int(v): i for i, v in enumerate(gt_ids)}
    hyp_index = {int(v): i for i, v in enumerate(hyp_ids)}
    overlap_counts = np.zeros((len(gt_ids), len(hyp_ids)))
    tracked = np.zeros((len(frames), len(gt_ids)), bool)
    present = np.zeros((len(frames), len(gt_ids)), bool)
    previous: dict[int, int] = {}
    last: dict[int, int] = {}
    tp = fp = fn = switches = 0
    iou_sum = 0.0
    for f_index, frame in enumerate(frames):
        g_rows, h_rows = gt.frames == frame, hypothesis.frames == frame
        g_ids, h_ids = gt.ids[g_rows], hypothesis.ids[h_rows]
        overlaps = iou_matrix(gt.boxes[g_rows], hypothesis.boxes[h_rows])
        good = overlaps >= min_iou
        for gi, hj in zip(*np.nonzero(good)):
            overlap_counts[gt_index[int(g_ids[gi])], hyp_index[int(h_ids[hj])]] += 1
        present[f_index, [gt_index[int(g)] for g in g_ids]] = True
        matches = _frame_matches(overlaps, g_ids, h_ids, previous, min_iou)
        current: dict[int, int] = {}
        for gi, hj in matches:
            g, h = int(g_ids[gi]), int(h_ids[hj])
            if g in last and last[g] != h:
                switches += 1
            last[g] = current[g] = h
            iou_sum += overlaps[gi, hj]
            tracked[f_index, gt_index[g]] = True
        previous = current
        tp += len(matches)
        fn += len(g_ids) - len(matches)
        fp += len(h_ids) - len(matches)
    num_gt, num_hyp = len(gt), len(hypothesis)
    fragmentations, mt, pt, ml = _coverage(present, tracked)
    idtp = _identity_true_positives(overlap_counts)
    return MotMetrics(
        mota=1.0 - (fn + fp + switches) / num_gt if num_gt else float("nan"),
        motp=float(iou_sum / tp) if tp else 0.0,
        idf1=2 * idtp / (num_gt + num_hyp) if num_gt + num_hyp else 0.0,
        idp=idtp / num_hyp if num_hyp else 0.0,
        idr=idtp / num_gt if num_gt else 0.0,
        num_gt=num_gt, num_hypotheses=num_hyp, true_positives=tp, false_positives=fp, false_negatives=fn, id_switches=switches,
        fragmentations=fragmentations, mostly_tracked=mt, partially_tracked=pt, mostly_lost=ml, num_objects=len(gt_ids), num_frames=len(frames),
    )
