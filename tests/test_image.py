import numpy as np
import pytest

from kinetrack.image import as_float, as_uint8, check_image, to_gray


def test_uint8_float_round_trip_is_exact():
    image = np.arange(256, dtype=np.uint8).reshape(16, 16)
    assert np.array_equal(as_uint8(as_float(image)), image)


def test_to_gray_matches_opencv_luma():
    import cv2

    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    ours = to_gray(rgb) * 255
    theirs = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    assert np.abs(ours - theirs).max() <= 0.51  # OpenCV rounds to uint8


@pytest.mark.parametrize(
    ("image", "error", "match"),
    [
        ([[1, 2]], TypeError, "numpy array"),
        (np.zeros((3, 3, 4)), ValueError, r"\(H, W\) or \(H, W, 3\)"),
        (np.zeros((0, 3)), ValueError, "empty"),
        (np.zeros((3, 3), np.int32), TypeError, "dtype=int32"),
    ],
)
def test_check_image_names_the_problem(image, error, match):
    with pytest.raises(error, match=match):
        check_image(image, "frame")
