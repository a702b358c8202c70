"""`tifish simulate` end to end on a tiny configuration: results, resume after kill -9 (at
several moments, once and twice), resume errors, rerun."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tifish.io.checkpoint import checkpoint_path, load_checkpoint, save_checkpoint
from tifish.io.results import read_results
from tifish.io.sequence import write_sequence

TINY = """[simulation]
cells_per_length = 10
margin = 0.3
duration = 0.004
output_interval = 0.0005
checkpoint_every = 0.0
"""


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    from tifish.synth.steady import steady_swimmer

    d = tmp_path_factory.mktemp("sim")
    seq = d / "seq.h5"
    write_sequence(seq, steady_swimmer(cycles=0.5, stations=41))
    cfg = d / "tiny.toml"
    cfg.write_text(TINY)
    return d, seq, cfg


def _run(seq, out, cfg, *extra, wait=True, kill_at=None):
    """`tifish simulate` in a subprocess; ``kill_at=(moment, n)`` makes it SIGKILL itself
    right after its n-th checkpoint ("after") or halfway through writing it ("during")."""
    head = ["-m", "tifish.cli"] if kill_at is None else ["-c", KILLER, kill_at[0], str(kill_at[1])]
    cmd = [sys.executable, *head, "simulate", str(seq), "-o", str(out), "--config", str(cfg),
           "--arch", "cpu", "--quiet", *extra]
    if not wait:
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=900)


@pytest.fixture(scope="module")
def clean_run(setup):
    d, seq, cfg = setup
    out = d / "clean.results.h5"
    proc = _run(seq, out, cfg, "--rerun", "save", "--rerun-target", str(d / "run.rrd"))
    assert proc.returncode == 0, proc.stderr
    return read_results(out), d / "run.rrd"


def test_results_hold_every_group_and_consistent_forces(clean_run):
    res, _ = clean_run
    assert {"kinematics", "fluid", "beam", "power", "grid"} <= set(res.groups)
    assert len(res["time"]) == 9
    np.testing.assert_allclose(np.diff(res["time"]), 5e-4, rtol=1e-12)
    # The distribution integrates back to the summed face forces (issue 5).
    R_total = res["fluid/total_force"]
    # Head z is world z for this swimmer: the planar f(s) carries the x, y part of the total.
    np.testing.assert_allclose(R_total[:, :2], res["fluid/skin_total_force"][:, :2], rtol=1e-10, atol=1e-14)
    f = res["fluid/force"]
    # The load on the body: traction, momentum flux and the fluid layer's momentum rate.
    parts = (res["fluid/pressure_force"] + res["fluid/viscous_force"] + res["fluid/flux_force"]
             + res["fluid/layer_force"])
    np.testing.assert_allclose(parts, f, rtol=1e-12, atol=1e-18)
    assert np.abs(res["fluid/layer_force"]).max() > 0.01 * np.abs(f).max()
    assert np.all(np.isfinite(res["beam/M"])) and np.abs(res["beam/M"][-1]).max() > 0
    # Free ends: M vanishes at snout and tail.
    assert np.abs(res["beam/M"][:, [0, -1]]).max() <= 1e-12 * np.abs(res["beam/M"]).max()
    assert res.attrs["preset"] == "ci" and "sha256:" in res.attrs["sequence"]


def test_rerun_recording_has_mesh_vorticity_and_forces_every_frame(clean_run):
    from tifish.viz.stream import rrd_entities

    res, rrd = clean_run
    rows = rrd_entities(str(rrd))
    n = len(res["time"])
    for entity in ("/body/skin", "/flow/vorticity", "/series/force/x", "/series/M_mid", "/body/fluid_force",
                   "/grid/extent"):
        assert rows.get(entity) == n, (entity, rows)


# A `tifish simulate` that SIGKILLs itself at a chosen checkpoint: argv[1:3] = moment, n.
KILLER = """
import io, os, signal, sys
import numpy as np
import tifish.io.checkpoint as checkpoint
from tifish.cli import main

moment, n = sys.argv[1], int(sys.argv[2])
del sys.argv[1:3]
save, savez, count = checkpoint.save_checkpoint, np.savez, [0]

def half_savez(fh, **payload):
    buf = io.BytesIO()
    savez(buf, **payload)
    fh.write(buf.getvalue()[: buf.tell() // 2])
    fh.flush()
    os.kill(os.getpid(), signal.SIGKILL)

def killing_save(path, arrays, meta):
    count[0] += 1
    if count[0] == n and moment == "during":
        np.savez = half_savez
    save(path, arrays, meta)
    if count[0] == n:
        os.kill(os.getpid(), signal.SIGKILL)

checkpoint.save_checkpoint = killing_save
main()
"""


def _partials(ckpt):
    return list(ckpt.parent.glob(f".{ckpt.name}.*.tmp"))


def _assert_same_results(path, clean) -> float:
    """Every dataset of results file ``path`` equals the uninterrupted run's to 1e-10 of its
    largest value; returns the largest relative difference."""
    back = read_results(path)
    assert sorted(back.keys()) == sorted(clean.keys())
    worst = 0.0
    for key in clean.keys():
        a, b = clean[key], back[key]
        assert a.shape == b.shape, key
        scale = float(np.max(np.abs(a))) if a.size else 0.0
        diff = float(np.max(np.abs(b - a))) if a.size else 0.0
        assert diff <= 1e-10 * scale, (key, diff, scale)
        worst = max(worst, diff / scale if scale else 0.0)
    return worst


def _resume_and_compare(seq, out, cfg, clean, steps_at_least=1):
    """Resume the run killed writing ``out`` from a checkpoint taken after a step; compare."""
    ckpt = checkpoint_path(out)
    assert ckpt.exists() and not out.exists()
    _, meta = load_checkpoint(ckpt)
    assert meta["steps"] >= steps_at_least and meta["next_output"] >= 2, meta
    again = _run(seq, out, cfg, "--resume")
    assert again.returncode == 0, again.stderr
    assert f"resuming at t = {meta['time'] * 1e3:.3f} ms, step {meta['steps']}" in again.stderr
    _assert_same_results(out, clean)
    assert not ckpt.exists() and not _partials(ckpt)
    return meta


def test_kill_9_after_the_first_checkpoint_and_resume(setup, clean_run):
    """kill -9 from outside as soon as a checkpoint is on disk. The first checkpoint comes
    after the first stepped output (with checkpoint_every = 0 the old code wrote one before
    any step, the only one this test used to resume from, so it never met dt_prev & co)."""
    d, seq, cfg = setup
    res, _ = clean_run
    out = d / "killed.results.h5"
    ckpt = checkpoint_path(out)
    proc = _run(seq, out, cfg, wait=False)
    deadline = time.time() + 600
    while time.time() < deadline and not ckpt.exists():
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    _resume_and_compare(seq, out, cfg, res)


@pytest.mark.slow
@pytest.mark.parametrize("moment, n", [("after", 1), ("after", 5), ("during", 4)])
def test_kill_at_a_checkpoint_and_resume(setup, clean_run, moment, n):
    """SIGKILL right after the first or a later checkpoint, or halfway through writing one
    (the previous checkpoint stays, a partial temporary file is left): the resumed run's
    results equal the uninterrupted run's."""
    d, seq, cfg = setup
    res, _ = clean_run
    out = d / f"killed-{moment}-{n}.results.h5"
    ckpt = checkpoint_path(out)
    proc = _run(seq, out, cfg, kill_at=(moment, n))
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    # One checkpoint per output after output 0: the n-th is at output n.
    _, meta = load_checkpoint(ckpt)
    assert meta["next_output"] == (n if moment == "after" else n - 1) + 1
    if moment == "during":
        assert [p.stat().st_size > 0 for p in _partials(ckpt)] == [True]
    _resume_and_compare(seq, out, cfg, res)


@pytest.mark.slow
def test_killed_twice_resume_of_a_resumed_run(setup, clean_run):
    d, seq, cfg = setup
    res, _ = clean_run
    out = d / "twice.results.h5"
    ckpt = checkpoint_path(out)
    assert _run(seq, out, cfg, kill_at=("after", 2)).returncode == -signal.SIGKILL
    _, first = load_checkpoint(ckpt)
    again = _run(seq, out, cfg, "--resume", kill_at=("after", 3))
    assert again.returncode == -signal.SIGKILL, again.stderr
    assert "resuming at" in again.stderr
    second = _resume_and_compare(seq, out, cfg, res, steps_at_least=first["steps"] + 1)
    assert second["next_output"] == first["next_output"] + 3


def _one_line_refusal(proc, *words):
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("tifish:")]
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and len(lines) == 1, proc.stderr
    for word in words:
        assert word in lines[0], lines[0]


def test_resume_refuses_a_checkpoint_of_another_run_in_one_line(setup, clean_run):
    from tifish import __version__
    from tifish.run.config import load_preset
    from tifish.io.digest import file_sha256
    from tifish.run.simulate import CHECKPOINT_FORMAT, run_key

    d, seq, cfg = setup
    out = d / "refused.results.h5"
    ckpt = checkpoint_path(out)
    key = run_key(file_sha256(seq), load_preset("ci", cfg))
    ours = {"key": key, "format": CHECKPOINT_FORMAT, "tifish_version": __version__, "precision": "f64"}
    ckpt.write_bytes(b"not a checkpoint")
    _one_line_refusal(_run(seq, out, cfg, "--resume"), str(ckpt), "corrupt checkpoint")
    save_checkpoint(ckpt, {}, ours | {"key": "0" * 64})
    _one_line_refusal(_run(seq, out, cfg, "--resume"), str(ckpt), "another sequence or configuration")
    save_checkpoint(ckpt, {}, ours | {"tifish_version": "0.0.1"})
    _one_line_refusal(_run(seq, out, cfg, "--resume"), str(ckpt), "tifish 0.0.1", f"this is tifish {__version__}")
    save_checkpoint(ckpt, {}, {"key": key})  # the format before issue 19
    _one_line_refusal(_run(seq, out, cfg, "--resume"), str(ckpt), "checkpoint format 1")
    # The right run and version, but entries that do not fit (checked against the built run).
    save_checkpoint(ckpt, {"s:solver.dt_prev": np.asarray(1e-5)}, ours)
    _one_line_refusal(_run(seq, out, cfg, "--resume"), str(ckpt), "does not fit this run", "lacks")
    assert not out.exists()


def test_resume_without_a_checkpoint(setup, clean_run):
    """No checkpoint: a finished output of the same run is left alone (exit 0); otherwise the
    run starts from the beginning with a one-line notice."""
    import shutil

    d, seq, cfg = setup
    done = d / "done.results.h5"
    shutil.copy(d / "clean.results.h5", done)
    before = done.stat().st_mtime_ns
    proc = _run(seq, done, cfg, "--resume")
    assert proc.returncode == 0 and "already holds the results of this run" in proc.stdout, proc.stderr
    assert done.stat().st_mtime_ns == before
    short = d / "short.toml"
    short.write_text(cfg.read_text().replace("duration = 0.004", "duration = 0.0005"))
    fresh = d / "fresh.results.h5"
    proc = _run(seq, fresh, short, "--resume")
    assert proc.returncode == 0, proc.stderr
    assert "no checkpoint to resume from; starting from the beginning" in proc.stderr
    np.testing.assert_allclose(read_results(fresh)["time"], [0.0, 5e-4], atol=1e-15)
