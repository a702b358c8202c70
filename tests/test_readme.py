"""The README's Python API snippets run as written, in order, and give consistent answers."""
import os
import re
import shutil
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _snippets() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Python API", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_python_api_snippets_run(tmp_path):
    import h5py

    blocks = _snippets()
    assert len(blocks) == 4
    (tmp_path / "demos").mkdir()
    shutil.copy(ROOT / "demos" / "steady_3dpf_free.h5", tmp_path / "demos")
    here = os.getcwd()
    os.chdir(tmp_path)
    scope: dict = {}
    try:
        for block in blocks:
            exec(compile(block, "README.md", "exec"), scope)  # noqa: S102 - the README's own code
    finally:
        os.chdir(here)
    # what the snippets read matches the files, read a second way (h5py, not xarray)
    with h5py.File(tmp_path / "results.h5") as f:
        np.testing.assert_array_equal(scope["M"].values, f["beam/M"][:])
        assert f["time"].shape[0] == scope["out"]["frames"] == 5  # 0 to 2 ms every 0.5 ms
    assert (tmp_path / "M.png").stat().st_size > 10_000
    with h5py.File(tmp_path / "dynamics.results.h5") as f:
        M = f["beam/M"][:]
    assert np.isfinite(M).all() and np.abs(M).max() > 0
    np.testing.assert_array_equal(scope["loads"]["M"].values, M)
