"""The skin: a watertight triangle mesh of elliptical cross-sections at any time.

Sections are ellipses of full width w(s) (lateral, along the centreline normal n) and full
height h(s) (dorsal, along the head z axis), centred on the centreline and perpendicular to it
(SPEC.md section 2). Each section is a polygon of ``n_around`` vertices on the true ellipse; the
section positions are ``n_along`` uniform stations from snout to tail plus the breakpoints of
the morphology table (so the piecewise-linear width and height are followed exactly). Neighbour
rings are joined by two triangles per quad; flat caps (a centre vertex and a fan) close the snout
and the tail, so the mesh is a closed, consistently wound (outward) 2-manifold.

The centreline at the section positions is integrated on the union of those positions and the
sequence's own stations, with κ linear between stations, so it is the same curve as
`BodyKinematics.centreline_head` (not a re-interpolation of it).

Offset skin (``offset = δ > 0``): every section vertex moves by δ along the ellipse's outward
normal in the section plane (the exact offset curve of the ellipse), and each cap is moved δ
beyond the body end along the centreline tangent, joined by one extra ring. Where the body tapers
the true 3D normal tilts along s; the in-plane offset neglects that tilt (error ∝ δ·|dw/ds|²).
"""
from __future__ import annotations

import numpy as np

from tifish.body.centreline import centreline_from_curvature


def _section_positions(kin, n_along: int) -> np.ndarray:
    ell = kin.length
    brk = np.asarray(kin.morphology.s, dtype=float)
    brk = brk[(brk > 0.0) & (brk < ell)]
    s = np.union1d(np.linspace(0.0, ell, int(n_along)), brk)
    # Drop near-duplicates (a breakpoint within 1e-9 ℓ of a uniform station).
    keep = np.concatenate([[True], np.diff(s) > 1e-9 * ell])
    return s[keep]


def head_frame_skin(kin, t: float, n_around: int = 64, n_along: int = 100,
                    offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Skin vertices (V,3) in the head frame (m) and triangles (F,3) at time t (s).

    See `skin_mesh` for the arguments; the layout: ring k of section positions occupies
    vertices k·n_around ... (k+1)·n_around − 1, then the cap centres (and the offset rings).
    """
    if n_around < 3 or n_along < 2:
        raise ValueError("need n_around >= 3 and n_along >= 2")
    if offset < 0:
        raise ValueError(f"offset must be >= 0, got {offset}")
    sec = _section_positions(kin, n_along)
    grid = np.union1d(sec, kin.s)
    kappa = np.interp(grid, kin.s, kin.curvature(float(t)))
    c = centreline_from_curvature(grid - grid[0], kappa)
    idx = np.searchsorted(grid, sec)
    # Positions relative to the snout: the stations may start at s[0] > 0 only if the sequence
    # does; the centreline origin is the first station, which is the snout in SPEC sequences.
    r = c.r[idx]
    th = c.theta[idx]
    a = 0.5 * kin.morphology.width_at(sec)
    b = 0.5 * kin.morphology.height_at(sec)
    phi = 2.0 * np.pi * np.arange(n_around) / n_around
    cp, sp = np.cos(phi), np.sin(phi)
    # Ellipse point (a cos φ, b sin φ) in (lateral, dorsal) and its outward unit normal.
    lat = a[:, None] * cp[None, :]
    dor = b[:, None] * sp[None, :]
    if offset > 0:
        nl = b[:, None] * cp[None, :]
        nd = a[:, None] * sp[None, :]
        nn = np.hypot(nl, nd)
        nn[nn == 0] = 1.0
        lat = lat + offset * nl / nn
        dor = dor + offset * nd / nn
    nx, ny = -np.sin(th), np.cos(th)
    verts = np.empty((sec.size, n_around, 3))
    verts[..., 0] = r[:, None, 0] + lat * nx[:, None]
    verts[..., 1] = r[:, None, 1] + lat * ny[:, None]
    verts[..., 2] = dor
    rings = [verts]
    if offset > 0:
        # Extra end rings δ beyond the snout and the tail, with the un-offset end ellipses.
        ends = []
        for k, sign in ((0, -1.0), (sec.size - 1, 1.0)):
            tx, ty = np.cos(th[k]), np.sin(th[k])
            ring = np.empty((1, n_around, 3))
            ring[0, :, 0] = r[k, 0] + sign * offset * tx + a[k] * cp * nx[k]
            ring[0, :, 1] = r[k, 1] + sign * offset * ty + a[k] * cp * ny[k]
            ring[0, :, 2] = b[k] * sp
            ends.append(ring)
        rings = [ends[0], verts, ends[1]]
    ringv = np.concatenate(rings, axis=0)
    n_rings = ringv.shape[0]
    head_c = ringv[0].mean(axis=0)
    tail_c = ringv[-1].mean(axis=0)
    vertices = np.concatenate([ringv.reshape(-1, 3), head_c[None], tail_c[None]])
    faces = _tube_faces(n_rings, n_around)
    return vertices, faces


def _tube_faces(n_rings: int, n: int) -> np.ndarray:
    """Triangles of ``n_rings`` rings of ``n`` vertices plus two cap centres, wound outward.

    Rings run from the snout towards the tail (+x of a straight body) and φ turns from the
    lateral (+n) towards the dorsal (+z) axis, so (k,j) -> (k,j+1) -> (k+1,j) faces outward.
    """
    k = np.arange(n_rings - 1)[:, None]
    j = np.arange(n)[None, :]
    j1 = (j + 1) % n
    v00 = k * n + j
    v01 = k * n + j1
    v10 = (k + 1) * n + j
    v11 = (k + 1) * n + j1
    quads = np.stack([np.stack([v00, v01, v10], -1), np.stack([v01, v11, v10], -1)], axis=2)
    side = quads.reshape(-1, 3)
    head = n_rings * n
    tail = head + 1
    jj = np.arange(n)
    cap_h = np.stack([np.full(n, head), (jj + 1) % n, jj], -1)
    last = (n_rings - 1) * n
    cap_t = np.stack([np.full(n, tail), last + jj, last + (jj + 1) % n], -1)
    return np.concatenate([side, cap_h, cap_t]).astype(np.int64)


def skin_mesh(kin, t: float, n_around: int = 64, n_along: int = 100, offset: float = 0.0):
    """The skin at time t (s) as a watertight `trimesh.Trimesh` in the world frame (m).

    kin: `BodyKinematics`. n_around: vertices per elliptical section. n_along: uniform section
    positions from snout to tail (the morphology breakpoints are added). offset: distance (m)
    of the returned surface outside the skin (0: the skin itself).
    """
    import trimesh

    v, f = head_frame_skin(kin, t, n_around, n_along, offset)
    hf = kin.head_frame(float(t))
    world = v @ hf.rotation.T + hf.position
    return trimesh.Trimesh(vertices=world, faces=f, process=False)


def body_coordinates(kin, t: float, points: np.ndarray, n_fine: int = 4001) -> np.ndarray:
    """Body coordinates (P,3) = (s, η, ζ) of world points (P,3) at time t (s).

    s: arc length of the foot of the perpendicular on the centreline (m, may fall outside
    [0, ℓ] beyond the ends), η: signed lateral offset along the section normal n (m), ζ: dorsal
    offset along the head z axis (m). Found by a nearest-sample search on a fine centreline and
    corrections along the local tangent, first on a 4001-point polyline, then on the exact
    curve (accuracy ~1e-15 ℓ); valid within the radius of curvature.
    """
    from scipy.spatial import cKDTree

    hf = kin.head_frame(float(t))
    q = (np.asarray(points, dtype=float) - hf.position) @ hf.rotation
    fine = np.union1d(np.linspace(0.0, kin.length, n_fine), kin.s)
    kappa = np.interp(fine, kin.s, kin.curvature(float(t)))
    c = centreline_from_curvature(fine - fine[0], kappa)
    j = cKDTree(c.r).query(q[:, :2])[1]
    s = fine[j]
    for _ in range(3):
        r = np.stack([np.interp(s, fine, c.r[:, 0]), np.interp(s, fine, c.r[:, 1])], -1)
        th = np.interp(s, fine, c.theta)
        d = q[:, :2] - r
        # Beyond the ends, extend the centreline straight along its end tangent.
        s = s + d[:, 0] * np.cos(th) + d[:, 1] * np.sin(th)
    # Two last corrections on the exact curve (κ linear between the sequence's stations).
    for _ in range(2):
        r, th = _exact_centreline(kin, t, s)
        d = q[:, :2] - r
        s = s + d[:, 0] * np.cos(th) + d[:, 1] * np.sin(th)
    r, th = _exact_centreline(kin, t, s)
    d = q[:, :2] - r
    eta = -d[:, 0] * np.sin(th) + d[:, 1] * np.cos(th)
    return np.stack([s, eta, q[:, 2]], -1)


def _exact_centreline(kin, t: float, s: np.ndarray):
    """Head-frame r (P,2) and θ (P,) at arbitrary arc lengths s (P,), straight beyond the ends."""
    sc = np.clip(s, 0.0, kin.length)
    grid, inv = np.unique(np.concatenate([sc, kin.s]), return_inverse=True)
    c = centreline_from_curvature(grid - grid[0], np.interp(grid, kin.s, kin.curvature(float(t))))
    j = inv[: s.size]
    r, th = c.r[j], c.theta[j]
    ext = s - sc
    r = r + ext[:, None] * np.stack([np.cos(th), np.sin(th)], -1)
    return r, th


def inside_body(kin, t: float, points: np.ndarray) -> np.ndarray:
    """(P,) bool: whether world points (P,3) lie inside the body (elliptical sections) at t (s)."""
    b = body_coordinates(kin, t, points)
    s, eta, zeta = b.T
    ok = (s >= 0.0) & (s <= kin.length)
    sc = np.clip(s, 0.0, kin.length)
    a = 0.5 * kin.morphology.width_at(sc)
    h = 0.5 * kin.morphology.height_at(sc)
    return ok & ((eta / a) ** 2 + (zeta / h) ** 2 <= 1.0)
