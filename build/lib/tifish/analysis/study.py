"""The study analysis: results files in, half-beat table, statistics, figures and report out.

``run_analysis(paths, out_dir, **options)`` (CLI: ``tifish analyze RESULTS.h5... -o DIR``)
writes ``DIR/halfbeats.csv``, ``DIR/summary.json``, ``DIR/figures/*.png`` and
``DIR/report.html``. Files that cannot be analysed (not a results file, no ``/beam/M``, no
centre-of-mass velocity or morphology, no valid choice of half-beats) are listed by name with
the reason in ``summary["skipped"]`` and the rest are analysed; if none is left the call raises
``InputError``. Every option is in ``AnalysisOptions`` (SI units).
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, fields

import numpy as np

from tifish.analysis import effort as eff
from tifish.analysis.halfbeats import SelectionCriteria, find_halfbeats
from tifish.analysis.models import gamma_glm, ols_interaction
from tifish.analysis.patterns import centre_of_volume, halfbeat_pattern, pattern_statistics
from tifish.analysis.periodicity import (angle_extrema, body_angle, find_periodic_stretch,
                                         phase_average)
from tifish.errors import InputError

COLUMNS = ["sequence", "index", "t_start", "t_end", "duration", "speed", "acceleration",
           "peak_moment", "effort", "vigour", "mean_power", "length", "age_dpf", "mass",
           "wetted_area", "sign", "amplitude", "cov_s", "cov_phase"]


@dataclass
class AnalysisOptions:
    """Every choice SPEC.md section 7 leaves open, with its default (SI units).

    Half-beats (tifish.analysis.halfbeats):
      mid: s/ℓ of the moment whose zero crossings split half-beats (SPEC: 0.5).
      merge_gap: s; crossings closer than this are one (odd runs -> middle crossing, even runs
        dropped). 0.5 ms: above the output interval of the paper preset (0.25 ms), far below a
        half-beat (≥ 2.5 ms).
      min_amplitude_fraction, min_duration, min_crossings: validity rules (SPEC: 5 %, 2.5 ms,
        "more than three" crossings = 4). The peak amplitude they refer to is the largest |M(mid)|
        between the first and the last crossing.
    Per half-beat (tifish.analysis.effort):
      speed: time mean of |centre-of-mass velocity| (3D) over the half-beat, exact integral of
        the sampled signal's linear interpolant; mean_power likewise of ∫ P_resultant ds (W).
      peak_percentile: of |M| over all stations and samples in the half-beat (SPEC: 95).
      effort: "M/T" (SPEC default, W) or "M/T^2" (N m/s²).
    Vigour: c_bounds (1/m): search range of c (grid + Brent; TLS in SI units); n_boot,
      ci_level, seed: percentile bootstrap over half-beats; water_density (kg/m³) for
      C_d = 2 c ⟨m/S⟩ / ρ.
    Models (tifish.analysis.models): glm_log_predictor: GLM of response on log(effort), so the
      coefficient is an exponent (paper: 1.06); False: on effort itself.
    Patterns (tifish.analysis.patterns): n_s, n_phase: common grid; pattern_norm: "max" (peak
      |M| on the grid) or "p95"; volume_weight: "positive" (main lobe) or "absolute".
    Periodic stretches (tifish.analysis.periodicity): periodicity_threshold (paper: 35, our
      dip-depth percentage), max_period (s), angle_prominence: body-angle extrema must stand
      out by this fraction of the angle's range.
    figures: write DIR/figures/*.png (and embed them in the report).
    """

    mid: float = 0.5                       # s/ℓ of the moment whose zero crossings split half-beats
    merge_gap: float = 0.5e-3              # s, crossings closer than this are one
    min_amplitude_fraction: float = 0.05
    min_duration: float = 2.5e-3           # s
    min_crossings: int = 4
    peak_percentile: float = 95.0
    effort: str = "M/T"                    # see effort.EFFORT_FORMULAS
    c_bounds: tuple = (0.0, 5000.0)        # 1/m, search range of the vigour coefficient
    n_boot: int = 1000
    ci_level: float = 0.95
    seed: int = 0
    water_density: float = 1000.0          # kg/m³
    glm_log_predictor: bool = True         # GLM on log(effort): response ∝ effort^exponent
    n_s: int = 51
    n_phase: int = 51
    pattern_norm: str = "max"
    volume_weight: str = "positive"
    periodicity_threshold: float = 35.0
    max_period: float = 0.1                # s, longest tail-beat period looked for
    angle_prominence: float = 0.2
    figures: bool = True

    def __post_init__(self) -> None:
        choices = {"effort": tuple(eff.EFFORT_FORMULAS), "pattern_norm": ("max", "p95"),
                   "volume_weight": ("positive", "absolute")}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise InputError(f"option {name}", "", f"{getattr(self, name)!r} is not one of "
                                 + ", ".join(allowed))
        positive = ("merge_gap", "min_duration", "water_density", "max_period")
        for name in positive:
            if not getattr(self, name) >= 0:
                raise InputError(f"option {name}", "", f"must be ≥ 0, got {getattr(self, name)!r}")
        if not 0 < self.mid < 1 or not 0 <= self.min_amplitude_fraction < 1:
            raise InputError("option mid/min_amplitude_fraction", "", "must lie in (0, 1) / [0, 1)")
        if self.min_crossings < 2 or self.n_boot < 1 or self.n_s < 2 or self.n_phase < 2:
            raise InputError("options", "", "min_crossings ≥ 2, n_boot ≥ 1, n_s ≥ 2, n_phase ≥ 2")
        if not 0 < self.ci_level < 1 or not 0 <= self.peak_percentile <= 100:
            raise InputError("option ci_level/peak_percentile", "", "must lie in (0, 1) / [0, 100]")
        self.c_bounds = tuple(float(c) for c in self.c_bounds)
        if len(self.c_bounds) != 2 or not self.c_bounds[0] < self.c_bounds[1]:
            raise InputError("option c_bounds", "", "needs (low, high) with low < high, 1/m")

    @classmethod
    def from_kwargs(cls, **kw) -> "AnalysisOptions":
        names = {f.name for f in fields(cls)}
        bad = sorted(set(kw) - names)
        if bad:
            raise TypeError(f"unknown analysis options: {', '.join(bad)}")
        return cls(**kw)

    @property
    def criteria(self) -> SelectionCriteria:
        return SelectionCriteria(self.min_amplitude_fraction, self.min_duration,
                                 self.min_crossings, self.merge_gap)


@dataclass
class SequenceData:
    """What the analysis needs from one results file."""

    name: str
    path: str
    t: np.ndarray
    s: np.ndarray
    M: np.ndarray
    com_velocity: np.ndarray
    length: float
    age_dpf: float
    mass: float
    wetted_area: float
    power: dict
    curvature: np.ndarray | None


def load_sequence(path: str) -> SequenceData:
    """Read and check one results file; raises InputError naming what is missing."""
    from tifish.io.results import read_results

    res = read_results(path)
    t, s = res["time"], res["s"]
    T, S = t.size, s.size

    def need(key, shape):
        if key not in res:
            raise InputError(path, "/" + key, "missing (needed by the analysis)")
        arr = np.asarray(res[key], float)
        if arr.shape != shape:
            raise InputError(path, "/" + key, f"has shape {arr.shape}, expected {shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(path, "/" + key, "has non-finite values")
        return arr

    M = need("beam/M", (T, S))
    com = need("kinematics/com_velocity", (T, 3))
    if T < 3 or np.any(np.diff(t) <= 0):
        raise InputError(path, "/time", "needs at least 3 strictly increasing times")
    try:
        length = float(res.attrs["length"])
    except (KeyError, TypeError, ValueError):
        raise InputError(path, "/", "attribute 'length' missing or not a number") from None
    if not length > 0:
        raise InputError(path, "/", f"attribute 'length' must be positive, got {length!r}")
    if S < 2 or np.any(np.diff(s) <= 0) or s[0] > 0.5 * length or s[-1] < 0.5 * length:
        raise InputError(path, "/s", "needs ≥ 2 increasing stations spanning mid-body")
    if res.morphology is None:
        raise InputError(path, "/morphology", "missing (body mass and wetted area come from it)")
    age = res.attrs.get("age_dpf")
    try:
        age = float(age) if age is not None else float("nan")
    except (TypeError, ValueError):
        age = float("nan")
    power = {k: need(f"power/{k}", (T, S)) for k in ("fluid", "kinetic", "resultant")
             if f"power/{k}" in res}
    curv = need("kinematics/curvature", (T, S)) if "kinematics/curvature" in res else None
    name = os.path.splitext(os.path.basename(path))[0]
    return SequenceData(name, path, t, s, M, com, length, age, res.morphology.mass(length),
                        res.morphology.wetted_area(length), power, curv)


def analyse_sequence(seq: SequenceData, opts: AnalysisOptions) -> tuple[list[dict], list[np.ndarray]]:
    """Half-beat rows (without vigour) and patterns of one sequence; InputError if none."""
    w = np.clip(np.searchsorted(seq.s, opts.mid * seq.length) - 1, 0, seq.s.size - 2)
    f = (opts.mid * seq.length - seq.s[w]) / (seq.s[w + 1] - seq.s[w])
    m_mid = (1 - f) * seq.M[:, w] + f * seq.M[:, w + 1]
    hb = find_halfbeats(seq.t, m_mid, opts.criteria)
    if hb is None:
        raise InputError(seq.path, "/beam/M", f"too short: no valid choice of ≥ {opts.min_crossings} "
                         f"zero crossings of M({opts.mid:g} ℓ) (half-beats need ≥ "
                         f"{opts.min_duration * 1e3:g} ms and ≥ {opts.min_amplitude_fraction:.0%} "
                         "of the peak amplitude)")
    speed_t = np.linalg.norm(seq.com_velocity, axis=1)
    total_power = (np.trapezoid(seq.power["resultant"], seq.s, axis=1)
                   if "resultant" in seq.power else None)
    T = hb.duration
    v = np.array([float(eff.interval_mean(seq.t, speed_t, a, b)) for a, b in zip(hb.t_start, hb.t_end)])
    acc = eff.accelerations(v, T)
    peak = np.array([eff.peak_moment(seq.t, seq.M, a, b, opts.peak_percentile)
                     for a, b in zip(hb.t_start, hb.t_end)])
    E = eff.effort(peak, T, opts.effort)
    rows, pats = [], []
    for i in range(len(hb)):
        p = halfbeat_pattern(seq.t, seq.s, seq.M, seq.length, hb.t_start[i], hb.t_end[i],
                             hb.sign[i], opts.n_s, opts.n_phase, opts.pattern_norm)
        cs, cp = centre_of_volume(p, opts.volume_weight)
        pats.append(p)
        rows.append({"sequence": seq.name, "index": i, "t_start": hb.t_start[i], "t_end": hb.t_end[i],
                     "duration": T[i], "speed": v[i], "acceleration": acc[i], "peak_moment": peak[i],
                     "effort": E[i], "vigour": np.nan,
                     "mean_power": (float(eff.interval_mean(seq.t, total_power, hb.t_start[i], hb.t_end[i]))
                                    if total_power is not None else np.nan),
                     "length": seq.length, "age_dpf": seq.age_dpf, "mass": seq.mass,
                     "wetted_area": seq.wetted_area, "sign": hb.sign[i], "amplitude": hb.amplitude[i],
                     "cov_s": cs, "cov_phase": cp})
    return rows, pats


def periodic_average(seq: SequenceData, opts: AnalysisOptions) -> dict | None:
    """Phase averages over the sequence's periodic stretch, or None if it has none."""
    if seq.curvature is None:
        return None
    st = find_periodic_stretch(seq.t, seq.curvature, opts.periodicity_threshold,
                               max_period=opts.max_period)
    if st is None:
        return None
    sl = slice(st.i0, st.i1)
    times, kinds = angle_extrema(seq.t[sl], body_angle(seq.s, seq.curvature[sl]), opts.angle_prominence)
    if times.size < 3:
        return None
    fields_ = {"curvature": (seq.curvature, True), "M": (seq.M, True)}
    fields_ |= {f"power_{k}": (v, False) for k, v in seq.power.items()}
    maps = {k: phase_average(seq.t, seq.s, F, times, kinds, odd, opts.n_phase)
            for k, (F, odd) in fields_.items()}
    return {"sequence": seq.name, "t_start": float(seq.t[st.i0]), "t_end": float(seq.t[st.i1 - 1]),
            "periodicity": st.periodicity, "period": st.period, "halfbeats": int(times.size - 1),
            "s_rel": seq.s / seq.length, "maps": maps}


def study_statistics(df, patterns: np.ndarray, opts: AnalysisOptions) -> dict:
    """c with its bootstrap interval, vigour, C_d, GLMs, pattern statistics, centre-of-volume OLS.

    df: the half-beat table (pandas); its "vigour" column is filled in place.
    """
    with_a = df["acceleration"].notna().to_numpy()
    sub = df[with_a]
    args = [sub[k].to_numpy() for k in ("effort", "mass", "speed", "acceleration")]
    out: dict = {}
    if with_a.sum() >= 3:
        c = eff.fit_vigour_coefficient(*args, c_bounds=opts.c_bounds)
        lo, hi = eff.bootstrap_vigour_coefficient(*args, n_boot=opts.n_boot, level=opts.ci_level,
                                                  seed=opts.seed, c_bounds=opts.c_bounds)
        df.loc[with_a, "vigour"] = eff.vigour(args[1], args[2], args[3], c)
        slope, icpt, _ = eff.tls_line(sub["effort"], df.loc[with_a, "vigour"])
        out["c"] = {"value": c, "ci": [lo, hi], "level": opts.ci_level, "n_boot": opts.n_boot,
                    "units": "1/m", "tls_slope": slope, "tls_intercept": icpt}
        out["drag_coefficient"] = eff.drag_coefficient(c, sub["mass"], sub["wetted_area"],
                                                       opts.water_density)
    else:
        out["c"] = None
        out["drag_coefficient"] = None
    out["glm_power_effort"] = gamma_glm(df["mean_power"], df["effort"], opts.glm_log_predictor)
    out["glm_vigour_effort"] = gamma_glm(df["vigour"], df["effort"], opts.glm_log_predictor)
    ps = pattern_statistics(patterns)
    out["patterns"] = {"difference_mean": ps["difference_mean"], "difference_sd": ps["difference_sd"],
                       "std_peak": ps["std_peak"], "std_peak_at": ps["std_peak_at"],
                       "cov_s_mean": float(df["cov_s"].mean()), "cov_phase_mean": float(df["cov_phase"].mean()),
                       "n": int(len(patterns))}
    out["centre_of_volume"] = {k: ols_interaction(df.loc[with_a, f"cov_{k}"], df.loc[with_a, "length"],
                                                  df.loc[with_a, "vigour"]) for k in ("s", "phase")}
    out["_maps"] = ps
    return out


def run_analysis(results_paths: list[str], out_dir: str, **options) -> dict:
    """Analyse a study; write halfbeats.csv, summary.json, figures/*.png, report.html in out_dir.

    options: fields of AnalysisOptions. Returns the summary (as written to summary.json) with
    "skipped": [{"file", "reason"}] for files left out. Raises InputError when no file is usable.
    """
    import pandas as pd

    from tifish.io.atomic import atomic_write

    opts = AnalysisOptions.from_kwargs(**options)
    rows, pats, skipped, periodic, names = [], [], [], [], set()
    for path in results_paths:
        try:
            seq = load_sequence(os.fspath(path))
            if seq.name in names:
                seq.name = os.fspath(path)
            r, p = analyse_sequence(seq, opts)
        except InputError as err:
            skipped.append({"file": os.fspath(path), "reason": str(err)})
            continue
        names.add(seq.name)
        rows += r
        pats += p
        pa = periodic_average(seq, opts)
        if pa is not None:
            periodic.append(pa)
    if not rows:
        raise InputError(", ".join(map(os.fspath, results_paths)) or "(no files)", "",
                         "no results file could be analysed: "
                         + "; ".join(s["reason"] for s in skipped))
    df = pd.DataFrame(rows)
    stats = study_statistics(df, np.asarray(pats), opts)
    maps = stats.pop("_maps")
    summary = stats | {
        "counts": {"files": len(results_paths), "sequences": int(df["sequence"].nunique()),
                   "halfbeats": int(len(df)), "halfbeats_with_acceleration": int(df["acceleration"].notna().sum()),
                   "skipped": len(skipped)},
        "periodic_stretches": [{k: v for k, v in p.items() if k not in ("maps", "s_rel")} for p in periodic],
        "skipped": skipped,
        "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(opts).items()},
        "units": {"duration": "s", "speed": "m/s", "acceleration": "m/s^2", "peak_moment": "N m",
                  "effort": eff.EFFORT_UNITS.get(opts.effort, "custom"), "vigour": "N",
                  "mean_power": "W", "length": "m", "mass": "kg", "wetted_area": "m^2"},
    }
    os.makedirs(out_dir, exist_ok=True)
    with atomic_write(os.path.join(out_dir, "halfbeats.csv")) as tmp:
        df[COLUMNS].to_csv(tmp, index=False, float_format="%.9g")
    figures = []
    if opts.figures:
        from tifish.analysis.figures import write_figures

        figures = write_figures(df, maps, periodic, os.path.join(out_dir, "figures"), summary, opts.effort)
    summary["figures"] = [os.path.relpath(f, out_dir) for f in figures]
    with atomic_write(os.path.join(out_dir, "summary.json")) as tmp:
        tmp.write_text(json.dumps(_finite(summary), indent=2, default=_json_default, allow_nan=False))
    from tifish.analysis.report import write_report

    write_report(os.path.join(out_dir, "report.html"), summary, df[COLUMNS], out_dir)
    return summary


def exit_status(summary: dict) -> int:
    """CLI exit status of ``tifish analyze``: 0 all files analysed, 1 some skipped (listed in
    summary["skipped"]); InputError (nothing usable, bad option) is 2, set by the CLI."""
    return 1 if summary.get("skipped") else 0


def _finite(x):
    """NaN and infinities become null (JSON has no NaN)."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    return x


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x).__name__)
