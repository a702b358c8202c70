"""`simulate` on a fixed refined hierarchy (`tifish.run.refined_loop`) against the uniform
run at the finest spacing (a second method)."""
import numpy as np
import pytest

import tifish

pytest.importorskip("taichi")


def _runs(**extra):
    from tifish.body.kinematics import BodyKinematics
    from tifish.run.config import load_preset
    from tifish.run.loop import FlowRun
    from tifish.run.refined_loop import RefinedFlowRun
    from tifish.synth.steady import steady_swimmer

    tifish.init(arch="cpu", precision="f64", quiet=True)
    kin = BodyKinematics(steady_swimmer(cycles=0.5, stations=41))
    common = dict(cells_per_length=20.0, margin=1.0, duration=0.0005, **extra)
    refined = RefinedFlowRun(kin, load_preset("ci", None, levels=2, refine_ratio=2, **common))
    uniform = FlowRun(kin, load_preset("ci", None, **common))
    return refined, uniform


def test_the_body_on_the_finest_level_gives_the_uniform_runs_loads():
    """Level 0 at ℓ/10, level 1 at ℓ/20 around the swept body, against ℓ/20 everywhere: the
    same immersed-boundary forces and bending moments (measured: 3e-5 of the peak |M| over
    4 ms of the demo), on a quarter of the cells."""
    refined, uniform = _runs()
    while not refined.finished:
        refined.advance_to_next_output()
        uniform.advance_to_next_output()
    assert refined.steps == uniform.steps
    a, b = refined.results(), uniform.results()
    for key in ("beam/M", "fluid/ib_total_force", "fluid/skin_total_force"):
        scale = np.abs(b[key]).max()
        assert np.abs(a[key] - b[key]).max() < 1e-3 * scale, key
    cells = a["grid/cells"][0]
    assert len(cells) == 2 and cells.sum() * 4 < b["grid/cells"][0, 0]
    # a skin that reaches past the finest level stops the run instead of reading zeros
    import dataclasses

    from tifish.amr.patch import SupportError

    skin = refined.stress.skin
    surface = skin.surface
    extent = refined.patch.grid.h * np.asarray(refined.patch.grid.shape)
    skin.surface = lambda t: dataclasses.replace(surface(t), centres=surface(t).centres
                                                 + np.array([extent[0], 0.0, 0.0]))
    with pytest.raises(SupportError, match="skin stress samples"):
        refined._sample(refined.time)


def test_a_refined_level_that_reaches_the_walls_is_refused():
    from tifish.errors import InputError

    with pytest.raises(InputError, match="margin"):
        _runs_small_margin()


def test_the_block_size_is_a_setting_and_a_bad_one_is_refused_in_one_line():
    from tifish.body.kinematics import BodyKinematics
    from tifish.errors import InputError
    from tifish.run.config import load_preset
    from tifish.run.refined_loop import motion_hierarchy
    from tifish.synth.steady import steady_swimmer

    kin = BodyKinematics(steady_swimmer(cycles=0.5, stations=41))
    common = dict(levels=2, refine_ratio=2, cells_per_length=40.0, margin=1.0)
    for block in (8, 16):
        cfg = load_preset("ci", None, block=block, **common)
        hier, _ = motion_hierarchy(kin, cfg, 0.0, 0.001)
        assert all(lay.block == block for lay in hier.levels[1:])     # level 0 has its own
    for bad in (7, 2, 128, 8.0, True):
        with pytest.raises(InputError, match=r"\[simulation\]\.block"):
            load_preset("ci", None, block=bad, **common)
    cfg = load_preset("ci", None, block=12, **common)   # allowed; 128 × 96 × 96 cells: no
    with pytest.raises(InputError, match=r"not whole blocks of 12"):
        motion_hierarchy(kin, cfg, 0.0, 0.001)


def _runs_small_margin():
    from tifish.body.kinematics import BodyKinematics
    from tifish.run.config import load_preset
    from tifish.run.refined_loop import RefinedFlowRun
    from tifish.synth.steady import steady_swimmer

    tifish.init(arch="cpu", precision="f64", quiet=True)
    kin = BodyKinematics(steady_swimmer(cycles=0.5, stations=41))
    return RefinedFlowRun(kin, load_preset("ci", None, levels=2, refine_ratio=2,
                                           cells_per_length=20.0, margin=0.2, duration=0.001))


def test_flow_every_writes_every_kth_frame_with_the_runs_hierarchy(tmp_path):
    """`simulate(..., flow_every=2)` on a refined preset: frames 0 and 2 of 3, each holding
    both levels with the blocks `motion_hierarchy` builds for that preset, at the output
    times, with the skin; the rerun recording shows each level's blocks at every frame, the
    finest ones around the body."""
    from tifish.body.kinematics import BodyKinematics
    from tifish.io.amr_vtkhdf import read_snapshot
    from tifish.io.sequence import write_sequence
    from tifish.run.config import load_preset
    from tifish.run.refined_loop import motion_hierarchy
    from tifish.run.simulate import simulate
    from tifish.synth.steady import steady_swimmer

    seq = steady_swimmer(cycles=0.5, stations=41)
    write_sequence(tmp_path / "seq.h5", seq)
    over = dict(levels=2, refine_ratio=2, cells_per_length=20.0, margin=1.0, duration=0.001,
                output_interval=0.0005, precision="f64")
    rrd = tmp_path / "run.rrd"
    out = simulate(tmp_path / "seq.h5", preset="ci", arch="cpu", quiet=True, overrides=over,
                   flow_every=2, rerun=("save", str(rrd)))
    folder = tmp_path / "seq.flow"
    assert out["flow"] == str(folder)
    assert sorted(p.name for p in folder.iterdir()) == ["frame_00000.vtkhdf", "frame_00002.vtkhdf"]
    kin = BodyKinematics(seq)
    t0 = float(seq.time[0])
    hier, _ = motion_hierarchy(kin, load_preset("ci", None, **over), t0, t0 + 0.001)
    for name, t in (("frame_00000.vtkhdf", t0), ("frame_00002.vtkhdf", t0 + 0.001)):
        snap = read_snapshot(folder / name)
        assert abs(snap["time"] - t) < 1e-12
        assert np.allclose(snap["origin"], hier.origin)
        assert [len(lv["boxes"]) for lv in snap["levels"]] == [lv.n_blocks for lv in hier.levels]
        assert [lv["h"] for lv in snap["levels"]] == pytest.approx([lv.h for lv in hier.levels])
        assert snap["skin"] is not None and snap["skin"][0].shape[1] == 3
    moved = read_snapshot(folder / "frame_00002.vtkhdf")["levels"][1]["vorticity"]
    assert np.isfinite(moved).all() and moved.max() > 0
    # the live view: every level's blocks at each of the 3 frames, coloured by level
    import rerun.chunk as chunk

    from tifish.body.skin import skin_mesh
    from tifish.viz.stream import level_colour

    logged = {}
    for ch in chunk.RrdReader(str(rrd)).stream():
        if ch.entity_path.startswith("/grid/level"):
            b = ch.to_record_batch()
            rows = [(np.asarray(c), np.asarray(hs), np.asarray(col)) for c, hs, col in zip(
                *(b.column(f"Boxes3D:{k}").to_pylist() for k in ("centers", "half_sizes", "colors")))]
            logged.setdefault(ch.entity_path, []).extend(rows)
    assert sorted(logged) == ["/grid/level0", "/grid/level1"]
    for l, lay in enumerate(hier.levels):
        rows = logged[f"/grid/level{l}"]
        assert len(rows) == 3
        centres, half, colours = rows[-1]
        assert len(centres) == lay.n_blocks
        assert np.allclose(half, lay.block * lay.h / 2)
        assert np.all(colours.astype(np.uint32) == int.from_bytes(bytes(level_colour(l)) + b"\xff", "big"))
    centres, half, _ = logged["/grid/level1"][-1]
    skin = np.asarray(skin_mesh(kin, t0 + 0.001, n_around=24, n_along=60).vertices)
    inside = np.any(np.all(np.abs(skin[:, None, :] - centres[None]) <= half[None], axis=-1), axis=1)
    assert inside.all()


def test_the_bodys_step_limit_is_on_the_finest_cells(monkeypatch):
    """The body's own Courant limit of a refined run is cfl·h/v on the finest level's h, as
    the uniform run's at that spacing (level 0's h, twice as large here, would let the tail
    cross twice the cells per step). The flow's limit and the cap are lifted to see it."""
    refined, uniform = _runs(max_dt=1.0)
    h = refined.hier.finest.h
    assert h == pytest.approx(uniform.domain.h) and refined.domain.h > 1.5 * h
    expect = refined.cfg.cfl * h / refined.body_speed
    for run in (refined, uniform):
        monkeypatch.setattr(run.solver, "cfl_dt", lambda cfl: float("inf"))
        assert run.time_step() == pytest.approx(expect, rel=1e-12)
