"""Taichi kernels only (no orchestration): `stencil` (ghost values, boundary faces,
divergence, correction), `advection` (momentum right-hand side, AB2 update), `poisson`
(multigrid smoothing and transfers), `reduce` (norms, maxima, energy), `ib` (immersed
boundary). Import after `tifish.init(...)`."""
