"""Tracker body model: centreline against tifish.body.centreline, batching, rotations."""
import numpy as np
from scipy.spatial.transform import Rotation

from tifish.body.centreline import centreline_from_curvature
from tifish.body.larva import default_larva
from tifish.track.model import BodyModel, matrix_to_quat, rotvec_to_matrix, rotvec_to_matrix_batch


def model():
    morph, L = default_larva(3.0)
    return BodyModel(morph, L)


def test_centreline_equals_body_module():
    m = model()
    rng = np.random.default_rng(0)
    for _ in range(3):
        c = rng.normal(0, 6, m.n_control) / m.length
        r, theta = m.head_frame(c)
        ref = centreline_from_curvature(m.s, m.curvature(c))
        assert np.max(np.abs(r - ref.r)) < 1e-6 * m.length
        assert np.allclose(theta, ref.theta, atol=1e-12)


def test_curvature_zero_on_head_and_tip_and_controls_recovered():
    m = model()
    c = np.array([1.0, -2.0, 3.0, -1.0, 2.0, 0.5]) / m.length
    k = m.curvature(c)
    assert np.all(k[m.s < 0.1 * m.length] == 0) and abs(k[-1]) < 1e-12
    assert np.allclose(m.control_from_curvature(m.s, k), c)


def test_batched_world_equals_single():
    m = model()
    rng = np.random.default_rng(2)
    X = rng.normal(0, 0.3, (4, m.n_state))
    R_ref = Rotation.from_rotvec([0.2, -0.1, 0.7]).as_matrix()
    cb, lb, db = m.world_batch(X, R_ref)
    for i in range(4):
        pos, R, c = m.split(X[i], R_ref)
        centre, lateral, dorsal = m.world(pos, R, c)
        assert np.allclose(cb[i], centre, atol=1e-15) and np.allclose(lb[i], lateral)
        assert np.allclose(db[i], dorsal)
    # Lateral normals are unit and perpendicular to the centreline's tangent.
    t = np.gradient(cb[0], axis=0)
    assert np.allclose(np.linalg.norm(lb[0], axis=1), 1.0)
    assert np.max(np.abs(np.sum(t * lb[0], axis=1)) / np.linalg.norm(t, axis=1)) < 2e-2


def test_rotations_against_scipy():
    rng = np.random.default_rng(3)
    V = rng.normal(0, 1.0, (5, 3))
    V[0] = 1e-9
    ref = Rotation.from_rotvec(V).as_matrix()
    assert np.allclose(rotvec_to_matrix_batch(V), ref, atol=1e-12)
    assert np.allclose(rotvec_to_matrix(V[2]), ref[2], atol=1e-12)
    q = matrix_to_quat(ref)
    assert np.allclose(Rotation.from_quat(q, scalar_first=True).as_matrix(), ref)
    m = model()
    x = m.state(np.array([1e-3, 2e-3, 0]), ref[1], np.ones(6) / m.length, ref[2])
    pos, R, c = m.split(x, ref[2])
    assert np.allclose(R, ref[1]) and np.allclose(c, 1 / m.length)


def test_world_jacobian_equals_finite_differences():
    m = model()
    rng = np.random.default_rng(4)
    R_ref = Rotation.from_rotvec([0.3, -0.2, 1.1]).as_matrix()
    for x in (np.r_[0.1, -0.2, 0.05, np.zeros(3), rng.normal(0, 4, m.n_control)],
              np.r_[rng.normal(0, 0.3, 6), rng.normal(0, 4, m.n_control)]):
        centre, lateral, dorsal, dc, dl, dd = m.world_jacobian(x, R_ref)
        cb, lb, db = m.world_batch(x[None], R_ref)
        assert np.allclose(centre, cb[0], atol=1e-15) and np.allclose(lateral, lb[0], atol=1e-15)
        assert np.allclose(dorsal, db[0], atol=1e-15)
        h = 1e-6
        E = h * np.eye(x.size)
        cp, lp, dp = m.world_batch(x + E, R_ref)
        cm, lm, dm = m.world_batch(x - E, R_ref)
        for an, fd, unit in ((dc, (cp - cm) / (2 * h), m.length), (dl, (lp - lm) / (2 * h), 1.0),
                             (dd, ((dp - dm) / (2 * h)).T, 1.0)):
            fd = np.moveaxis(fd, 0, -1) if fd.ndim == 3 else fd
            assert np.max(np.abs(an - fd)) < 1e-7 * unit
