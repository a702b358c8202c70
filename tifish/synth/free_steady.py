"""`tifish synth steady --free`: the steady swimmer swimming freely in the flow simulation.

Above `simulate` (it runs it), so its own module rather than part of the free time loop
(`tifish.run.free_loop`), which `simulate` itself uses.
"""
from __future__ import annotations


def free_steady_swimmer(preset: str = "ci", arch: str = "auto", quiet: bool = True, **options):
    """The steady swimmer of `tifish.synth.steady.steady_swimmer` (same options) swimming
    freely: its curvature wave and first pose go through `tifish.run.simulate.simulate` with
    ``free=True`` on ``preset``; returns the swum motion as a Sequence. The centre-of-mass
    ``speed`` option only sizes the flow box (the prescribed path's travel)."""
    import tempfile
    from dataclasses import replace
    from pathlib import Path

    from tifish.io.sequence import read_sequence, write_sequence
    from tifish.run.simulate import simulate
    from tifish.synth.steady import steady_swimmer

    with tempfile.TemporaryDirectory() as tmp:
        prescribed, swum = Path(tmp) / "prescribed.h5", Path(tmp) / "swum.h5"
        straight = steady_swimmer(**options)
        prescribed_source = straight.source
        write_sequence(prescribed, straight)
        simulate(prescribed, Path(tmp) / "results.h5", preset=preset, arch=arch, quiet=quiet,
                 free=True, swum_path=swum)
        seq = read_sequence(swum)
    return replace(seq, source=f"{prescribed_source} swum freely (tifish simulate --free, "
                               f"planar, preset {preset})")
