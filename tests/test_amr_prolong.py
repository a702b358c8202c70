"""Regrid transfers (tifish.amr.prolong) against independent answers: the divergence of each
new fine cell (computed here from the face arrays) equals its coarse cell's, fields the
interpolation holds exactly are reproduced, and smooth fields converge at third order."""
import math

import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.validate.amr_tgv import exact
from tifish.amr.face_ghosts import canonical_face
from tifish.amr.flow import AMRFlow
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.prolong import (_local_laplacian_pinv, new_parent_cells, prolong_cells,
                                prolong_velocity)


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


# the Taylor-Green face means of `amr-tgv` (U = k = 1: solenoidal)
_tgv = exact(0.0)


def _hier(n0, box, ratio=4):
    L = 2 * math.pi
    size = np.array([L, L, L / 4])
    lo, hi = (np.asarray(b) * size for b in box)
    return Hierarchy.from_boxes((n0, n0, n0 // 4), L / n0, [(lo, hi)], refine_ratio=ratio)


A = ((0.125, 0.25, 0.0), (0.5, 0.625, 1.0))
B = ((0.25, 0.125, 0.0), (0.625, 0.5, 1.0))


def _flow(hier, fn):
    f = AMRFlow(hier, ti.f64, 1.0, 0.01)
    f.set_velocity(fn)
    return f


def _faces(flow, l):
    return [u.to_numpy() for u in flow.levels[l].u]


def _child_divergence(level, u, P, r):
    """(M, r³) flux divergence of the children of coarse cells P, from canonical faces."""
    span = np.stack(np.meshgrid(*[np.arange(r)] * 3, indexing="ij"), -1).reshape(-1, 3)
    G = P[:, None, :] * r + span[None]
    d = np.zeros(G.shape[:2])
    for c in range(3):
        e = np.eye(3, dtype=np.int64)[c]
        d += u[c][canonical_face(level, G + e, c)] - u[c][canonical_face(level, G, c)]
    return d


@pytest.mark.parametrize("ratio,keep", [(2, False), (4, False), (4, True)])
def test_new_children_have_their_coarse_cells_divergence(ratio, keep):
    old = _hier(16, A, ratio)
    new = _hier(16, B, ratio)
    f = _flow(old, _tgv)
    pu = _faces(f, 0)
    if keep:     # the old level's faces kept: the coarse faces are their means (synchronised)
        held, ou = old.levels[1], _faces(f, 1)
    else:        # all new: a divergent coarse field, each child must inherit its divergence
        rng = np.random.default_rng(1)
        pu = [a + 0.1 * rng.standard_normal(a.shape) for a in pu]
        held, ou = None, None
    u = prolong_velocity(new.levels[0], pu, new.levels[1], held, ou, ratio)
    P = new_parent_cells(new.levels[1], held, ratio)
    assert len(P) > 0
    got = _child_divergence(new.levels[1], u, P, ratio)
    coarse = np.zeros(len(P))
    for c in range(3):
        e = np.eye(3, dtype=np.int64)[c]
        coarse += (pu[c][canonical_face(new.levels[0], P + e, c)]
                   - pu[c][canonical_face(new.levels[0], P, c)])
    # flux units: a child's face-flux difference is the coarse one over r
    np.testing.assert_allclose(got, np.repeat(coarse[:, None] / ratio, ratio ** 3, 1),
                               atol=1e-12)


def test_faces_the_old_level_held_are_copied_bit_for_bit():
    old, new = _hier(16, A), _hier(16, B)
    f = _flow(old, _tgv)
    ou = _faces(f, 1)
    u = prolong_velocity(new.levels[0], _faces(f, 0), new.levels[1], old.levels[1], ou, 4)
    from tifish.amr.prolong import own_faces
    for c in range(3):
        dst, F = own_faces(new.levels[1], c)
        src = canonical_face(old.levels[1], F, c)
        held = src >= 0
        assert held.any() and (~held).any()
        assert np.array_equal(u[c][dst[held]], ou[c][src[held]])


def test_a_linear_solenoidal_field_is_prolonged_exactly():
    def linear(X, c, _h):      # u = (0.3 + 0.2y, -0.1 + 0.4x, 0.05): divergence free
        return [0.3 + 0.2 * X[:, 1], -0.1 + 0.4 * X[:, 0], np.full(len(X), 0.05)][c]
    old, new = _hier(16, A), _hier(16, B)
    f = _flow(old, linear)
    g = _flow(new, linear)
    u = prolong_velocity(new.levels[0], _faces(f, 0), new.levels[1], None, None, 4)
    for c, want in enumerate(_faces(g, 1)):
        from tifish.amr.prolong import own_faces
        dst, _ = own_faces(new.levels[1], c)
        np.testing.assert_allclose(u[c][dst], want[dst], atol=1e-13)


def test_smooth_fields_converge_at_third_order():
    errs = []
    for n0 in (16, 32):
        old, new = _hier(n0, A), _hier(n0, B)
        f, g = _flow(old, _tgv), _flow(new, _tgv)
        u = prolong_velocity(new.levels[0], _faces(f, 0), new.levels[1], None, None, 4)
        from tifish.amr.prolong import own_faces
        e = 0.0
        for c in range(2):
            dst, _ = own_faces(new.levels[1], c)
            e = max(e, float(np.max(np.abs(u[c][dst] - _faces(g, 1)[c][dst]))))
        errs.append(e)
    assert math.log2(errs[0] / errs[1]) > 2.7, errs


def test_cells_interpolate_quadratics_exactly_and_keep_held_cells():
    old, new = _hier(16, A), _hier(16, B)
    quad = lambda G, h: (0.1 + ((G + 0.5) * h)[:, 0] ** 2
                         - 0.3 * ((G + 0.5) * h)[:, 0] * ((G + 0.5) * h)[:, 1])

    def array(lay):
        flat, G = lay.interior_cells()
        a = np.zeros(lay.size)
        a[flat] = quad(G, lay.h)
        return a
    # a quadratic's cell means differ from its centre values by h²/12 per x² term: both
    # levels sample centre values, which the triquadratic reproduces exactly
    x = prolong_cells(new.levels[0], array(new.levels[0]), new.levels[1], old.levels[1],
                      array(old.levels[1]), 4)
    flat, G = new.levels[1].interior_cells()
    np.testing.assert_allclose(x[flat], quad(G, new.levels[1].h), atol=1e-12)


@pytest.mark.parametrize("r", [2, 4])
def test_local_neumann_solve_inverts_the_laplacian_on_zero_mean_data(r):
    P = _local_laplacian_pinv(r)
    n = r ** 3
    b = np.random.default_rng(0).standard_normal(n)
    b -= b.mean()
    idx = np.arange(n).reshape(r, r, r)
    A = np.zeros((n, n))     # the graph Laplacian again, from neighbour pairs
    for i in np.ndindex(r, r, r):
        for a in range(3):
            j = list(i)
            j[a] += 1
            if j[a] < r:
                p, q = idx[i], idx[tuple(j)]
                A[p, q] += 1; A[q, p] += 1; A[p, p] -= 1; A[q, q] -= 1
    np.testing.assert_allclose(A @ (P @ b), b, atol=1e-10)


def test_fine_faces_on_a_coarse_face_average_to_it_before_any_shift():
    from tifish.amr.prolong import interpolate_faces
    hier = _hier(16, B)
    f = _flow(_hier(16, A), _tgv)
    pu = _faces(f, 0)
    P = new_parent_cells(hier.levels[1], None, 4)
    q = np.stack(np.meshgrid(np.arange(1), np.arange(4), np.arange(4), indexing="ij"),
                 -1).reshape(-1, 3)
    F = P[:, None, :] * 4 + q[None]
    got = interpolate_faces(hier.levels[0], pu[0], F.reshape(-1, 3), 4, 0).reshape(len(P), -1)
    want = pu[0][canonical_face(hier.levels[0], P, 0)]
    np.testing.assert_allclose(got.mean(1), want, atol=1e-14)
