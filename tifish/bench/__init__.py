"""Benchmarks (`tifish bench NAME`): one module per bench with `run(quick=False) -> dict`."""
from __future__ import annotations

import importlib
import pkgutil


def available() -> list[str]:
    import tifish.bench as pkg

    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_"))


def run_bench(name: str, quick: bool = False, arch: str | None = None,
              precision: str | None = None) -> dict:
    """Run one benchmark and return its figures. arch, precision: `tifish.init`'s, set before
    it runs (None: the bench's own choice; `flow` times both precisions unless one is given)."""
    if arch is not None or precision is not None:
        from tifish import runtime

        runtime.init(arch=arch or "auto", precision=precision)
    return importlib.import_module(f"tifish.bench.{name}").run(quick=quick)
