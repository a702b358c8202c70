"""Validation case ``halfbeats-synthetic``: the analysis recovers a planted study.

A synthetic study (``tifish.analysis.synthetic``) with noise on the bending moment, scatter on
vigour and gamma scatter on power is analysed with the default options. Metrics:

- ``halfbeat_recall``: planted half-beats found with both ends within 0.5 ms;
- ``spurious``: half-beats found that match no planted one;
- ``c_rel_err``: |c − c_planted| / c_planted;
- ``glm_exponent_err``: |exponent − planted exponent| of the power ~ effort gamma GLM;
- ``selection_seconds_200``: wall time of the exact selection among 200 crossings (issue: < 1 s).

Presets: ``quick`` 20 sequences, ``full`` 60 sequences (both with noise 2 % of the peak moment).
The thin module ``tifish/validate/halfbeats_synthetic.py`` re-exports ``run``.
"""
from __future__ import annotations

import os
import tempfile

import numpy as np

REFERENCE = {"halfbeat_recall": 0.98, "spurious": 0, "c_rel_err": 0.02, "glm_exponent_err": 0.02,
             "selection_seconds_200": 1.0}
PRESETS = {"quick": {"n_sequences": 20, "seed": 1}, "full": {"n_sequences": 60, "seed": 2}}


def match_halfbeats(planted: np.ndarray, t_start: np.ndarray, t_end: np.ndarray,
                    tol: float = 0.5e-3) -> tuple[int, int]:
    """(planted half-beats found, found half-beats matching none) for one sequence.

    planted: (n+1,) boundaries s; t_start, t_end: (k,) s of the found half-beats.
    """
    p0, p1 = planted[:-1], planted[1:]
    hit = (np.abs(p0[:, None] - t_start[None, :]) <= tol) & (np.abs(p1[:, None] - t_end[None, :]) <= tol)
    return int(hit.any(axis=1).sum()), int((~hit.any(axis=0)).sum())


def selection_seconds(n_crossings: int = 200, seed: int = 0) -> float:
    """Wall time (s) of the exact half-beat selection among ``n_crossings`` random crossings
    (random gaps 0.5 to 8 ms, random amplitudes, a fifth of the signs broken)."""
    import time

    from tifish.analysis.halfbeats import select_crossings

    rng = np.random.default_rng(seed)
    c = np.cumsum(rng.uniform(0.5e-3, 8e-3, n_crossings))
    ext = rng.uniform(0.0, 1.0, n_crossings - 1) * (-1.0) ** np.arange(n_crossings - 1)
    ext[rng.random(n_crossings - 1) < 0.2] *= -1
    start = time.perf_counter()
    select_crossings(c, ext)
    return time.perf_counter() - start


def run(preset: str = "quick", noise: float = 0.02, c: float = 517.7, exponent: float = 1.06) -> dict:
    """Run the case; returns {"metrics", "reference", "passed"} (JSON-ready)."""
    import pandas as pd

    from tifish.analysis.study import run_analysis
    from tifish.analysis.synthetic import synth_study

    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, not {preset!r}")
    with tempfile.TemporaryDirectory(prefix="tifish-hb-") as tmp:
        planted = synth_study(os.path.join(tmp, "in"), noise=noise, c=c, exponent=exponent,
                              **PRESETS[preset])
        out = os.path.join(tmp, "out")
        summary = run_analysis([p.path for p in planted], out, n_boot=50, figures=False)
        df = pd.read_csv(os.path.join(out, "halfbeats.csv"))
    found = spurious = total = 0
    for p in planted:
        name = os.path.splitext(os.path.basename(p.path))[0]
        rows = df[df["sequence"] == name]
        f, s = match_halfbeats(p.boundaries, rows["t_start"].to_numpy(), rows["t_end"].to_numpy())
        found, spurious, total = found + f, spurious + s, total + len(p.boundaries) - 1
    got_c = summary["c"]["value"] if summary.get("c") else float("nan")
    got_b = summary["glm_power_effort"]["exponent"]
    metrics = {"halfbeat_recall": found / total, "spurious": spurious,
               "c_rel_err": abs(got_c - c) / c, "glm_exponent_err": abs(got_b - exponent),
               "c": got_c, "glm_exponent": got_b, "halfbeats_planted": total,
               "skipped": len(summary["skipped"]), "selection_seconds_200": selection_seconds()}
    passed = bool(metrics["halfbeat_recall"] >= REFERENCE["halfbeat_recall"]
                  and metrics["spurious"] <= REFERENCE["spurious"]
                  and metrics["c_rel_err"] <= REFERENCE["c_rel_err"]
                  and metrics["glm_exponent_err"] <= REFERENCE["glm_exponent_err"]
                  and metrics["selection_seconds_200"] <= REFERENCE["selection_seconds_200"])
    return {"metrics": metrics, "reference": dict(REFERENCE), "passed": passed}
