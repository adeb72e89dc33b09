"""Image conventions: ``(H, W)`` gray or ``(H, W, 3)`` RGB, ``uint8`` or ``float32`` in [0, 1].

Every other module converts its input through these functions, so the convention is checked
in one place.
"""

from kinetrack.image._convert import as_float, as_uint8, check_image, to_gray
from kinetrack.image._sample import sample_bilinear

__all__ = ["as_float", "as_uint8", "check_image", "sample_bilinear", "to_gray"]
