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
