"""`make demo-real`: two real DeepLabCut bouts through import -> simulate -> plot.

1. `tifish import dlc` of demos/real/bout_a.csv and bout_b.csv (648 frames/s, 14 spine
   keypoints, 25.2 µm per pixel) with --bouts, into OUT/a and OUT/b (bout_000.h5, bouts.csv);
2. `tifish simulate --preset ci --config demos/real/demo.toml` (its first 50 ms) and
   `tifish plot` on the first bout of each (pass `a` or `b` as a second argument to run only
   that one).
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SPINE = "Head,BF,SB,T1,T2,T3,T4,T5,T6,T7,T8,T9,T10,ET"
# The recording's own configuration (data/samples/jsons/BaseConfig.json, video_parameters):
# pixel_scale_factor × dish_diameter_m / pixel_diameter, as its code computes the scale.
SCALE = 1.825 * 0.02 / 1450
FPS = 648.0


def tifish(*args: str) -> None:
    print("$ tifish " + " ".join(args), flush=True)
    subprocess.run([sys.executable, "-m", "tifish.cli", *args], check=True)


def main(out: str = "demos/out/real", only: str | None = None) -> None:
    out_dir = Path(out)
    for name in ("a", "b") if only is None else (only,):
        folder = out_dir / name
        tifish("import", "dlc", str(HERE / f"bout_{name}.csv"), "--fps", str(FPS), "--spine", SPINE,
               "--scale", f"{SCALE:.6g}", "--age", "5", "--bouts", "-o", str(folder))
        seq = folder / "bout_000.h5"
        tifish("info", str(seq))
        results = folder / "results.h5"
        tifish("simulate", str(seq), "--preset", "ci", "--config", str(HERE / "demo.toml"), "--quiet",
               "-o", str(results))
        tifish("plot", str(results), "-o", str(folder / "figures"))


if __name__ == "__main__":
    main(*sys.argv[1:])
