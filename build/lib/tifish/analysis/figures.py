"""The paper's Figs 2 to 5 rebuilt from a study's half-beat table (matplotlib, Agg backend).

Axes show the SI quantity in readable units (mm, ms, µN m, µW, µN): the data stay in SI.
"""
from __future__ import annotations

import os

import numpy as np

#: (scale, unit label) for display.
SCALE = {"duration": (1e3, "ms"), "speed": (1e3, "mm/s"), "acceleration": (1.0, "m/s²"),
         "peak_moment": (1e9, "nN m"), "effort": (1e6, "µW"), "vigour": (1e6, "µN"),
         "mean_power": (1e6, "µW"), "length": (1e3, "mm")}
LABEL = {"duration": "half-beat duration", "speed": "mean speed", "acceleration": "mean acceleration",
         "peak_moment": "peak bending moment", "effort": "swimming effort", "vigour": "swimming vigour",
         "mean_power": "mean resultant power", "length": "body length"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str) -> str:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def label(key: str, effort_units: str | None = None) -> str:
    """Axis label "quantity (unit)" of a half-beat column, in its display unit."""
    scale, unit = SCALE[key]
    if key == "effort" and effort_units not in (None, "W"):
        return f"{LABEL[key]} ({effort_units})"
    return f"{LABEL[key]} ({unit})"


def _val(df, key, effort_units=None):
    scale = 1.0 if key == "effort" and effort_units not in (None, "W") else SCALE[key][0]
    return df[key].to_numpy(float) * scale


def fig_phase_average(pa: dict, path: str) -> str:
    """Fig 2: phase-averaged curvature, M, fluid, kinetic and resultant power over s/ℓ and phase."""
    plt = _pyplot()
    panels = [("curvature", "curvature (1/mm)", 1e-3), ("M", "bending moment (nN m)", 1e9),
              ("power_fluid", "fluid power (µW/mm)", 1e3), ("power_kinetic", "kinetic power (µW/mm)", 1e3),
              ("power_resultant", "resultant power (µW/mm)", 1e3)]
    panels = [p for p in panels if p[0] in pa["maps"]]
    fig, axes = plt.subplots(1, len(panels), figsize=(3.3 * len(panels), 3.2), squeeze=False)
    for ax, (key, title, scale) in zip(axes[0], panels):
        m = pa["maps"][key] * scale
        phase = np.linspace(0, 1, m.shape[1])
        lim = float(np.max(np.abs(m))) or 1.0
        im = ax.pcolormesh(phase, pa["s_rel"], m, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="auto")
        fig.colorbar(im, ax=ax, label=title)
        ax.set_xlabel("tail-beat phase (-)")
        ax.set_ylabel("position along body s/ℓ (-)")
    fig.suptitle(f"{pa['sequence']}: {pa['halfbeats']} half-beats, periodicity {pa['periodicity']:.0f}")
    return _save(fig, path)


def fig_effort(df, summary: dict, path: str, effort_units: str = "W") -> str:
    """Fig 3: effort against power, vigour against effort, effort against speed and acceleration."""
    plt = _pyplot()
    fig, ax = plt.subplots(2, 2, figsize=(9, 7.5))
    E = _val(df, "effort", effort_units)
    glm = summary.get("glm_power_effort") or {}
    a = ax[0, 0]
    P = _val(df, "mean_power")
    ok = np.isfinite(E) & np.isfinite(P) & (E > 0) & (P > 0)
    if ok.any():                       # log axes need positive data (power may be absent)
        a.scatter(E[ok], P[ok], s=10)
        a.set_xscale("log"), a.set_yscale("log")
    else:
        a.text(0.5, 0.5, "no positive power data", ha="center", transform=a.transAxes)
    if glm.get("exponent") is not None and ok.any():
        x = np.geomspace(E[ok].min(), E[ok].max(), 50)
        escale = 1.0 if effort_units not in (None, "W") else SCALE["effort"][0]
        y = np.exp(glm["intercept"]) * (x / escale) ** glm["exponent"] * SCALE["mean_power"][0]
        a.plot(x, y, "k-", label=f"gamma GLM: exponent {glm['exponent']:.3f}")
        a.legend(fontsize=8)
    a.set_xlabel(label("effort", effort_units)), a.set_ylabel(label("mean_power"))
    a.set_title("A")
    b = ax[0, 1]
    b.scatter(E, _val(df, "vigour"), s=10)
    c = summary.get("c") or {}
    if c:
        x = np.linspace(np.nanmin(E), np.nanmax(E), 2)
        escale = 1.0 if effort_units not in (None, "W") else SCALE["effort"][0]
        b.plot(x, (c["tls_slope"] * x / escale + c["tls_intercept"]) * SCALE["vigour"][0], "k-",
               label=f"TLS line, c = {c['value']:.1f} 1/m")
        b.legend(fontsize=8)
    b.set_xlabel(label("effort", effort_units)), b.set_ylabel(label("vigour"))
    b.set_title("B")
    for a, key, col in ((ax[1, 0], "speed", "acceleration"), (ax[1, 1], "acceleration", "speed")):
        sc = a.scatter(E, _val(df, key), c=_val(df, col), s=10, cmap="viridis")
        fig.colorbar(sc, ax=a, label=label(col))
        a.set_xlabel(label("effort", effort_units)), a.set_ylabel(label(key))
    ax[1, 0].set_title("C"), ax[1, 1].set_title("D")
    return _save(fig, path)


def fig_patterns(df, maps: dict, path: str) -> str:
    """Fig 4: mean and sd of normalised patterns, centre of volume, duration and peak M vs length."""
    plt = _pyplot()
    fig, ax = plt.subplots(2, 4, figsize=(15, 7))
    for a, key, title, cmap in ((ax[0, 0], "mean", "A: mean normalised M (-)", "RdBu_r"),
                                (ax[0, 1], "std", "B: sd of normalised M (-)", "magma")):
        m = maps[key]
        im = a.pcolormesh(np.linspace(0, 1, m.shape[1]), np.linspace(0, 1, m.shape[0]), m,
                          cmap=cmap, shading="auto", **({"vmin": -1, "vmax": 1} if key == "mean" else {}))
        fig.colorbar(im, ax=a, label=title.split(": ")[1])
        a.set_xlabel("half-beat phase (-)"), a.set_ylabel("position along body s/ℓ (-)")
        a.set_title(title.split(":")[0])
    panels = [(ax[0, 2], "length", "cov_s", "C"), (ax[0, 3], "vigour", "cov_s", "D"),
              (ax[1, 0], "length", "cov_phase", "E"), (ax[1, 1], "vigour", "cov_phase", "F")]
    for a, x, y, t in panels:
        a.scatter(_val(df, x), df[y], s=10)
        a.set_xlabel(label(x))
        a.set_ylabel("centre of volume s/ℓ (-)" if y == "cov_s" else "centre of volume phase (-)")
        a.set_title(t)
    for a, y, t in ((ax[1, 2], "duration", "G"), (ax[1, 3], "peak_moment", "H")):
        a.scatter(_val(df, "length"), _val(df, y), s=10)
        a.set_xlabel(label("length")), a.set_ylabel(label(y)), a.set_title(t)
    return _save(fig, path)


def fig_landscape(df, path: str, effort_formula: str = "M/T") -> str:
    """Fig 5: the effort landscape over peak moment and duration, half-beats coloured by a, v, V."""
    plt = _pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    T = _val(df, "duration")
    Mp = _val(df, "peak_moment")
    Tg, Mg = np.meshgrid(np.linspace(0.9 * T.min(), 1.1 * T.max(), 80),
                         np.linspace(0.0, 1.1 * Mp.max(), 80))
    # contour of the chosen effort formula, evaluated in SI
    from tifish.analysis.effort import EFFORT_UNITS, effort as effort_of

    effort_units = EFFORT_UNITS[effort_formula]
    Eg = effort_of(Mg / SCALE["peak_moment"][0], Tg / SCALE["duration"][0], effort_formula)
    if effort_units == "W":
        Eg = Eg * SCALE["effort"][0]
    for a, key, t in zip(ax, ("acceleration", "speed", "vigour"), "ABC"):
        cs = a.contour(Tg, Mg, Eg, levels=8, colors="0.6", linewidths=0.7)
        a.clabel(cs, fontsize=7, fmt="%.2g")
        sc = a.scatter(T, Mp, c=_val(df, key), s=12, cmap="viridis")
        fig.colorbar(sc, ax=a, label=label(key))
        a.set_xlabel(label("duration")), a.set_ylabel(label("peak_moment"))
        a.set_title(f"{t}: contours = {label('effort', effort_units)}")
    return _save(fig, path)


def write_figures(df, maps: dict, periodic: list[dict], out_dir: str, summary: dict,
                  effort_formula: str = "M/T") -> list[str]:
    """Write fig2_phase_average.png (longest periodic stretch, if any), fig3_effort.png,
    fig4_patterns.png, fig5_landscape.png into ``out_dir``; return their paths."""
    from tifish.analysis.effort import EFFORT_UNITS

    units = EFFORT_UNITS.get(effort_formula, "custom")
    os.makedirs(out_dir, exist_ok=True)
    paths = []
    if periodic:
        pa = max(periodic, key=lambda p: p["t_end"] - p["t_start"])
        paths.append(fig_phase_average(pa, os.path.join(out_dir, "fig2_phase_average.png")))
    paths.append(fig_effort(df, summary, os.path.join(out_dir, "fig3_effort.png"), units))
    paths.append(fig_patterns(df, maps, os.path.join(out_dir, "fig4_patterns.png")))
    paths.append(fig_landscape(df, os.path.join(out_dir, "fig5_landscape.png"), effort_formula))
    return paths
