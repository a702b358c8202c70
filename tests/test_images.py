"""Bilinear sampling of coverage images (`tifish.track.images`) against OpenCV."""
import cv2
import numpy as np

from tifish.track.images import sample


def test_bilinear_sampling_matches_opencv_remap():
    rng = np.random.default_rng(0)
    img = rng.random((30, 40)).astype(np.float32)
    q = rng.uniform(1, 28, (100, 2))
    val, inside = sample(img, q)
    ref = cv2.remap(img, q[:, 0].astype(np.float32).reshape(-1, 1), q[:, 1].astype(np.float32).reshape(-1, 1),
                    cv2.INTER_LINEAR).ravel()
    assert inside.all() and np.max(np.abs(val - ref)) < 1e-2  # remap uses 5-bit fixed-point weights
    assert not sample(img, np.array([[-1.0, 3.0]]))[1][0]
