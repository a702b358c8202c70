"""Bench `beam`: inverse-model speed per frame and the forward integrator's sparse-Jacobian
speed-up over the dense finite-difference Jacobian (same beam, same steps, same run).

Figures: inverse_ms_per_frame (median over frames, Levenberg-Marquardt, 101 stations),
inverse_linear_ms_per_frame (batched direct least squares, per frame), forward_sparse_ms_per_step,
forward_dense_ms_per_step, forward_sparse_speedup, plus the sizes used.
"""
from __future__ import annotations

import time

import numpy as np


def _frames(T: int, S: int):
    from tifish.beam.equations import BeamFrames
    L = 3.8e-3
    s = np.linspace(0, L, S)
    sig = s / L
    t = np.arange(T) / T
    ph = 2 * np.pi * (t[:, None] - sig[None, :])
    kap = 1200.0 * sig * np.sin(ph)
    th = np.cumsum(kap, axis=1) * (L / (S - 1))
    r = np.stack([np.cumsum(np.cos(th), 1), np.cumsum(np.sin(th), 1)], -1) * (L / (S - 1))
    w = 2 * np.pi * 50
    return BeamFrames(s=s, length=L, mu=1e-4 * (1 - 0.7 * sig), j=1e-13, r=r,
                      rdot=w * np.roll(r, 1, axis=0) * 0.1, rddot=-w**2 * r * 0.1, theta=th,
                      thetaddot=-w**2 * th, a0=np.stack([np.cos(w * t), np.sin(w * t)], -1),
                      omega=10 * np.sin(w * t), alpha=w * 10 * np.cos(w * t),
                      force=-0.03 * w * r * 0.1, moment=np.zeros((T, S)), kappa=kap)


def run(quick: bool = False) -> dict:
    from tifish.beam.forward import BeamState, _Stepper
    from tifish.beam.inverse import solve
    from tifish.validate.swimmer import swimmer_beam

    S = 101
    T = 20 if quick else 100
    fr = _frames(T, S)
    per = []
    for i in range(T):
        sub = type(fr)(s=fr.s, length=fr.length, mu=fr.mu, j=fr.j, r=fr.r[i], rdot=fr.rdot[i],
                       rddot=fr.rddot[i], theta=fr.theta[i], thetaddot=fr.thetaddot[i],
                       a0=fr.a0[i], omega=fr.omega[i], alpha=fr.alpha[i], force=fr.force[i],
                       moment=fr.moment[i], kappa=fr.kappa[i])
        t0 = time.perf_counter()
        solve(sub, "lm")
        per.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    solve(fr, "linear")
    lin = (time.perf_counter() - t0) / T

    K = 30 if quick else 80
    steps = 3 if quick else 6
    beam = swimmer_beam(K)
    dt = 1.0 / 50 / 60
    timing = {}
    for kind in ("sparse", "dense"):
        stp = _Stepper(beam, dt, kind)
        st = BeamState.straight(beam)
        iters = 0
        t0 = time.perf_counter()
        for n in range(1, steps + 1):
            st, it = stp.step(st, n * dt + 0.005)
            iters += it
        timing[kind] = ((time.perf_counter() - t0) / steps, iters, stp.n)
    return {
        "inverse_ms_per_frame": 1e3 * float(np.median(per)),
        "inverse_linear_ms_per_frame": 1e3 * lin,
        "inverse_stations": S,
        "forward_sparse_ms_per_step": 1e3 * timing["sparse"][0],
        "forward_dense_ms_per_step": 1e3 * timing["dense"][0],
        "forward_sparse_speedup": timing["dense"][0] / timing["sparse"][0],
        "forward_unknowns": timing["sparse"][2],
        "forward_newton_iterations": [timing["sparse"][1], timing["dense"][1]],
        "forward_steps": steps,
    }
