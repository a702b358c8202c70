"""`tifish simulate`: every input problem is one line and exit 2 before any work starts."""
import os
import subprocess
import sys

import pytest

from tifish.errors import InputError
from tifish.io.sequence import write_sequence
from tifish.run.simulate import prepare


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "tifish.cli", "simulate", *args], capture_output=True, text=True)


@pytest.fixture
def seq_file(tmp_path, sequence):
    p = tmp_path / "seq.h5"
    write_sequence(p, sequence)
    return p


def test_refined_presets_are_accepted_and_bad_levels_refused(seq_file, tmp_path):
    from tifish.run.simulate import simulate

    _, cfg, _ = prepare(seq_file, None, "paper", None, None)
    assert cfg.levels == 4 and cfg.refine_ratio == 4 and cfg.finest_cell == 15.1e-6
    with pytest.raises(InputError, match="refine_ratio"):
        prepare(seq_file, None, "ci", None, {"refine_ratio": 3, "levels": 2})
    with pytest.raises(InputError, match="levels"):
        prepare(seq_file, None, "ci", None, {"levels": 0})
    # free swimming on a hierarchy fixed in time cannot cover a path not known in advance:
    # refused before any work
    with pytest.raises(InputError, match="fixed in time"):
        simulate(seq_file, tmp_path / "r.h5", preset="refined", free=True, quiet=True,
                 overrides={"vorticity_thresholds": []})
    assert not (tmp_path / "r.h5").exists()


def test_unknown_preset(seq_file):
    out = _cli(str(seq_file), "--preset", "nonsense", "--quiet")
    assert out.returncode == 2 and "nonsense" in out.stderr and "Traceback" not in out.stderr


def test_bad_sequence_and_unwritable_output_leave_old_results(tmp_path, seq_file):
    old = tmp_path / "old.results.h5"
    old.write_bytes(b"earlier results")
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    out = _cli(str(bad), "-o", str(old), "--quiet")
    assert out.returncode == 2 and "bad.h5" in out.stderr
    assert old.read_bytes() == b"earlier results"
    out = _cli(str(seq_file), "-o", str(tmp_path / "missing" / "r.h5"), "--quiet")
    assert out.returncode == 2 and "does not exist" in out.stderr
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    try:
        if not os.access(ro, os.W_OK):  # root ignores permissions
            out = _cli(str(seq_file), "-o", str(ro / "r.h5"), "--quiet")
            assert out.returncode == 2 and "not writable" in out.stderr
    finally:
        os.chmod(ro, 0o700)


def test_config_file_errors(tmp_path, seq_file):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[simulation]\nfinest_cel = 1e-4\n")
    with pytest.raises(InputError, match="finest_cel"):
        prepare(seq_file, None, "ci", cfg, None)
    cfg.write_text("[simulation\n")
    with pytest.raises(InputError, match="TOML"):
        prepare(seq_file, None, "ci", cfg, None)
    cfg.write_text("[simulation]\noutput_interval = 'soon'\n")
    with pytest.raises(InputError, match="number"):
        prepare(seq_file, None, "ci", cfg, None)
    cfg.write_text("[simulation]\nduration = 1.0\n")
    with pytest.raises(InputError, match="duration"):
        prepare(seq_file, None, "ci", cfg, None)
