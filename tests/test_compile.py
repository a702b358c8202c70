"""bench compile's timer: one record per kernel instance (its first launch only), and the
summary agrees with sums and maxima taken by hand."""
import pytest

import tifish
from tifish.bench import compile as bench_compile

ti = pytest.importorskip("taichi")


def test_timer_records_each_instance_once():
    from taichi.lang.kernel_impl import Kernel

    tifish.init(arch="cpu", precision="f64", quiet=True)
    # under `bench compile suite` the timer is already installed: leave it so (removing it
    # here stopped the suite's records at this test)
    already = bool(getattr(Kernel, "_tifish_timed", False))
    bench_compile.install_timer()
    bench_compile.install_timer()             # a second install wraps nothing twice
    try:
        _launch_twice_on_two_fields()
    finally:
        if not already:
            bench_compile.uninstall_timer()


def _launch_twice_on_two_fields():
    before = len(bench_compile._records)

    @ti.kernel
    def scale(f: ti.template(), by: float):
        for i in f:
            f[i] *= by

    a = ti.field(ti.f64, shape=4)
    b = ti.field(ti.f64, shape=5)
    a.fill(2.0)
    for _ in range(3):
        scale(a, 1.5)                         # one instance, launched three times
    scale(b, 1.5)                             # a second instance (another template field)
    mine = [r for r in bench_compile._records[before:] if r["kernel"].endswith(".scale")]
    assert len(mine) == 2
    assert all(r["first_launch_s"] > 0.0 and r["translate_cpu_s"] >= 0.0 for r in mine)
    assert a.to_numpy() == pytest.approx([2.0 * 1.5 ** 3] * 4)


def test_report_sums_and_slowest():
    def rec(name, wall, cpu, tr):
        return {"kernel": name, "first_launch_s": wall, "first_launch_cpu_s": cpu,
                "translate_cpu_s": tr}

    records = [rec("m.a", 1.0, 0.5, 0.1), rec("m.b", 4.0, 3.0, 0.2), rec("m.a", 2.5, 2.0, 0.3)]
    out = bench_compile.report(records, 10.0)
    assert out["instances"] == 3 and out["wall_s"] == 10.0
    assert out["compile_total_s"] == pytest.approx(7.5)
    assert out["compile_total_cpu_s"] == pytest.approx(5.5)
    assert out["translate_cpu_s"] == pytest.approx(0.6)
    assert out["slowest_kernel"] == "m.b" and out["slowest_compile_s"] == 4.0
    assert out["slowest_compile_cpu_s"] == 3.0
    a = out["kernels"]["m.a"]
    assert a["instances"] == 2 and a["slowest_s"] == 2.5 and a["first_launch_s"] == 3.5
    assert list(out["kernels"]) == ["m.b", "m.a"]      # slowest first
    assert bench_compile.report([], 1.0)["slowest_kernel"] is None
