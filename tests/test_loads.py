import numpy as np

from tifish.run.loads import body_loads, ib_loads


def _identity(T):
    return np.broadcast_to(np.eye(3), (T, 3, 3)).copy()


def test_ib_loads_are_centred_interval_means_second_order():
    """Impulse ∫F dt over each interval with F = cos(ωt) and held momentum P = sin(2ωt)/ω²:
    the load at the inner output times is F + dP/dt to O(Δt²) (halving Δt quarters it)."""
    w = 2 * np.pi * 50.0
    errs = []
    for n in (41, 81):
        t = np.linspace(0.0, 0.02, n)
        impulse = np.zeros(n)
        impulse[1:] = (np.sin(w * t[1:]) - np.sin(w * t[:-1])) / w
        P = np.sin(2 * w * t) / w ** 2
        frames = np.zeros((n, 2, 1, 3))
        frames[:, 0, 0, 0], frames[:, 1, 0, 0] = impulse, P
        f = ib_loads(frames, t, _identity(n))[:, 0, 0]
        exact = np.cos(w * t) + 2 * np.cos(2 * w * t) / w
        errs.append(np.abs(f - exact)[1:-1].max() / np.abs(exact).max())
    assert errs[1] < 0.3 * errs[0] and errs[1] < 2e-3


def test_body_loads_subtract_the_layer_momentum_rate_only_when_asked():
    t = np.linspace(0.0, 1.0, 11)
    frames = {"force": np.ones((11, 2, 2)), "layer_momentum": np.zeros((11, 2, 3))}
    frames["layer_momentum"][:, :, 1] = 3.0 * t[:, None]
    R = _identity(11)
    np.testing.assert_allclose(body_loads(frames, t, R, False), 1.0)
    f = body_loads(frames, t, R, True)
    np.testing.assert_allclose(f[..., 0], 1.0)
    np.testing.assert_allclose(f[..., 1], 1.0 - 3.0, atol=1e-12)


def test_ib_load_sums_the_steps_impulse_on_the_device_and_resets():
    """IBLoad.add_step over three steps then sample: the impulse term is −ρ Σ_steps F dt ΔV
    per station (the hat-weighted sum of `Segments`), computed here on the host; the next
    interval starts from zero."""
    import taichi as ti

    import tifish
    from tifish.forces.segments import Segments
    from tifish.run import runtime
    from tifish.run.loads import IBLoad

    if runtime.current() is None:
        tifish.init(arch="cpu", precision="f64", quiet=True)
    rng = np.random.default_rng(5)
    P, rho = 40, 1000.0
    station = np.sort(rng.uniform(0.0, 1e-3, P))
    s = np.linspace(0.0, 1e-3, 6)
    dv = rng.uniform(1e-12, 2e-12, P)

    class Body:
        volume_np = dv
        Ftot = ti.Vector.field(3, ti.f64, shape=P)

        @staticmethod
        def state(t):
            return None, np.zeros((P, 3))

    load = IBLoad(station, s, rho)
    total = np.zeros((P, 3))
    for dt in (1e-5, 2e-5, 1.5e-5):
        F = rng.normal(size=(P, 3))
        Body.Ftot.from_numpy(F)
        load.add_step(Body, dt)
        total += F * dt
    got = load.sample(Body, 0.0)
    seg = Segments(station, s, "hat")
    want = seg.station_forces(-rho * total * dv[:, None]) / seg.weights[:, None]
    np.testing.assert_allclose(got[0], want, rtol=1e-12)
    assert np.abs(got[0]).max() > 0
    np.testing.assert_array_equal(load.sample(Body, 0.0)[0], 0.0)
