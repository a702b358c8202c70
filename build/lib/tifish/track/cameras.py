"""Pinhole cameras with OpenCV lens distortion, stored as a JSON calibration file.

A camera maps world points X (m) to pixels by ``x_cam = R X + t`` (R, t: world -> camera, the
OpenCV convention: camera z looks along the optical axis, x right, y down in the image), then
OpenCV's distortion model (k1, k2, p1, p2, k3) and the intrinsic matrix K. Projection goes
through ``cv2.projectPoints`` so the tracker and the renderer use exactly OpenCV's model.

File format (``cams.json``)::

    {"format": "tifish.cameras", "version": 1,
     "cameras": [{"name": "top", "image_size": [width, height],
                  "K": [[fx,0,cx],[0,fy,cy],[0,0,1]], "distortion": [k1,k2,p1,p2,k3],
                  "R": [[...],[...],[...]], "t": [tx,ty,tz]}, ...]}
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass

import cv2
import numpy as np

from tifish.errors import InputError
from tifish.io.atomic import atomic_write

FORMAT = "tifish.cameras"
VERSION = 1


@dataclass
class Camera:
    """One calibrated camera.

    name: file stem of its video. K: (3,3) intrinsic matrix, px. distortion: (5,) OpenCV
    (k1, k2, p1, p2, k3). R: (3,3) rotation world -> camera. t: (3,) translation world ->
    camera, m. image_size: (width, height), px.
    """

    name: str
    K: np.ndarray
    distortion: np.ndarray
    R: np.ndarray
    t: np.ndarray
    image_size: tuple[int, int]

    def __post_init__(self) -> None:
        self.K = np.asarray(self.K, dtype=float).reshape(3, 3)
        self.distortion = np.asarray(self.distortion, dtype=float).ravel()
        self.R = np.asarray(self.R, dtype=float).reshape(3, 3)
        self.t = np.asarray(self.t, dtype=float).reshape(3)
        self.image_size = (int(self.image_size[0]), int(self.image_size[1]))
        self._rvec = cv2.Rodrigues(self.R)[0]

    @property
    def centre(self) -> np.ndarray:
        """Optical centre in the world frame (3,), m."""
        return -self.R.T @ self.t

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points (N,3) -> camera-frame points (N,3), m."""
        return np.asarray(points, dtype=float) @ self.R.T + self.t

    def project(self, points: np.ndarray) -> np.ndarray:
        """World points (N,3), m -> pixel coordinates (N,2) (x right, y down; pixel centres at
        integers), through ``cv2.projectPoints``."""
        pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 1, 3))
        if pts.shape[0] == 0:
            return np.zeros((0, 2))
        img, _ = cv2.projectPoints(pts, self._rvec, self.t, self.K, self.distortion)
        return img.reshape(-1, 2)

    def project_fast(self, points: np.ndarray) -> np.ndarray:
        """Same as `project` (OpenCV's model: k1, k2, p1, p2, k3[, k4, k5, k6]), in NumPy for any leading
        shape (..., 3) -> (..., 2): cheaper than cv2.projectPoints for the tracker's small
        batches; tests check the two agree."""
        X = np.asarray(points, dtype=float) @ self.R.T + self.t
        z = X[..., 2]
        x, y = X[..., 0] / z, X[..., 1] / z
        d = np.zeros(8)
        d[:self.distortion.size] = self.distortion
        k1, k2, p1, p2, k3, k4, k5, k6 = d
        r2 = x * x + y * y
        radial = (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6)))
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        K = self.K
        return np.stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=-1)

    def depth(self, points: np.ndarray) -> np.ndarray:
        """Distance along the optical axis (N,), m; positive in front of the camera."""
        return self.to_camera(points)[:, 2]

    def pixel_scale(self, point: np.ndarray) -> float:
        """Pixels per metre at a world point (3,) (mean focal length over depth)."""
        z = float(self.depth(np.asarray(point, dtype=float).reshape(1, 3))[0])
        return 0.5 * (self.K[0, 0] + self.K[1, 1]) / z

    def ray(self, pixel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Back-project pixels (N,2) -> (origin (3,), unit directions (N,3)) in the world frame."""
        px = np.asarray(pixel, dtype=float).reshape(-1, 1, 2)
        norm = cv2.undistortPoints(px, self.K, self.distortion).reshape(-1, 2)
        d_cam = np.column_stack([norm, np.ones(len(norm))])
        d = d_cam @ self.R  # R^T applied to each row
        return self.centre, d / np.linalg.norm(d, axis=1, keepdims=True)

    def to_dict(self) -> dict:
        return {"name": self.name, "image_size": list(self.image_size), "K": self.K.tolist(),
                "distortion": self.distortion.tolist(), "R": self.R.tolist(), "t": self.t.tolist()}


def _array(path: str, where: str, value, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(path, where, "is not a numeric array") from None
    if a.shape != shape:
        raise InputError(path, where, f"has shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(path, where, "contains non-finite values")
    return a


def camera_from_dict(d: dict, path: str = "<cameras>", index: int = 0) -> Camera:
    """Build and validate one camera from its JSON object; InputError naming the field."""
    w = f"cameras[{index}]"
    if not isinstance(d, dict):
        raise InputError(path, w, "is not an object")
    for key in ("name", "image_size", "K", "distortion", "R", "t"):
        if key not in d:
            raise InputError(path, f"{w}.{key}", "missing")
    name = d["name"]
    if not isinstance(name, str) or not name or os.sep in name or name.startswith("."):
        raise InputError(path, f"{w}.name", f"must be a plain file stem, got {name!r}")
    size = _array(path, f"{w}.image_size", d["image_size"], (2,))
    if np.any(size < 1) or np.any(size != np.round(size)):
        raise InputError(path, f"{w}.image_size", f"must be two positive integers, got {d['image_size']}")
    K = _array(path, f"{w}.K", d["K"], (3, 3))
    if K[0, 0] <= 0 or K[1, 1] <= 0 or abs(K[2, 2] - 1.0) > 1e-9 or np.any(K[2, :2] != 0):
        raise InputError(path, f"{w}.K", "must be [[fx,s,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0")
    dist = np.asarray(d["distortion"], dtype=float).ravel()
    if dist.shape[0] not in (4, 5, 8) or not np.all(np.isfinite(dist)):
        raise InputError(path, f"{w}.distortion", "must be 4, 5 or 8 finite OpenCV coefficients")
    R = _array(path, f"{w}.R", d["R"], (3, 3))
    if np.max(np.abs(R @ R.T - np.eye(3))) > 1e-6 or np.linalg.det(R) < 0:
        raise InputError(path, f"{w}.R", "is not a rotation matrix (orthonormal, det +1, tol 1e-6)")
    t = _array(path, f"{w}.t", d["t"], (3,))
    return Camera(name=name, K=K, distortion=dist, R=R, t=t, image_size=(int(size[0]), int(size[1])))


def read_cameras(path: str | os.PathLike) -> list[Camera]:
    """Read and validate a calibration file; raises InputError (one line) on any problem."""
    p = os.fspath(path)
    try:
        with open(p, encoding="utf-8") as f:
            doc = json.load(f)
    except FileNotFoundError:
        raise InputError(p, "", "no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(p, "", f"not a readable JSON calibration ({err})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InputError(p, "format", f"expected {FORMAT!r}")
    if doc.get("version") != VERSION:
        raise InputError(p, "version", f"expected {VERSION}, got {doc.get('version')!r}")
    cams = doc.get("cameras")
    if not isinstance(cams, list) or not cams:
        raise InputError(p, "cameras", "must be a non-empty list")
    out = [camera_from_dict(c, p, i) for i, c in enumerate(cams)]
    names = [c.name for c in out]
    if len(set(names)) != len(names):
        raise InputError(p, "cameras", f"camera names are not unique: {names}")
    return out


def write_cameras(path: str | os.PathLike, cameras: list[Camera]) -> None:
    """Write a calibration file (atomic)."""
    doc = {"format": FORMAT, "version": VERSION, "cameras": [c.to_dict() for c in cameras]}
    with atomic_write(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=1))


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, t (world -> camera) of a camera at ``eye`` looking at ``target``; image y points
    along -up projected onto the image plane."""
    eye = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=float))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.vstack([x, y, z])
    return R, -R @ eye


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(axis, dtype=float) * angle)[0]


def three_camera_setup(path: str | os.PathLike | None = None, centre=(0.0, 0.0, 0.0),
                       field_of_view: float = 12e-3, image_size: tuple[int, int] = (1024, 1024),
                       distance: float = 0.25, tilt_deg: float = 6.0, azimuth_deg: float = 0.0,
                       k1: float = -0.02) -> list[Camera]:
    """Three roughly orthogonal cameras around a small tank, like the paper's set-up.

    One camera looks down from above, two look horizontally from the -y and +x sides; each is
    tilted a few degrees off the exact axis (``tilt_deg``) as real rigs are, and has a little
    barrel distortion (``k1``). azimuth_deg turns the whole rig about the vertical (so a
    larva swimming along x is not seen end-on by a side camera). centre: (3,) point all cameras aim at, m. field_of_view: width
    of the image at ``centre``, m (sets the focal length, px). distance: camera to centre, m.
    Writes the calibration to ``path`` when given; returns the cameras.
    """
    c = np.asarray(centre, dtype=float)
    w, h = int(image_size[0]), int(image_size[1])
    f = w * distance / field_of_view
    K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
    dist = np.array([k1, 0.0, 0.0, 0.0, 0.0])
    tilt = np.deg2rad(tilt_deg)
    # (name, viewing direction, image-up vector, tilt axes): directions are perturbed by small
    # rotations about two axes so no view is exactly along a world axis.
    views = [("top", np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]), (0.7, -0.5)),
             ("side_a", np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), (-0.6, 0.8)),
             ("side_b", np.array([-1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), (0.9, 0.4))]
    cams = []
    turn = _rot(np.array([0.0, 0.0, 1.0]), np.deg2rad(azimuth_deg))
    for name, d, up, (a, b) in views:
        d, up = turn @ d, turn @ up
        u1 = np.cross(d, up)
        u1 /= np.linalg.norm(u1)
        d2 = _rot(up, a * tilt) @ _rot(u1, b * tilt) @ d
        R, t = look_at(c - distance * d2, c, up)
        cams.append(Camera(name=name, K=K.copy(), distortion=dist.copy(), R=R, t=t, image_size=(w, h)))
    if path is not None:
        write_cameras(path, cams)
    return cams


def triangulate(cameras: list[Camera], pixels: list[np.ndarray | None]) -> np.ndarray:
    """Least-squares 3D point (3,) from its pixel (2,) in each camera (None where unseen):
    the point nearest to all back-projected rays. Needs at least two cameras."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    n = 0
    for cam, px in zip(cameras, pixels):
        if px is None:
            continue
        o, d = cam.ray(np.asarray(px, dtype=float).reshape(1, 2))
        P = np.eye(3) - np.outer(d[0], d[0])
        A += P
        b += P @ o
        n += 1
    if n < 2:
        raise ValueError("triangulate needs the point in at least two cameras")
    return np.linalg.solve(A, b)
