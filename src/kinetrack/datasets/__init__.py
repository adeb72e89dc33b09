"""Standard formats and dataset readers; the data folder is named by ``KINETRACK_DATA``.

Formats: Middlebury ``.flo`` flow files, MOTChallenge ``gt.txt``/``det.txt`` tables (1-based
frames in files, 0-based in memory), the CMP homography pairs, OTB sequences, laser scans with poses (``.mat``), and the folders written by
:func:`kinetrack.synth.save`.
"""

from kinetrack.datasets._change import CDNET_LABELS, ChangeSequence, read_cdnet, read_davis
from kinetrack.datasets._flo import read_flo, write_flo
from kinetrack.datasets._flowsets import FlowPair, read_middlebury, read_sintel
from kinetrack.datasets._laser import LaserScans, read_laser_scans
from kinetrack.datasets._homography import HOMOGRAPHY_PAIRS, HomographyPair, read_homography_pair
from kinetrack.datasets._mot import MotRecords, read_mot, write_mot
from kinetrack.datasets._otb import OtbSequence, read_otb
from kinetrack.datasets._root import DATA_ENV, data_path, data_root
from kinetrack.datasets._synthetic import GroundTruth, RecordedScene, read_synthetic, write_synthetic

__all__ = [
    "CDNET_LABELS",
    "DATA_ENV",
    "ChangeSequence",
    "FlowPair",
    "HOMOGRAPHY_PAIRS",
    "GroundTruth",
    "HomographyPair",
    "LaserScans",
    "MotRecords",
    "OtbSequence",
    "RecordedScene",
    "data_path",
    "data_root",
    "read_cdnet",
    "read_davis",
    "read_flo",
    "read_homography_pair",
    "read_laser_scans",
    "read_middlebury",
    "read_mot",
    "read_otb",
    "read_sintel",
    "read_synthetic",
    "write_flo",
    "write_mot",
    "write_synthetic",
]
