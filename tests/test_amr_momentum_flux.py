"""Momentum refluxing at coarse-fine boundaries (`tifish.amr.momentum_flux`).

Independent answers: the composite momentum Σ V H summed here from the face arrays (a
periodic box has no boundary flux, so a conservative predictor changes Σ u V by nothing),
and the exact H = Σ_a ∂_a(ν ∂_a u_c - u_a u_c) of an analytic field, differentiated
numerically.
"""
import math

import numpy as np
import pytest

ti = pytest.importorskip("taichi")

NU = 0.01
K = 2 * math.pi


def field(X, c, h):
    """A smooth periodic velocity (m/s) that is not divergence free (every term counts)."""
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    return [np.sin(K * x) * np.cos(K * y) + 0.3 * np.cos(K * z) + 0.2,
            -np.cos(K * x) * np.sin(K * y) + 0.4 * np.sin(K * (x + z)) - 0.1,
            0.5 * np.cos(K * (x - y)) + 0.3][c]


@pytest.fixture(scope="module")
def runtime():
    import tifish
    tifish.init(arch="cpu", precision="f64", quiet=True)


def rhs(boxes, n0=16, tangential=True, normal=False):
    """The flow and its H (every level, refluxed as asked) for `field` on a unit box."""
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.amr import flow_sequences
    from tifish.amr.replay import direct

    hier = Hierarchy.from_boxes((n0, n0, n0), 1.0 / n0, boxes, refine_ratio=4)
    flow = AMRFlow(hier, ti.f64, 1.0, NU)
    flow.reflux_tangential, flow.reflux_normal = tangential, normal
    flow.set_velocity(field)
    flow._check_flux_rows()
    flow_sequences.momentum_rhs(flow, direct, new=0)      # every level's H, then refluxed
    return flow, [[lf.H[c][0].to_numpy() for c in range(3)] for lf in flow.levels]


def composite_sums(flow, H, extended: bool):
    """(Σ V H_c, Σ V |H_c|) per component over the composite grid's faces: every face once
    (canonical copies), coarse faces the finer level covers left out; ``extended``: the
    fine faces on a coarse-fine boundary normal to c have the extended CV ((r+1)/2 h)."""
    from tifish.amr.face_ghosts import _wrap_periodic, canonical_face, face_restriction_table

    hier, r = flow.hier, flow.hier.refine_ratio
    out = []
    for c in range(3):
        e = np.eye(3, dtype=np.int64)[c]
        tot = np.zeros(2)
        for l, lay in enumerate(hier.levels):
            _, G = lay.interior_cells()
            F = np.unique(_wrap_periodic(lay, np.concatenate([G, G + e])), axis=0)
            flat = canonical_face(lay, F, c)
            vol = np.full(len(F), lay.h ** 3)
            if l + 1 < hier.n_levels:
                covered, _ = face_restriction_table(hier.levels[l + 1], lay, r, c)
                keep = ~np.isin(flat, covered)
                flat, vol, F = flat[keep], vol[keep], F[keep]
            if l and extended:
                inner = lay.covers(lay.wrap(F)) & lay.covers(lay.wrap(F - e))
                vol = np.where(inner, vol, vol * (r + 1) / 2)
            x = H[l][c][flat]
            tot += [np.sum(x * vol), np.sum(np.abs(x) * vol)]
        out.append(tot)
    return np.array(out)


SLAB = [((0.25, 0.0, 0.0), (0.625, 1.0, 1.0))]     # refined across x only: no corners
BOX = [((0.25, 0.25, 0.0), (0.625, 0.5, 1.0))]


def test_slab_tangential_momentum_conserved(runtime):
    """Refluxing makes Σ V H of the components tangential to the coarse-fine planes (v, w)
    vanish to rounding; without it they do not."""
    flow, H = rhs(SLAB)
    rel = composite_sums(flow, H, extended=False)
    assert np.all(np.abs(rel[1:, 0]) <= 1e-13 * rel[1:, 1])
    flow, H = rhs(SLAB, tangential=False)
    rel = composite_sums(flow, H, extended=False)
    assert np.all(np.abs(rel[1:, 0]) >= 1e-5 * rel[1:, 1])


def test_slab_extended_normal_cvs_conserve_all(runtime):
    """With the normal component's extended fine CVs too, all three components are
    conserved to rounding; the normal one is not without them."""
    flow, H = rhs(SLAB, normal=True)
    rel = composite_sums(flow, H, extended=True)
    assert np.all(np.abs(rel[:, 0]) <= 1e-13 * rel[:, 1])
    flow, H = rhs(SLAB)
    rel = composite_sums(flow, H, extended=True)
    assert abs(rel[0, 0]) >= 1e-4 * rel[0, 1]


def test_box_w_conserved(runtime):
    """A refined box periodic in z: w is tangential to every coarse-fine plane and has no
    partial coarse CV side, so it is conserved to rounding."""
    flow, H = rhs(BOX)
    rel = composite_sums(flow, H, extended=False)
    assert abs(rel[2, 0]) <= 1e-13 * rel[2, 1]


def exact_h(X, c):
    """Σ_a ∂_a(ν ∂_a u_c - u_a u_c) of `field` at points X (m, 3), central differences."""
    d = 1e-4
    out = np.zeros(len(X))
    for a in range(3):
        e = np.zeros(3)
        e[a] = d

        def flux(P):
            grad = (field(P + e, c, 0) - field(P - e, c, 0)) / (2 * d)
            return NU * grad - field(P, a, 0) * field(P, c, 0)
        out += (flux(X + e) - flux(X - e)) / (2 * d)
    return out


def refluxed_error(n0):
    """max |H - exact| over the refluxed coarse faces, per (c, a, side) group."""
    from tifish.amr.face_ghosts import face_dims, face_flat
    from tifish.amr.momentum_flux import momentum_flux_rows

    flow, H = rhs(BOX, n0=n0)
    lay = flow.hier.levels[0]
    out = []
    for t in momentum_flux_rows(flow.hier.levels[1], lay, 4, normal=False):
        d = face_dims(lay, t.c)
        loc = np.stack(np.meshgrid(*[np.arange(k) for k in d], indexing="ij"),
                       -1).reshape(-1, 3)
        pos = np.zeros((lay.n_blocks * len(loc) + 1, 3))
        for s in range(lay.n_blocks):
            p = (lay.blocks[s] * lay.block + loc - lay.ghost + 0.5) * lay.h
            p[:, t.c] -= 0.5 * lay.h
            pos[face_flat(lay, s, loc, t.c)] = p
        out.append(np.max(np.abs(H[0][t.c][t.dst] - exact_h(pos[t.dst], t.c))))
    return np.array(out)


def test_refluxed_coarse_faces_consistent(runtime):
    """The refluxed coarse H converges to the exact one (the half-refined CV sides beside
    the fine region's corners included): the error falls by ≥ 2 per refinement."""
    coarse, fine = refluxed_error(16), refluxed_error(32)
    assert len(coarse) == 8
    assert np.all(fine <= coarse / 2)
