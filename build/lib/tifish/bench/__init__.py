"""Benchmarks (`tifish bench NAME`): one module per bench with `run(quick=False) -> dict`."""
from __future__ import annotations

import importlib
import pkgutil


def available() -> list[str]:
    import tifish.bench as pkg

    return sorted(m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_"))


def run_bench(name: str, quick: bool = False) -> dict:
    """Run one benchmark and return its figures."""
    return importlib.import_module(f"tifish.bench.{name}").run(quick=quick)
