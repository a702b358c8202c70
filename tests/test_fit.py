"""Fitting: the LM loop, the analytic Jacobian against finite differences, candidate
segments against all segments, one frame."""
import cv2
import numpy as np
from scipy.optimize import least_squares

from tifish.body.kinematics import BodyKinematics
from tifish.body.larva import default_larva
from tifish.io.sequence import Sequence
from tifish.track.cameras import three_camera_setup
from tifish.track.coverage import predicted
from tifish.track.fit import Fitter, FitSettings
from tifish.track.images import View
from tifish.track.lm import levenberg_marquardt
from tifish.track.model import BodyModel
from tifish.track.render import _skin_triangles, RenderSettings, coverage_image


def test_levenberg_marquardt_equals_scipy_least_squares():
    t = np.linspace(0, 2, 40)
    y = 2.0 * np.exp(-1.3 * t) + 0.3
    y[7] += 1.5  # an outlier, for the robust loss

    def res(x):
        return x[0] * np.exp(-x[1] * t) + x[2] - y

    def batch(X):
        return np.array([res(x) for x in X])

    def jac(x):
        E = np.exp(-x[1] * t)
        return res(x), np.column_stack([E, -x[0] * t * E, np.ones_like(t)])

    ref = least_squares(res, [1.0, 1.0, 0.0], loss="soft_l1", f_scale=0.1, xtol=1e-12, ftol=1e-12).x
    x_fd, _ = levenberg_marquardt(batch, np.array([1.0, 1.0, 0.0]), 100, 0.1, step=1e-7, rtol=1e-12)
    x_an, _ = levenberg_marquardt(batch, np.array([1.0, 1.0, 0.0]), 100, 0.1, jacobian=jac, rtol=1e-12)
    x_br, _ = levenberg_marquardt(batch, np.array([1.0, 1.0, 0.0]), 100, 0.1, jacobian=jac, refresh=2,
                                  rtol=1e-12)
    for x in (x_fd, x_an, x_br):
        assert np.allclose(x, ref, atol=1e-4)


def bent_sequence():
    morph, L = default_larva(3.0)
    T = 6
    t = np.arange(T) / 2000.0
    s = np.linspace(0, L, 41)
    # A curvature the tracker's model can represent exactly (its own spline, at its stations).
    k = BodyModel(morph, L).curvature(np.array([1.0, 3.0, 4.0, 2.5, -1.0, -2.0]) / L)
    yaw = 0.3
    q = np.tile([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)], (T, 1))
    pos = np.tile([-1.5e-3, -0.6e-3, 0.0], (T, 1))
    return Sequence(time=t, head_position=pos, head_rotation=q, s=s, curvature=np.tile(k, (T, 1)),
                    length=L, morphology=morph, age_dpf=3.0, fps=2000.0)


def one_frame(blurs=(6.0, 3.0, 1.5, 0.0)):
    """A bent larva rendered (noise-free) into three 200² cameras: the fitter, its views with
    one image per extra blur, the true state and its reference rotation."""
    seq = bent_sequence()
    kin = BodyKinematics(seq)
    # Side cameras at 45° to the body axis (yaw 17°, rig turned by −28°).
    cams = three_camera_setup(field_of_view=6e-3, image_size=(200, 200), azimuth_deg=-28)
    tris = _skin_triangles(kin, 0.0, RenderSettings())
    model = BodyModel(seq.morphology, seq.length)
    fitter = Fitter(model, cams, FitSettings(psf_sigma=1.05))
    views = []
    for cam in cams:
        cov = np.zeros((200, 200), np.float32)
        coverage_image(cam, tris, cov)
        cov = cv2.GaussianBlur(cov, (0, 0), 1.0)
        views.append(View(cam, [cov if e == 0 else cv2.GaussianBlur(cov, (0, 0), e) for e in blurs],
                          np.zeros(2)))
    from tifish.body.centreline import quat_to_matrix
    R = quat_to_matrix(seq.head_rotation[0])
    c_true = model.control_from_curvature(seq.s, seq.curvature[0])
    return seq, model, fitter, views, model.state(seq.head_position[0], R, c_true, R), R


def test_analytic_jacobian_equals_finite_differences():
    seq, model, fitter, views, x_true, R = one_frame((3.0, 0.0))
    # Off the truth (the middle samples then sit on the centreline of a bent, rotated body),
    # with one camera left out.
    x = x_true + np.array([0.01, -0.01, 0.005, 0.01, 0.02, -0.03, 0.5, -0.4, 0.3, 0.2, -0.6, 0.4])
    for views_used in (views, [views[0], None, views[2]]):
        for k, blur in enumerate((3.0, 0.0)):
            stage = fitter.prepare_stage(x, R, views_used, float(np.hypot(1.05, blur)), k)
            r, J = fitter.residuals_jacobian(x, R, stage, x_true)
            assert np.allclose(r, fitter.residuals_batch(x[None], R, stage, x_true)[0], atol=1e-12)
            h = 1e-6
            E = h * np.eye(x.size)
            J_fd = ((fitter.residuals_batch(x + E, R, stage, x_true)
                     - fitter.residuals_batch(x - E, R, stage, x_true)) / (2 * h)).T
            # Rows where a sample crosses a pixel edge or changes its winning segment within
            # ±h differ (a kink); everywhere else the two agree to differencing accuracy.
            err = np.linalg.norm(J - J_fd, axis=1)
            scale = np.linalg.norm(J_fd, axis=1) + 1e-3 * np.abs(J_fd).max()
            assert np.mean(err > 1e-4 * scale) < 0.005
            assert np.linalg.norm(J - J_fd) < 0.01 * np.linalg.norm(J_fd)


def test_candidate_segments_cover_every_segment_that_matters():
    """The image points' pruned sample-segment pairs give the same predicted coverage and
    depth as taking every segment of the body (brute force), at the state they were chosen for
    and after the body moves by about a pixel. (Model samples leave out their own station's
    next-but-one segments on purpose.)"""
    seq, model, fitter, views, x_true, R = one_frame((0.0,))
    stage = fitter.prepare_stage(x_true, R, views, 1.05, 0)
    V, N, M = 3, model.s.size, fitter.n_res_cam
    for dx in (np.zeros(12), np.r_[0.004, -0.003, 0.0, 0.0, 0.003, 0.0, np.zeros(6)]):
        x = x_true + dx
        p, a, b = fitter.project_views(x[None], R, stage.cams)
        q = fitter.samples(*(g.reshape(V, N, 2) for g in (p, a, b)), 1.05).reshape(1, V * M, 2)
        q = np.concatenate([q, stage.q_img[None]], axis=1)
        flat = [g.reshape(1, V * N, 2) for g in (p, a, b)]
        cov, depth = predicted(q, *flat, (stage.si, stage.seg, stage.starts), 1.05, depth=True)
        # Brute force: each sample against every segment of its own view.
        view = np.r_[np.repeat(np.arange(V), M), np.repeat(np.arange(V), np.diff(stage.img_start))]
        si = np.repeat(np.arange(view.size), N - 1)
        seg = (view[:, None] * N + np.arange(N - 1)).ravel()
        ref_cov, ref_depth = predicted(q, *flat, (si, seg, np.arange(view.size) * (N - 1)), 1.05,
                                              depth=True)
        img = slice(V * M, None)
        assert np.max(np.abs(cov[0, img] - ref_cov[0, img])) < 1e-3
        assert np.max(np.abs(depth[0, img] - ref_depth[0, img])[ref_depth[0, img] > -3]) < 1e-9


def test_one_frame_fit_recovers_pose_and_curvature():
    seq, model, fitter, views, x_true, R = one_frame()
    x0 = x_true + np.concatenate([[0.02, -0.02, 0.01], [0.0, 0.02, -0.04], 0.8 * np.ones(6)])
    x, rms = fitter.fit(x0, R, views, (6.0, 3.0, 1.5, 0.0), 30)
    cb, _, _ = model.world_batch(x[None], R)
    ct, _, _ = model.world_batch(x_true[None], R)
    err = np.sqrt(np.mean(np.sum((cb - ct) ** 2, axis=-1))) / seq.length
    # The objective's strip model of the blurred silhouette is approximate at the blunt snout,
    # the tail tip and where the body overlaps itself in a view, so the optimum sits a little
    # off the truth; issue 7's tolerance is 0.01 ℓ.
    assert err < 0.01
    assert np.sqrt(np.mean((model.curvature(x[6:] / seq.length) - seq.curvature[0]) ** 2)) \
        < 0.15 * np.sqrt(np.mean(seq.curvature[0] ** 2))
