"""`tifish plot results.h5 -o DIR`: heat maps in the style of the paper's Fig 2 (and the
refinement levels of the run's last flow snapshot, `tifish.viz.level_layout`).

Curvature, bending moment, fluid power and kinetic power over s/ℓ (vertical) and time
(horizontal), each on a symmetric diverging colour scale, and the muscle cross-sectional area
beside the bending moment when the morphology has it.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

PANELS = (
    ("kinematics/curvature", "curvature", "κℓ", lambda v, L: v * L),
    ("beam/M", "bending_moment", "M (µN m)", lambda v, L: v * 1e6),
    ("power/fluid", "fluid_power", "P_fluid (µW/mm)", lambda v, L: v * 1e3),
    ("power/kinetic", "kinetic_power", "P_kinetic (µW/mm)", lambda v, L: v * 1e3),
    ("power/resultant", "resultant_power", "P_resultant (µW/mm)", lambda v, L: v * 1e3),
)


def plot_results(results_path: str | os.PathLike, out_dir: str | os.PathLike) -> list[Path]:
    """Write one PNG per available quantity plus an overview, and the refinement levels on the
    mid-plane (`tifish.viz.level_layout`) of the last flow snapshot beside the results
    (`simulate --flow-every`); returns the paths written. Given a flow snapshot (.vtkhdf)
    instead of results, only its level layout."""
    from tifish.io.amr_vtkhdf import flow_folder
    from tifish.viz.level_layout import plot_level_layout

    out = Path(out_dir)
    if os.fspath(results_path).endswith(".vtkhdf"):
        out.mkdir(parents=True, exist_ok=True)
        return [plot_level_layout(results_path, out / "level_layout.png")]
    written = _plot_heat_maps(results_path, out)
    snapshots = sorted(flow_folder(results_path).glob("frame_*.vtkhdf"))
    if snapshots:
        written.append(plot_level_layout(snapshots[-1], out / "level_layout.png"))
    return written


def _plot_heat_maps(results_path: str | os.PathLike, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tifish.io.atomic import atomic_write
    from tifish.io.results import read_results

    res = read_results(results_path)
    out.mkdir(parents=True, exist_ok=True)
    time = res["time"]
    s = res["s"]
    length = float(res.attrs.get("length", s[-1]))
    written: list[Path] = []
    present = [p for p in PANELS if p[0] in res]
    fig_all, axes = plt.subplots(len(present), 1, figsize=(8, 2.4 * len(present)), sharex=True,
                                 squeeze=False)
    for ax_all, (key, name, label, scale) in zip(axes[:, 0], present):
        values = scale(np.asarray(res[key], float), length)
        vmax = float(np.nanmax(np.abs(values))) or 1.0
        extent = (time[0] * 1e3, time[-1] * 1e3, s[-1] / length, s[0] / length)
        has_muscle = key == "beam/M" and res.morphology is not None and res.morphology.muscle_area is not None
        fig, ax = plt.subplots(1, 2 if has_muscle else 1, figsize=(8 if has_muscle else 6.5, 3.2),
                               squeeze=False, gridspec_kw={"width_ratios": [4, 1]} if has_muscle else None)
        for target in (ax[0, 0], ax_all):
            im = target.imshow(values.T, aspect="auto", cmap="RdBu_r", vmin=-vmax, vmax=vmax,
                               extent=extent, interpolation="nearest")
            target.set_ylabel("s/ℓ")
            (fig if target is ax[0, 0] else fig_all).colorbar(im, ax=target, label=label)
        ax[0, 0].set_xlabel("time (ms)")
        if has_muscle:
            m = res.morphology
            ax[0, 1].plot(m.muscle_area * 1e6, m.s / length)
            ax[0, 1].set(ylim=(1, 0), xlabel="muscle area (mm²)")
        fig.tight_layout()
        path = out / f"{name}.png"
        with atomic_write(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)
        written.append(path)
    axes[-1, 0].set_xlabel("time (ms)")
    fig_all.tight_layout()
    path = out / "overview.png"
    with atomic_write(path) as tmp:
        fig_all.savefig(tmp, dpi=100, format="png")
    plt.close(fig_all)
    written.append(path)
    return written
