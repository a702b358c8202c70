"""The refinement levels on a horizontal mid-plane, from a flow snapshot (.vtkhdf).

Read with h5py (`tifish.io.amr_vtkhdf.read_snapshot`), so `tifish plot` needs neither the
solver nor VTK. The plane z = const goes through the centre of a finest cell halfway up the
finest level (so it never lies on a cell face of any level); on it:

- the vorticity magnitude |ω| (1/s) of the cells the plane cuts, each level drawn over the
  coarser ones where its blocks are, on one colour scale;
- the outline of every block (AMR box) the plane cuts, coloured by level;
- the body's skin cut by the plane, when the snapshot holds the skin.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

#: Outline colours of levels 0, 1, 2, ... (matplotlib's tab10 order).
LEVEL_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")


def mid_plane(snap: dict) -> float:
    """z (m) of the plane: the centre of the finest cell halfway up the finest non-empty
    level's boxes."""
    lv = [lv for lv in snap["levels"] if len(lv["boxes"])][-1]
    k = (int(lv["boxes"][:, 4].min()) + int(lv["boxes"][:, 5].max())) // 2
    return float(snap["origin"][2] + (k + 0.5) * lv["h"])


def cut_boxes(boxes: np.ndarray, h: float, z0: float, origin_z: float) -> np.ndarray:
    """Indices of the boxes (nb, 6 inclusive cell extents, spacing h) whose z-extent holds
    the plane z0 (half-open: [k0 h, (k1 + 1) h))."""
    k = np.floor((z0 - origin_z) / h)
    return np.flatnonzero((boxes[:, 4] <= k) & (k <= boxes[:, 5]))


def layout_figure(snap: dict, z0: float | None = None):
    """The figure (matplotlib) of the snapshot ``snap`` (`read_snapshot`) on the plane z0 (m;
    default `mid_plane`). Block outlines are Rectangle patches with gid ``level<L>``; the body
    outline a LineCollection with gid ``body``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    z0 = mid_plane(snap) if z0 is None else float(z0)
    ox, oy, oz = snap["origin"]
    mm = 1e3
    layers = []
    for l, lv in enumerate(snap["levels"]):
        layers.append(_slice(lv, cut_boxes(lv["boxes"], lv["h"], z0, oz), z0 - oz))
    finite = [v[np.isfinite(v)] for v, _ in layers if v is not None]
    vmax = float(np.percentile(np.concatenate(finite), 99)) if finite and sum(map(len, finite)) else 1.0
    # a figure of the box's aspect, so that the colour bar is as tall as the plot
    b0, h0 = snap["levels"][0]["boxes"], snap["levels"][0]["h"]
    aspect = (b0[:, 3].max() + 1 - b0[:, 2].min()) / (b0[:, 1].max() + 1 - b0[:, 0].min())
    fig, ax = plt.subplots(figsize=(8.0, float(np.clip(6.5 * aspect, 2.5, 9.0)) + 1.2))
    im = None
    for l, (lv, (image, rect)) in enumerate(zip(snap["levels"], layers)):
        h = lv["h"]
        if image is not None:
            i0, i1, j0, j1 = rect
            im = ax.imshow(image, origin="lower", cmap="magma", vmin=0, vmax=vmax or 1.0,
                           interpolation="nearest", zorder=l,
                           extent=((ox + i0 * h) * mm, (ox + i1 * h) * mm,
                                   (oy + j0 * h) * mm, (oy + j1 * h) * mm))
        colour = LEVEL_COLOURS[l % len(LEVEL_COLOURS)]
        idx = cut_boxes(lv["boxes"], h, z0, oz)
        for b in lv["boxes"][idx]:
            ax.add_patch(Rectangle(((ox + b[0] * h) * mm, (oy + b[2] * h) * mm),
                                   (b[1] + 1 - b[0]) * h * mm, (b[3] + 1 - b[2]) * h * mm,
                                   fill=False, edgecolor=colour, linewidth=0.6 + 0.4 * l,
                                   zorder=100 + l, gid=f"level{l}"))
        ax.plot([], [], color=colour, label=f"level {l}: {h * 1e6:.3g} µm, {len(idx)} blocks")
    if snap["skin"] is not None:
        segments = skin_section(*snap["skin"], z0)
        if len(segments):
            ax.add_collection(LineCollection(segments[:, :, :2] * mm, colors="white",
                                             linewidths=1.2, zorder=200, gid="body"))
    if im is not None:
        fig.colorbar(im, ax=ax, label="|ω| (1/s)", shrink=0.9)
    ax.set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal",
           title=f"levels at z = {z0 * mm:.3f} mm, t = {snap['time'] * mm:.3f} ms")
    ax.autoscale_view()
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8).set_zorder(300)
    fig.tight_layout()
    return fig


def plot_level_layout(snapshot_path: str | os.PathLike, out_path: str | os.PathLike,
                      z0: float | None = None) -> Path:
    """Write the `layout_figure` of the snapshot file as a PNG (atomically); returns its path."""
    import matplotlib.pyplot as plt

    from tifish.io.amr_vtkhdf import read_snapshot
    from tifish.io.atomic import atomic_write

    fig = layout_figure(read_snapshot(snapshot_path, names=("vorticity",)), z0)
    out = Path(out_path)
    with atomic_write(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return out


def skin_section(vertices: np.ndarray, faces: np.ndarray, z0: float) -> np.ndarray:
    """Segments (n, 2, 3) (m) where the triangle mesh crosses the plane z = z0."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    return trimesh.intersections.mesh_plane(mesh, [0.0, 0.0, 1.0], [0.0, 0.0, z0])


def _slice(lv: dict, idx: np.ndarray, z: float):
    """(image (ny, nx) of |ω| on the cut layer over the boxes' bounding rectangle, NaN where
    no box, (i0, i1, j0, j1) its cell extent, exclusive) or (None, None)."""
    if not len(idx):
        return None, None
    boxes, h = lv["boxes"], lv["h"]
    size = (boxes[:, 1] - boxes[:, 0] + 1) * (boxes[:, 3] - boxes[:, 2] + 1) * (
        boxes[:, 5] - boxes[:, 4] + 1)
    start = np.concatenate([[0], np.cumsum(size)])
    cut = boxes[idx]
    i0, i1 = int(cut[:, 0].min()), int(cut[:, 1].max()) + 1
    j0, j1 = int(cut[:, 2].min()), int(cut[:, 3].max()) + 1
    image = np.full((j1 - j0, i1 - i0), np.nan)
    k = int(np.floor(z / h))
    for b, box in zip(idx, cut):      # one slab per cut block (hundreds at most on a plane)
        nx, ny, nz = box[1] - box[0] + 1, box[3] - box[2] + 1, box[5] - box[4] + 1
        cells = lv["vorticity"][start[b]:start[b + 1]].reshape(nz, ny, nx)
        image[box[2] - j0:box[3] + 1 - j0, box[0] - i0:box[1] + 1 - i0] = cells[k - box[4]]
    return image, (i0, i1, j0, j1)
