"""The level-layout panel (tifish.viz.level_layout) from a written flow snapshot."""
import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.io.amr_vtkhdf import read_snapshot, write_snapshot

H0 = 1.0 / 32
ORIGIN = np.array([0.1, -0.2, 0.3])


@pytest.fixture(scope="module")
def snapshot(tmp_path_factory):
    """Level 0: 32 × 32 × 16 cells (four 16³ blocks); level 1 (ratio 2, blocks of 8): an L of
    blocks on layer z = 1 (5 blocks) over a square on layer z = 2 (4 blocks); a sphere's skin
    of radius 0.12 centred on the finest level."""
    import trimesh

    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy

    tifish.init(arch="cpu", precision="f64", quiet=True)
    lower = [(2, 2, 1), (3, 2, 1), (4, 2, 1), (2, 3, 1), (2, 4, 1)]
    upper = [(2, 2, 2), (3, 2, 2), (2, 3, 2), (3, 3, 2)]
    hier = Hierarchy((32, 32, 16), H0, refine_ratio=2, block=8,
                     fine_blocks=[np.array(lower + upper)], origin=ORIGIN)
    flow = AMRFlow(hier, ti.f64, 1.0, 0.01, tolerance=1e-12)
    flow.set_velocity(lambda X, c, h: np.sin(2 * np.pi * X[:, (c + 1) % 3]))
    centre = ORIGIN + np.array([0.4, 0.4, 0.25])
    skin = trimesh.creation.icosphere(subdivisions=3, radius=0.12)
    skin.apply_translation(centre)
    path = write_snapshot(flow, tmp_path_factory.mktemp("snap") / "frame_00000.vtkhdf", 0.002,
                          skin=skin)
    return path, hier, centre


def test_the_plotted_blocks_are_those_the_plane_cuts(snapshot):
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    from tifish.viz.level_layout import layout_figure, mid_plane

    path, hier, centre = snapshot
    snap = read_snapshot(path, names=("vorticity",))
    z0 = mid_plane(snap)
    # finest level: fine cells 8..23 in z, so the plane is at the centre of fine cell 15
    assert z0 == pytest.approx(ORIGIN[2] + 15.5 * H0 / 2, abs=1e-15)
    ax = layout_figure(snap).axes[0]
    for l, lay in enumerate(hier.levels):
        extent = lay.block * lay.h
        lo = ORIGIN[2] + lay.blocks[:, 2] * extent
        want = int(np.sum((lo <= z0) & (z0 < lo + extent)))
        got = [p for p in ax.patches if isinstance(p, Rectangle) and p.get_gid() == f"level{l}"]
        assert len(got) == want, l
    assert [len([p for p in ax.patches if p.get_gid() == f"level{l}"]) for l in (0, 1)] == [4, 5]
    # the finest layer's image: 5 blocks of 8 × 8 cells with values, NaN around the L
    fine = ax.images[1].get_array()
    assert np.count_nonzero(np.isfinite(np.ma.filled(fine, np.nan))) == 5 * 64
    # the sphere cut at z0: a circle of radius √(R² - d²) (facets of the icosphere: 1 %)
    body = [c for c in ax.collections if isinstance(c, LineCollection) and c.get_gid() == "body"]
    assert len(body) == 1
    pts = np.concatenate(body[0].get_segments()) * 1e-3
    r = np.hypot(pts[:, 0] - centre[0], pts[:, 1] - centre[1])
    want_r = np.sqrt(0.12 ** 2 - (z0 - centre[2]) ** 2)
    assert np.abs(r / want_r - 1).max() < 0.02


def test_plot_writes_the_panel_of_a_snapshot(snapshot, tmp_path):
    from click.testing import CliRunner

    from tifish.cli import main

    path, _, _ = snapshot
    result = CliRunner().invoke(main, ["plot", str(path), "-o", str(tmp_path / "figs")])
    assert result.exit_code == 0, result.output
    png = tmp_path / "figs" / "level_layout.png"
    assert f"wrote {png}" in result.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_a_snapshot_that_is_not_overlapping_amr_is_one_line_exit_2(snapshot, tmp_path):
    import shutil

    import h5py
    from click.testing import CliRunner

    from tifish.cli import main

    image = tmp_path / "image.vtkhdf"
    with h5py.File(image, "w") as f:
        f.create_group("VTKHDF").attrs["Type"] = np.bytes_("ImageData")
    bare = tmp_path / "bare.vtkhdf"
    shutil.copy(snapshot[0], bare)
    with h5py.File(bare, "a") as f:
        del f["VTKHDF/Level1/CellData/vorticity"]
    for path, where in ((image, "/VTKHDF: attribute Type is 'ImageData', not 'OverlappingAMR'"),
                        (bare, "/VTKHDF/Level1/CellData/vorticity: missing")):
        result = CliRunner().invoke(main, ["plot", str(path), "-o", str(tmp_path / "figs")])
        assert result.exit_code == 2
        assert result.output.strip() == f"tifish: {path}: {where}"
