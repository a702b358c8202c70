"""Lagrangian point cloud filling the body, for the immersed boundary (SPEC.md section 8).

Each point keeps its body coordinates (arc length s, lateral offset η along the section normal
n, dorsal offset ζ along the head z axis), so it moves with the body and its velocity is exact.

Layout: a body-centred-cubic (BCC) lattice in the coordinates (u, η, ζ), with nearest-neighbour
distance d₀ = ``lattice`` · spacing (default 1.03), plus its projection onto the skin.

- u is a bending-stretched arc length, du/ds = 1 + max_t |κ(s, t)| a(s) (a: half-width, the max
  over the sequence and over ±spacing in s). On a bent body the world distance along s is
  (1 − κη) ds ≤ du, so world distances between points never exceed their (u, η, ζ) distances
  (to first order in κ·spacing); the cloud is denser in s only where the body bends.
- Lattice planes u = i·Δu (Δu = d₀/√3, slightly shrunk so that both ends u = 0 and u = U are
  planes), in-plane points (jΔ, kΔ) with Δ = d₀/√3 and i ≡ j ≡ k (mod 2): the BCC lattice with
  its cube axes along u, η, ζ. Points inside the elliptical sections are kept as they are.
- Skin points: every lattice point outside the body whose Voronoi cell (the truncated
  octahedron, grown by 2 %) reaches into the body is moved to its closest point on the skin
  (3D, in (u, η, ζ)). The flat caps at s = 0 and s = ℓ are lattice planes, which are mirror
  planes of the lattice, so nothing beyond them is needed.

Why it covers. Every point c of the body lies in the Voronoi cell of some lattice point p, at
distance ≤ ρ = √(5/12) d₀ = 0.6455 d₀ (the BCC covering radius). If p is inside, it is a cloud
point; if not, its projection P(p) onto the (locally convex) body is, and |c − P(p)| ≤ |c − p|
because projection onto a convex set does not increase distances to points of that set. So every
point of the body is within ρ = 0.665 · spacing (at d₀ = 1.03) of a cloud point, and every cube
of side spacing/0.75 (in any orientation) whose centre is inside the body contains the ball of
radius 0.667 · spacing around its centre, hence a point. d₀ = 1.03 is the largest value with a
round margin below that bound (ρ ≤ 0.667 spacing needs d₀ ≤ 1.033). The approximations: the
body is convex only locally (the width tables have gentle kinks), and the bending stretch is
first order.

Measured (default larva, steady swimmer, world positions; 13 frames of the 3-beat swimmer with
3 random grid offsets each, using `empty_cells` and `covering_radius` of
`tifish.validate.kinematics`):

=========  ========  ======  ===========  =========================  ==========================
spacing d  points    N d³/V  mean NN / d  covering radius / d (2e5   largest empty cube / d
                                          random body points/frame)  (2 random orientations)
=========  ========  ======  ===========  =========================  ==========================
40 µm      5 908     1.77    0.860        0.658                      1.23
30 µm      12 841    1.63    0.888        0.659                      1.23
25 µm      21 113    1.55    0.907        0.661                      1.24
15 µm      88 987    1.41    0.948        0.661                      1.25
11.3 µm    200 919   1.36    0.964        0.662                      1.23
=========  ========  ======  ===========  =========================  ==========================

(V: body volume; the bound is 0.665 d, a cell is d/0.75 = 1.333 d; no cell whose centre is
inside the body was empty at any spacing, frame or offset.) Construction takes ≈ 0.7 s at
11.3 µm. The previous ring-and-merge layout gave 0.90 d and one empty cell in ≈ 8·10⁵ at
11.3 µm, 0.84 d at 40 µm. Deep inside, the nearest-neighbour distance is d₀ = 1.03 d; the
skin points and the lattice points within ≈ 0.6 d below the skin have ≈ 0.79 d, which pulls
the mean below d where the body is only a few spacings thick (coarse spacings, the thin tail):
at 15 µm and coarser the mean misses d by more than 5 %. Removing or merging crowded skin
points raises the mean but opens holes (measured: merging pairs closer than 0.6 d leaves empty
cubes of side 1.4 d; thinning checked against sampled cubes reached 0.89 d at 40 µm and still
missed holes), so this layout does not do it.
"""
from __future__ import annotations

import numpy as np

from tifish.body.centreline import centreline_from_curvature

#: Default nearest-neighbour distance of the BCC lattice, in units of the requested spacing.
LATTICE = 1.03
#: BCC covering radius in units of its nearest-neighbour distance: √5/4 · (2/√3).
BCC_COVERING = float(np.sqrt(5.0 / 12.0))


def bcc_voronoi_vertices(nn: float) -> np.ndarray:
    """The 24 vertices (24,3) of the Voronoi cell (truncated octahedron) of a BCC lattice point
    at the origin, for nearest-neighbour distance ``nn`` (m): permutations of (0, ±A/4, ±A/2)
    with cube side A = 2 nn/√3. Their distance from the origin is the covering radius."""
    q = 2.0 * nn / np.sqrt(3.0) / 4.0
    out = []
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        for s1 in (1.0, -1.0):
            for s2 in (1.0, -1.0):
                v = np.zeros(3)
                v[perm[1]] = s1 * q
                v[perm[2]] = s2 * 2.0 * q
                out.append(v)
    return np.array(out)


def ellipse_closest(x: np.ndarray, y: np.ndarray, a: np.ndarray, b: np.ndarray,
                    iters: int = 56) -> tuple[np.ndarray, np.ndarray]:
    """Closest points on the ellipses (a cos φ, b sin φ) to points (x, y) outside them.

    Bisection on φ in the point's quadrant, where the normality condition
    (a² − b²) sin φ cos φ − |x| a sin φ + |y| b cos φ = 0 has a single root. Arrays broadcast."""
    X, Y = np.abs(x), np.abs(y)
    a, b = np.broadcast_to(a, X.shape), np.broadcast_to(b, X.shape)
    lo, hi = np.zeros_like(X), np.full_like(X, 0.5 * np.pi)
    for _ in range(iters):
        m = 0.5 * (lo + hi)
        sm, cm = np.sin(m), np.cos(m)
        up = (a * a - b * b) * sm * cm - X * a * sm + Y * b * cm > 0.0
        lo, hi = np.where(up, m, lo), np.where(up, hi, m)
    phi = 0.5 * (lo + hi)
    return np.copysign(a * np.cos(phi), x), np.copysign(b * np.sin(phi), y)


def bend_stretch(kin, s: np.ndarray, window: float) -> np.ndarray:
    """g(s) = 1 + max |κ| a: the largest stretch (1 − κη) of arc length in the section at s.

    κ: the sequence's curvature at its samples and three points between each pair (quintic
    splines), linear between stations (the bound takes the larger end); a = w(s)/2; the max
    also runs over ±``window`` (m) in s. s: (F,) increasing, m. Returns (F,)."""
    t = kin.time
    tt = np.concatenate([t, *(t[:-1] + f * np.diff(t) for f in (0.25, 0.5, 0.75))])
    kmax = np.max(np.abs(kin.curvature(tt)), axis=0)
    if kin.s.size > 1:
        j = np.clip(np.searchsorted(kin.s, s), 1, kin.s.size - 1)
        k = np.maximum(kmax[j - 1], kmax[j])
    else:
        k = np.full(s.size, kmax[0])
    ka = k * 0.5 * kin.morphology.width_at(s)
    step = s[1] - s[0] if s.size > 1 else 1.0
    w = int(np.ceil(window / step))
    if w > 0:
        from scipy.ndimage import maximum_filter1d

        ka = maximum_filter1d(ka, 2 * w + 1, mode="nearest")
    return 1.0 + ka


def _centreline(kin, t: float, grid: np.ndarray, order: int):
    """Head-frame centreline of `kin` at t on the stations ``grid`` (which include kin.s, so κ
    is linear between the sequence's stations: exactly the curve of BodyKinematics)."""
    ks = [np.interp(grid, kin.s, kin.curvature(float(t), d)) for d in range(order + 1)]
    return centreline_from_curvature(grid - grid[0], *ks)


def _head_positions(c, idx: np.ndarray, lateral: np.ndarray, dorsal: np.ndarray) -> np.ndarray:
    r, th = c.r[idx], c.theta[idx]
    out = np.empty((idx.size, 3))
    out[:, 0] = r[:, 0] - lateral * np.sin(th)
    out[:, 1] = r[:, 1] + lateral * np.cos(th)
    out[:, 2] = dorsal
    return out


def world_positions(kin, t: float, station: np.ndarray, lateral: np.ndarray,
                    dorsal: np.ndarray) -> np.ndarray:
    """World positions (P,3) (m) at time t (s) of body points (P,) s, η, ζ (m), s in [0, ℓ]:
    the inverse of `tifish.body.skin.body_coordinates`."""
    station = np.asarray(station, dtype=float)
    grid = np.union1d(np.unique(station), kin.s)
    x = _head_positions(_centreline(kin, t, grid, 0), np.searchsorted(grid, station),
                        np.asarray(lateral, dtype=float), np.asarray(dorsal, dtype=float))
    hf = kin.head_frame(float(t))
    return x @ hf.rotation.T + hf.position


def _bcc_points(step: float, a: np.ndarray, b: np.ndarray, pad: float):
    """BCC lattice points (plane index (N,), η (N,), ζ (N,) in m) within ``pad`` (m) of the
    bounding boxes of the planes' ellipses (half-axes a, b (K,), m): in plane i, the points
    (j, k)·step with i ≡ j ≡ k (mod 2)."""
    jm = int(np.ceil((a.max() + pad) / step)) + 1
    km = int(np.ceil((b.max() + pad) / step)) + 1
    out = []
    for parity in (0, 1):
        i = np.arange(parity, a.size, 2)
        j = np.arange(-jm + (jm + parity) % 2, jm + 1, 2)
        k = np.arange(-km + (km + parity) % 2, km + 1, 2)
        I, J, K = (x.ravel() for x in np.meshgrid(i, j, k, indexing="ij"))
        near = (np.abs(J) * step <= a[I] + pad) & (np.abs(K) * step <= b[I] + pad)
        out.append((I[near], J[near] * step, K[near] * step))
    return tuple(np.concatenate(c) for c in zip(*out))


def ib_inset(spacing: float, h: float) -> float:
    """Inset (m) of a body cloud for the immersed boundary on cells of size h (m): half a point
    spacing (the outermost points sit on the skin, a volume element reaches half a spacing past
    them) plus `tifish.flow.ib.RETRACTION` cells, as for the calibrated sphere clouds, whose
    outer shell sits half a spacing plus RETRACTION·h inside the surface."""
    from tifish.flow.ib import RETRACTION

    return 0.5 * spacing + RETRACTION * h


class BodyCloud:
    """Points filling the body of `kin` (a `BodyKinematics`) at spacing ``spacing`` (m).

    lattice: nearest-neighbour distance of the BCC lattice / spacing (see the module
    docstring). Attributes: station (P,) arc length s (m), lateral (P,) η (m), dorsal (P,) ζ (m),
    section (P,) index into `section_s` (K,), the stations of the lattice planes (m), or −1 for
    skin points (which have their own station); covering_radius: the bound (m) on the distance
    from any point of the body to the nearest cloud point; n_skin: the number of skin points.
    inset: m, squeeze the finished cloud into the body shrunk by this distance (`_retract`;
    0 by default, so the cloud fills the body as issue 2 checks it). The flow runs use
    ``ib_inset(spacing, h)``.
    """

    def __init__(self, kin, spacing: float, lattice: float = LATTICE, inset: float = 0.0):
        if not (np.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing must be positive, got {spacing!r}")
        if not (np.isfinite(inset) and 0.0 <= inset < 0.5 * kin.length):
            raise ValueError(f"inset must be in [0, length/2), got {inset!r}")
        if not (np.isfinite(lattice) and lattice > 0):
            raise ValueError(f"lattice must be positive, got {lattice!r}")
        self.kin = kin
        self.spacing = float(spacing)
        self.lattice = float(lattice)
        nn = self.lattice * self.spacing
        self.covering_radius = BCC_COVERING * nn
        morph, ell = kin.morphology, kin.length
        # Stretched arc length u(s) on a fine table (20 samples per spacing).
        sf = np.linspace(0.0, ell, max(2001, int(np.ceil(20.0 * ell / spacing)) + 1))
        g = bend_stretch(kin, sf, spacing)
        uf = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(sf))])
        self._sf, self._uf = sf, uf
        step = nn / np.sqrt(3.0)
        n_planes = max(1, int(np.ceil(uf[-1] / step)))
        du = uf[-1] / n_planes
        u_planes = du * np.arange(n_planes + 1)
        self.section_s = np.interp(u_planes, uf, sf)
        a = 0.5 * morph.width_at(self.section_s)
        b = 0.5 * morph.height_at(self.section_s)
        # Lattice points near the body: within the covering radius of it in 3D, i.e. within
        # ρ (1 + steepest slope of the width/height tables) in their own plane.
        slope = np.max(np.abs(np.diff(np.stack([morph.width, morph.height]), axis=1)
                              / np.maximum(np.diff(morph.s), 1e-300))) * 0.5
        pad = 1.05 * self.covering_radius * (1.0 + slope)
        sec, lat, dor = _bcc_points(step, a, b, pad)
        inside = (lat / a[sec]) ** 2 + (dor / b[sec]) ** 2 <= 1.0
        out = np.where(~inside)[0]
        pe, pz = ellipse_closest(lat[out], dor[out], a[sec[out]], b[sec[out]])
        out = out[np.hypot(lat[out] - pe, dor[out] - pz) <= pad]
        # Outside points whose Voronoi cell (grown by 2 %) reaches into the body.
        cell = 1.02 * bcc_voronoi_vertices(nn)
        cell[:, 0] *= du / step
        P = np.stack([u_planes[sec[out]], lat[out], dor[out]], -1)
        need = self._inside_u(P[:, None, :] + cell[None, :, :]).any(axis=1)
        P = P[need]
        skin_s, skin_eta, skin_zeta = self._project_to_skin(P)
        # Distinct skin points only (two lattice points may project to the same skin point).
        if skin_s.size > 1:
            from scipy.spatial import cKDTree

            Q = np.stack([np.interp(skin_s, sf, uf), skin_eta, skin_zeta], -1)
            pairs = cKDTree(Q).query_pairs(1e-6 * spacing, output_type="ndarray")
            keep = np.ones(skin_s.size, dtype=bool)
            keep[pairs[:, 1]] = False
            skin_s, skin_eta, skin_zeta = skin_s[keep], skin_eta[keep], skin_zeta[keep]
        self.n_skin = int(skin_s.size)
        self.section = np.concatenate([sec[inside], np.full(self.n_skin, -1)])
        self.lateral = np.concatenate([lat[inside], skin_eta])
        self.dorsal = np.concatenate([dor[inside], skin_zeta])
        self.station = np.concatenate([self.section_s[sec[inside]], skin_s])
        self.inset = float(inset)
        if inset > 0.0:
            self._retract(inset)
        # Centreline is evaluated on the union of the point stations and the sequence's own
        # stations (κ linear between the latter), i.e. exactly the curve of BodyKinematics.
        self._grid = np.union1d(np.unique(self.station), kin.s)
        self._pidx = np.searchsorted(self._grid, self.station)

    # ------------------------------------------------------------------ construction
    def _retract(self, inset: float) -> None:
        """Squeeze the cloud into the body shrunk by ``inset`` (m).

        The snout moves back by ``inset`` (s mapped affinely from [0, ℓ] onto [inset, ℓ]), and
        the section at s maps onto the section at its new station with semi-axes
        max(a − inset, 0), max(b − inset, 0) (η, ζ scaled by the ratios). A section thinner
        than 2·inset collapses onto its midplane or axis: a sheet or line of points that still
        blocks the flow. The shrunk ellipse is not exactly the inner parallel curve: between
        the axes of a flat section it passes up to about 25 % closer than ``inset`` to the skin.
        Why: the forcing of a volume-filled cloud reaches past its outermost points (see
        `tifish.flow.ib.RETRACTION`)."""
        morph, ell = self.kin.morphology, self.kin.length
        a = 0.5 * morph.width_at(self.station)
        b = 0.5 * morph.height_at(self.station)
        moved = inset + self.station * (ell - inset) / ell
        # the section at s maps onto the shrunk section at its new station
        a_new = np.maximum(0.5 * morph.width_at(moved) - inset, 0.0)
        b_new = np.maximum(0.5 * morph.height_at(moved) - inset, 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.lateral = self.lateral * np.where(a > 0, a_new / a, 0.0)
            self.dorsal = self.dorsal * np.where(b > 0, b_new / b, 0.0)
        self.station = moved
        self.section_s = inset + self.section_s * (ell - inset) / ell

    def _inside_u(self, Y: np.ndarray) -> np.ndarray:
        """Whether points (..., 3) = (u, η, ζ) lie in the body (closed)."""
        u = Y[..., 0]
        s = np.interp(u, self._uf, self._sf)
        a = 0.5 * self.kin.morphology.width_at(s)
        b = 0.5 * self.kin.morphology.height_at(s)
        return ((u >= 0.0) & (u <= self._uf[-1])
                & ((Y[..., 1] / a) ** 2 + (Y[..., 2] / b) ** 2 <= 1.0))

    def _project_to_skin(self, P: np.ndarray, iters: int = 5):
        """Closest skin points (s, η, ζ) of points P (N,3) = (u, η, ζ) outside the body.

        Alternates the closest point on the section ellipse at the current s with a step of s
        along the skin's tangent ∂X/∂s (φ fixed), clamped to [0, ℓ]; the width and height
        tables are piecewise linear, so their slopes are exact per segment."""
        morph, ell = self.kin.morphology, self.kin.length
        sf, uf = self._sf, self._uf
        dudsf = np.gradient(uf, sf)
        ms = morph.s
        dw = np.diff(morph.width) / np.maximum(np.diff(ms), 1e-300)
        dh = np.diff(morph.height) / np.maximum(np.diff(ms), 1e-300)
        u, eta, zeta = P[:, 0], P[:, 1], P[:, 2]
        s = np.interp(u, uf, sf)
        for _ in range(iters):
            a, b = 0.5 * morph.width_at(s), 0.5 * morph.height_at(s)
            pe, pz = ellipse_closest(eta, zeta, a, b)
            seg = np.clip(np.searchsorted(ms, s, side="right") - 1, 0, ms.size - 2)
            ca = np.where(a > 0, pe / np.maximum(a, 1e-300), 0.0)
            sb = np.where(b > 0, pz / np.maximum(b, 1e-300), 0.0)
            T = np.stack([np.interp(s, sf, dudsf), 0.5 * dw[seg] * ca, 0.5 * dh[seg] * sb], -1)
            r = np.stack([u - np.interp(s, sf, uf), eta - pe, zeta - pz], -1)
            s = np.clip(s + np.sum(r * T, -1) / np.sum(T * T, -1), 0.0, ell)
        a, b = 0.5 * morph.width_at(s), 0.5 * morph.height_at(s)
        pe, pz = ellipse_closest(eta, zeta, a, b)
        inside = (eta / a) ** 2 + (zeta / b) ** 2 <= 1.0  # beyond a cap rim: keep (η, ζ)
        return s, np.where(inside, eta, pe), np.where(inside, zeta, pz)

    # ------------------------------------------------------------------ motion
    def __len__(self) -> int:
        return self.station.size

    def _sections(self, t: float, order: int):
        return _centreline(self.kin, t, self._grid, order)

    def head_positions(self, t: float) -> np.ndarray:
        """Head-frame positions (P,3) of the points at time t (s), m."""
        return _head_positions(self._sections(t, 0), self._pidx, self.lateral, self.dorsal)

    def positions(self, t: float) -> np.ndarray:
        """World positions (P,3) of the points at time t (s), m."""
        hf = self.kin.head_frame(float(t))
        return self.head_positions(t) @ hf.rotation.T + hf.position

    def velocities(self, t: float) -> np.ndarray:
        """World velocities (P,3) of the points at time t (s), m/s: V = ṗ + R(ω×x + ẋ)."""
        x, xd = self.head_motion(t)
        hf = self.kin.head_frame(float(t))
        rel = np.cross(hf.omega, x) + xd
        return rel @ hf.rotation.T + hf.velocity

    def head_motion(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Head-frame positions x (P,3) m and their head-frame rates ẋ (P,3) m/s at t (s): the
        deformation alone, without the head frame's own motion."""
        c = self._sections(t, 1)
        sel = self._pidx
        r, rd = c.r[sel], c.r_dot[sel]
        th, thd = c.theta[sel], c.theta_dot[sel]
        x = np.empty((self.station.size, 3))
        x[:, 0] = r[:, 0] - self.lateral * np.sin(th)
        x[:, 1] = r[:, 1] + self.lateral * np.cos(th)
        x[:, 2] = self.dorsal
        xd = np.zeros_like(x)
        # d/dt of η n(θ) = −η θ̇ (cos θ, sin θ); ζ ẑ is fixed in the head frame.
        xd[:, 0] = rd[:, 0] - self.lateral * thd * np.cos(th)
        xd[:, 1] = rd[:, 1] - self.lateral * thd * np.sin(th)
        return x, xd
