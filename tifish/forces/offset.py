"""The stress surface: the skin offset outside the body, triangulated at the cell size.

Traction is sampled at the centres of the triangles of a closed surface a small distance
outside the body (SPEC.md section 8: 20 µm at 15.1 µm cells), where the immersed-boundary
velocity is smooth enough to differentiate. Triangles are sized from the finest cell edge
``h`` (``resolution`` h along the body and around the sections), so the midpoint quadrature
resolves what the trilinear sampling can see and no more.

`Surface` is the plain description the traction kernel consumes (face centres, outward unit
normals, areas); `OffsetSkin` builds it for a swimming body at any time from
`tifish.body.skin.skin_mesh`, `sphere_surface` for a sphere (validation).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Offset of the paper (m) and the offset in cells used where grids are coarser than 15 µm.
PAPER_OFFSET = 20e-6
OFFSET_CELLS = 1.33


def default_offset(h: float) -> float:
    """Offset distance (m) for a finest cell edge h (m): 20 µm, or 1.33 h if that is larger."""
    return max(PAPER_OFFSET, OFFSET_CELLS * float(h))


@dataclass
class Surface:
    """A closed triangulated surface as the traction kernel sees it.

    centres: (F,3) face centroids, m. normals: (F,3) outward unit normals (into the fluid).
    areas: (F,) face areas, m².
    """

    centres: np.ndarray
    normals: np.ndarray
    areas: np.ndarray

    @classmethod
    def from_mesh(cls, mesh) -> "Surface":
        """Faces of a `trimesh.Trimesh` (outward winding assumed, as trimesh's normals)."""
        v = np.asarray(mesh.vertices, dtype=np.float64)
        f = np.asarray(mesh.faces)
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        cross = np.cross(b - a, c - a)
        double_area = np.linalg.norm(cross, axis=1)
        # Degenerate faces (zero area, e.g. at a cap centre of a zero-width tip) get a zero
        # normal: they carry no force whatever is sampled there.
        safe = np.where(double_area > 0, double_area, 1.0)
        normals = cross / safe[:, None] * (double_area > 0)[:, None]
        return cls(centres=(a + b + c) / 3.0, normals=normals, areas=0.5 * double_area)

    @property
    def n_faces(self) -> int:
        return int(self.areas.shape[0])

    def enclosed_volume(self) -> float:
        """Volume (m³) enclosed, by the divergence theorem Σ (x_c·n) A / 3 (exact for a
        closed triangle mesh); a check of closure and orientation."""
        return float(np.sum(np.einsum("fi,fi->f", self.centres, self.normals) * self.areas) / 3.0)


def sphere_surface(centre, radius: float, h: float, resolution: float = 1.0) -> Surface:
    """Icosphere of ``radius`` (m) about ``centre`` (3,) m with edges ≤ resolution·h (m).

    Vertices lie on the sphere; each subdivision halves the edge of the icosahedron
    (edge ≈ 1.05 radius / 2ⁿ), so the edge lands between ½ and 1 × resolution·h.
    """
    import trimesh

    target = resolution * h
    n = max(0, int(np.ceil(np.log2(1.0515 * radius / target))))
    if n > 8:
        raise ValueError(f"sphere of radius {radius} m needs {n} subdivisions at edge {target} m")
    mesh = trimesh.creation.icosphere(subdivisions=n, radius=radius)
    mesh.apply_translation(np.asarray(centre, dtype=np.float64))
    return Surface.from_mesh(mesh)


class OffsetSkin:
    """The skin of a `BodyKinematics` body, offset by ``offset`` (m), sized for cells of h (m).

    n_along = ⌈ℓ / (resolution h)⌉ + 1 sections; n_around vertices per section such that the
    widest offset section's perimeter is split into pieces ≤ resolution·h. The vertex layout of
    the mesh is the same at every time (sections at fixed s), so each face keeps its arc-length
    station `station` (F,) m, found once by projecting the face centres onto the centreline at
    ``reference_time`` (default the first frame). Faces that project beyond an end (the caps
    and the offset tube past the snout and the tail tip, up to ``offset`` out) are mirrored
    into the body (s → −s, s → 2ℓ − s): a free end carries no point load (the beam's N, Q and
    M vanish there), so a cap's force is spread over the length of body it reaches past the
    end instead of piling onto the end station. Clipped to [0, ℓ] as before, the caps' force
    made f(s) rise ninefold over the last tenth at 32 cells/ℓ (offset 4 % of ℓ), where 71 % of
    the beam's squared residual sat; at the paper's 20 µm the caps reach 0.5 % of ℓ.
    """

    def __init__(self, kin, h: float, offset: float | None = None, resolution: float = 1.0,
                 reference_time: float | None = None):
        if h <= 0 or resolution <= 0:
            raise ValueError(f"need h > 0 and resolution > 0, got {h}, {resolution}")
        self.kin = kin
        self.h = float(h)
        self.offset = default_offset(h) if offset is None else float(offset)
        if self.offset < 0:
            raise ValueError(f"offset must be >= 0, got {self.offset}")
        self.resolution = float(resolution)
        edge = self.resolution * self.h
        self.n_along = int(np.ceil(kin.length / edge)) + 1
        self.n_around = max(8, int(np.ceil(self._max_perimeter() / edge)))
        t_ref = kin.t_start if reference_time is None else float(reference_time)
        self.reference_time = t_ref
        self.station = self._stations(t_ref)

    def _max_perimeter(self) -> float:
        m = self.kin.morphology
        s = np.linspace(0.0, self.kin.length, 401)
        a = 0.5 * m.width_at(s) + self.offset
        b = 0.5 * m.height_at(s) + self.offset
        # Ramanujan's perimeter of an ellipse (relative error < 1e-9 · ((a−b)/(a+b))¹⁰).
        hh = ((a - b) / (a + b)) ** 2
        per = np.pi * (a + b) * (1 + 3 * hh / (10 + np.sqrt(4 - 3 * hh)))
        return float(per.max())

    def mesh(self, t: float):
        """The offset skin at t (s) as a watertight `trimesh.Trimesh`, world frame, m."""
        from tifish.body.skin import skin_mesh

        return skin_mesh(self.kin, float(t), n_around=self.n_around, n_along=self.n_along,
                         offset=self.offset)

    def surface(self, t: float) -> Surface:
        """Face centres, normals and areas of the offset skin at t (s), world frame."""
        return Surface.from_mesh(self.mesh(t))

    def face_velocity(self, t: float, step: float | None = None) -> np.ndarray:
        """Velocity (F,3) m/s of the face centres at t (s), world frame: the head frame's
        motion v₀ + R (ω × x + ẋ) of each head-frame centre x, with ẋ (the deformation) by
        central differences of the head-frame mesh (one-sided at the ends of the sequence).
        Only the head frame at t itself is asked for, so a free body's kinematics, known at
        its current time only, serves too.

        step: the difference step (s), default 1e-6 of the sequence duration.
        """
        from tifish.body.skin import head_frame_skin

        k = self.kin
        eps = 1e-6 * (k.t_end - k.t_start) if step is None else float(step)
        a, b = max(k.t_start, t - eps), min(k.t_end, t + eps)

        def centres(time: float) -> np.ndarray:
            v, f = head_frame_skin(k, time, self.n_around, self.n_along, self.offset)
            return v[f].mean(axis=1)

        hf = k.head_frame(float(t))
        x = centres(float(t))
        x_dot = (centres(b) - centres(a)) / (b - a)
        return hf.velocity + (np.cross(hf.omega, x) + x_dot) @ hf.rotation.T

    def _stations(self, t: float) -> np.ndarray:
        from tifish.body.skin import body_coordinates

        c = self.surface(t).centres
        s = body_coordinates(self.kin, t, c)[:, 0]
        L = self.kin.length
        return np.clip(L - np.abs(L - np.abs(s)), 0.0, L)
