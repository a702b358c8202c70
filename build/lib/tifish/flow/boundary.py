"""Boundary conditions of the box: one kind per side, as compile-time codes for the kernels.

Kinds (per side of the box; "periodic" must be on both sides of an axis):

- ``periodic``: the field wraps; the last face equals the first.
- ``noslip``: wall at rest, u = 0 (tangential ghost values mirror with a sign change).
- ``freeslip``: wall, normal velocity 0, zero tangential stress (tangential mirror, same sign).
- ``inflow``: prescribed uniform velocity ``inflow_velocity`` (m/s, all three components).
- ``outflow``: convective outflow for the normal component, ∂u/∂t + U_c ∂u/∂n = 0 with U_c the
  mean inflow speed through the opposite side (or ``convective_speed``), then rescaled so the
  box conserves mass exactly; tangential components zero-gradient.

The pressure (projection) condition is periodic on periodic axes and homogeneous Neumann on
every other side, so the Poisson problem is always singular and its mean is removed.
"""
from __future__ import annotations

from dataclasses import dataclass

PERIODIC, NOSLIP, FREESLIP, INFLOW, OUTFLOW = 0, 1, 2, 3, 4
KINDS = {"periodic": PERIODIC, "noslip": NOSLIP, "freeslip": FREESLIP,
         "inflow": INFLOW, "outflow": OUTFLOW}


@dataclass(frozen=True)
class Boundary:
    """Kinds of the six sides: ``x = (low, high)`` etc., names as in the module docstring.

    inflow_velocity: (3,) m/s on ``inflow`` sides. convective_speed: m/s for ``outflow``;
    None means the speed of the inflow through the opposite side (or 1 m/s if none).
    """

    x: tuple[str, str] = ("periodic", "periodic")
    y: tuple[str, str] = ("periodic", "periodic")
    z: tuple[str, str] = ("periodic", "periodic")
    inflow_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    convective_speed: float | None = None

    def __post_init__(self):
        for name, pair in zip("xyz", self.sides()):
            if len(pair) != 2 or any(k not in KINDS for k in pair):
                raise ValueError(f"boundary {name}: kinds must be two of {sorted(KINDS)}")
            if (pair[0] == "periodic") != (pair[1] == "periodic"):
                raise ValueError(f"boundary {name}: periodic must be on both sides")

    # --- common set-ups --------------------------------------------------------------
    @classmethod
    def periodic(cls) -> "Boundary":
        return cls()

    @classmethod
    def closed_box(cls, slip: bool = False) -> "Boundary":
        """Fluid at rest in a closed box (moving-body cases): walls on all six sides."""
        k = "freeslip" if slip else "noslip"
        return cls(x=(k, k), y=(k, k), z=(k, k))

    @classmethod
    def channel(cls, speed: float, lateral: str = "freeslip") -> "Boundary":
        """Uniform stream ``speed`` (m/s) along +x, convective outflow at x high.

        lateral: kind of the four y/z sides ("freeslip", "noslip" or "periodic").
        """
        return cls(x=("inflow", "outflow"), y=(lateral, lateral), z=(lateral, lateral),
                   inflow_velocity=(float(speed), 0.0, 0.0))

    # --- views for the solver and the kernels ------------------------------------------
    def sides(self) -> tuple[tuple[str, str], tuple[str, str], tuple[str, str]]:
        return (tuple(self.x), tuple(self.y), tuple(self.z))

    def codes(self) -> tuple[int, int, int, int, int, int]:
        """(x_lo, x_hi, y_lo, y_hi, z_lo, z_hi) integer kinds."""
        return tuple(KINDS[k] for pair in self.sides() for k in pair)

    def code(self) -> int:
        """All six kinds packed in one int (3 bits each, x_lo lowest): a kernel template arg."""
        c = 0
        for n, k in enumerate(self.codes()):
            c |= k << (3 * n)
        return c

    def periodic_axes(self) -> tuple[bool, bool, bool]:
        return tuple(pair[0] == "periodic" for pair in self.sides())

    def has(self, kind: str) -> bool:
        return any(k == kind for pair in self.sides() for k in pair)


def side_kind(code: int, axis: int, high: int) -> int:
    """Unpack one side's kind from ``Boundary.code()`` (usable inside ti.static)."""
    return (code >> (3 * (2 * axis + high))) & 7
