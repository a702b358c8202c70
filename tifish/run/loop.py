"""The time loop of `simulate` on one uniform grid: body, flow, stress at every output time.

    for each output time t_k:
        while t < t_k:  dt = CFL step (or the preset's fixed step), never past t_k
                        flow.step(dt)      predict, immersed-boundary forcing, project, correct
        sample the skin stress at t_k -> f(s) head frame, totals world frame

`FlowRun.results()` then runs the beam inverse dynamics and power on the sampled loads
(`tifish.beam.dynamics.compute`) and returns the datasets of results.h5. `capture`/`restore`
give the exact state for checkpoints.
"""
from __future__ import annotations

import numpy as np

from tifish.run.config import Preset
from tifish.run.domain import motion_domain


class FlowDiverged(RuntimeError):
    """The flow blew up (non-finite or implausibly fast): a solver failure, not bad input."""


#: Fluid faster than this many times the fastest body point means the time step is unstable.
DIVERGENCE_SPEED_FACTOR = 100.0

FRAME_KEYS = ("force", "pressure_force", "viscous_force", "total_force", "total_torque",
              "ib_force", "ib_torque", "max_divergence", "slip", "layer_momentum",
              "layer_angular_momentum", "ib_load", "fluid_energy", "step_energy")

#: Entries of a capture besides the solver's (tagged ``"<tag>:solver...."``), always present.
RUN_ENTRIES = tuple(f"frames/{k}" for k in FRAME_KEYS) + (
    "body/momentum_prev", "body/force", "body/torque")
META_ENTRIES = ("time", "steps", "next_output", "wall_s", "slip")


class FlowRun:
    """One simulation of the body of ``kin`` (a BodyKinematics) with the preset ``cfg``.

    Build after `tifish.init`. Attributes: ``domain`` (tifish.run.domain.Domain), ``solver``
    (FlowSolver), ``body`` (ImmersedBody), ``stress`` (SkinStress), ``time`` (s), ``steps``.
    """

    def __init__(self, kin, cfg: Preset):
        from tifish.body.cloud import BodyCloud, ib_inset
        from tifish.forces.traction import SkinStress

        self.kin = kin
        self.cfg = cfg
        length = kin.length
        h = cfg.cell_size(length)
        self.t_start = float(kin.seq.time[0])
        self.t_end = float(kin.seq.time[-1] if cfg.duration is None else self.t_start + cfg.duration)
        #: the body's largest point speed (m/s) over the run, of the prescribed motion
        self.body_speed = float(np.max(np.linalg.norm(
            kin.centreline_world(np.linspace(self.t_start, self.t_end, 200), 1), axis=-1)))
        self.domain = self._domain(kin, h)
        self.solver = self._make_solver(h)
        spacing = cfg.point_spacing * h
        cloud = BodyCloud(kin, spacing, inset=ib_inset(spacing, h))
        s_fine = np.linspace(0.0, length, 2001)
        volume = float(np.trapezoid(kin.morphology.area(s_fine), s_fine))
        self.cloud = cloud
        self.body = self._make_body(cloud, volume)
        from tifish.run.loads import IBLoad

        self.ib_load = IBLoad(cloud.station, kin.s, cfg.density)
        self.solver.forcings = [self._forcing(self.body)]
        from tifish.flow.energy import StepEnergy

        self.step_energy = StepEnergy() if cfg.energy_budget else None
        self.solver.monitor = self.step_energy
        self.stress = SkinStress(self._stress_source(), self.stress_kinematics(),
                                 offset=cfg.skin_offset * h,
                                 momentum_flux=cfg.layer_correction, density=cfg.density,
                                 layer=True)
        n_out = int(np.floor((self.t_end - self.t_start) / cfg.output_interval + 1e-9)) + 1
        self.output_times = self.t_start + cfg.output_interval * np.arange(n_out)
        self.solver.time = self.t_start
        self.time = self.t_start
        self.steps = 0
        self.wall_s = 0.0
        self.frames: dict[str, list] = {k: [] for k in FRAME_KEYS}
        self.next_output = 0

    # --- hooks (a free-swimming run, tifish.run.free_loop, overrides these) -------------
    def _domain(self, kin, h: float):
        return self._box(kin, h)

    def _box(self, kin, h: float):
        """The flow's box in cells of h (m): the uniform grid, or a hierarchy's level 0."""
        return motion_domain(kin, h, self.cfg.margin * kin.length, self.t_end)

    def _make_solver(self, h: float):
        """The flow solver on the domain (a closed box of no-slip walls), finest cell h (m)."""
        from tifish.flow.boundary import Boundary
        from tifish.flow.grid import Grid
        from tifish.flow.solver import FlowSolver

        grid = Grid(self.domain.shape, h, tuple(self.domain.origin))
        return FlowSolver(grid, self.cfg.density, self.cfg.viscosity, Boundary.closed_box(),
                          tolerance=self.cfg.pressure_tolerance)

    def _forcing(self, body):
        """What the solver's forcing hook runs for the body."""
        return body

    def _stress_source(self):
        """Where the skin stress reads the flow (a solver or grids, `SkinStress`)."""
        return self.solver

    def _make_body(self, cloud, volume: float):
        from tifish.flow.ib import ImmersedBody

        return ImmersedBody.from_cloud(cloud, volume)

    def stress_kinematics(self):
        """The kinematics the skin stress is sampled on (the prescribed motion)."""
        return self.kin

    # --- stepping ------------------------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.next_output >= len(self.output_times)

    def finest_cell(self) -> float:
        """Edge (m) of the cells the body moves through: the grid's (the finest level's on a
        hierarchy, `tifish.run.refined_loop`)."""
        return float(self.domain.h)

    def time_step(self) -> float:
        """Fixed step of the preset, or the CFL step of the flow and the body, ≤ max_dt."""
        cfg = self.cfg
        if cfg.dt is not None:
            return cfg.dt
        h = self.finest_cell()
        flow = self.solver.cfl_dt(cfg.cfl)
        body = cfg.cfl * h / max(self.body_speed, 1e-12)
        return min(cfg.max_dt, flow, body)

    def advance_to_next_output(self) -> None:
        """Step the flow to the next output time and sample the forces there."""
        target = float(self.output_times[self.next_output])
        # Equal steps that land on the output time: a short last step would make the direct
        # forcing divide the remaining slip by a tiny dt and spike the force.
        span = target - self.time
        if span > 1e-12 * max(1.0, abs(target)):
            n = max(1, int(np.ceil(span / self.time_step() - 1e-9)))
            dt = span / n
            for _ in range(n):
                self._step(dt)
                self.ib_load.add_step(self.body, dt)
                self.steps += 1
            self.solver.time = self.time = target
        self.body.history.clear()
        self._check_stable(target)
        self._sample(target)
        self.next_output += 1

    def _step(self, dt: float) -> None:
        """One flow step (a refined run regrids first when it is due)."""
        self.solver.step(dt)

    def _check_stable(self, t: float) -> None:
        speed = float(self.solver.max_speed_sum())
        limit = DIVERGENCE_SPEED_FACTOR * max(self.body_speed, 1e-6)
        if not (speed <= limit):  # also catches NaN
            raise FlowDiverged(f"flow diverged by t = {t * 1e3:.3f} ms: fluid speed {speed:.3g} m/s "
                               f"(body at most {self.body_speed:.3g} m/s); reduce the time step or CFL")

    def _sample(self, t: float) -> None:
        sample = self.stress.sample(t)
        for key in ("force", "pressure_force", "viscous_force", "total_force", "total_torque",
                    "layer_momentum", "layer_angular_momentum"):
            self.frames[key].append(np.asarray(sample[key], float))
        self.frames["ib_force"].append(np.asarray(self.body.force, float).copy())
        self.frames["ib_torque"].append(np.asarray(self.body.torque, float).copy())
        self.frames["ib_load"].append(self.ib_load.sample(self.body, t))
        self.frames["max_divergence"].append(float(self.solver.max_divergence()))
        self.frames["slip"].append(float(self.body.slip))
        self.frames["fluid_energy"].append(self._fluid_energy(t))
        self.frames["step_energy"].append(np.full(3, np.nan) if self.step_energy is None
                                          else self.step_energy.totals())

    def _fluid_energy(self, t: float) -> np.ndarray:
        """(kinetic energy J and dissipation W of the fluid outside the body, the same of the
        whole box) now (`tifish.flow.energy.fluid_energy`)."""
        from tifish.flow.energy import BodySections, fluid_energy

        return fluid_energy(self.solver, BodySections.of(self.stress_kinematics(), t))

    # --- checkpoints ---------------------------------------------------------------------
    def capture(self) -> tuple[dict[str, np.ndarray], dict]:
        """The exact state of the run: every entry of the solver (`tifish.run.snapshot`: fields,
        AB2 history, pressure, previous step, counters), the body forcing's state, the frames
        sampled so far and the loop's counters. The entries are the same before and after any
        number of steps (`RUN_ENTRIES`, `META_ENTRIES`): what is None before the first step
        is saved as such (the body's previous momentum as an empty (0, 3) array).

        Nothing random is drawn during a run (the point cloud's offsets are fixed by the
        kinematics), so there is no generator state to keep.
        """
        arrays = self._capture_solver()
        for key, values in self.frames.items():
            arrays[f"frames/{key}"] = np.asarray(values, float)
        prev = self.body._momentum_prev
        arrays["body/momentum_prev"] = (np.zeros((0, 3)) if prev is None
                                        else np.stack([np.asarray(prev[0]), np.asarray(prev[1])]))
        for name in ("force", "torque"):
            arrays[f"body/{name}"] = np.asarray(getattr(self.body, name), float)
        meta = {"time": self.time, "steps": self.steps, "next_output": self.next_output,
                "wall_s": self.wall_s, "slip": self.body.slip}
        return arrays, meta

    def restore(self, arrays: dict[str, np.ndarray], meta: dict) -> None:
        """Put a `capture` back into a run built from the same kinematics and preset.

        Raises `tifish.run.snapshot.SnapshotMismatch`, before changing anything, if the capture
        does not fit this run (taken of a run built another way).
        """
        from tifish.run.snapshot import SnapshotMismatch

        _check_run_entries(arrays, meta)
        n = int(meta["next_output"])
        if not 0 <= n <= len(self.output_times):
            raise SnapshotMismatch(f"snapshot is at output {n} of a run with {len(self.output_times)}")
        for key in FRAME_KEYS:
            if len(arrays[f"frames/{key}"]) != n:
                raise SnapshotMismatch(f"snapshot holds {len(arrays[f'frames/{key}'])} frames of "
                                       f"{key}, not the {n} outputs it has passed")
        self._restore_solver({k: v for k, v in arrays.items() if ":" in k})
        for key in FRAME_KEYS:
            self.frames[key] = [np.array(v) if np.ndim(v) else float(v)
                                for v in arrays[f"frames/{key}"]]
        prev = arrays["body/momentum_prev"]
        self.body._momentum_prev = None if len(prev) == 0 else (prev[0].copy(), prev[1].copy())
        self.body.force = arrays["body/force"].copy()
        self.body.torque = arrays["body/torque"].copy()
        self.body.slip = float(meta["slip"])
        if self.step_energy is not None:
            # checkpoints are taken at output times: the sums are the last frame's
            last = self.frames["step_energy"][-1] if n else np.zeros(3)
            (self.step_energy.predictor, self.step_energy.forcing,
             self.step_energy.projection) = (float(x) for x in last)
        self.time = float(meta["time"])
        self.solver.time = self.time
        self.steps = int(meta["steps"])
        self.next_output = n
        self.wall_s = float(meta["wall_s"])

    def _capture_solver(self) -> dict[str, np.ndarray]:
        """The solver's entries of a capture (keys with a ``:``)."""
        from tifish.run.snapshot import capture

        return capture({"solver": self.solver})

    def _restore_solver(self, arrays: dict[str, np.ndarray]) -> None:
        from tifish.run.snapshot import restore

        restore({"solver": self.solver}, arrays)

    # --- results -------------------------------------------------------------------------
    def results(self) -> dict[str, np.ndarray]:
        """Datasets of results.h5 (SPEC.md section 4) for the frames sampled so far."""
        from tifish.beam.dynamics import compute

        n = len(self.frames["force"])
        time = self.output_times[:n]
        force = self.body_loads(self.results_kinematics(), time)
        data, _ = compute(self.kin, time, force, np.zeros(force.shape[:2]))
        data.update(self._fluid_datasets(n))
        return data

    def results_kinematics(self):
        """The motion the results describe (the prescribed one; a free run's swum one)."""
        return self.kin

    def body_loads(self, kin, time: np.ndarray) -> np.ndarray:
        """The fluid's force per length on the body (T,S,2) N/m, head frame, at the sampled
        output times (T,) s (`tifish.run.loads.body_loads`)."""
        from tifish.run.loads import body_loads

        rotation = kin.head_frame(time).rotation if len(time) else np.zeros((0, 3, 3))
        return body_loads(self.frames, time, rotation, self.cfg.layer_correction)

    def _fluid_datasets(self, n: int) -> dict[str, np.ndarray]:
        """The flow's own datasets of results.h5 for the first n frames."""
        from tifish.run.loads import load_datasets

        data = load_datasets(self.frames, self.output_times[:n], self.results_kinematics(),
                             self.stress.segments.weights, self.cfg.layer_correction)
        data["flow/max_divergence"] = np.asarray(self.frames["max_divergence"])
        data["flow/ib_slip"] = np.asarray(self.frames["slip"])
        energy = np.asarray(self.frames["fluid_energy"], float).reshape(-1, 4)
        for col, key in enumerate(("kinetic_energy", "dissipation", "kinetic_energy_box",
                                   "dissipation_box")):
            data[f"flow/{key}"] = energy[:, col]
        if self.step_energy is not None:
            split = np.asarray(self.frames["step_energy"], float).reshape(-1, 3)
            for col, key in enumerate(("predictor", "forcing", "projection")):
                data[f"flow/{key}_energy"] = split[:, col]
        data["grid/cells"] = np.full((n, 1), int(np.prod(self.domain.shape)))
        return data

    # --- flow snapshots ------------------------------------------------------------------
    def write_flow(self, path) -> None:
        """The flow on every level at the last output time, with the skin, as a VTKHDF
        OverlappingAMR file (`tifish.io.amr_vtkhdf.write_snapshot`)."""
        from tifish.body.skin import skin_mesh
        from tifish.io.amr_vtkhdf import write_snapshot

        t = float(self.output_times[self.next_output - 1])
        write_snapshot(self.solver, path, t, skin=skin_mesh(self.stress_kinematics(), t,
                                                            n_around=24, n_along=60))

    # --- live view -----------------------------------------------------------------------
    def log_frame(self, logger) -> None:
        """Send the last sampled frame to a `tifish.viz.stream.FrameLogger`."""
        from tifish.body.skin import skin_mesh

        t = float(self.output_times[self.next_output - 1])
        mesh = skin_mesh(self.kin, t, n_around=24, n_along=60)
        R = self.kin.head_frame(t).rotation
        centre = self.kin.centreline_world(t)
        f_head = np.asarray(self.frames["force"][-1])
        f_world = np.concatenate([f_head, np.zeros((f_head.shape[0], 1))], axis=1) @ R.T
        scale = 0.3 * self.kin.length / max(float(np.max(np.linalg.norm(f_world, axis=1))), 1e-30)
        lo, hi = self.domain.origin, self.domain.upper
        from tifish.beam.dynamics import compute

        # The beam fit of one frame costs milliseconds: M(0.5 ℓ) can be shown live.
        beam, _ = compute(self.kin, np.array([t]), f_head[None], np.zeros((1, f_head.shape[0])))
        s = self.kin.s
        moment_mid = float(np.interp(0.5 * self.kin.length, s, beam["beam/M"][0]))
        logger.log_frame(t, mesh, points=self.cloud.positions(t) if logger.show_points else None,
                         vorticity=self.midplane_vorticity(t), boxes=[(lo, hi)],
                         arrows=(centre[::4], f_world[::4] * scale),
                         total_force=self.frames["total_force"][-1],
                         moment_mid=moment_mid, level_boxes=self.level_boxes())

    def level_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per refinement level, the (lower, upper) corners (nb, 3) m of its blocks (none on
        one uniform grid: ``grid/extent`` shows it)."""
        return []

    def _vorticity_grid(self):
        """The dense grid the live view's vorticity slice is taken from."""
        return self.solver.grid

    def midplane_vorticity(self, t: float) -> np.ndarray:
        """|ω| (1/s) on the horizontal grid plane through the body's centre of mass, (ny, nx)."""
        g = self._vorticity_grid()
        u, v, w = g.velocity_numpy()
        h = g.h
        k = int(np.clip(round((self.kin.com_position(t)[2] - g.origin[2]) / h - 0.5), 1, g.shape[2] - 2))
        # z vorticity at cell centres of plane k from the face velocities (central differences).
        uc = 0.5 * (u[1:, :, k] + u[:-1, :, k])
        vc = 0.5 * (v[:, 1:, k] + v[:, :-1, k])
        wz = np.gradient(vc, h, axis=0) - np.gradient(uc, h, axis=1)
        return np.abs(wz).T


def _check_run_entries(arrays: dict, meta: dict) -> None:
    from tifish.run.snapshot import SnapshotMismatch, check_names

    check_names(RUN_ENTRIES, [k for k in arrays if ":" not in k])
    check_names(META_ENTRIES, [k for k in META_ENTRIES if k in meta])
    if arrays["body/momentum_prev"].shape not in ((0, 3), (2, 3)):
        raise SnapshotMismatch(f"body/momentum_prev has shape {arrays['body/momentum_prev'].shape}")
