"""Validation `import-synthetic`: synthetic swimmers as other trackers' files, imported, compared.

The demo's steady swimmer and the fast start (`tifish.synth`, 3 dpf, 2000 frames/s) are sampled
at 14 keypoints uniform in s/ℓ along the midline, projected to pixels (20 µm per pixel, image
y pointing down) and spoiled the way trackers spoil them: 1 px Gaussian noise on every
coordinate, 5 % of the points at low likelihood (0 to 0.4) and displaced by up to 15 px, 1 %
gross outliers (likelihood 0.95, 20 to 60 px off) and one 10-frame gap (all points lost). Each
is written as a DeepLabCut CSV, a SLEAP analysis file and a tail-angle table (the angles of the
noisy chords; angles touching a low-likelihood point empty, 1 % of the angles 0.4 to 1 rad
off, head and heading lost only in the gap), imported with
`tifish.pose` and compared with the truth on 41 stations over the frames kept:

- ``curvature_rms_rel``: RMS(κ_imported − κ_true) / RMS(κ_true) over frames and stations s/ℓ;
- ``heading_err_deg``: RMS angle between imported and true head x axes;
- ``position_err_over_L``: RMS snout position error over ℓ;
- ``m_rel_diff`` (preset ``full`` only): `simulate --preset ci` on the imported and on the true
  steady swimmer (DeepLabCut import); RMS(M_imported − M_true) / RMS(M_true) over the common
  output times and all stations.

Each metric per case (``..._steady_dlc`` ...) and as the worst. Issue 18 asks for ≤ 0.1, ≤ 2°,
≤ 0.01 and (m_rel_diff) ≤ 0.1. Presets: ``quick`` (kinematics only, seconds), ``full``
(adds the two simulate runs, minutes).
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

REFERENCE = {"curvature_rms_rel": 0.1, "heading_err_deg": 2.0, "position_err_over_L": 0.01,
             "m_rel_diff": 0.1}
PIXEL = 12.5e-6  # m per pixel: a 3.8 mm larva spans 304 px
KEYPOINTS = 14
FPS = 2000.0


def keypoints(truth, n: int = KEYPOINTS) -> np.ndarray:
    """World x-y (T,n,2) m of n keypoints uniform in s/ℓ along the true midline."""
    from tifish.body.centreline import centreline_from_curvature, head_to_world

    s = np.linspace(0.0, truth.length, n)
    k = np.array([np.interp(s, truth.s, kk) for kk in truth.curvature])
    return head_to_world(centreline_from_curvature(s, k).r, truth.head_position, truth.head_rotation)[..., :2]


def to_pixels(world: np.ndarray) -> np.ndarray:
    """World x-y (T,K,2) m -> pixels, image y down, every coordinate ≥ 100 px (the margin)."""
    px = np.stack([world[..., 0], -world[..., 1]], -1) / PIXEL
    return px + (100.0 - px.reshape(-1, 2).min(0))


def spoil(world: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pixels (T,K,2) (y down), likelihood (T,K), and the low-likelihood and outlier masks."""
    rng = np.random.default_rng(seed)
    T, K, _ = world.shape
    px = to_pixels(world) + rng.normal(0.0, 1.0, world.shape)
    lik = rng.uniform(0.9, 1.0, (T, K))
    low = rng.random((T, K)) < 0.05
    lik[low] = rng.uniform(0.0, 0.4, low.sum())
    px[low] += rng.uniform(-15.0, 15.0, (low.sum(), 2))
    gross = ~low & (rng.random((T, K)) < 0.01)
    angle = rng.uniform(0, 2 * np.pi, gross.sum())
    px[gross] += rng.uniform(20.0, 60.0, gross.sum())[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)
    lik[gross] = 0.95
    g0 = T // 2 - 5
    lik[g0:g0 + 10] = rng.uniform(0.0, 0.1, (10, K))
    px[g0:g0 + 10] += rng.uniform(-40.0, 40.0, (10, K, 2))
    return px, lik, low, gross


def angle_table(clean: np.ndarray, px: np.ndarray, lik: np.ndarray, seed: int = 1):
    """A tail-angle table in mm with y up: head (T,2), heading (T,), tail angles (T,K−2).

    clean: (T,K,2) noiseless pixels, px: spoiled pixels, lik: their likelihood. Tail-angle
    trackers find the head as a blob (eyes, swim bladder): head point and heading are the
    true ones with 1 px of noise (over the head segment, for the heading), lost only where
    the whole animal is (the gap). Tail angles are those of the spoiled chords from the body
    axis, empty where they touch a low-likelihood point; 1 % are 0.4 to 1 rad off.
    """
    rng = np.random.default_rng(seed)
    mm = PIXEL * 1e3

    def world(p):
        return np.stack([p[..., 0], -p[..., 1]], -1) * mm

    xy, ref = world(px), world(clean)
    axis = np.arctan2(*(ref[:, 1] - ref[:, 0])[:, ::-1].T)  # snout -> first tail point
    seg = np.linalg.norm(ref[0, 1] - ref[0, 0])
    axis = axis + rng.normal(0.0, mm / seg, axis.shape)
    head = ref[:, 0] + rng.normal(0.0, mm, ref[:, 0].shape)
    d = np.diff(xy, axis=1)[:, 1:]
    tail = np.angle(np.exp(1j * (np.arctan2(d[..., 1], d[..., 0]) - axis[:, None])))
    bad = lik < 0.5
    tail[bad[:, 1:-1] | bad[:, 2:]] = np.nan
    wild = rng.random(tail.shape) < 0.01
    tail[wild] += rng.choice([-1, 1], wild.sum()) * rng.uniform(0.4, 1.0, wild.sum())
    lost = bad.all(axis=1)
    head[lost] = np.nan
    heading = np.where(lost, np.nan, axis + np.pi)
    return head, heading, tail


def compare(truth, imported, n: int = 41) -> dict:
    """Curvature, heading and snout errors of ``imported`` against ``truth`` at its times."""
    from tifish.body.centreline import quat_to_matrix

    idx = np.rint(imported.time * FPS).astype(int)
    sig = np.linspace(0.0, 1.0, n)
    ka = np.array([np.interp(sig, truth.s / truth.length, k) for k in truth.curvature[idx]])
    kb = np.array([np.interp(sig, imported.s / imported.length, k) for k in imported.curvature])
    ha = quat_to_matrix(truth.head_rotation[idx])[:, :, 0]
    hb = quat_to_matrix(imported.head_rotation)[:, :, 0]
    ang = np.degrees(np.arccos(np.clip(np.sum(ha * hb, axis=1), -1.0, 1.0)))
    d = np.linalg.norm(truth.head_position[idx] - imported.head_position, axis=-1)
    return {"curvature_rms_rel": float(np.sqrt(np.mean((ka - kb) ** 2) / np.mean(ka ** 2))),
            "heading_err_deg": float(np.sqrt(np.mean(ang ** 2))),
            "position_err_over_L": float(np.sqrt(np.mean(d ** 2)) / truth.length),
            "frames_kept_fraction": float(len(idx) / len(truth.time))}


def import_case(truth, folder: Path) -> dict:
    """Write ``truth`` in the three formats, import each, compare; keys ``<metric>_<format>``."""
    from tifish.io.sequence import read_sequence
    from tifish.pose.convert import ImportOptions, write_pieces
    from tifish.pose.formats import read_angles, read_dlc, read_sleap, write_angles_csv, write_dlc_csv, write_sleap

    folder.mkdir(parents=True, exist_ok=True)
    world = keypoints(truth)
    px, lik, low, gross = spoil(world)
    # The truth's frame-zero pixel origin: snout positions come back in the world frame shifted
    # by the margin, so compare against the truth moved the same way.
    names = [f"k{i}" for i in range(KEYPOINTS)]
    write_dlc_csv(folder / "dlc.csv", px, lik, names)
    write_sleap(folder / "sleap.h5", px, lik, names)
    clean = to_pixels(world)
    head, heading, tail = angle_table(clean, px, lik)
    write_angles_csv(folder / "angles.csv", head, heading, tail)
    seg = truth.length / (KEYPOINTS - 1)
    tracks = {"dlc": read_dlc(folder / "dlc.csv", names), "sleap": read_sleap(folder / "sleap.h5", names),
              "angles": read_angles(folder / "angles.csv", seg, seg)}
    shift = _pixel_shift(truth)
    out = {}
    for kind, track in tracks.items():
        opts = ImportOptions(fps=FPS, scale=PIXEL if kind != "angles" else None)
        write_pieces(track, opts, folder / f"{kind}.seq.h5")
        imported = read_sequence(folder / f"{kind}.seq.h5")
        imported.head_position = imported.head_position - shift
        for key, val in compare(truth, imported).items():
            out[f"{key}_{kind}"] = val
    return out


def _pixel_shift(truth) -> np.ndarray:
    """World offset (3,) m the 100 px margin of `spoil` adds (image y flipped back to world y)."""
    w = keypoints(truth).reshape(-1, 2)
    lo = np.array([w[:, 0].min(), (-w[:, 1]).min()]) / PIXEL
    origin_px = 100.0 - lo
    return np.array([origin_px[0] * PIXEL, -origin_px[1] * PIXEL, 0.0])


def m_rel_diff(truth, imported_path: Path, folder: Path) -> float:
    """`simulate --preset ci` on the truth and on the imported file; relative RMS difference of M."""
    import h5py

    from tifish.io.sequence import write_sequence
    from tifish.simulate import simulate

    write_sequence(folder / "truth.h5", truth)
    simulate(folder / "truth.h5", folder / "truth.results.h5", preset="ci", quiet=True)
    simulate(imported_path, folder / "imported.results.h5", preset="ci", quiet=True)
    with h5py.File(folder / "truth.results.h5") as fa, h5py.File(folder / "imported.results.h5") as fb:
        ta, ma, sa = fa["time"][()], fa["beam/M"][()], fa["s"][()] / fa.attrs["length"]
        tb, mb, sb = fb["time"][()], fb["beam/M"][()], fb["s"][()] / fb.attrs["length"]
    common = (ta >= tb[0] - 1e-9) & (ta <= tb[-1] + 1e-9)
    mb_t = np.stack([np.interp(ta[common], tb, mb[:, j]) for j in range(mb.shape[1])], 1)
    mb_ts = np.stack([np.interp(sa, sb, row) for row in mb_t])
    return float(np.sqrt(np.mean((mb_ts - ma[common]) ** 2) / np.mean(ma[common] ** 2)))


def run(preset: str = "quick") -> dict:
    """Run the case (module docstring); returns {"metrics", "reference", "passed"}."""
    from tifish.synth.faststart import fast_start
    from tifish.synth.steady import steady_swimmer

    if preset not in ("quick", "full"):
        raise ValueError(f"preset must be quick or full, not {preset!r}")
    cases = {"steady": steady_swimmer(cycles=3.0, fps=FPS), "fast_start": fast_start(beats=3.0, fps=FPS)}
    metrics: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="tifish-import-") as tmp:
        for name, truth in cases.items():
            for key, val in import_case(truth, Path(tmp) / name).items():
                metrics[f"{key}_{name}"] = float(val)
        if preset == "full":
            # The imported file's snout carries the pixel margin: shift the truth instead.
            truth = cases["steady"]
            truth.head_position = truth.head_position + _pixel_shift(truth)
            metrics["m_rel_diff"] = m_rel_diff(truth, Path(tmp) / "steady" / "dlc.seq.h5", Path(tmp))
    keys = ("curvature_rms_rel", "heading_err_deg", "position_err_over_L")
    for key in keys:
        metrics[key] = max(v for k, v in metrics.items() if k.startswith(key + "_"))
    passed = all(metrics[k] <= REFERENCE[k] for k in keys)
    if "m_rel_diff" in metrics:
        passed = passed and metrics["m_rel_diff"] <= REFERENCE["m_rel_diff"]
    reference = {k: v for k, v in REFERENCE.items() if k in metrics}
    return {"metrics": metrics, "reference": reference, "passed": bool(passed)}
