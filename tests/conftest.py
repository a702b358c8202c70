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


def small_swimmer(fps: float = 2000.0):
    """Half a beat of the steady swimmer (41 stations) for the refined loops' tests, after
    `tifish.init` on the CPU in f64."""
    import tifish
    from tifish.body.kinematics import BodyKinematics
    from tifish.synth.steady import steady_swimmer

    tifish.init(arch="cpu", precision="f64", quiet=True)
    return BodyKinematics(steady_swimmer(cycles=0.5, stations=41, fps=fps))


def two_level_preset(**extra):
    """The ci preset at 20 cells per length, margin 1 ℓ, on two levels refined by 2."""
    from tifish.run.config import load_preset

    return load_preset("ci", None, cells_per_length=20.0, margin=1.0, levels=2,
                       refine_ratio=2, **extra)


def run_to_end(run):
    """Step a FlowRun through all its output times; its results datasets."""
    while not run.finished:
        run.advance_to_next_output()
    return run.results()
