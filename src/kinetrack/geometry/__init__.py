"""Geometry of two views: the DLT family, geometric errors, refinement, robust estimation,
calibrated two-view geometry (essential matrix, relative pose, triangulation).

Conventions: points are ``(N, 2)`` float64 ``(x, y)``; homographies ``(3, 3)`` float64 with
``x' ~ H x`` and ``H[2, 2] = 1``; error functions return **squared** distances per
correspondence (px^2), compared with ``inlier_threshold(...) ** 2``. Equations follow
Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., ch. 4 (``docs/REFERENCE.md`` sec. 2).
Boxes ``(x, y, w, h)`` and their overlaps (:func:`iou_matrix`, :func:`box_iou`) are here too:
their home for the trackers; their code is :mod:`kinetrack.evaluation`'s, the bottom layer,
whose metrics need them.
"""

from kinetrack.evaluation import box_iou, iou_matrix
from kinetrack.geometry._dlt import (
    affine_transform,
    camera_matrix_dlt,
    fundamental_matrix,
    homography_dlt,
    homography_inhomogeneous,
    similarity_normalization,
)
from kinetrack.geometry._epipolar import decompose_essential, essential_from_pose, triangulate_points
from kinetrack.geometry._errors import (
    ReprojectionError,
    algebraic_error,
    epipolar_sampson_error,
    inlier_threshold,
    reprojection_error,
    sampson_error,
    symmetric_transfer_error,
    transfer_error,
)
from kinetrack.geometry._models import AffineModel, EssentialModel, FundamentalModel, HomographyModel, RobustModel
from kinetrack.geometry._ransac import METHODS, RansacResult, ransac, ransac_trials
from kinetrack.geometry._refine import refine_homography
from kinetrack.geometry._robust import (
    AffineResult,
    EssentialResult,
    FundamentalResult,
    HomographyResult,
    RobustResult,
    find_affine,
    find_essential,
    find_fundamental,
    find_homography,
)
from kinetrack.geometry._transforms import chain_homographies, compose, invert, normalize_homography, warp_image, warp_points

__all__ = [
    "METHODS",
    "AffineModel",
    "AffineResult",
    "EssentialModel",
    "EssentialResult",
    "FundamentalModel",
    "FundamentalResult",
    "HomographyModel",
    "HomographyResult",
    "RansacResult",
    "ReprojectionError",
    "RobustModel",
    "RobustResult",
    "affine_transform",
    "algebraic_error",
    "box_iou",
    "camera_matrix_dlt",
    "chain_homographies",
    "compose",
    "decompose_essential",
    "epipolar_sampson_error",
    "essential_from_pose",
    "find_affine",
    "find_essential",
    "find_fundamental",
    "find_homography",
    "fundamental_matrix",
    "homography_dlt",
    "homography_inhomogeneous",
    "inlier_threshold",
    "invert",
    "iou_matrix",
    "normalize_homography",
    "ransac",
    "ransac_trials",
    "refine_homography",
    "reprojection_error",
    "sampson_error",
    "similarity_normalization",
    "symmetric_transfer_error",
    "transfer_error",
    "triangulate_points",
    "warp_image",
    "warp_points",
]


def __getattr__(name: str):
    if name == "RansacOutcome":  # the old name of RansacResult, kept for one release (#20: results are *Result)
        from kinetrack._deprecation import moved

        return moved("kinetrack.geometry.RansacOutcome", "kinetrack.geometry.RansacResult", lambda: RansacResult)
    raise AttributeError(f"module 'kinetrack.geometry' has no attribute {name!r}")
