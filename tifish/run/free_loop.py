"""Free swimming on the `simulate` loop: the sequence's deformation, the body's own rigid motion.

`FreeFlowRun` is `tifish.run.loop.FlowRun` with three hooks changed:

- the body is a `tifish.body.free.FreeBody` whose shape is the sequence's body-frame (head-frame)
  deformation and whose initial pose is the sequence's first frame, at rest in fluid at rest;
- the skin stress is sampled on `FreeKinematics`, the sequence's deformation placed at the
  body's current free pose;
- the domain is the prescribed motion's box stretched by ``travel_factor`` times the prescribed
  path's travel along it, both ways (the free path is not known in advance; a body that
  reaches the box edge stops the run with `BodyLeftDomain`).

`swum_sequence` turns the trajectory into a `Sequence` (SPEC.md section 2, world frame) at the
sequence's frame times, and `results` runs the beam on that sequence, so results.h5 describes the
motion that was swum. Planar (x, y, yaw) unless ``six_dof``.
"""
from __future__ import annotations

import numpy as np

from tifish.body.centreline import quat_continuous, quat_normalise, quat_to_matrix
from tifish.body.kinematics import BodyKinematics, HeadFrame
from tifish.run.loop import FlowDiverged, FlowRun


#: The free body's state in a capture (arrays), and the columns of its trajectory.
FREE_STATE = ("position", "orientation", "velocity", "angular_velocity", "_spin",
              "fluid_force", "fluid_torque", "_pos_now", "_vel_now")
TRAJECTORY = ("time", "centre", "orientation", "velocity", "angular_velocity")
FREE_ENTRIES = tuple(f"free/{k}" for k in FREE_STATE) + tuple(
    f"free/trajectory/{k}" for k in TRAJECTORY)


class BodyLeftDomain(FlowDiverged):
    """The free body's kernel support reached the edge of the flow box."""


class FreeKinematics(BodyKinematics):
    """The kinematics of ``base`` (deformation, morphology) at the free body's current pose.

    Only ``head_frame`` differs: the head frame of a body whose point-volume centroid is at the
    body's centre with orientation q: p = X − R x̄, ṗ = U + Ω × (p − X) − R ẋ̄ (world), ω = Rᵀ Ω.
    Valid at the body's current time (the stress samples); accelerations are not needed there
    and are zero.
    """

    def __init__(self, base: BodyKinematics, body):
        self.__dict__.update(base.__dict__)
        self.body = body

    def head_frame(self, t) -> HeadFrame:
        t = float(np.asarray(t))
        b = self.body
        if abs(t - b.trajectory[-1][0]) > 1e-9 * max(1.0, abs(t)):
            raise ValueError(f"free kinematics asked for t = {t}, the body is at "
                             f"{b.trajectory[-1][0]}")
        R = quat_to_matrix(b.orientation)
        xc = b.body_centroid(t)
        eps = 1e-7 * (self.t_end - self.t_start)
        t0, t1 = max(t - eps, self.t_start), min(t + eps, self.t_end)
        xc_dot = (b.body_centroid(t1) - b.body_centroid(t0)) / (t1 - t0)
        p = b.position - R @ xc
        v = b.velocity + np.cross(b.angular_velocity, p - b.position) - R @ xc_dot
        zero = np.zeros(3)
        return HeadFrame(position=p, rotation=R, velocity=v, acceleration=zero, a0=zero,
                         omega=R.T @ b.angular_velocity, alpha=zero, quaternion=b.orientation)


class FreeFlowRun(FlowRun):
    """`FlowRun` of a freely swimming body (see the module docstring)."""

    def __init__(self, kin, cfg, six_dof: bool = False, travel_factor: float = 1.0):
        self.six_dof = bool(six_dof)
        self.travel_factor = float(travel_factor)
        super().__init__(kin, cfg)

    def _box(self, kin, h: float):
        """The prescribed motion's box (cells h, m) stretched by ``travel_factor`` times the
        prescribed path's travel along it, both ways."""
        from tifish.run.domain import Domain, motion_domain, round_cells

        d = motion_domain(kin, h, self.cfg.margin * kin.length, self.t_end)
        travel = kin.com_position(self.t_end) - kin.com_position(self.t_start)
        grow = self.travel_factor * np.abs(travel)
        grow[2] = 0.0
        lo, hi = d.origin - grow, d.upper + grow
        shape = tuple(round_cells((hi[a] - lo[a]) / h) for a in range(3))
        origin = 0.5 * (lo + hi) - 0.5 * np.asarray(shape) * h
        return Domain(origin=origin, shape=shape, h=h)

    def _make_body(self, cloud, volume: float):
        from tifish.body.free import ALL_SIX, PLANAR, FreeBody

        t0 = self.t_start
        hf = self.kin.head_frame(t0)
        x, _ = cloud.head_motion(t0)
        n = len(x)
        xc = x.mean(0)
        free = ALL_SIX if self.six_dof else PLANAR
        return FreeBody(cloud.head_motion, volume / n, t0, hf.position + hf.rotation @ xc,
                        hf.quaternion, self.kin.morphology.density,
                        translation=free[0], rotation=free[1])

    def stress_kinematics(self):
        return FreeKinematics(self.kin, self.body)

    def advance_to_next_output(self) -> None:
        super().advance_to_next_output()
        self._check_inside()

    def _check_inside(self) -> None:
        pos = self.body._pos_now
        lo, hi = self.domain.origin, self.domain.upper
        pad = 2.0 * self.domain.h
        if np.any(pos < lo + pad) or np.any(pos > hi - pad):
            raise BodyLeftDomain(f"the free body reached the edge of the flow box by t = "
                                 f"{self.time * 1e3:.3f} ms; give a larger margin")

    # --- results -------------------------------------------------------------------------
    def swum_sequence(self, source: str = "tifish simulate --free"):
        """The motion swum so far as a Sequence at the input's frame times (plus the last
        time reached when that is not a frame)."""
        return swum_sequence(self.kin, self.body, source)

    def results_kinematics(self):
        return BodyKinematics(self.swum_sequence())

    def results(self) -> dict[str, np.ndarray]:
        from tifish.beam.dynamics import compute

        kin = self.results_kinematics()
        n = len(self.frames["force"])
        time = self.output_times[:n]
        force = self.body_loads(kin, time)
        data, _ = compute(kin, time, force, np.zeros(force.shape[:2]))
        data.update(self._fluid_datasets(n))
        traj = self.body.trajectory_arrays()
        data["free/time"] = traj["time"]
        data["free/centre"] = traj["centre"]
        data["free/velocity"] = traj["velocity"]
        data["free/angular_velocity"] = traj["angular_velocity"]
        return data

    # --- checkpoints ---------------------------------------------------------------------
    def capture(self) -> tuple[dict[str, np.ndarray], dict]:
        """`FlowRun.capture` plus the free body's state (``FREE_ENTRIES``): its pose, rigid
        velocities, angular momentum, last fluid force and torque, the points' positions and
        velocities of the last step, and the trajectory so far. Everything else the body
        holds (the point fields, gains, targets) is rebuilt from these at every step."""
        arrays, meta = super().capture()
        b = self.body
        for name in FREE_STATE:
            arrays[f"free/{name}"] = np.array(getattr(b, name), dtype=float)
        for name, values in b.trajectory_arrays().items():
            arrays[f"free/trajectory/{name}"] = values
        return arrays, meta

    def restore(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        """Put a `capture` back (see `FlowRun.restore`); raises SnapshotMismatch, before
        changing anything, if the free body's entries are missing or do not fit this body."""
        from tifish.run.snapshot import SnapshotMismatch, check_names

        free = {k: v for k, v in arrays.items() if k.startswith("free/")}
        check_names(FREE_ENTRIES, free)
        b = self.body
        for name in FREE_STATE:
            want = np.shape(getattr(b, name))
            if free[f"free/{name}"].shape != want:
                raise SnapshotMismatch(f"snapshot free/{name} has shape "
                                       f"{free[f'free/{name}'].shape}, this body {want}")
        super().restore({k: v for k, v in arrays.items() if k not in free}, meta)
        for name in FREE_STATE:
            setattr(b, name, free[f"free/{name}"].copy())
        cols = [free[f"free/trajectory/{name}"] for name in TRAJECTORY]
        b.trajectory = [(float(row[0]), *(np.array(c) for c in row[1:])) for row in zip(*cols)]


def swum_sequence(kin: BodyKinematics, body, source: str):
    """Sequence (SPEC.md section 2) of the free body's trajectory with the deformation of
    ``kin``: snout position and head quaternion at kin's frame times up to the body's time."""
    from scipy.interpolate import make_interp_spline

    from tifish.io.sequence import Sequence

    traj = body.trajectory_arrays()
    t_run = traj["time"]
    frames = kin.time[kin.time <= t_run[-1] + 1e-12]
    if frames[-1] < t_run[-1] - 1e-9:
        frames = np.append(frames, t_run[-1])
    if frames.size < 6:
        raise ValueError(f"the free run covers {frames.size} frames; the sequence needs 6")
    # The steps are far shorter than the frames: cubic splines of the step states are exact
    # to well below the splines BodyKinematics fits to the frames.
    k = min(3, t_run.size - 1)
    centre = make_interp_spline(t_run, traj["centre"], k=k)(frames)
    q = make_interp_spline(t_run, quat_continuous(traj["orientation"]), k=k)(frames)
    q = quat_normalise(q)
    xc = np.array([body.body_centroid(t) for t in frames])
    R = quat_to_matrix(q)
    head = centre - np.einsum("tij,tj->ti", R, xc)
    seq = kin.seq
    fps = None if seq.fps is None else float(seq.fps)
    return Sequence(time=frames, head_position=head, head_rotation=q, s=kin.s,
                    curvature=kin.curvature(frames), length=kin.length,
                    morphology=kin.morphology, age_dpf=seq.age_dpf, fps=fps, source=source)
