"""Contract test bases: what every detector, every single-target tracker and every map must
do, whatever its method (GPyTorch's ``BaseKernelTestCase`` is the model).

A new implementation gets the whole contract by subclassing its base in a ``Test*`` class and
saying how to make one::

    class TestMyDetector(DetectorContract):
        def make(self):
            return MyDetector(MyConfig())

The bases' names do not start with ``Test``, so pytest collects only their subclasses
(``tests/test_contracts.py``). The scenes are small (160x120) so that a contract costs seconds.
"""

from __future__ import annotations

import functools
from collections import deque

import numpy as np
import pytest

from kinetrack.evaluation import iou_matrix
from kinetrack.synth import SceneConfig, render


@functools.cache
def _scene(camera: str, n_objects: int, n_frames: int, rng: int, entering: int = 0, **kw):
    """Objects not ``entering`` the view start moving at frame 5."""
    return render(SceneConfig(size=(160, 120), camera=camera, n_frames=n_frames, n_objects=n_objects, entering=entering, start_frames=(5,) * (n_objects - entering), rng=rng, **kw))


def detector_footprint(detector) -> tuple[int, int]:
    """Bytes of every array a detector holds (its own, its followed objects' masks, the
    deques of past values), and how many objects it follows (``_objects``)."""
    total = 0
    for value in vars(detector).values():
        items = value if isinstance(value, (list, tuple, deque)) else [value]
        for item in items:
            if isinstance(item, np.ndarray):
                total += item.nbytes
            elif hasattr(item, "mask") and isinstance(item.mask, np.ndarray):
                total += item.mask.nbytes
    return total, len(getattr(detector, "_objects", ()))


class DetectorContract:
    """A detector: ``update(frame, *, elapsed=1) -> DetectorState``, one frame at a time.

    ``max_delay``: frames from an object's onset within which it must be declared.
    """

    max_delay = 15

    def make(self):  # pragma: no cover - each subclass says
        raise NotImplementedError

    def _states(self, video, detector=None):
        detector = self.make() if detector is None else detector
        return [detector.update(frame) for frame in video.frames]

    def test_each_frame_gives_its_state_boxes_and_masks(self):
        video = _scene("static", 1, 20, 5, object_speed=(3.0, 3.0))
        states = self._states(video)
        assert [s.frame for s in states] == list(range(20))
        declarations = [d for s in states for d in s.declarations]
        assert declarations, "nothing declared: the checks below would check nothing"
        for s in states:
            assert s.objects.ndim == 2 and s.objects.shape[1] == 4
            for d in s.declarations:
                assert d.frame == s.frame and d.change_frame <= d.frame
                assert d.box.shape == (4,) and d.mask.shape == (120, 160) and d.mask.dtype == bool
                x, y, w, h = d.box
                ys, xs = np.nonzero(d.mask)
                assert len(xs) and x - 1 <= xs.min() and xs.max() <= x + w + 1 and y - 1 <= ys.min() and ys.max() <= y + h + 1

    def test_a_static_scene_declares_nothing(self):
        video = _scene("static", 0, 40, 2)
        declared = [s.frame for s in self._states(video) if s.declarations]
        assert declared == [], f"declarations on a static scene at frames {declared}"

    def test_an_object_that_starts_moving_is_declared_on_it_soon_after(self):
        video = _scene("static", 1, 30, 5, object_speed=(3.0, 3.0))
        declarations = [d for s in self._states(video) for d in s.declarations]
        assert declarations, "the mover was never declared"
        first = declarations[0]
        assert 5 <= first.frame <= 5 + self.max_delay, first.frame
        truth = video.truth.boxes[first.frame]
        assert iou_matrix(first.box[None], truth).max() > 0.3, (first.box, truth)

    def test_memory_does_not_grow_with_the_video(self):
        # movers that enter, cross the view and leave, under a shaking camera: the followed
        # objects (the only state that can grow) are forgotten when they leave or stay lost
        video = _scene("shake", 3, 150, 3, entering=2, object_speed=(2.5, 3.5))
        detector = self.make()
        footprints = []
        for frame in video.frames:
            detector.update(frame)
            footprints.append(detector_footprint(detector))
        nbytes = np.array([f[0] for f in footprints[10:]])
        followed = np.array([f[1] for f in footprints])
        assert followed.max() >= 1, "nothing was followed: the test would not see the growth it guards against"
        assert followed.max() <= 3 * 2  # the movers, and a few fragments
        # the frame-sized arrays stay what they were; what the followed objects add is bounded
        # by the frame, whatever the length of the video
        frame_bytes = 160 * 120  # a boolean mask of the frame
        assert nbytes.max() - nbytes.min() <= 2 * frame_bytes, (nbytes.min(), nbytes.max())
        assert followed[-1] == 0  # every mover has left the view by the end: none is kept

    def test_bad_input_is_refused_by_name(self):
        detector = self.make()
        frame = _scene("static", 0, 6, 2).frames[0]
        with pytest.raises(ValueError, match="elapsed must be an integer >= 1"):
            detector.update(frame, elapsed=0)
        detector.update(frame)
        with pytest.raises(ValueError, match="frame must be 160x120 like the first"):
            detector.update(np.zeros((60, 80, 3), np.uint8))
        with pytest.raises(ValueError, match="frame"):
            detector.update(np.zeros((120, 160, 5), np.uint8))


def _target_video(n: int = 25, speed: float = 2.0, size: tuple[int, int] = (160, 120), target: int = 24):
    """A red, textured square of ``target`` px crossing a grey, textured background at
    ``speed`` px/frame along x (and half of it along y); returns the frames and true boxes."""
    rng = np.random.default_rng(7)
    w, h = size
    background = np.clip(110 + 25 * rng.standard_normal((h, w, 1)), 0, 255) * np.ones(3)
    patch = np.clip(np.array([200.0, 40.0, 40.0]) + 20 * rng.standard_normal((target, target, 3)), 0, 255)
    frames, boxes = [], []
    for t in range(n):
        x, y = 20 + speed * t, 30 + 0.5 * speed * t
        frame = background.copy()
        xi, yi = round(x), round(y)
        frame[yi : yi + target, xi : xi + target] = patch
        frames.append(frame.astype(np.uint8))
        boxes.append(np.array([xi, yi, target, target], np.float64))
    return frames, boxes


class SingleTargetTrackerContract:
    """A single-target tracker: ``start(frame, box)``, then ``update(frame) -> TrackState``.

    ``min_iou``: the overlap with the true box it keeps on a clear target.
    """

    min_iou = 0.5

    def make(self):  # pragma: no cover - each subclass says
        raise NotImplementedError

    def test_update_before_start_is_refused(self):
        frames, _ = _target_video(2)
        with pytest.raises(RuntimeError, match="start"):
            self.make().update(frames[0])

    def test_a_box_outside_the_frame_is_refused_by_name(self):
        frames, _ = _target_video(2)
        for box in [(500.0, 10.0, 20.0, 20.0), (10.0, 10.0, 0.0, 20.0), (np.nan, 10.0, 20.0, 20.0)]:
            with pytest.raises(ValueError, match="box"):
                self.make().start(frames[0], box)

    def test_a_still_target_stays_where_it_is(self):
        frames, boxes = _target_video(8, speed=0.0)
        tracker = self.make()
        tracker.start(frames[0], tuple(boxes[0]))
        for frame in frames[1:]:
            state = tracker.update(frame)
            assert state.box.shape == (4,) and not state.lost
            assert np.abs(state.box[:2] + state.box[2:] / 2 - (boxes[0][:2] + boxes[0][2:] / 2)).max() <= 1.0, state.box
            assert state.similarity > 0.9

    def test_a_moving_target_is_followed(self):
        frames, boxes = _target_video(25, speed=2.0)
        tracker = self.make()
        tracker.start(frames[0], tuple(boxes[0]))
        overlaps = [iou_matrix(tracker.update(frame).box[None], truth[None])[0, 0] for frame, truth in zip(frames[1:], boxes[1:], strict=True)]
        assert min(overlaps) > self.min_iou, np.round(overlaps, 2)


def _two_rooms(rng: np.random.Generator, n: int = 3000) -> tuple[np.ndarray, np.ndarray]:
    """Points in [0, 3] x [0, 2] and their class: 0 left of x = 1, 1 in between, 2 right of
    x = 2."""
    points = rng.uniform([0.0, 0.0], [3.0, 2.0], (n, 2))
    return points, np.digitize(points[:, 0], [1.0, 2.0])


class MapContract:
    """A tiled GP map: ``fit(points, labels)``, ``predict(points) -> (probability, variance)``,
    ``update``, ``save`` / ``load``.

    Subclasses say how to ``make`` one, how its labels come from the three-class layout of
    :func:`_two_rooms` (``labels``), and which label its probabilities predict
    (``predicted_class``).
    """

    def make(self):  # pragma: no cover - each subclass says
        raise NotImplementedError

    def labels(self, classes: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def predicted_class(self, probability: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    @functools.cached_property
    def _data(self):
        points, classes = _two_rooms(np.random.default_rng(0))
        return points, self.labels(classes)

    def _fitted(self):
        points, labels = self._data
        return self.make().fit(points, labels)

    def test_predict_before_fit_is_refused(self):
        with pytest.raises(RuntimeError, match="not fitted"):
            self.make().predict(np.zeros((1, 2)))

    def test_bad_points_are_refused_by_name(self):
        points, labels = self._data
        with pytest.raises(ValueError, match="points must be finite"):
            self.make().fit(np.where(np.arange(len(points))[:, None] == 3, np.nan, points), labels)
        with pytest.raises(ValueError, match="points"):
            self.make().fit(points[:, :1], labels)

    def test_it_learns_the_labels_and_knows_where_it_has_not_seen(self):
        m = self._fitted()
        rng = np.random.default_rng(1)
        q = rng.uniform([0.0, 0.0], [3.0, 2.0], (500, 2))
        away = (np.abs(q[:, 0] - 1.0) > 0.2) & (np.abs(q[:, 0] - 2.0) > 0.2)
        p, v = m.predict(q)
        assert len(p) == len(v) == len(q) and np.all(v >= 0) and np.all((0 <= p) & (p <= 1))
        truth = self.labels(np.digitize(q[:, 0], [1.0, 2.0]))
        assert np.mean(self.predicted_class(p)[away] == truth[away]) > 0.95
        _, v_far = m.predict(np.array([[30.0, 30.0]]))
        assert v_far[0] > 2 * np.median(v)  # unexplored: the prior's uncertainty, not the data's

    def test_update_changes_the_map_only_near_the_new_samples(self):
        m = self._fitted()
        far = np.random.default_rng(2).uniform([0.0, 0.0], [1.0, 2.0], (100, 2))
        p_far = m.predict(far)[0].copy()
        before = dict(m._tiles)
        # the middle class seen in unexplored space, 2 units beyond the samples
        new = np.column_stack([np.full(50, 5.0), np.linspace(0.5, 1.5, 50)])
        middle = self.labels(np.ones(50, int))
        assert not np.any(self.predicted_class(m.predict(new)[0]) == middle)
        m.update(new, middle)
        assert 0 < sum(m._tiles[k] is not before.get(k) for k in m._tiles) < len(before)
        np.testing.assert_allclose(m.predict(far)[0], p_far, atol=1e-10)
        assert np.all(self.predicted_class(m.predict(new)[0]) == middle)

    def test_save_and_load_give_the_same_map(self, tmp_path):
        m = self._fitted()
        loaded = type(m).load(m.save(tmp_path / "map.npz"))
        q = np.random.default_rng(3).uniform([-1.0, -1.0], [4.0, 3.0], (300, 2))
        for a, b in zip(loaded.predict(q), m.predict(q), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-10)

    def test_the_same_samples_give_the_same_map(self):
        q = np.random.default_rng(4).uniform([0.0, 0.0], [3.0, 2.0], (200, 2))
        np.testing.assert_array_equal(self._fitted().predict(q)[0], self._fitted().predict(q)[0])
