"""Kinetrack: see what moves in video.

Dense optical flow (:mod:`kinetrack.flow`), robust camera motion (:mod:`kinetrack.geometry`),
minimum-delay moving-object detection (:mod:`kinetrack.detection`), tracking
(:mod:`kinetrack.tracking`) and Gaussian-process maps (:mod:`kinetrack.mapping`), built on
pixels in and out (:mod:`kinetrack.image`, :mod:`kinetrack.video`), synthetic scenes with
complete ground truth (:mod:`kinetrack.synth`) and dataset readers (:mod:`kinetrack.datasets`).
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
