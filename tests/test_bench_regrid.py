"""`tifish bench regrid` (tifish.bench.regrid): the regrid share of a mid-swim refined run."""
import pytest


@pytest.mark.slow
def test_quick_bench_accounts_for_its_time():
    import tifish
    from tifish.bench import regrid

    tifish.init(arch="cpu", precision="f64", quiet=True)
    out = regrid.run(quick=True)
    assert out["steps"] > 0 and out["plans"] >= 1
    assert 0.0 < out["regrid_share"] < 1.0
    # the parts (plan, rebuild, the body's box) make up the whole
    assert sum(out["shares"].values()) == pytest.approx(out["regrid_share"], rel=0.05)
    assert len(out["mean_cells_per_level"]) == 2
