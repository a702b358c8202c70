"""Flow snapshots as VTKHDF OverlappingAMR files (ParaView 5.12+, `vtkHDFReader`).

One file holds one instant, every level (VTK's "VTKHDF File Format", OverlappingAMR):

    /VTKHDF                 attrs Version (2, 0), Type "OverlappingAMR", Origin (3,) m
      LevelL                attr Spacing (3,) m: the cell edge of level L
        AMRBox              (nboxes, 6) int32: i0, i1, j0, j1, k0, k1, inclusive, in level L's
                            global cell indices (cell (0, 0, 0) of every level at Origin)
        CellData/NAME       (Σ box cells,) or (Σ box cells, 3): the boxes' cells one after the
                            other, x fastest inside a box (VTK's order)
    /tifish                 attrs time (s), units (JSON: name -> SI unit), solver; optional
      skin/vertices, faces  the body's skin mesh at that instant (m, world frame)

Each block of a refined level is one box of B³ cells; a uniform grid is one level of one box.
Cell data, in the solver's precision: ``velocity`` (m/s, the mean of a cell's two faces per component), ``pressure``
(Pa), ``vorticity`` (|∇×u|, 1/s, central differences of the cell velocities; a block's
outer cells read the level's ghost faces, a uniform grid's wall cells one-sided
differences), ``level`` and ``vtkGhostType`` (REFINEDCELL where a finer level covers the
cell, so ParaView shows the finest data; VTK's reader also blanks them itself). The file is
written atomically.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: VTKHDF format version written (OverlappingAMR is unchanged since 1.0; 2.0 is what
#: ParaView 5.12's reader knows).
VERSION = (2, 0)
#: vtkDataSetAttributes.REFINEDCELL: a cell that a finer level covers.
REFINED_CELL = 8
UNITS = {"length": "m", "time": "s", "velocity": "m/s", "pressure": "Pa",
         "vorticity": "1/s", "level": "1"}


@dataclass
class LevelCells:
    """One level as VTK sees it. h: cell edge (m); boxes: (nb, 6) inclusive cell extents;
    cells: name -> (Σ box cells, …) arrays in the boxes' order, x fastest inside each."""

    h: float
    boxes: np.ndarray
    cells: dict[str, np.ndarray] = field(default_factory=dict)


def flow_folder(results_path: str | os.PathLike) -> Path:
    """Folder of a run's flow snapshots: ``<name>.flow`` beside ``<name>.results.h5``."""
    out = Path(results_path)
    return out.with_name(out.name.removesuffix(".h5").removesuffix(".results") + ".flow")


def frame_path(folder: str | os.PathLike, frame: int) -> Path:
    """The snapshot file of output frame ``frame`` (0-based) in ``folder``."""
    return Path(folder) / f"frame_{int(frame):05d}.vtkhdf"


def snapshot_levels(solver) -> list[LevelCells]:
    """The cell data of every level of ``solver``: an `tifish.amr.flow.AMRFlow` (one box per
    block) or a uniform `tifish.flow.solver.FlowSolver` (one level of one box)."""
    if hasattr(solver, "hier"):
        return amr_levels(solver)
    return [grid_level(solver.grid)]


def write_snapshot(solver, path: str | os.PathLike, time: float, skin=None) -> Path:
    """Write the flow of ``solver`` at ``time`` (s) to ``path`` (.vtkhdf); skin: an optional
    trimesh.Trimesh of the body (m, world frame). Returns the path."""
    origin = solver.hier.origin if hasattr(solver, "hier") else solver.grid.origin
    kind = "AMRFlow" if hasattr(solver, "hier") else "FlowSolver"
    return write_overlapping_amr(path, origin, snapshot_levels(solver), time, kind, skin)


def write_overlapping_amr(path: str | os.PathLike, origin, levels: list[LevelCells],
                          time: float, solver: str = "", skin=None) -> Path:
    """Write ``levels`` (coarsest first) with the global ``origin`` (3,) m as one VTKHDF
    OverlappingAMR file at ``path``, atomically."""
    import h5py

    from tifish.io.atomic import atomic_write

    path = Path(path)
    with atomic_write(path) as tmp, h5py.File(tmp, "w") as f:
        root = f.create_group("VTKHDF")
        root.attrs["Version"] = np.asarray(VERSION, dtype=np.int64)
        root.attrs.create("Type", np.bytes_("OverlappingAMR"))
        root.attrs["Origin"] = np.asarray(origin, dtype=np.float64)
        for l, lv in enumerate(levels):
            g = root.create_group(f"Level{l}")
            g.attrs["Spacing"] = np.full(3, lv.h, dtype=np.float64)
            g.create_dataset("AMRBox", data=np.asarray(lv.boxes, dtype=np.int32).reshape(-1, 6))
            cd = g.create_group("CellData")
            for name, values in lv.cells.items():
                cd.create_dataset(name, data=values)
        meta = f.create_group("tifish")
        meta.attrs["time"] = float(time)
        meta.attrs["units"] = json.dumps(UNITS)
        meta.attrs["solver"] = solver
        if skin is not None:
            s = meta.create_group("skin")
            s.create_dataset("vertices", data=np.asarray(skin.vertices, dtype=np.float64))
            s.create_dataset("faces", data=np.asarray(skin.faces, dtype=np.int64))
    return path


# --- the cell data of a refined hierarchy ---------------------------------------------------
def amr_levels(flow) -> list[LevelCells]:
    """Every level of an `AMRFlow` as `LevelCells`, one box per block (after synchronising
    its ghost faces, which a step's projection leaves synchronised anyway)."""
    flow.ensure_synchronised()
    hier = flow.hier
    r = hier.refine_ratio
    out = []
    for l, (lay, lf) in enumerate(zip(hier.levels, flow.levels)):
        nb, B, g, n = lay.n_blocks, lay.block, lay.ghost, lay.n
        lo = lay.blocks * B
        boxes = np.stack([lo[:, 0], lo[:, 0] + B - 1, lo[:, 1], lo[:, 1] + B - 1,
                          lo[:, 2], lo[:, 2] + B - 1], axis=1)
        if nb == 0:
            out.append(LevelCells(lay.h, boxes.reshape(0, 6), _empty_cells()))
            continue
        # cell velocities on the interior and a ring of one ghost cell: (nb, B+2, B+2, B+2, 3)
        ring = slice(g - 1, g + B + 1)
        U = np.empty((nb, B + 2, B + 2, B + 2, 3))
        for c in range(3):
            d = tuple(n + 1 if a == c else n for a in range(3))
            faces = lf.u[c].to_numpy()[:nb * np.prod(d)].reshape(nb, *d)
            lower = [ring] * 3
            upper = [ring] * 3
            upper[c] = slice(g, g + B + 2)
            U[..., c] = 0.5 * (faces[(slice(None), *lower)].astype(np.float64)
                               + faces[(slice(None), *upper)])
        inner = (slice(None),) + (slice(1, B + 1),) * 3
        omega = vorticity_magnitude(U, lay.h)[inner]
        p = flow.p[l].to_numpy().astype(np.float64)[:nb * n ** 3].reshape(nb, n, n, n)
        p = p[(slice(None),) + (slice(g, g + B),) * 3]
        level = np.full((nb, B, B, B), l, dtype=np.uint8)
        ghost = np.zeros((nb, B, B, B), dtype=np.uint8)
        if l + 1 < hier.n_levels:
            _, G = lay.interior_cells()
            covered = hier.levels[l + 1].covers(G * r).reshape(nb, B, B, B)
            ghost[covered] = REFINED_CELL
        real = faces.dtype        # the solver's precision (computed in float64)
        out.append(LevelCells(lay.h, boxes, {
            "velocity": _vtk_order(U[inner]).astype(real), "pressure": _vtk_order(p).astype(real),
            "vorticity": _vtk_order(omega).astype(real), "level": _vtk_order(level),
            "vtkGhostType": _vtk_order(ghost)}))
    return out


def grid_level(grid) -> LevelCells:
    """A uniform `tifish.flow.grid.Grid` as one level of one box."""
    real = grid.u.to_numpy().dtype          # the solver's precision
    u, v, w = grid.velocity_numpy()
    U = np.stack([0.5 * (u[1:] + u[:-1]), 0.5 * (v[:, 1:] + v[:, :-1]),
                  0.5 * (w[:, :, 1:] + w[:, :, :-1])], axis=-1)
    omega = vorticity_magnitude(U[None], grid.h)[0]
    nx, ny, nz = grid.shape
    return LevelCells(grid.h, np.array([[0, nx - 1, 0, ny - 1, 0, nz - 1]]), {
        "velocity": _vtk_order(U[None]).astype(real),
        "pressure": _vtk_order(grid.pressure_numpy()[None]).astype(real),
        "vorticity": _vtk_order(omega[None]).astype(real),
        "level": np.zeros(grid.n_cells, dtype=np.uint8),
        "vtkGhostType": np.zeros(grid.n_cells, dtype=np.uint8)})


def vorticity_magnitude(U: np.ndarray, h: float) -> np.ndarray:
    """|∇×u| (1/s) of cell velocities U (nb, X, Y, Z, 3) (m/s) at spacing h (m): central
    differences inside each box, one-sided on its outer cells."""
    d = [[np.gradient(U[..., c], h, axis=1 + a) for a in range(3)] for c in range(3)]
    wx = d[2][1] - d[1][2]
    wy = d[0][2] - d[2][0]
    wz = d[1][0] - d[0][1]
    return np.sqrt(wx ** 2 + wy ** 2 + wz ** 2)


def _vtk_order(a: np.ndarray) -> np.ndarray:
    """(nb, X, Y, Z, …) per-box cell arrays → (nb·X·Y·Z, …), x fastest inside each box."""
    a = np.asarray(a)
    a = np.moveaxis(a, (1, 2, 3), (3, 2, 1))
    return np.ascontiguousarray(a.reshape((-1,) + a.shape[4:]))


def _empty_cells() -> dict[str, np.ndarray]:
    return {"velocity": np.zeros((0, 3)), "pressure": np.zeros(0), "vorticity": np.zeros(0),
            "level": np.zeros(0, np.uint8), "vtkGhostType": np.zeros(0, np.uint8)}


# --- reading back (h5py only: `tifish plot` needs no VTK) -------------------------------
def read_snapshot(path: str | os.PathLike, names=("vorticity", "level")) -> dict:
    """The layout and the named cell arrays of a snapshot: {"origin": (3,), "time": s,
    "levels": [{"h", "boxes" (nb, 6), name: array}], "skin": (vertices, faces) or None}."""
    from tifish.errors import InputError
    from tifish.io.h5util import open_h5

    p = os.fspath(path)
    with open_h5(p) as f:
        root = f.get("VTKHDF")
        kind = None if root is None else root.attrs.get("Type")
        kind = kind.decode() if isinstance(kind, bytes) else kind
        if kind != "OverlappingAMR":
            raise InputError(p, "/VTKHDF", f"attribute Type is {kind!r}, not 'OverlappingAMR'")
        if "Origin" not in root.attrs or "Level0" not in root:
            raise InputError(p, "/VTKHDF", "no Origin attribute or no Level0 group")
        levels, l = [], 0
        while f"Level{l}" in root:
            where = f"/VTKHDF/Level{l}"
            g = root[where]
            if "Spacing" not in g.attrs or "AMRBox" not in g:
                raise InputError(p, where, "no Spacing attribute or no AMRBox dataset")
            boxes = np.asarray(g["AMRBox"], dtype=np.int64).reshape(-1, 6)
            lv = {"h": float(np.asarray(g.attrs["Spacing"])[0]), "boxes": boxes}
            n_cells = int(np.prod(boxes[:, 1::2] - boxes[:, ::2] + 1, axis=1).sum())
            for name in names:
                if f"CellData/{name}" not in g:
                    raise InputError(p, f"{where}/CellData/{name}", "missing")
                lv[name] = np.asarray(g["CellData"][name])
                if len(lv[name]) != n_cells:
                    raise InputError(p, f"{where}/CellData/{name}", f"has {len(lv[name])} "
                                     f"values for the {n_cells} cells of the AMR boxes")
            levels.append(lv)
            l += 1
        meta = f.get("tifish")
        skin = None
        if meta is not None and "skin" in meta:
            skin = (np.asarray(meta["skin/vertices"]), np.asarray(meta["skin/faces"]))
        time = float(meta.attrs["time"]) if meta is not None else float("nan")
        return {"origin": np.asarray(root.attrs["Origin"], dtype=np.float64), "time": time,
                "levels": levels, "skin": skin}
