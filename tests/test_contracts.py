"""The contracts of ``tests/contracts.py`` for every detector, single-target tracker and map."""

from __future__ import annotations

import numpy as np
from contracts import DetectorContract, MapContract, SingleTargetTrackerContract

from kinetrack.detection import (
    DetectorConfig,
    FrameDifferenceDetector,
    MinimumDelayDetector,
    Mog2Detector,
)
from kinetrack.mapping import OccupancyMap, SemanticMap
from kinetrack.tracking import CamShiftTracker, MeanShiftTracker


class TestMinimumDelayDetector(DetectorContract):
    def make(self):
        return MinimumDelayDetector(DetectorConfig())


class TestFrameDifferenceDetector(DetectorContract):
    def make(self):
        return FrameDifferenceDetector()


class TestMog2Detector(DetectorContract):
    def make(self):
        return Mog2Detector()


class TestMeanShiftTracker(SingleTargetTrackerContract):
    def make(self):
        return MeanShiftTracker()


class TestCamShiftTracker(SingleTargetTrackerContract):
    def make(self):
        return CamShiftTracker()


class TestOccupancyMap(MapContract):
    """Occupied: the middle class."""

    def make(self):
        return OccupancyMap()

    def labels(self, classes):
        return classes == 1

    def predicted_class(self, probability):
        return probability > 0.5


class TestSemanticMap(MapContract):
    def make(self):
        return SemanticMap(3)

    def labels(self, classes):
        return classes

    def predicted_class(self, probability):
        return np.argmax(probability, axis=1)
