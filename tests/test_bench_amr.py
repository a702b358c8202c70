"""tifish.bench.amr: the steps it compares are timed in turn."""
import time

import pytest

pytest.importorskip("taichi")


def test_steps_are_timed_in_turn_and_each_gets_its_median():
    import tifish
    from tifish.bench.amr import _median_steps

    tifish.init(arch="cpu", precision="f64", quiet=True)
    order = []

    def sleeper(k, dt):
        def step():
            order.append(k)
            time.sleep(dt)
        return step

    a, b = _median_steps([sleeper("a", 0.002), sleeper("b", 0.02)], 3)
    assert order == ["a", "b"] * 5              # two warm-up rounds, three timed, in turn
    assert 0.002 <= a < 0.015 and 0.02 <= b < 0.05
