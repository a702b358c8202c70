"""Sphere point clouds of the validation cases: volumes, extent, retraction."""
import numpy as np
import pytest

from tifish.body.sphere import sphere_cloud


@pytest.mark.parametrize("retraction", [0.0, 0.1 / 8, 0.3 / 8])
def test_retracted_cloud_keeps_the_volume_and_moves_inside(retraction):
    """Σ ΔV = 4π R³/3 for any retraction; the outermost points sit half a spacing below
    R − retraction (the shell layout), and the centroid stays at the centre."""
    R, h = 0.5, 1.0 / 8
    spacing = 0.75 * h
    pos, vol = sphere_cloud(R, spacing, centre=(0.2, -0.1, 0.3), retraction=retraction)
    assert vol.sum() == pytest.approx(4 / 3 * np.pi * R ** 3, rel=1e-12)
    r = np.linalg.norm(pos - [0.2, -0.1, 0.3], axis=1)
    n_shells = max(1, int(round((R - retraction) / spacing)))
    outer = (R - retraction) - 0.5 * (R - retraction) / n_shells
    assert r.max() == pytest.approx(outer, rel=1e-12)
    assert np.abs((pos * vol[:, None]).sum(0) / vol.sum() - [0.2, -0.1, 0.3]).max() < 0.02 * h


def test_bad_retraction_is_refused():
    with pytest.raises(ValueError, match="retraction"):
        sphere_cloud(0.5, 0.1, retraction=0.5)
    with pytest.raises(ValueError, match="retraction"):
        sphere_cloud(0.5, 0.1, retraction=-0.01)
