"""One-page HTML report of a study, readable offline.

Figures are embedded as base64 PNG (so the page works alone) and each links its file under
``figures/``; tables: counts, the vigour coefficient and drag coefficient, the GLMs, the pattern
statistics, the centre-of-volume models, skipped files, and the half-beat table.
"""
from __future__ import annotations

import base64
import html
import os

from tifish.io.atomic import atomic_write


def _fmt(x) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.4g}"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return html.escape(str(x))


def _table(rows: list[tuple], head: tuple | None = None) -> str:
    out = ["<table>"]
    if head:
        out.append("<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>")
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{_fmt(v)}</td>" for v in r) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def write_report(path: str, summary: dict, table, out_dir: str) -> str:
    """Write ``path`` (report.html) from the summary dict and the half-beat table (DataFrame)."""
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>tifish study report</title>",
             "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}"
             "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;"
             "padding:2px 6px;font-size:13px}img{max-width:100%}</style></head><body>",
             "<h1>tifish study report</h1>"]
    cnt = summary["counts"]
    parts.append("<h2>Counts</h2>" + _table([(k, v) for k, v in cnt.items()]))
    c = summary.get("c") or {}
    parts.append("<h2>Vigour coefficient and drag</h2>" + _table([
        ("c (1/m)", c.get("value")), (f"c {100 * c.get('level', 0.95):.0f} % bootstrap interval (1/m)",
                                       c.get("ci")),
        ("drag coefficient C_d = 2 c m / (ρ S) (-)", summary.get("drag_coefficient"))]))
    rows = []
    for key, name in (("glm_power_effort", "mean power ~ effort"), ("glm_vigour_effort", "vigour ~ effort")):
        g = summary.get(key) or {}
        rows.append((name, g.get("exponent"), g.get("exponent_ci"), g.get("p_value"), g.get("n"),
                     g.get("dropped")))
    parts.append("<h2>Gamma GLMs (log link, on log effort)</h2>"
                 + _table(rows, ("model", "exponent", "95 % CI", "P", "n", "dropped")))
    p = summary["patterns"]
    parts.append("<h2>Bending-moment patterns</h2>" + _table([
        ("mean |difference| to the mean pattern (mean ± sd)",
         f"{p['difference_mean']:.4g} ± {p['difference_sd']:.4g}"),
        ("peak of the sd map", p["std_peak"]), ("at (s/ℓ, phase)", p["std_peak_at"]),
        ("mean centre of volume s/ℓ", p["cov_s_mean"]), ("mean centre of volume phase", p["cov_phase_mean"])]))
    rows = []
    for key, model in summary["centre_of_volume"].items():
        if model.get("coefficients"):
            for term, value in model["coefficients"].items():
                rows.append((f"centre of volume {key}", term, value, model["p_values"][term], model["n"]))
    parts.append("<h2>Centre-of-volume OLS (y ~ length * vigour, SI units)</h2>"
                 + _table(rows, ("response", "term", "coefficient", "P", "n")))
    if summary.get("periodic_stretches"):
        rows = [(s["sequence"], s["t_start"], s["t_end"], s["periodicity"], s["period"], s["halfbeats"])
                for s in summary["periodic_stretches"]]
        parts.append("<h2>Periodic stretches</h2>" + _table(
            rows, ("sequence", "start (s)", "end (s)", "periodicity (%)", "period (s)", "half-beats")))
    parts.append("<h2>Figures</h2>")
    for rel in summary.get("figures", []):
        with open(os.path.join(out_dir, rel), "rb") as f:
            data = base64.b64encode(f.read()).decode()
        parts.append(f"<p><a href='{html.escape(rel)}'>{html.escape(rel)}</a><br>"
                     f"<a href='{html.escape(rel)}'><img alt='{html.escape(rel)}' "
                     f"src='data:image/png;base64,{data}'></a></p>")
    if summary.get("skipped"):
        parts.append("<h2>Skipped files</h2>" + _table([(s["file"], s["reason"]) for s in summary["skipped"]],
                                                         ("file", "reason")))
    parts.append("<h2>Half-beats (SI units)</h2>" + _table(
        [tuple(r) for r in table.itertuples(index=False)], tuple(table.columns)))
    parts.append("</body></html>")
    with atomic_write(path) as tmp:
        tmp.write_text("\n".join(parts), encoding="utf-8")
    return path
