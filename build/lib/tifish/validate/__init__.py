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


def run_case(case: str, preset: str = "quick") -> dict:
    """Run one case and return SPEC.md section 9's object: case, preset, metrics, reference,
    passed, wall_s."""
    if case not in available():
        raise KeyError(case)
    module = importlib.import_module(f"tifish.validate.{case.replace('-', '_')}")
    start = time.perf_counter()
    out = module.run(preset=preset)
    wall = time.perf_counter() - start
    return {"case": case, "preset": preset, "metrics": out["metrics"],
            "reference": out.get("reference", {}), "passed": bool(out["passed"]),
            "wall_s": round(wall, 3)}
