"""pyproject.toml's ranges against requirements.lock, the exact versions CI and `make` install."""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _lock() -> dict[str, Version]:
    """{canonical name: pinned version} from the lock; every line that is not a comment is a pin."""
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"([A-Za-z0-9_.-]+)==([^\s;]+)", line)
        assert m, f"requirements.lock: {line!r} is not an exact pin"
        pins[canonicalize_name(m.group(1))] = Version(m.group(2))
    return pins


def _locked_requirements() -> list[Requirement]:
    """The runtime dependencies and the `test` extra: what `make test` installs from the lock."""
    project = _project()
    return [Requirement(r) for r in project["dependencies"] + project["optional-dependencies"]["test"]]


def test_every_dependency_is_pinned_inside_its_range():
    pins = _lock()
    env = {"python_version": "3.11", "python_full_version": "3.11.7", "sys_platform": "linux",
           "platform_system": "Linux", "extra": ""}
    checked = 0
    for req in _locked_requirements():
        if req.marker is not None and not req.marker.evaluate(env):
            continue
        name = canonicalize_name(req.name)
        assert name in pins, f"requirements.lock has no pin for {req}"
        assert req.specifier.contains(pins[name], prereleases=True), \
            f"requirements.lock pins {name}=={pins[name]}, outside pyproject.toml's {req}"
        checked += 1
    assert checked >= 15


def test_ranges_not_pins_and_python_311_to_313():
    spec = Requirement(f"python{_project()['requires-python']}").specifier
    assert [v for v in ("3.11.0", "3.12.5", "3.13.1") if not spec.contains(v)] == []
    assert not spec.contains("3.14.0") and not spec.contains("3.10.12")
    for req in _locked_requirements():
        # a range with a lower bound that a lab's own newer release still satisfies
        assert not any(s.operator in ("==", "===", "~=") for s in req.specifier), f"{req} is a pin"
        assert any(s.operator == ">=" for s in req.specifier), f"{req} has no lower bound"
