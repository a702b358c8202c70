"""Simulation presets (frozen dataclasses) and TOML overrides.

| preset | levels × ratio | finest cell     | margin | time step          | output  |
|--------|----------------|-----------------|--------|--------------------|---------|
| ci     | 1              | ℓ/20 (190 µm)   | 0.5 ℓ  | CFL 0.4, ≤ 50 µs   | 0.5 ms  |
| coarse | 1              | ℓ/40 (95 µm)    | 1 ℓ    | CFL 0.4, ≤ 20 µs   | 0.25 ms |
| medium | 1              | ℓ/80 (48 µm)    | 1 ℓ    | CFL 0.4, ≤ 10 µs   | 0.25 ms |
| refined| 3 × 4          | ℓ/128 (30 µm)   | 2 ℓ    | CFL 0.4, ≤ 50 µs   | 0.25 ms |
| paper  | 4 × 4          | 15.1 µm         | 2 ℓ    | fixed 0.5 µs       | 0.25 ms |

(ℓ = 3.8 mm for the cell sizes in brackets.) Presets with levels > 1 run on a refined
hierarchy. With `vorticity_thresholds` (one per refined level, 1/s: level l+1 where level
l's |ω| exceeds the l-th; `refined` 25, 250; `paper` 1, 25, 250 as the paper) it adapts:
the finest level follows the body, the others its vorticity (`tifish.run.adaptive_loop`).
Without them (an empty list in TOML) each finer level covers the box the body sweeps over
the whole run, fixed in time (`tifish.run.refined_loop`). `paper` is a GPU job: `tifish simulate --dry-run` estimates it. A TOML file overrides any field: ``[simulation]`` keys with the
field names below, e.g. ``finest_cell = 1e-4`` or ``output_interval = 5e-4``.
"""
from __future__ import annotations

import dataclasses
import os
import tomllib
from dataclasses import dataclass

from tifish.errors import InputError

WATER_DENSITY = 1000.0  # kg/m³ (SPEC.md section 8)
WATER_VISCOSITY = 0.8301e-3  # Pa s (SPEC.md section 8)


@dataclass(frozen=True)
class Preset:
    """Everything a `simulate` run depends on (stored as JSON in results.h5 `config`).

    cells_per_length: finest cell = ℓ / cells_per_length, unless `finest_cell` (m) is set.
    margin: domain = bounding box of the motion + margin (in body lengths) on every side.
    dt: fixed time step (s), or None for a CFL-limited step (`cfl`, capped at `max_dt`).
    output_interval: s between stored frames. point_spacing: Lagrangian spacing / finest cell.
    skin_offset: stress surface distance outside the skin, in finest cells (paper: 20 µm / 15.1
    µm = 1.33). layer_correction: the loads are the force on the body alone (True: the
    traction on the stress surface less the momentum flux through it and the rate of the
    momentum of the fluid layer between it and the skin, `tifish.forces.layer`), or the
    traction alone, as the paper (False; its error is first order in the offset).
    pressure_tolerance: relative residual of the pressure solve.
    checkpoint_every: wall-clock seconds between checkpoints.
    duration: simulate only the first `duration` seconds of the sequence (None: all of it).
    energy_budget: also record what each part of every time step does to the fluid's
    kinetic energy (`tifish.flow.energy.StepEnergy`: results ``flow/predictor_energy``,
    ``flow/forcing_energy``, ``flow/projection_energy``, cumulative J), which splits the
    power balance into the resolved viscous dissipation and the scheme's own; four more
    energy sums per step.
    block: cells per side of a refined level's blocks (levels > 1; even, 4 to 64). 8 by
    default: 16 costs about 0.75 × as much per active cell, but on the larva's tagged region
    it holds 1.6 × the finest cells and its step is slower (README, "Block size").
    """

    name: str
    levels: int = 1
    refine_ratio: int = 4
    cells_per_length: float = 20.0
    finest_cell: float | None = None
    margin: float = 0.5
    dt: float | None = None
    cfl: float = 0.4
    max_dt: float = 5e-5
    output_interval: float = 5e-4
    point_spacing: float = 0.75
    skin_offset: float = 1.33
    layer_correction: bool = True
    density: float = WATER_DENSITY
    viscosity: float = WATER_VISCOSITY
    pressure_tolerance: float = 1e-3
    precision: str | None = None
    vorticity_thresholds: tuple[float, ...] = ()
    checkpoint_every: float = 120.0
    duration: float | None = None
    energy_budget: bool = False
    block: int = 8

    def cell_size(self, length: float) -> float:
        """Finest cell size h (m) for a body of length ``length`` (m)."""
        return self.finest_cell if self.finest_cell is not None else length / self.cells_per_length

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


PRESETS: dict[str, Preset] = {
    "ci": Preset("ci"),
    "coarse": Preset("coarse", cells_per_length=40.0, margin=1.0, max_dt=2e-5, output_interval=2.5e-4),
    "medium": Preset("medium", cells_per_length=80.0, margin=1.0, max_dt=1e-5, output_interval=2.5e-4),
    "refined": Preset("refined", levels=3, refine_ratio=4, cells_per_length=128.0, margin=2.0,
                      output_interval=2.5e-4, vorticity_thresholds=(25.0, 250.0)),
    "paper": Preset("paper", levels=4, refine_ratio=4, finest_cell=15.1e-6, margin=2.0, dt=0.5e-6,
                    output_interval=2.5e-4, vorticity_thresholds=(1.0, 25.0, 250.0)),
}


def load_preset(name: str, config_path: str | os.PathLike | None = None, **overrides) -> Preset:
    """The named preset with the `[simulation]` table of a TOML file and keyword overrides."""
    if name not in PRESETS:
        raise InputError("--preset", "", f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    preset = PRESETS[name]
    changes: dict = {}
    if config_path is not None:
        p = os.fspath(config_path)
        try:
            with open(p, "rb") as fh:
                table = tomllib.load(fh)
        except FileNotFoundError:
            raise InputError(p, "", "no such file") from None
        except tomllib.TOMLDecodeError as err:
            raise InputError(p, "", f"not valid TOML ({err})") from None
        changes.update(table.get("simulation", {}))
        unknown = set(table) - {"simulation"}
        if unknown:
            raise InputError(p, "", f"unknown table(s) {sorted(unknown)}; only [simulation] is read")
        _check_fields(p, changes)
    changes.update({k: v for k, v in overrides.items() if v is not None})
    _check_fields("override", changes)
    fields = {f.name: f for f in dataclasses.fields(Preset)}
    for key, value in list(changes.items()):
        if key == "vorticity_thresholds":
            changes[key] = tuple(float(x) for x in value)
        elif key == "block":
            if (not isinstance(value, int) or isinstance(value, bool) or value % 2
                    or not 4 <= value <= 64):
                raise InputError("config", "[simulation].block",
                                 f"must be an even whole number from 4 to 64, got {value!r}")
        elif fields[key].type in ("float", "float | None") and value is not None:
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise InputError("config", f"[simulation].{key}", f"must be a number, got {value!r}")
            changes[key] = float(value)
    return dataclasses.replace(preset, **changes)


def _check_fields(source: str, changes: dict) -> None:
    names = {f.name for f in dataclasses.fields(Preset)} - {"name"}
    for key in changes:
        if key not in names:
            raise InputError(source, f"[simulation].{key}", f"unknown setting; known: {', '.join(sorted(names))}")
