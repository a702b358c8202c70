"""The coverage images a fit reads: one camera's crops (`View`), several views laid end to
end (`Atlas`) so that one gather samples them all, bilinear sampling with its gradient, and
the covered pixels that a fit must explain (`image_points`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tifish.track.cameras import Camera


@dataclass
class View:
    """One camera in one frame: coverage images per stage (ROI crops) and the ROI origin (px)."""

    cam: Camera
    images: list[np.ndarray]
    origin: np.ndarray


@dataclass
class Atlas:
    """Images of several views laid end to end, so that one gather samples them all: the
    pixels (flat), and per view the index of its first pixel, its width and height (px) and
    the origin (px) of its region of interest in the full image."""

    flat: np.ndarray
    offset: np.ndarray
    width: np.ndarray
    height: np.ndarray
    origin: np.ndarray

    @classmethod
    def of(cls, images: list[np.ndarray], origins: np.ndarray | None = None) -> "Atlas":
        sizes = np.array([img.size for img in images])
        return cls(flat=np.concatenate([img.ravel() for img in images]),
                   offset=np.concatenate([[0], np.cumsum(sizes)[:-1]]),
                   width=np.array([img.shape[1] for img in images]),
                   height=np.array([img.shape[0] for img in images]),
                   origin=np.zeros((len(images), 2)) if origins is None else np.asarray(origins, float))


def sample(img: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear samples of img (H,W) at pixel positions q (..., 2) and a mask of those inside."""
    val, inside, _ = sample_views(Atlas.of([img]), q, 0, gradient=False)
    return val, inside


def sample_views(atlas: Atlas, q: np.ndarray, view: np.ndarray | int, gradient: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Bilinear samples at full-image pixel positions q (..., P, 2) of the atlas' image of
    each point's view (P,) (or one view for all), the mask of those inside it, and
    (gradient=True) the interpolant's gradient (..., P, 2) per px with respect to q (that of
    the pixel cell each sample falls in)."""
    w, h, org = atlas.width[view], atlas.height[view], atlas.origin[view]
    x, y = q[..., 0] - org[..., 0], q[..., 1] - org[..., 1]
    inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
    x = np.clip(x, 0, w - 1.000001)
    y = np.clip(y, 0, h - 1.000001)
    x0 = x.astype(np.intp)
    y0 = y.astype(np.intp)
    fx, fy = x - x0, y - y0
    i = atlas.offset[view] + y0 * w + x0
    img = atlas.flat
    v00, v01 = img[i], img[i + 1]
    v10, v11 = img[i + w], img[i + w + 1]
    top = v00 + (v01 - v00) * fx
    bot = v10 + (v11 - v10) * fx
    if not gradient:
        return top + (bot - top) * fy, inside, None
    gx = (v01 - v00) + ((v11 - v10) - (v01 - v00)) * fy
    return top + (bot - top) * fy, inside, np.stack([gx, bot - top], axis=-1)


def image_points(img: np.ndarray, threshold: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of at most n pixels of img whose value exceeds threshold, spread
    evenly over them: those on the coarsest square lattice of spacing g px that keeps at
    least n of them, then every k-th of those (a row-major subsample of all of them would
    alias with the rows of a body lying across the image)."""
    mask = img > threshold
    count = int(np.count_nonzero(mask))
    g = max(1, int(np.sqrt(count / max(n, 1))))
    while g > 1 and np.count_nonzero(mask[::g, ::g]) < n:
        g -= 1
    ys, xs = np.nonzero(mask[::g, ::g])
    if ys.size > n:
        pick = np.linspace(0, ys.size - 1, n).round().astype(int)
        ys, xs = ys[pick], xs[pick]
    return ys * g, xs * g
