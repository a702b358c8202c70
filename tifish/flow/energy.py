"""The fluid's energy budget: kinetic energy and viscous dissipation outside a body.

For the fluid outside a body in a closed box of no-slip walls (the `simulate` box),

    ∫ P_fluid ds  =  d/dt ∫_out ½ ρ |u|² dV  +  ∫_out 2 µ S:S dV

(SPEC.md section 6: P_fluid the power the body gives the fluid per length; the walls do no
work and nothing flows through them). `fluid_energy` gives the two terms on the right at one
instant, on a uniform grid or over a hierarchy's valid cells (each cell once, at its finest
level); `power_balance` compares their budget over a run with the body's work. What the
budget misses is the scheme's own dissipation (upwinded convection, the immersed boundary's
smearing of the skin) and the error of the sampled loads: the balance is a check of the
whole flow-and-stress chain, not of one part.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np


@dataclass
class BodySections:
    """The body's sections at one instant (world frame): centreline points ``X`` (S,3) m,
    lateral and dorsal unit vectors ``lat``, ``dor`` (S,3), half-width ``a`` and
    half-height ``b`` (S,) m, and a bounding ``box`` (2,3) m."""

    X: np.ndarray
    lat: np.ndarray
    dor: np.ndarray
    a: np.ndarray
    b: np.ndarray
    box: np.ndarray

    @classmethod
    def of(cls, kin, t: float) -> "BodySections":
        """The sections of kinematics ``kin`` (a BodyKinematics) at time t (s)."""
        X = np.asarray(kin.centreline_world(t), float)
        R = np.asarray(kin.head_frame(t).rotation, float)
        th = np.asarray(kin.theta(t), float)
        lat_head = np.stack([-np.sin(th), np.cos(th), np.zeros_like(th)], axis=1)
        lat = lat_head @ R.T
        dor = np.broadcast_to(R[:, 2], X.shape).copy()
        a = 0.5 * np.asarray(kin.morphology.width_at(kin.s), float)
        b = 0.5 * np.asarray(kin.morphology.height_at(kin.s), float)
        r = float(max(np.max(a), np.max(b)))
        box = np.stack([X.min(axis=0) - r, X.max(axis=0) + r])
        return cls(X, lat, dor, a, b, box)

    @classmethod
    def none(cls) -> "BodySections":
        """No body: every cell is outside."""
        z = np.zeros((1, 3))
        return cls(z, z, z, np.zeros(1), np.zeros(1), np.zeros((2, 3)))

    @property
    def n(self) -> int:
        return 0 if self.a.size < 2 else int(self.a.size)

    def device(self) -> tuple:
        from tifish.amr.device import real_array
        import taichi as ti

        return (real_array(self.X, ti.f64), real_array(self.lat, ti.f64),
                real_array(self.dor, ti.f64), real_array(self.a, ti.f64),
                real_array(self.b, ti.f64), self.n, real_array(self.box, ti.f64))


def fluid_energy(solver, body: BodySections | None = None) -> np.ndarray:
    """(kinetic energy outside the body J, dissipation outside W, kinetic energy of the
    whole box J, dissipation of the whole box W) of the flow in ``solver`` (a
    `tifish.flow.solver.FlowSolver` or a `tifish.amr.flow.AMRFlow`), (4,) float64."""
    return _energy(solver, body or BodySections.none(), 1)


def box_kinetic_energy(solver) -> float:
    """The kinetic energy (J) of the whole box, as `fluid_energy`'s third column (cheaper:
    no strain, no body; on a uniform grid the solver's own face sum, the same norm)."""
    from tifish.amr.flow import AMRFlow

    if not isinstance(solver, AMRFlow):
        return float(solver.kinetic_energy())
    return float(_energy(solver, BodySections.none(), 0)[2])


def _energy(solver, body: BodySections, strain: int) -> np.ndarray:
    from tifish.amr.flow import AMRFlow

    if isinstance(solver, AMRFlow):
        return _hierarchy_energy(solver, body, strain)
    return _grid_energy(solver, body, strain)


def _grid_energy(solver, body: BodySections, strain: int) -> np.ndarray:
    import taichi as ti

    from tifish.amr.device import index_array, real_array
    from tifish.kernels import energy as KE

    g = solver.grid
    partial = ti.ndarray(ti.f64, shape=(g.shape[0], 4))
    periodic = index_array(np.asarray(solver.boundary.periodic_axes(), dtype=np.int64))
    KE.grid_energy(g.u, g.v, g.w, g.h, real_array(g.origin, ti.f64), periodic,
                   float(solver.density), float(solver.viscosity), *body.device(), strain,
                   partial)
    return partial.to_numpy().sum(axis=0)


#: Per flow (a hierarchy's `AMRFlow`): its levels' device tables and the no-body arrays,
#: built once (the split sums the energy four times a step); gone with the flow.
_TABLES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _hierarchy_tables(flow) -> dict:
    import taichi as ti

    from tifish.amr.device import index_array, real_array

    tables = _TABLES.get(flow)
    if tables is None:
        hier = flow.hier
        tables = {"origin": real_array(hier.origin, ti.f64),
                  "periodic": index_array(np.asarray(hier.periodic, dtype=np.int64)),
                  "levels": [(index_array(lay.blocks),
                              index_array(np.asarray(lay.cells, dtype=np.int64)))
                             for lay in hier.levels],
                  "partial": [ti.ndarray(ti.f64, shape=(max(lay.n_blocks, 1), 4))
                              for lay in hier.levels],
                  "none": BodySections.none().device()}
        _TABLES[flow] = tables
    return tables


def _hierarchy_energy(flow, body: BodySections, strain: int) -> np.ndarray:
    from tifish.kernels import energy as KE

    flow.ensure_synchronised()
    tables = _hierarchy_tables(flow)
    dev = tables["none"] if body.n == 0 else body.device()
    mu = flow.nu * flow.density
    total = np.zeros(4)
    for l, (lf, lay) in enumerate(zip(flow.levels, flow.hier.levels)):
        if lay.n_blocks == 0:
            continue
        blocks, cells = tables["levels"][l]
        partial = tables["partial"][l]
        KE.block_energy(*lf.u, lf.lay, flow.poisson.masks[l], blocks, lay.n_blocks,
                        lay.block, lay.ghost, lay.h, tables["origin"], cells,
                        tables["periodic"], flow.density, mu, *dev, strain, partial)
        total += partial.to_numpy()[:lay.n_blocks].sum(axis=0)
    return total


class StepEnergy:
    """What each part of the time step does to the box's kinetic energy, summed over the
    steps (J): ``predictor`` (convection, viscosity and the lagged pressure gradient),
    ``forcing`` (the immersed boundary's forcing: the work of the body on the fluid as the
    solver applies it) and ``projection`` (what making the field divergence-free removes).
    Install as a solver's ``monitor`` (`FlowSolver.step` and `AMRFlow.step` call ``before``,
    ``after_predict``, ``after_forcing`` and ``after``).

    Step by step, forcing = Δe − predictor − projection; with ∫ Φ dt the resolved viscous
    dissipation, the scheme's own dissipation is −predictor − projection − ∫ Φ dt."""

    def __init__(self, predictor: float = 0.0, forcing: float = 0.0, projection: float = 0.0):
        self.predictor = float(predictor)
        self.forcing = float(forcing)
        self.projection = float(projection)
        self._last = 0.0
        self._after = None          # (weakref to the flow, its step count) `_last` is the end of

    def _mark(self, solver) -> float:
        e, self._last = self._last, box_kinetic_energy(solver)
        return self._last - e

    def before(self, solver) -> None:
        # the last step's end is this one's start, unless the flow changed in between (a
        # regrid hands on a new flow, a restore starts without one)
        if self._after is None or self._after[0]() is not solver or \
                self._after[1] != solver.step_count:
            self._mark(solver)

    def after_predict(self, solver) -> None:
        self.predictor += self._mark(solver)

    def after_forcing(self, solver) -> None:
        self.forcing += self._mark(solver)

    def after(self, solver) -> None:
        self.projection += self._mark(solver)
        # the solver counts the step after this call
        self._after = (weakref.ref(solver), solver.step_count + 1)

    def totals(self) -> np.ndarray:
        """(predictor, forcing, projection) J."""
        return np.array([self.predictor, self.forcing, self.projection])


@dataclass
class PowerBalance:
    """The body's work on the fluid against the fluid's energy budget over a run (J), and
    their relative difference ``error`` = (work − budget) / |work| (> 0: energy the budget
    does not see, the scheme's own dissipation among it)."""

    work: float
    kinetic_change: float
    dissipated: float
    error: float

    @property
    def budget(self) -> float:
        return self.kinetic_change + self.dissipated


def power_balance(time: np.ndarray, body_power: np.ndarray, kinetic: np.ndarray,
                  dissipation: np.ndarray) -> PowerBalance:
    """The balance from samples at times (T,) s of the body's power on the fluid (∫ P_fluid
    ds, W), the fluid's kinetic energy outside the body (J) and its dissipation (W): work =
    ∫ P dt and ∫ Φ dt by the trapezoidal rule, the kinetic change end minus start."""
    time = np.asarray(time, float)
    work = float(np.trapezoid(body_power, time))
    dissipated = float(np.trapezoid(dissipation, time))
    change = float(kinetic[-1] - kinetic[0])
    return PowerBalance(work, change, dissipated,
                        (work - change - dissipated) / max(abs(work), 1e-300))


def results_power_balance(res) -> PowerBalance | None:
    """The balance over the whole run of a results file (`tifish.io.results.Results` of
    `simulate`): the body's power ∫ ``power/fluid`` ds against ``flow/kinetic_energy`` and
    ``flow/dissipation``; None for a file without them (written before they existed, or by
    `dynamics`)."""
    if "flow/kinetic_energy" not in res or "power/fluid" not in res:
        return None
    body = np.trapezoid(res["power/fluid"], res["s"], axis=1)
    return power_balance(res["time"], body, res["flow/kinetic_energy"],
                         res["flow/dissipation"])


def balance_metrics(res) -> dict:
    """``power_balance_err`` over the run (`tifish.flow.energy.results_power_balance`: the
    body's work ∫∫ P_fluid ds dt against the fluid's kinetic energy change and dissipation
    outside the body) with its three parts (J); empty for results without the energy."""
    pb = results_power_balance(res)
    if pb is None:
        return {}
    out = {"power_balance_err": pb.error, "body_work": pb.work,
           "fluid_kinetic_change": pb.kinetic_change, "fluid_dissipated": pb.dissipated}
    if "flow/forcing_energy" in res:
        # the run's energy split (`Preset.energy_budget`): the forcing's work on the fluid
        # and the scheme's own dissipation (what the predictor and projection remove beyond
        # the resolved viscous dissipation of the whole box)
        lost = -(res["flow/predictor_energy"][-1] + res["flow/projection_energy"][-1])
        viscous = float(np.trapezoid(res["flow/dissipation_box"], res["time"]))
        out.update({"forcing_work": float(res["flow/forcing_energy"][-1]),
                    "scheme_dissipated": float(lost - viscous),
                    "scheme_share": float((lost - viscous) / max(abs(
                        res["flow/forcing_energy"][-1]), 1e-300))})
    return out
