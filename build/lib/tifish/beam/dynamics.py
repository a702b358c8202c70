"""`tifish dynamics`: beam loads and power from a sequence and an external fluid load.

    run_dynamics("seq.h5", "forces.h5", "results.h5")

reads the sequence (tifish.io.sequence) and the load (tifish.io.forces), interpolates the load
onto the sequence's times and stations, takes the motion from tifish.body.kinematics
(quintic splines in time, exact head-frame derivatives), solves the inverse beam model at every
sequence time and writes results.h5 (SPEC.md section 4): kinematics, fluid load, beam, power.

Interpolation of the load is linear in time and in s (it never overshoots). The load must cover
the sequence's time span (to 1e-9 of it); in s it may stop short of the body's ends by at most
one of its own station spacings (a solver that reports segment centres), where the end value is
held; anything else is an InputError. fluid/total_force is ∫ f ds and fluid/total_torque is
∫ (X − X_com) × f ds + ∫ m ds ẑ, both in the world frame, about the centre of mass.
"""
from __future__ import annotations

import os
import time as _time

import numpy as np

from tifish.beam.equations import BeamFrames
from tifish.beam.inverse import InverseResult, solve
from tifish.beam.power import body_power, head_to_world
from tifish.errors import InputError
from tifish.io.digest import file_sha256


def _linear_weights(x_out: np.ndarray, x_in: np.ndarray) -> np.ndarray:
    """(len(x_out), len(x_in)) matrix of linear interpolation, end values held outside."""
    W = np.zeros((x_out.size, x_in.size))
    if x_in.size == 1:
        W[:, 0] = 1.0
        return W
    xo = np.clip(x_out, x_in[0], x_in[-1])
    k = np.clip(np.searchsorted(x_in, xo, side="right") - 1, 0, x_in.size - 2)
    lam = (xo - x_in[k]) / (x_in[k + 1] - x_in[k])
    rows = np.arange(x_out.size)
    W[rows, k] = 1.0 - lam
    W[rows, k + 1] += lam
    return W


def interpolate_forces(forces, time: np.ndarray, s: np.ndarray, length: float,
                       path: str = "<forces>") -> tuple[np.ndarray, np.ndarray]:
    """Load of a ForceData on (time (T,), s (S,)): force (T,S,2) N/m, moment (T,S) N m/m.

    Raises InputError when the load does not cover the time span or the body (see module).
    """
    ft, fs = np.asarray(forces.time, float), np.asarray(forces.s, float)
    span = max(float(time[-1] - time[0]), 1e-300)
    tol = 1e-9 * span
    if ft[0] > time[0] + tol or ft[-1] < time[-1] - tol:
        raise InputError(path, "/time", f"covers [{ft[0]:.6g}, {ft[-1]:.6g}] s but the sequence "
                                        f"needs [{time[0]:.6g}, {time[-1]:.6g}] s")
    gap = (np.max(np.diff(fs)) if fs.size > 1 else 0.0) + 1e-9 * length
    if fs[0] - s[0] > gap or s[-1] - fs[-1] > gap:
        raise InputError(path, "/s", f"covers [{fs[0]:.6g}, {fs[-1]:.6g}] m but the body needs "
                                     f"[{s[0]:.6g}, {s[-1]:.6g}] m")
    Wt = _linear_weights(time, ft)
    Ws = _linear_weights(s, fs)
    F = np.asarray(forces.force, float)
    force = np.einsum("sj,tjk->tsk", Ws, np.tensordot(Wt, F, axes=(1, 0)))
    moment = Wt @ np.asarray(forces.moment, float) @ Ws.T
    return force, moment


def beam_frames(kin, time: np.ndarray, force: np.ndarray, moment: np.ndarray) -> BeamFrames:
    """Inverse-model input at ``time`` (T,) from a BodyKinematics and the head-frame load."""
    hf = kin.head_frame(time)
    m = kin.morphology
    return BeamFrames(
        s=kin.s, length=kin.length, mu=m.mass_per_length(kin.s), j=m.rotational_inertia(kin.s),
        r=kin.centreline_head(time, 0), rdot=kin.centreline_head(time, 1),
        rddot=kin.centreline_head(time, 2), theta=kin.theta(time, 0),
        thetaddot=kin.theta(time, 2), a0=hf.a0[:, :2], omega=hf.omega[:, 2],
        alpha=hf.alpha[:, 2], force=force, moment=moment, kappa=kin.curvature(time))


def compute(kin, time: np.ndarray, force: np.ndarray, moment: np.ndarray,
            method: str = "linear") -> tuple[dict[str, np.ndarray], InverseResult]:
    """Results datasets (SPEC.md section 4 keys) for the motion ``kin`` under the head-frame
    load force (T,S,2) N/m, moment (T,S) N m/m at ``time`` (T,) s; also the inverse result."""
    time = np.asarray(time, float)
    fr = beam_frames(kin, time, force, moment)
    inv = solve(fr, method=method)
    hf = kin.head_frame(time)
    X = kin.centreline_world(time, 0)
    V = kin.centreline_world(time, 1)
    A = kin.centreline_world(time, 2)
    f_world = head_to_world(force, hf.rotation)
    pw = body_power(kin.s, fr.mu, f_world, V, A)
    com = kin.com_position(time)
    zw = hf.rotation[..., :, 2]                    # head z axis in the world
    torque = (np.trapezoid(np.cross(X - com[:, None, :], f_world), kin.s, axis=1)
              + np.trapezoid(moment, kin.s, axis=1)[:, None] * zw)
    data = {
        "time": time, "s": kin.s,
        "kinematics/centreline": X, "kinematics/velocity": V,
        "kinematics/com_velocity": kin.com_velocity(time),
        "kinematics/curvature": kin.curvature(time),
        "fluid/force": force,
        "fluid/total_force": np.trapezoid(f_world, kin.s, axis=1),
        "fluid/total_torque": torque,
        "beam/N": inv.N, "beam/Q": inv.Q, "beam/M": inv.M, "beam/residual": inv.residual,
        "power/fluid": pw.fluid, "power/kinetic": pw.kinetic, "power/resultant": pw.resultant,
    }
    return data, inv


def run_dynamics(sequence_path: str | os.PathLike, forces_path: str | os.PathLike,
                 output_path: str | os.PathLike, method: str = "linear") -> None:
    """Beam loads and power for a sequence under a given fluid load; writes results.h5.

    sequence_path: seq.h5 (SPEC.md section 2). forces_path: forces.h5 (section 3), any times
    and stations covering the sequence. output_path: results.h5 (section 4), written
    atomically. method: "linear" (direct least squares) or "lm" (Levenberg-Marquardt; same
    answer, slower). Bad input raises tifish.errors.InputError (CLI: exit 2) before any output.
    """
    from tifish import __version__
    from tifish.body.kinematics import BodyKinematics
    from tifish.io.forces import read_forces
    from tifish.io.results import write_results
    from tifish.io.sequence import read_sequence

    start = _time.perf_counter()
    seq_path, f_path = os.fspath(sequence_path), os.fspath(forces_path)
    seq = read_sequence(seq_path)
    forces = read_forces(f_path)
    try:
        kin = BodyKinematics(seq)
    except ValueError as err:
        raise InputError(seq_path, "/time", str(err)) from None
    force, moment = interpolate_forces(forces, np.asarray(seq.time, float), kin.s, kin.length,
                                       f_path)
    data, _ = compute(kin, np.asarray(seq.time, float), force, moment, method=method)
    attrs = {
        "tifish_version": __version__, "preset": "dynamics",
        "config": {"command": "dynamics", "method": method, "forces": f_path,
                   "forces_sha256": file_sha256(f_path), "interpolation": "linear in t and s",
                   "spline_control_points": 12},
        "arch": "numpy", "sequence": f"{seq_path} sha256:{file_sha256(seq_path)}",
        "length": float(seq.length), "age_dpf": seq.age_dpf,
        "wall_s": _time.perf_counter() - start,
    }
    write_results(output_path, data, attrs, seq.morphology)
