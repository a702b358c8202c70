"""tifish: bending moments in swimming fish larvae from measured kinematics.

Pipeline: kinematics (seq.h5) -> moving body -> immersed-boundary flow -> skin stress ->
force per unit length -> large-deformation beam inverse dynamics -> N, Q, M and power ->
half-beat statistics. Every stage is a plain function; the CLI (`tifish ...`) is a thin layer.

`import tifish` stays light: Taichi, rerun and Dask load only where they are used.
"""
from __future__ import annotations

import os

# Taichi prints its version banner to standard output on import, which would corrupt the
# `--json` output of the CLI; tifish reports the backend itself (`tifish.init`).
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")

__version__ = "0.1.0"

from tifish.errors import InputError
from tifish.run.runtime import init

__all__ = ["__version__", "InputError", "init", "simulate", "batch"]


def __getattr__(name: str):
    """Lazy exports: `tifish.simulate(...)` (the whole pipeline on one seq.h5) and the
    `tifish.batch` package load NumPy, h5py and their modules only when first used."""
    if name == "simulate":
        from tifish.run.simulate import simulate

        return simulate
    if name == "batch":
        import importlib

        return importlib.import_module("tifish.batch")
    raise AttributeError(f"module 'tifish' has no attribute {name!r}")
