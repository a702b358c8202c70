"""Validation cases: one module per case, each with `run(preset) -> dict` (docs/interfaces.md)."""
from __future__ import annotations

import importlib
import pkgutil
import time


def available() -> list[str]:
    """Case names (hyphenated, as on the command line)."""
    import tifish.validate as pkg

    return sorted(m.name.replace("_", "-") for m in pkgutil.iter_modules(pkg.__path__)
                  if not m.name.startswith("_"))


def run_case(case: str, preset: str = "quick", arch: str | None = None,
             precision: str | None = None) -> dict:
    """Run one case and return SPEC.md section 9's object: case, preset, metrics, reference,
    passed, wall_s, and device (what `tifish.init` chose; None for a case without kernels).

    arch, precision: `tifish.init`'s, set before the case runs (None: the case's own choice)."""
    from tifish import runtime

    if case not in available():
        raise KeyError(case)
    if arch is not None or precision is not None:
        runtime.init(arch=arch or "auto", precision=precision)
    module = importlib.import_module(f"tifish.validate.{case.replace('-', '_')}")
    start = time.perf_counter()
    out = module.run(preset=preset)
    wall = time.perf_counter() - start
    return {"case": case, "preset": preset, "metrics": out["metrics"],
            "reference": out.get("reference", {}), "passed": bool(out["passed"]),
            "wall_s": round(wall, 3), "device": runtime.current()}
