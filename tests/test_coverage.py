"""Predicted coverage of the projected body (`tifish.track.coverage`) against brute force."""
import numpy as np

from tifish.track.coverage import predicted


def test_strip_coverage_matches_brute_force_blur():
    r, sigma = 3.0, 1.3
    p = np.array([[[0.0, 0.0], [60.0, 0.0], [120.0, 0.0]]])
    a = np.tile([0.0, r], (1, 3, 1))
    b = np.tile([0.5 * r, 0.0], (1, 3, 1))  # the other half-axis, along the strip
    q = np.array([[[60.0, y] for y in (-6.0, -3.0, -1.0, 0.0, 2.0, 4.5)]])
    pairs = (np.repeat(np.arange(6), 2), np.tile([0, 1], 6), np.arange(0, 12, 2))
    pred = predicted(q, p, a, b, pairs, sigma)[0]
    # Brute force: rasterise the band |y| <= r on a fine grid and blur it with the Gaussian.
    fine = 0.01
    y = np.arange(-20, 20, fine)
    band = (np.abs(y) <= r).astype(float)
    for yi, val in zip(q[0, :, 1], pred):
        g = np.exp(-0.5 * ((y - yi) / sigma) ** 2)
        assert abs(np.sum(g * band) / np.sum(g) - val) < 2e-3
