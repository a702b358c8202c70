"""Body shape and mass distribution along the arc length.

Cross-sections are ellipses of full lateral width ``w`` and full dorsoventral height ``h``
(SPEC.md section 2): area ``A = π w h / 4`` and second moment of area about the dorsoventral
axis ``I = π w³ h / 64``. Tables are interpolated linearly in ``s`` (piecewise-linear keeps
the shape exactly as tabulated and never overshoots into negative widths).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Morphology:
    """Width and height tables of one body.

    s: (M,) stations, m, increasing. width, height: (M,) full width and height, m.
    density: body density, kg/m³. muscle_area: (M,) m², optional (plots only).
    """

    s: np.ndarray
    width: np.ndarray
    height: np.ndarray
    density: float = 1000.0
    muscle_area: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        self.s = np.asarray(self.s, dtype=float)
        self.width = np.asarray(self.width, dtype=float)
        self.height = np.asarray(self.height, dtype=float)
        self.density = float(self.density)
        if self.muscle_area is not None:
            self.muscle_area = np.asarray(self.muscle_area, dtype=float)

    def width_at(self, s: np.ndarray | float) -> np.ndarray:
        """Full lateral width (m) at arc length ``s`` (m)."""
        return np.interp(s, self.s, self.width)

    def height_at(self, s: np.ndarray | float) -> np.ndarray:
        """Full dorsoventral height (m) at arc length ``s`` (m)."""
        return np.interp(s, self.s, self.height)

    def area(self, s: np.ndarray | float) -> np.ndarray:
        """Cross-sectional area A = π w h / 4 (m²)."""
        return np.pi * self.width_at(s) * self.height_at(s) / 4.0

    def second_moment(self, s: np.ndarray | float) -> np.ndarray:
        """Second moment of area about the dorsoventral axis, I = π w³ h / 64 (m⁴)."""
        return np.pi * self.width_at(s) ** 3 * self.height_at(s) / 64.0

    def mass_per_length(self, s: np.ndarray | float) -> np.ndarray:
        """μ = ρ A (kg/m)."""
        return self.density * self.area(s)

    def rotational_inertia(self, s: np.ndarray | float) -> np.ndarray:
        """j = ρ I (kg m), rotational inertia per unit length about the dorsoventral axis."""
        return self.density * self.second_moment(s)

    def mass(self, length: float, n: int = 4001) -> float:
        """Body mass (kg): ∫₀^ℓ ρ A ds, by the trapezoidal rule on a fine grid."""
        s = np.linspace(0.0, length, n)
        return float(np.trapezoid(self.mass_per_length(s), s))

    def wetted_area(self, length: float, n: int = 4001) -> float:
        """Approximate wetted surface area (m²): ∫ perimeter ds, Ramanujan's ellipse perimeter."""
        s = np.linspace(0.0, length, n)
        a = self.width_at(s) / 2.0
        b = self.height_at(s) / 2.0
        perim = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))
        return float(np.trapezoid(perim, s))
