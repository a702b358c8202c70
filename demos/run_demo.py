"""`make demo`: the main job on the bundled demo sequence.

1. the bundled sequence demos/steady_3dpf_free.h5: the steady swimmer's curvature wave swum
   freely, the fluid's forces moving the body (`tifish synth steady --free`, regenerated if
   absent; demos/steady_3dpf.h5 is the same wave on a prescribed straight path),
2. `tifish info` on it,
3. a picture of the centreline over one tail beat (OUT/centreline.png),
4. `tifish simulate --preset ci` (flow, skin stress, beam, power) into OUT/results.h5 and
   `tifish plot` figures of it in OUT/figures/.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def tifish(*args: str) -> None:
    cmd = [sys.executable, "-m", "tifish.cli", *args]
    print("$ tifish " + " ".join(args), flush=True)
    subprocess.run(cmd, check=True)


def centreline_picture(seq_path: Path, out_png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from tifish.body.kinematics import BodyKinematics
    from tifish.io.sequence import read_sequence

    seq = read_sequence(seq_path)
    kin = BodyKinematics(seq)
    period = 1.0 / 50.0
    t_end = seq.time[-1] - 5.0 / (seq.fps or 2000.0)
    times = np.linspace(t_end - period, t_end, 11)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    colours = plt.cm.viridis(np.linspace(0, 1, len(times)))
    for t, c in zip(times, colours):
        rh = kin.centreline_head(t)
        rw = kin.centreline_world(t)
        ax1.plot(rh[:, 0] * 1e3, rh[:, 1] * 1e3, color=c)
        ax2.plot(rw[:, 0] * 1e3, rw[:, 1] * 1e3, color=c)
    ax1.set(title="head frame, one tail beat", xlabel="x (mm)", ylabel="y (mm)", aspect="equal")
    ax2.set(title="world frame", xlabel="x (mm)", ylabel="y (mm)", aspect="equal")
    fig.tight_layout()
    fig.savefig(out_png, dpi=120)
    print(f"wrote {out_png}")


def main(out: str = "demos/out") -> None:
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    seq = HERE / "steady_3dpf_free.h5"
    if not seq.exists():
        tifish("synth", "steady", "--free", "--age", "3", "--cycles", "3", "-o", str(seq))
    tifish("info", str(seq))
    centreline_picture(seq, out_dir / "centreline.png")
    from tifish.cli import main as cli_main  # noqa: F401 - the commands below exist once built

    results = out_dir / "results.h5"
    tifish("simulate", str(seq), "--preset", "ci", "-o", str(results))
    tifish("info", str(results))
    tifish("plot", str(results), "-o", str(out_dir / "figures"))


if __name__ == "__main__":
    main(*sys.argv[1:])
