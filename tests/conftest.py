import os

# The suite's grids are small: Taichi's IR optimisation passes cost more compile time than
# they save run time there (tifish.run.runtime.compile_mode). Subprocesses inherit it.
os.environ.setdefault("TIFISH_COMPILE", "fast")

import numpy as np
import pytest

from tifish.body.morphology import Morphology
from tifish.io.sequence import Sequence


def make_sequence(T: int = 21, S: int = 11, length: float = 3.8e-3) -> Sequence:
    """A small valid sequence built by hand (no synthetic-swimmer code involved)."""
    t = np.linspace(0.0, 0.01, T)
    s = np.linspace(0.0, length, S)
    kappa = 300.0 * np.sin(2 * np.pi * 50 * t[:, None] - 2 * np.pi * s[None, :] / length)
    yaw = 0.1 * np.sin(2 * np.pi * 50 * t)
    q = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)
    pos = np.stack([-0.03 * t, 1e-4 * np.sin(2 * np.pi * 50 * t), 0 * t], axis=1)
    ms = np.linspace(0.0, length, 9)
    width = 4e-4 * np.sin(np.pi * np.clip(ms / length, 0, 1)) ** 0.5 + 1e-6
    height = 6e-4 * np.sin(np.pi * np.clip(ms / length, 0, 1)) ** 0.5 + 1e-6
    return Sequence(time=t, head_position=pos, head_rotation=q, s=s, curvature=kappa, length=length,
                    morphology=Morphology(ms, width, height, 1000.0), age_dpf=3.0, fps=2000.0,
                    source="hand-made test sequence")


@pytest.fixture
def sequence() -> Sequence:
    return make_sequence()
