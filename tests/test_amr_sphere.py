"""The amr-sphere case's verdict (tifish.validate.amr_sphere.evaluate) from given runs."""
import pytest

import tifish
from tifish.validate import amr_sphere


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


def _runs(amr_steps, uni_steps, cd=1.09):
    amr = {"cd": cd, "cd_stress": cd, "max_div": 1e-15, "max_div_step": 1e-8,
           "active_cells": 100, "cells_per_level": [50, 50], "iterations_per_step": 1.0,
           "steps": len(amr_steps), "wall_s": sum(amr_steps), "step_walls": amr_steps}
    uni = {"cd": cd, "cells": 1000, "wall_s": sum(uni_steps), "steps": len(uni_steps),
           "step_walls": uni_steps}
    return amr, uni


def test_time_ratio_counts_every_step_and_the_median_leaves_the_first_out():
    # a refined run whose first step (its kernel loads) costs as much as 40 steps
    amr, uni = _runs([2.0] + [0.05] * 40, [0.5] + [0.22] * 40)
    m = amr_sphere.evaluate(amr_sphere.PRESETS["full"], amr, uni)["metrics"]
    assert m["time_ratio"] == pytest.approx((0.5 + 0.22 * 40) / (2.0 + 0.05 * 40))
    assert m["time_ratio_median"] == pytest.approx(0.22 / 0.05)
    assert m["first_step_amr_s"] == 2.0
    assert m["step_median_uniform_s"] == pytest.approx(0.22)


def test_the_verdict_is_the_whole_runs_time_ratio():
    amr, uni = _runs([2.0] + [0.05] * 40, [0.5] + [0.22] * 40)   # median 4.4, whole 2.3
    out = amr_sphere.evaluate(amr_sphere.PRESETS["full"], amr, uni)
    assert out["metrics"]["time_ratio_median"] > 4 > out["metrics"]["time_ratio"]
    assert not out["passed"]
    amr, uni = _runs([0.05] * 41, [0.22] * 41)
    assert amr_sphere.evaluate(amr_sphere.PRESETS["full"], amr, uni)["passed"]
