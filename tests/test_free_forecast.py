"""`free-forecast`'s error measure (tifish.validate.free_forecast) on an analytic trajectory."""
import numpy as np


def test_forecast_errors_of_uniformly_accelerated_body_are_zero_and_half_a_tau_squared():
    """A rigid body whose centre accelerates uniformly without turning: the second-order
    forecast misses by nothing (to rounding), the linear one by ½ |A| τ² exactly."""
    from tifish.body.free import FreeBody, rigid_shape
    from tifish.validate.free_forecast import forecast_errors

    pts = np.random.default_rng(1).normal(scale=1e-3, size=(30, 3))
    A = np.array([4.0, -3.0, 0.0])
    body = FreeBody(rigid_shape(pts), 1e-12, 0.0, np.zeros(3), np.array([1.0, 0, 0, 0]),
                    1000.0)
    t = np.arange(0.0, 4e-3, 1e-5)
    body.trajectory = [(ti, 0.5 * A * ti * ti, np.array([1.0, 0, 0, 0]), A * ti, np.zeros(3))
                       for ti in t]
    ahead = (5e-4, 1e-3)
    err, linear = forecast_errors(body, ahead, range(10, 200, 20))
    assert np.all(err < 1e-15)
    np.testing.assert_allclose(linear, 0.5 * np.linalg.norm(A) * np.square(ahead), rtol=1e-9)
    assert len(body.trajectory) == t.size       # put back as it was
