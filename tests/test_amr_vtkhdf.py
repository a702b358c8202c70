"""Flow snapshots (tifish.io.amr_vtkhdf) read back by VTK's own vtkHDFReader."""
import subprocess
import sys

import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.io.amr_vtkhdf import (REFINED_CELL, grid_level, read_snapshot, write_overlapping_amr,
                                  write_snapshot)

vtk_hdf = pytest.importorskip("vtkmodules.vtkIOHDF")
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402

A = np.array([0.3, -0.2, 0.1])
G = np.array([[0.2, -0.1, 0.05], [0.4, 0.1, -0.3], [-0.25, 0.15, 0.2]])   # ∂u_c/∂x_a
CURL = np.array([G[2, 1] - G[1, 2], G[0, 2] - G[2, 0], G[1, 0] - G[0, 1]])
ORIGIN = np.array([-0.5, 0.1, 2.0])


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


def _linear(X, c, _h):
    """A linear field: its face mean is its value at the face centre, its cells' two-face
    mean the value at the cell centre, its curl constant."""
    return A[c] + (X - ORIGIN) @ G[c]


def _pressure(X):
    return 2.0 + X[:, 0] * X[:, 1] - 3.0 * X[:, 2] ** 2


def _two_levels():
    """16³ level 0 (periodic) over [0, 1)³ + ORIGIN, one 16³ block; level 1 (ratio 2, blocks
    of 8 fine cells = 0.25) over x ∈ [0.25, 0.75), y ∈ [0.25, 0.5), z ∈ [0.5, 0.75): 2 blocks."""
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy

    hier = Hierarchy.from_boxes((16, 16, 16), 1.0 / 16, [((0.25, 0.25, 0.5), (0.75, 0.5, 0.75))],
                                refine_ratio=2, block=8, origin=ORIGIN)
    flow = AMRFlow(hier, ti.f64, 1.0, 0.01, tolerance=1e-12)
    flow.set_velocity(_linear)
    for l, lay in enumerate(hier.levels):
        flat, Gc = lay.interior_cells()
        p = np.zeros(lay.size)
        p[flat] = _pressure(lay.cell_centres(Gc, hier.origin))
        flow.p[l].from_numpy(p)
    return flow


def _read(path):
    reader = vtk_hdf.vtkHDFReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def _cells(grid):
    """Cell centres (m) of a vtkImageData in VTK's order (x fastest) and its arrays."""
    ext = np.asarray(grid.GetExtent())
    axes = [grid.GetOrigin()[a] + (np.arange(ext[2 * a], ext[2 * a + 1]) + 0.5)
            * grid.GetSpacing()[a] for a in range(3)]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    X = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    cd = grid.GetCellData()
    return X, {cd.GetArrayName(i): vtk_to_numpy(cd.GetArray(i))
               for i in range(cd.GetNumberOfArrays())}


def test_refined_snapshot_round_trips_through_vtk(tmp_path):
    flow = _two_levels()
    hier = flow.hier
    path = write_snapshot(flow, tmp_path / "frame_00003.vtkhdf", time=0.0125)
    amr = _read(path)
    assert amr.GetNumberOfLevels() == 2
    assert [amr.GetNumberOfBlocks(l) for l in range(2)] == [1, 2]
    lo_box = ORIGIN + np.array([0.25, 0.25, 0.5])
    seen_boxes = []
    for l, lay in enumerate(hier.levels):
        h = 1.0 / 16 / 2 ** l
        for i in range(amr.GetNumberOfBlocks(l)):
            grid = amr.GetDataSetAsImageData(l, i)
            assert np.allclose(grid.GetSpacing(), h, rtol=1e-15)
            assert grid.GetNumberOfCells() == lay.block ** 3
            X, arrays = _cells(grid)
            lo = np.asarray(grid.GetOrigin())
            box_lo, box_hi = [0] * 3, [0] * 3
            amr.GetAMRBox(l, i).GetDimensions(box_lo, box_hi)
            seen_boxes.append((l, tuple(box_lo), tuple(box_hi)))
            # the box's lower cell sits at the global origin + its index · h
            assert np.allclose(lo, ORIGIN + np.asarray(box_lo) * h, rtol=0, atol=1e-13)
            # the fine boxes lie in the refined box, on whole blocks of 8 fine cells
            if l == 1:
                assert np.all(lo >= lo_box - 1e-12) and np.all(lo + 8 * h <= lo_box + [0.5, 0.25, 0.25] + 1e-12)
            assert np.all(arrays["level"] == l)
            # the top cells of the periodic box see the wrapped face of the bottom side (the
            # linear field is not periodic); the others carry the linear field exactly
            inside = np.all(X - ORIGIN < 1 - h, axis=1)
            want_u = np.stack([_linear(X, c, h) for c in range(3)], axis=1)
            assert np.abs(arrays["velocity"] - want_u)[inside].max() < 1e-13
            assert np.abs(arrays["pressure"] - _pressure(X)).max() < 1e-13
            # central differences of a linear field are exact two cells away from the seam
            away = np.all((X - ORIGIN > h) & (X - ORIGIN < 1 - 2 * h), axis=1)
            assert away.sum() > 0.5 * len(X)
            assert np.abs(arrays["vorticity"][away] - np.linalg.norm(CURL)).max() < 1e-12
            covered = arrays["vtkGhostType"] & REFINED_CELL != 0
            if l == 0:   # the coarse cells under the two fine blocks: 2 · 8³ / 2³
                assert covered.sum() == 2 * 8 ** 3 // 8
                assert np.all(np.all((X[covered] > lo_box) & (X[covered] < lo_box + [0.5, 0.25, 0.25]), axis=1))
            else:
                assert not covered.any()
    assert sorted(seen_boxes) == [(0, (0, 0, 0), (15, 15, 15)), (1, (8, 8, 16), (15, 15, 23)),
                                  (1, (16, 8, 16), (23, 15, 23))]
    # the reader blanks covered cells itself; the file's own marks (for other readers) agree
    back = read_snapshot(path, names=("vtkGhostType",))
    assert back["time"] == 0.0125
    assert [len(lv["boxes"]) for lv in back["levels"]] == [1, 2]
    assert [int(np.sum(lv["vtkGhostType"] == REFINED_CELL)) for lv in back["levels"]] == [128, 0]


def test_uniform_grid_is_one_level_of_one_box(tmp_path):
    from tifish.flow.grid import Grid

    grid = Grid((6, 4, 5), 0.1, tuple(ORIGIN))
    grid.set_velocity(*[_linear(grid.face_points(c).reshape(-1, 3), c, grid.h).reshape(grid.face_shape(c))
                        for c in range(3)])
    path = write_overlapping_amr(tmp_path / "u.vtkhdf", grid.origin, [grid_level(grid)], 0.0)
    amr = _read(path)
    assert amr.GetNumberOfLevels() == 1 and amr.GetNumberOfBlocks(0) == 1
    img = amr.GetDataSetAsImageData(0, 0)
    assert img.GetNumberOfCells() == 6 * 4 * 5
    X, arrays = _cells(img)
    want = np.stack([_linear(X, c, grid.h) for c in range(3)], axis=1)
    assert np.abs(arrays["velocity"] - want).max() < 1e-13
    # one-sided differences at the walls are exact too for a linear field
    assert np.abs(arrays["vorticity"] - np.linalg.norm(CURL)).max() < 1e-12


def test_import_tifish_does_not_import_vtk():
    code = ("import sys, tifish, tifish.io.amr_vtkhdf, tifish.viz.plots; "
            "sys.exit(int(any(m.split('.')[0] in ('vtk', 'vtkmodules') for m in sys.modules)))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
