"""Validation case `kinematics` (issue 2 item 5): centreline, spline derivatives, skin, cloud.

Metrics (all dimensionless):
- centreline_err: constant curvature κℓ ∈ {0.5, 3, 6, 2π} on 101 stations against the exact
  circular arc, max distance / ℓ;
- velocity_rel_err, accel_rel_err: an analytic 50 Hz travelling curvature wave (κℓ = 6, 3.3 ℓ per
  beat) with an analytic head motion (surge, sway, yaw oscillation), sampled at 2000 fps; world
  velocity and acceleration of every station from the splines at off-sample times (0.3 of a
  frame after each sample, ≥ 5 frames from either end) against the analytic ones (same spatial
  integration, exact time derivatives), max error / max amplitude;
- spline_order: log₂ of the acceleration-error ratio between 2000 and 4000 fps;
- mesh_volume_rel_err: skin mesh volume against ∫A ds, max over the frames of a steady swimmer;
  watertight: whether the mesh is watertight (and consistently wound) at every frame;
- cloud_spacing_rel_err: |mean nearest-neighbour distance − d| / d of `BodyCloud` at the
  paper's d = 0.75 × 15.1 µm, the worst checked frame; cloud_empty_cells: cells of size d/0.75
  (world grid, random offsets: 3 per frame at full, 2 at quick) with their centre inside the
  body and no point, summed over the checked frames (13 at full, 1 at quick); information
  only: cloud_covering, the largest distance / d from a random point of the body (2·10⁵ per
  frame, 30 % of them on the skin) to the nearest cloud point (≤ 2/3 means every such cell
  holds a point whatever its alignment), and cloud_points_per_volume, N d³ / body volume;
  the same at d = 30 µm (``_30um``, information only: not part of ``passed``);
- steady_lateral_drift: the steady swimmer's centre-of-mass lateral drift per tail beat / ℓ;
  steady_angular_momentum: max |L| about the centre of mass / (m ℓ² 2π f), from the splines.
"""
from __future__ import annotations

import numpy as np

from tifish.body.centreline import centreline_from_curvature, quat_from_yaw
from tifish.body.kinematics import BodyKinematics
from tifish.body.larva import default_larva

REFERENCE = {"centreline_err": 1e-9, "velocity_rel_err": 1e-6, "accel_rel_err": 1e-5,
             "spline_order": 3.8, "mesh_volume_rel_err": 0.005, "cloud_spacing_rel_err": 0.1,
             "cloud_empty_cells": 0, "steady_lateral_drift": 0.01,
             "steady_angular_momentum": 1e-6}


def centreline_error(n_stations: int = 101) -> float:
    """Max distance / ℓ of constant-curvature centrelines from the exact circular arcs."""
    ell = 3.8e-3
    s = np.linspace(0.0, ell, n_stations)
    worst = 0.0
    for kl in (0.5, 3.0, 6.0, 2 * np.pi, -4.0):
        R = ell / kl
        c = centreline_from_curvature(s, np.full(n_stations, 1.0 / R))
        ex = np.stack([R * np.sin(s / R), R * (1 - np.cos(s / R))], -1)
        worst = max(worst, float(np.max(np.linalg.norm(c.r - ex, axis=-1)) / ell))
    return worst


class AnalyticSwimmer:
    """Travelling wave with analytic head motion: exact world positions and time derivatives."""

    def __init__(self, frequency=50.0, amplitude=6.0, wave_speed=3.3, stations=101):
        self.morph, self.length = default_larva(3)
        self.s = np.linspace(0.0, self.length, stations)
        self.f = frequency
        self.w = 2 * np.pi * frequency
        self.env = amplitude / self.length * np.clip((self.s / self.length - 0.2) / 0.6, 0, 1)
        self.k = 2 * np.pi * self.s / (wave_speed * self.length)
        ell = self.length
        self.U, self.X, self.Y, self.P = 8 * ell, 0.05 * ell, 0.08 * ell, 0.25

    def curvature(self, t):
        t = np.asarray(t, dtype=float)[:, None]
        ph = self.w * t - self.k
        return (self.env * np.sin(ph), self.env * self.w * np.cos(ph),
                -self.env * self.w ** 2 * np.sin(ph))

    def head(self, t):
        """Snout position, velocity, acceleration (T,3) and yaw, its rate, its acceleration."""
        t = np.asarray(t, dtype=float)
        w, z = self.w, np.zeros_like(t)
        p = np.stack([self.U * t + self.X * np.sin(w * t), self.Y * np.sin(w * t + 1.0), z], -1)
        v = np.stack([self.U + self.X * w * np.cos(w * t), self.Y * w * np.cos(w * t + 1.0), z], -1)
        a = np.stack([-self.X * w * w * np.sin(w * t), -self.Y * w * w * np.sin(w * t + 1.0), z], -1)
        yaw = np.pi + self.P * np.sin(w * t + 0.5)
        return p, v, a, yaw, self.P * w * np.cos(w * t + 0.5), -self.P * w * w * np.sin(w * t + 0.5)

    def sequence(self, fps, cycles=3.0):
        from tifish.io.sequence import Sequence

        time = np.arange(int(round(cycles * fps / self.f)) + 1) / fps
        p, _, _, yaw, _, _ = self.head(time)
        return Sequence(time=time, head_position=p, head_rotation=quat_from_yaw(yaw), s=self.s,
                        curvature=self.curvature(time)[0], length=self.length,
                        morphology=self.morph, age_dpf=3.0, fps=float(fps), source="analytic")

    def world(self, t):
        """Exact world velocity and acceleration (T,S,3) of the stations."""
        c = centreline_from_curvature(self.s, *self.curvature(t))
        p, v, a, yaw, yd, ydd = self.head(t)
        cs, sn = np.cos(yaw)[:, None], np.sin(yaw)[:, None]

        def rot(u):
            return np.stack([cs * u[..., 0] - sn * u[..., 1], sn * u[..., 0] + cs * u[..., 1],
                             np.zeros(u.shape[:-1])], -1)

        def zx(u):  # ẑ × u
            return np.stack([-u[..., 1], u[..., 0]], -1)

        W, Wd = yd[:, None, None], ydd[:, None, None]
        vel = v[:, None, :] + rot(W * zx(c.r) + c.r_dot)
        acc = a[:, None, :] + rot(Wd * zx(c.r) - W * W * c.r + 2 * W * zx(c.r_dot) + c.r_ddot)
        return vel, acc


def derivative_errors(fps: float, swimmer: AnalyticSwimmer | None = None,
                      frac: float = 0.3) -> tuple[float, float]:
    """(velocity, acceleration) relative errors of spline kinematics at ``fps``; see module."""
    sw = swimmer or AnalyticSwimmer()
    kin = BodyKinematics(sw.sequence(fps))
    t = kin.time[5:-6] + frac / fps
    vel, acc = sw.world(t)
    v = kin.centreline_world(t, 1)
    a = kin.centreline_world(t, 2)
    ev = np.max(np.linalg.norm(v - vel, axis=-1)) / np.max(np.linalg.norm(vel, axis=-1))
    ea = np.max(np.linalg.norm(a - acc, axis=-1)) / np.max(np.linalg.norm(acc, axis=-1))
    return float(ev), float(ea)


def mesh_checks(kin, times, n_around=64, n_along=100) -> tuple[float, bool]:
    """(max |mesh volume / ∫A ds − 1|, watertight and consistently wound at every time)."""
    from tifish.body.skin import skin_mesh

    ss = np.linspace(0.0, kin.length, 20001)
    volume = float(np.trapezoid(kin.morphology.area(ss), ss))
    worst, ok = 0.0, True
    for t in times:
        m = skin_mesh(kin, float(t), n_around=n_around, n_along=n_along)
        ok = ok and bool(m.is_watertight) and bool(m.is_winding_consistent)
        worst = max(worst, abs(float(m.volume) / volume - 1.0))
    return worst, ok


def empty_cells(cloud, t: float, cell: float, offset: np.ndarray) -> int:
    """Cells of a world grid (size ``cell``, shifted by ``offset``) whose centre is inside the
    body at t and that hold no cloud point (brute force over the bounding box)."""
    from tifish.body.skin import inside_body

    P = cloud.positions(t)
    lo = P.min(0) - cell - offset
    n = np.ceil((P.max(0) + cell - lo) / cell).astype(np.int64)
    g = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
    inside = inside_body(cloud.kin, t, lo + (g + 0.5) * cell)

    def key(c):
        return (c[:, 0] * n[1] + c[:, 1]) * n[2] + c[:, 2]

    occupied = np.zeros(int(n.prod()), dtype=bool)
    occupied[key(np.floor((P - lo) / cell).astype(np.int64))] = True
    return int(np.sum(inside & ~occupied[key(g)]))


def body_samples(kin, n: int, rng, skin_fraction: float = 0.3):
    """n random body points (s, η, ζ), each (n,) in m: s with density ∝ the section area,
    uniform over the section ellipse; the first ``skin_fraction``·n on the skin itself."""
    m = kin.morphology
    fine = np.linspace(0.0, kin.length, 4001)
    cdf = np.cumsum(m.area(fine))
    s = np.interp(rng.random(n), cdf / cdf[-1], fine)
    r = np.sqrt(rng.random(n))
    r[: int(skin_fraction * n)] = 1.0
    phi = 2.0 * np.pi * rng.random(n)
    return s, 0.5 * m.width_at(s) * r * np.cos(phi), 0.5 * m.height_at(s) * r * np.sin(phi)


def covering_radius(cloud, t: float, n: int = 200_000, rng=None) -> float:
    """Largest distance (m) from n random points of the body (`body_samples`) to the nearest
    point of `cloud` at time t (s): a brute-force lower bound of the covering radius."""
    from scipy.spatial import cKDTree

    from tifish.body.cloud import world_positions

    rng = np.random.default_rng(0) if rng is None else rng
    q = world_positions(cloud.kin, t, *body_samples(cloud.kin, n, rng))
    return float(cKDTree(cloud.positions(t)).query(q)[0].max())


def cloud_checks(kin, spacing, times, seed=0, offsets=1) -> tuple[float, int, float, float]:
    """(max relative error of the mean nearest-neighbour spacing, total empty cells over
    ``offsets`` random grid offsets per time, max covering radius / spacing, N d³ / volume)."""
    from scipy.spatial import cKDTree

    from tifish.body.cloud import BodyCloud

    cl = BodyCloud(kin, spacing)
    rng = np.random.default_rng(seed)
    cell = spacing / 0.75
    err, empty, cover = 0.0, 0, 0.0
    for t in times:
        P = cl.positions(float(t))
        nn = cKDTree(P).query(P, k=2)[0][:, 1]
        err = max(err, abs(float(nn.mean()) / spacing - 1.0))
        for _ in range(offsets):
            empty += empty_cells(cl, float(t), cell, rng.random(3) * cell)
        cover = max(cover, covering_radius(cl, float(t), rng=rng) / spacing)
    per_volume = len(cl) * spacing ** 3 / (kin.mass / kin.morphology.density)
    return err, empty, cover, per_volume


def steady_checks(cycles=3.0) -> tuple[float, float]:
    """(lateral drift of the centre of mass per tail beat / ℓ, max |L| / (m ℓ² 2π f))."""
    from tifish.synth.steady import steady_swimmer

    seq = steady_swimmer(cycles=cycles)
    kin = BodyKinematics(seq)
    f = 50.0
    t = np.linspace(kin.t_start, kin.t_end, 20 * seq.time.size)
    com = kin.com_position(t)
    drift = float(np.ptp(com[:, 1]) / seq.length / cycles)
    tt = kin.time[5:-6] + 0.3 / seq.fps
    L = kin.angular_momentum(np.concatenate([kin.time[5:-5], tt]))
    ang = float(np.max(np.abs(L[:, 2])) / (kin.mass * seq.length ** 2 * 2 * np.pi * f))
    return drift, ang


def run(preset: str = "quick") -> dict:
    """Run the case; returns {"metrics", "reference", "passed"} (JSON-ready)."""
    if preset not in ("quick", "full"):
        raise ValueError(f"preset must be quick or full, got {preset!r}")
    from tifish.synth.steady import steady_swimmer

    full = preset == "full"
    m = {"centreline_err": centreline_error()}
    sw = AnalyticSwimmer()
    ev, ea = derivative_errors(2000.0, sw)
    _, ea2 = derivative_errors(4000.0, sw)
    m["velocity_rel_err"], m["accel_rel_err"] = ev, ea
    m["spline_order"] = float(np.log2(ea / ea2))
    seq = steady_swimmer()
    kin = BodyKinematics(seq)
    m["mesh_volume_rel_err"], m["watertight"] = mesh_checks(kin, seq.time)
    # The paper's spacing (0.75 × 15.1 µm); a coarse 30 µm cloud is reported for information.
    spacing = 0.75 * 15.1e-6
    ctimes = seq.time[::10] if full else seq.time[[45]]
    offsets = 3 if full else 2
    (m["cloud_spacing_rel_err"], m["cloud_empty_cells"], m["cloud_covering"],
     m["cloud_points_per_volume"]) = cloud_checks(kin, spacing, ctimes, offsets=offsets)
    m["cloud_spacing"] = spacing
    (m["cloud_spacing_rel_err_30um"], m["cloud_empty_cells_30um"], m["cloud_covering_30um"],
     m["cloud_points_per_volume_30um"]) = cloud_checks(
        kin, 3.0e-5, seq.time[::10] if full else seq.time[[0, 97]], offsets=offsets)
    m["steady_lateral_drift"], m["steady_angular_momentum"] = steady_checks()
    ref = dict(REFERENCE)
    passed = (m["centreline_err"] <= ref["centreline_err"]
              and m["velocity_rel_err"] <= ref["velocity_rel_err"]
              and m["accel_rel_err"] <= ref["accel_rel_err"]
              and m["spline_order"] >= ref["spline_order"]
              and m["mesh_volume_rel_err"] <= ref["mesh_volume_rel_err"]
              and m["watertight"]
              and m["cloud_spacing_rel_err"] <= ref["cloud_spacing_rel_err"]
              and m["cloud_empty_cells"] <= ref["cloud_empty_cells"]
              and m["steady_lateral_drift"] <= ref["steady_lateral_drift"]
              and m["steady_angular_momentum"] <= ref["steady_angular_momentum"])
    return {"metrics": {k: (bool(v) if isinstance(v, (bool, np.bool_)) else float(v))
                        for k, v in m.items()},
            "reference": ref, "passed": bool(passed)}
