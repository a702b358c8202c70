"""tifish.amr.flow_sequences: the refined flow's steps give the same numbers with their launch
sequences replayed from graphs as launched from Python, and the projection's own-face
synchronisation leaves what the full one leaves."""
import math

import numpy as np
import pytest
import taichi as ti

import tifish


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


def _steps(replay: bool) -> list[np.ndarray]:
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.amr.poisson import CompositePoisson
    from tifish.validate import amr_tgv

    L = 2 * math.pi
    size = np.array([L, L, L / 4])
    lo, hi = (np.asarray(b) * size for b in amr_tgv.BOX)
    hier = Hierarchy.from_boxes((16, 16, 4), L / 16, [(lo, hi)])
    old = CompositePoisson.replay
    CompositePoisson.replay = replay
    try:
        flow = AMRFlow(hier, ti.f64, 1000.0, 1000.0 * amr_tgv.NU, tolerance=1e-5,
                       velocity_scale=amr_tgv.SPEED)
        flow.set_velocity(amr_tgv.exact(0.0))
        flow.project(None)
        for dt in (0.02, 0.025, 0.02):          # dt changes: the AB2 graph's inputs
            flow.step(dt)
        return [a.to_numpy() for lf in flow.levels for a in [*lf.u, *lf.H[0], *lf.H[1]]] + \
            [a.to_numpy() for a in flow.p]
    finally:
        CompositePoisson.replay = old


def test_replayed_steps_are_bitwise_the_direct_ones():
    direct, replayed = _steps(False), _steps(True)
    assert max(np.abs(a).max() for a in direct) > 0.1
    for a, b in zip(direct, replayed):
        np.testing.assert_array_equal(a, b)


def test_own_face_synchronisation_gives_the_full_ones_divergence():
    """After a step and a forcing-like change of canonical face copies, the divergence after
    `synchronise_own_faces` equals the one after the full `synchronise_velocity`."""
    from tifish.amr import flow_sequences as FS
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.amr.replay import direct
    from tifish.validate import amr_tgv

    L = 2 * math.pi
    size = np.array([L, L, L / 4])
    lo, hi = (np.asarray(b) * size for b in amr_tgv.BOX)
    flow = AMRFlow(Hierarchy.from_boxes((16, 16, 4), L / 16, [(lo, hi)]), ti.f64, 1000.0, 1.0)
    flow.set_velocity(amr_tgv.exact(0.0))
    rng = np.random.default_rng(7)
    for l in range(flow.hier.n_levels):
        for c in range(3):
            flat, _ = flow.own_faces(l, c)               # one copy of every face
            u = flow.levels[l].u[c].to_numpy()
            u[flat] += 0.1 * rng.standard_normal(len(flat))
            flow.levels[l].u[c].from_numpy(u)
    before = [lf.u[c].to_numpy() for lf in flow.levels for c in range(3)]
    out = []
    for sync in (FS.synchronise_own_faces, FS.synchronise_velocity):
        for i, (lf, c) in enumerate((lf, c) for lf in flow.levels for c in range(3)):
            lf.u[c].from_numpy(before[i])
        sync(flow, direct)
        FS.divergence(flow, direct, flow.div)
        out.append([d.to_numpy()[lay.interior_cells()[0]]
                    for d, lay in zip(flow.div, flow.hier.levels)])
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)
    assert max(np.abs(a).max() for a in out[0]) > 1e-3       # the change shows
