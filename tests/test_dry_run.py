"""`simulate --dry-run` (tifish.run.dry_run): the figures it prints against their sources."""
import numpy as np
import pytest

pytest.importorskip("taichi")


def test_dry_run_reports_the_grid_it_would_run_and_writes_nothing(tmp_path):
    from tifish.run.domain import motion_domain
    from tifish.run.dry_run import dry_run
    from tifish.synth.steady import steady_swimmer
    from tifish.body.kinematics import BodyKinematics
    from tifish.io.sequence import read_sequence, write_sequence

    seq_path = tmp_path / "s.h5"
    write_sequence(seq_path, steady_swimmer(cycles=0.5, stations=41))
    before = set(tmp_path.iterdir())
    d = dry_run(seq_path, "ci", "cpu", None, {"duration": 0.002, "precision": "f64"}, steps=2)
    assert set(tmp_path.iterdir()) == before
    kin = BodyKinematics(read_sequence(seq_path))
    dom = motion_domain(kin, kin.length / 20.0, 0.5 * kin.length, float(kin.seq.time[0]) + 0.002)
    n = int(np.prod(dom.shape))
    assert d["cells_per_level"] == [n] and d["active_cells"] == n
    # u, v, w, p and the two AB2 histories at least, in f64
    assert d["memory_bytes"] >= 8 * n * 4 + 8 * 2 * 3 * n
    assert d["steps"] == int(np.ceil(0.002 / d["dt"]))
    assert d["estimated_wall_s"] == pytest.approx(d["step_s"] * d["steps"])


def test_flow_bytes_counts_the_hierarchy_tables():
    """`flow_bytes` on a refined flow reaches every array, the ghost tables nested in the
    levels included (it once stopped four attributes deep and missed most of them):
    against the arrays listed by hand."""
    import math

    import taichi as ti

    import tifish
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.run.dry_run import flow_bytes

    tifish.init(arch="cpu", precision="f64", quiet=True)
    L = 2 * math.pi
    hier = Hierarchy.from_boxes((16, 16, 4), L / 16, [((2.0, 2.0, 0.2), (4.0, 4.0, 1.4))])
    flow = AMRFlow(hier, ti.f64, 1000.0, 1.0)

    def nbytes(a):
        return int(np.prod(a.shape)) * (4 if a.dtype in (ti.f32, ti.i32) else 8)

    listed = {}
    for lf in flow.levels:
        for c in range(3):
            for a in [lf.u[c], *lf.H[c]]:
                listed[id(a)] = nbytes(a)
            for t in (lf.ghosts[c], lf.own[c]):
                for a in (t.copy_rows, t.copy_src, t.copy_weight, t.rows, t.ptr, t.src,
                          t.weight):
                    listed[id(a)] = nbytes(a)
    for m in flow.poisson.mg:
        for t in m.ghosts_colour:
            for a in (t.copy_rows, t.copy_src, t.copy_weight, t.rows, t.ptr, t.src, t.weight):
                listed[id(a)] = nbytes(a)
    total = flow_bytes(flow)
    assert total >= sum(listed.values()) > 0
