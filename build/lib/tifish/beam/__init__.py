"""Large-deformation beam mechanics (SPEC.md sections 5 and 6).

equations: head-frame equations of motion, fictitious loads. splines: the zero-ended quintic
splines of N, Q, M. inverse: N, Q, M from motion and load (direct least squares or LM).
forward, loads, reference: the Hookean-beam integrator for reference data, its loads, and its
head-frame description. power: fluid, kinetic and resultant power. dynamics: `tifish dynamics`.
"""
