"""A default zebrafish larva: body length, width and height tables, density, by age.

Where the numbers come from, and what is assumed
------------------------------------------------
- Length. The 3 dpf body length ℓ = 3.8 mm is the paper's reference larva (Voesenek et al.
  2020, supplement section on the CFD comparison: "the fish length 3.8 mm"). For other ages
  the length is interpolated linearly in a small growth table (3 dpf 3.8 mm, 5 dpf 4.1 mm,
  7 dpf 4.4 mm, 9 dpf 4.7 mm, 12 dpf 5.2 mm). Those later values are approximate standard
  lengths of laboratory zebrafish larvae reared at 28.5 °C as reported in staging tables
  (Kimmel et al. 1995; Parichy et al. 2009), read to about ±0.2 mm; they are an assumption,
  not a measurement made for this project. Outside 3 to 12 dpf the table is clamped.
- Shape. Width and height are tabulated in normalised arc length s/ℓ and in units of ℓ, read
  approximately from lateral and dorsal images of 3 dpf larvae (the shapes used by the paper's
  3D tracking body model, Voesenek et al. 2016, PLoS ONE 11:e0146682): a blunt snout, the
  widest point at the eyes (≈ 0.11 ℓ), the highest at the yolk sac (≈ 0.13 ℓ at s ≈ 0.2 ℓ),
  a tapering trunk and tail. "Height" is the full dorsoventral extent *including the median
  fin fold* (dorsal and ventral), which is what the fluid sees; the cross-section is still
  modelled as an ellipse (SPEC.md section 2), so area and mass behind the yolk are somewhat
  overestimated where the real section is a thin membrane around a narrower trunk. The shape
  is assumed isometric with age (all dimensions scale with ℓ): the fin fold's later
  differentiation into fins is ignored. The snout and the tail tip keep a small positive
  width and height so the skin has closed, flat caps.
- Density. 1000 kg/m³: neutrally buoyant, as the paper's free-swimming CFD reference assumes
  for its fish (water density 1000 kg/m³); real larvae before swim-bladder inflation are
  slightly denser (a few per cent), which this ignores.

The resulting 3 dpf body has a volume of about 0.25 mm³ (mass ≈ 0.25 mg at 1000 kg/m³),
the order of the wet mass reported for 3 dpf larvae; `tests/test_larva.py` checks the
volume against an independent brute-force integral of the tables.
"""
from __future__ import annotations

import numpy as np

from tifish.body.morphology import Morphology

#: Body length (m) against age (days post fertilisation): the assumed growth table.
GROWTH_AGE = np.array([3.0, 5.0, 7.0, 9.0, 12.0])
GROWTH_LENGTH = np.array([3.8e-3, 4.1e-3, 4.4e-3, 4.7e-3, 5.2e-3])

#: Shape tables of a 3 dpf larva: s/ℓ, full width/ℓ, full height (with fin fold)/ℓ.
#: Millimetre values at ℓ = 3.8 mm are in the comments.
_SHAPE = np.array([
    # s/ℓ    w/ℓ       h/ℓ         w (mm)  h (mm)
    [0.000, 0.0158, 0.0158],   # 0.060  0.060  snout tip (flat cap)
    [0.010, 0.0474, 0.0447],   # 0.180  0.170
    [0.030, 0.0789, 0.0684],   # 0.300  0.260
    [0.060, 0.1053, 0.0868],   # 0.400  0.330  eyes
    [0.100, 0.1105, 0.1000],   # 0.420  0.380  widest, behind the eyes
    [0.150, 0.1000, 0.1184],   # 0.380  0.450  yolk sac
    [0.200, 0.0947, 0.1316],   # 0.360  0.500  highest
    [0.250, 0.0789, 0.1237],   # 0.300  0.470  yolk extension
    [0.300, 0.0605, 0.1105],   # 0.230  0.420
    [0.400, 0.0500, 0.1053],   # 0.190  0.400  trunk with dorsal and ventral fin fold
    [0.500, 0.0421, 0.1026],   # 0.160  0.390
    [0.600, 0.0342, 0.1000],   # 0.130  0.380
    [0.700, 0.0263, 0.0947],   # 0.100  0.360
    [0.800, 0.0184, 0.0842],   # 0.070  0.320
    [0.900, 0.0105, 0.0658],   # 0.040  0.250
    [0.950, 0.0066, 0.0500],   # 0.025  0.190  caudal fin fold rounds off
    [1.000, 0.0026, 0.0105],   # 0.010  0.040  tail tip (flat cap)
])

#: Body density (kg/m³), see the module docstring.
DENSITY = 1000.0


def larva_length(age_dpf: float = 3.0) -> float:
    """Body length ℓ (m) of the default larva at ``age_dpf`` days post fertilisation."""
    age = float(age_dpf)
    if not np.isfinite(age):
        raise ValueError(f"age_dpf must be finite, got {age_dpf!r}")
    return float(np.interp(age, GROWTH_AGE, GROWTH_LENGTH))


def default_larva(age_dpf: float = 3.0) -> tuple[Morphology, float]:
    """The default zebrafish larva at ``age_dpf`` (days post fertilisation).

    Returns (morphology, length): width and height tables (m) at 17 stations (m) from the
    snout (s = 0) to the tail tip (s = ℓ), density 1000 kg/m³, and the body length ℓ (m);
    3 dpf gives ℓ = 3.8 mm. See the module docstring for sources and assumptions.
    """
    length = larva_length(age_dpf)
    sigma, w, h = _SHAPE.T
    morph = Morphology(s=sigma * length, width=w * length, height=h * length, density=DENSITY)
    return morph, length
