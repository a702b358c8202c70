"""Small float64 fields that kernels write sums or maxima into, and reading them back.

Its own module (not `reduce`) because the stencils need it too (`balance_outflow`) and
`reduce` itself needs the stencils' boundary codes.
"""

import taichi as ti

_out: dict = {}


def scratch(n: int = 4):
    """A float64 field (n,) for reduction results, made once per Taichi program (a re-init
    by `tifish.init` invalidates fields, so the cache is keyed on the program)."""
    prog = id(ti.lang.impl.get_runtime().prog)
    key = (prog, n)
    f = _out.get(key)
    if f is None:
        _out.clear() if len(_out) > 16 else None
        f = _out[key] = ti.field(ti.f64, shape=n)
    return f


@ti.kernel
def _read3(out: ti.template()) -> ti.types.vector(3, ti.f64):
    return ti.Vector([ti.cast(out[0], ti.f64), ti.cast(out[1], ti.f64),
                      ti.cast(out[2], ti.f64)])


def read3(out) -> tuple[float, float, float]:
    """The first three entries of a small field of sums, as floats.

    One serial launch that returns them (``field.to_numpy()`` runs a parallel copy kernel,
    which costs about 0.1 ms on the CPU backend, once or twice in every time step)."""
    a, b, c = _read3(out)
    return float(a), float(b), float(c)
