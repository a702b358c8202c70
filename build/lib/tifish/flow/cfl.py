"""Stable time step of the explicit scheme (AB2 convection and diffusion)."""


#: Largest ν dt / h² allowed (below AB2's 1/12 for the 7-point Laplacian, with margin).
VISCOUS_LIMIT = 0.05


def stable_dt(speed_sum: float, h: float, nu: float, cfl: float = 0.3) -> float:
    """Largest step (s) for Courant number ``cfl``.

    speed_sum: max over cells of |u|+|v|+|w| (m/s); h: cell size (m); nu: m²/s.
    Advection: dt = cfl h / speed_sum. Diffusion: AB2 is stable on the negative real axis
    up to λ dt = 1, and the 3-D 7-point Laplacian reaches λ = 12 ν / h², so ν dt / h² ≤ 1/12;
    we take ν dt / h² ≤ min(cfl / 3, 0.05): the bound alone is not enough once advection
    moves the eigenvalues off the real axis (a Re 20 sphere at ν dt / h² = 0.08 diverged).
    """
    dt_adv = cfl * h / max(speed_sum, 1e-30)
    dt_visc = min(cfl / 3.0, VISCOUS_LIMIT) * h * h / max(nu, 1e-30)
    return min(dt_adv, dt_visc)
