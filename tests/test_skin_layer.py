"""The skin-layer validation on a coarse grid: the body load against the immersed boundary's."""
import tifish


def test_body_load_is_closer_to_the_immersed_boundary_than_the_traction():
    """On one flow (ℓ/30, 4 ms from rest): the traction at 1.33 cells misses a third of the
    immersed boundary's lateral force; with the layer's momentum rate and the flux it lands
    within 15 %, and the offset no longer moves it in both directions."""
    from tifish.validate.skin_layer import one_grid

    tifish.init(arch="cpu", precision="f64", quiet=True)
    g = one_grid(30.0, 4e-3)
    for key in ("Fy", "M"):
        assert abs(g[f"body_vs_ib_{key}"]) < 0.15
        assert abs(g[f"body_vs_ib_{key}"]) < 0.5 * abs(g[f"traction_vs_ib_{key}"])
    assert g["traction_vs_ib_Fy"] < -0.2
