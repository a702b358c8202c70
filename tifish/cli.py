"""The `tifish` command: parse, call one library function, print, exit.

Exit status: 0 success, 1 a validation or batch that ran but did not pass, 2 bad input (one
line on stderr naming the file, the path inside it and the problem; never a traceback).
"""
from __future__ import annotations

import json
import logging
import sys

import click

from tifish import cli_tracking
from tifish.errors import InputError
from tifish.run.runtime import ARCHS


class _Group(click.Group):
    """Turns InputError anywhere below into one line and exit status 2."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except InputError as err:
            click.echo(f"tifish: {err}", err=True)
            sys.exit(2)


def _show_debug_log(ctx, param, value) -> None:  # noqa: ARG001 - click callback signature
    if value:
        logging.basicConfig(level=logging.DEBUG, stream=sys.stderr, format="%(name)s: %(message)s")


def _device_options(default_arch: str | None):
    """--arch, --precision and --verbose, the same for every command that runs kernels."""
    def add(f):
        f = click.option("--verbose", is_flag=True, expose_value=False, callback=_show_debug_log,
                         help="Also show Taichi's start-up messages and the device probes.")(f)
        f = click.option("--precision", type=click.Choice(["f32", "f64"]), default=None,
                         help="Default: f64 on the CPU, f32 on a GPU.")(f)
        return click.option("--arch", type=click.Choice(ARCHS), default=default_arch,
                            show_default=default_arch is not None,
                            help="auto never picks a software Vulkan device; vulkan runs on one."
                            + ("" if default_arch else " Default: each case's own (auto)."))(f)
    return add


@click.group(cls=_Group)
@click.version_option(package_name="tifish")
def main() -> None:
    """tifish: bending moments of swimming fish larvae from their kinematics."""


@main.command()
@click.argument("file", type=click.Path())
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def info(file: str, as_json: bool) -> None:
    """Summarise a tifish file (sequence, forces or results)."""
    from tifish.io.info import describe, format_summary

    summary = describe(file)
    click.echo(json.dumps(summary) if as_json else format_summary(summary))


@main.command()
@click.argument("case")
@click.option("--preset", type=click.Choice(["quick", "full", "fine"]), default="quick", show_default=True,
              help="fine: a case's finer reference run, where it has one (amr-sphere).")
@click.option("--json", "as_json", is_flag=True, help="Print exactly one JSON object.")
@_device_options(None)
def validate(case: str, preset: str, as_json: bool, arch: str | None, precision: str | None) -> None:
    """Run a validation case (`tifish validate list` lists them)."""
    from tifish.validate import available, run_case

    if case == "list":
        click.echo("\n".join(available()))
        return
    if case not in available():
        click.echo(f"tifish: validate: unknown case {case!r}; known: {', '.join(available())}", err=True)
        sys.exit(2)
    try:
        out = run_case(case, preset, arch=arch, precision=precision)
    except InputError:
        raise
    except Exception as err:  # noqa: BLE001 - SPEC.md 9: exit 2 on error, with a reason
        if as_json:
            click.echo(json.dumps({"case": case, "preset": preset, "error": f"{type(err).__name__}: {err}",
                                   "passed": False}))
        click.echo(f"tifish: validate {case}: {type(err).__name__}: {err}", err=True)
        sys.exit(2)
    if as_json:
        click.echo(json.dumps(out))
    else:
        click.echo(f"{case} ({preset}): {'PASSED' if out['passed'] else 'FAILED'} in {out['wall_s']:.1f} s")
        for key, value in out["metrics"].items():
            ref = out["reference"].get(key, "")
            click.echo(f"  {key:28s} {value!s:>24}   {ref}")
    sys.exit(0 if out["passed"] else 1)


@main.command()
@click.argument("name", required=False, default="all")
@click.option("--quick", is_flag=True, help="Smaller sizes, for a smoke run.")
@click.option("--json", "as_json", is_flag=True, help="Print exactly one JSON object.")
@_device_options(None)
def bench(name: str, quick: bool, as_json: bool, arch: str | None, precision: str | None) -> None:
    """Run benchmarks (flow, beam, ...); ratios and per-cell costs, medians of repeats."""
    from tifish.bench import available, run_bench

    names = available() if name == "all" else [name]
    unknown = [n for n in names if n not in available()]
    if unknown:
        click.echo(f"tifish: bench: unknown {unknown[0]!r}; known: {', '.join(available())}", err=True)
        sys.exit(2)
    out = {n: run_bench(n, quick=quick, arch=arch, precision=precision) for n in names}
    if len(names) == 1:
        out = out[names[0]]
    click.echo(json.dumps(out, indent=None if as_json else 2))


@main.group()
def synth() -> None:
    """Synthetic swimming sequences (seq.h5)."""


def _wave_options(f):
    for opt in reversed([
        click.option("--age", "age_dpf", type=float, default=3.0, show_default=True, help="Age, days post fertilisation."),
        click.option("--fps", type=float, default=2000.0, show_default=True, help="Frames per second."),
        click.option("--amplitude", type=float, default=6.0, show_default=True, help="Peak curvature κℓ of the wave."),
        click.option("--wave-speed", type=float, default=3.3, show_default=True, help="Curvature wave speed, ℓ per tail beat."),
        click.option("--onset", type=float, default=0.25, show_default=True, help="s/ℓ where the wave starts."),
        click.option("--peak", type=float, default=0.8, show_default=True, help="s/ℓ of the peak amplitude."),
        click.option("--heading", type=float, default=0.0, show_default=True, help="Direction of travel, rad from +x."),
        click.option("--stations", type=int, default=101, show_default=True, help="Arc-length stations."),
        click.option("-o", "--output", required=True, type=click.Path(), help="Output seq.h5."),
    ]):
        f = opt(f)
    return f


def _write(seq, output: str) -> None:
    from tifish.io.sequence import write_sequence

    write_sequence(output, seq)
    click.echo(f"wrote {output}: {len(seq.time)} frames, {seq.duration * 1e3:.1f} ms")


@synth.command("steady")
@_wave_options
@click.option("--frequency", type=float, default=50.0, show_default=True, help="Tail-beat frequency, Hz.")
@click.option("--cycles", type=float, default=3.0, show_default=True, help="Number of tail beats.")
@click.option("--speed", type=float, default=8.0, show_default=True, help="Final centre-of-mass speed, ℓ/s.")
@click.option("--ramp-cycles", type=float, default=1.0, show_default=True, help="Tail beats of ramp-up from rest.")
@click.option("--free", is_flag=True, help="Swim freely (flow simulation): the fluid forces move the body, "
              "--speed is ignored. Without it the centre of mass follows a prescribed straight path.")
@click.option("--preset", default="ci", show_default=True, help="With --free: the simulate preset.")
@click.option("--arch", type=click.Choice(ARCHS), default="auto", show_default=True,
              help="With --free: where the flow runs.")
def synth_steady(output: str, free: bool, preset: str, arch: str, **options) -> None:
    """Steady swimming: a travelling curvature wave with inertial recoil."""
    from tifish.synth.steady import steady_swimmer

    if not free:
        _write(steady_swimmer(**options), output)
        return
    from tifish.synth.free_steady import free_steady_swimmer

    _write(free_steady_swimmer(preset=preset, arch=arch, quiet=False, **options), output)


@synth.command("faststart")
@_wave_options
@click.option("--bend-amplitude", type=float, default=5.0, show_default=True, help="Stage-1 C-bend curvature κℓ.")
@click.option("--bend-duration", type=float, default=0.006, show_default=True, help="Stage-1 duration, s.")
@click.option("--frequency", type=float, default=70.0, show_default=True, help="Tail-beat frequency after the bend, Hz.")
@click.option("--beats", type=float, default=3.0, show_default=True, help="Tail beats after the bend.")
@click.option("--speed", type=float, default=15.0, show_default=True, help="Final centre-of-mass speed, ℓ/s.")
def synth_faststart(output: str, **options) -> None:
    """Fast start: C-bend, counter-bend, then tail beats."""
    from tifish.synth.faststart import fast_start

    _write(fast_start(**options), output)


@main.command()
@click.argument("sequence", type=click.Path())
@click.option("--forces", "forces", required=True, type=click.Path(), help="forces.h5 (SPEC.md section 3).")
@click.option("-o", "--output", required=True, type=click.Path(), help="Output results.h5.")
@click.option("--method", type=click.Choice(["linear", "lm"]), default="linear", show_default=True,
              help="Direct least squares or Levenberg-Marquardt (same answer).")
def dynamics(sequence: str, forces: str, output: str, method: str) -> None:
    """Beam loads (N, Q, M) and power from a sequence and a fluid load from any solver."""
    from tifish.beam.dynamics import run_dynamics

    run_dynamics(sequence, forces, output, method=method)
    click.echo(f"wrote {output}")


def _dry_run(sequence, preset, arch, precision, config_path, free=False) -> None:
    from tifish.run.dry_run import dry_run

    d = dry_run(sequence, preset, arch, config_path,
                {"precision": precision} if precision else None, free=free)
    for l, (n, h) in enumerate(zip(d["cells_per_level"], d["cell_size_per_level"])):
        click.echo(f"level {l}: {n} active cells of {h * 1e6:.1f} µm")
    if "rebuild_s" in d:
        share = d["regrid_per_step_s"] / (d["step_s"] + d["regrid_per_step_s"])
        click.echo(f"regrid: a plan {d['plan_s']:.3g} s every {d['regrid_every']} steps, a "
                   f"rebuild {d['rebuild_s']:.3g} s at most every third: about "
                   f"{100 * share:.0f} % of the time")
    click.echo(f"{d['active_cells']} cells, {d['memory_bytes'] / 2**20:.0f} MiB of flow arrays; "
               f"dt {d['dt'] * 1e6:.3g} µs{' (fixed)' if d['fixed_dt'] else ' (at rest)'}, "
               f"{d['steps']} steps; {d['step_s']:.3g} s per step on {d['arch']}: about "
               f"{d['estimated_wall_s'] / 3600:.2f} h for the sequence")


@main.command()
@click.argument("sequence", type=click.Path())
@click.option("-o", "--output", type=click.Path(), default=None,
              help="Output results.h5 (default: <sequence>.results.h5 beside the input).")
@click.option("--preset", default="ci", show_default=True,
              help="ci | coarse | medium | refined | paper.")
@_device_options("auto")
@click.option("--config", "config_path", type=click.Path(), default=None, help="TOML overriding preset fields.")
@click.option("--resume", is_flag=True,
              help="Continue from the checkpoint beside the output (none: start from the beginning).")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--rerun", "rerun_mode", type=click.Choice(["spawn", "save", "connect", "serve"]), default=None,
              help="Live or saved rerun view.")
@click.option("--rerun-target", default=None, help="File (.rrd) for save, URL for connect.")
@click.option("--show-points", is_flag=True, help="Also stream the Lagrangian points.")
@click.option("--free", is_flag=True, help="Free swimming: the fluid forces move the body; "
              "the swum motion is written as a new seq.h5.")
@click.option("--swum", "swum_path", type=click.Path(), default=None,
              help="With --free: the swum seq.h5 (default: <results name>.free.h5).")
@click.option("--six-dof", is_flag=True, help="With --free: all six degrees of freedom (default planar x, y, yaw).")
@click.option("--dry-run", is_flag=True, help="Build the grids, time a few steps and estimate the run; "
              "write nothing.")
@click.option("--flow-every", type=click.IntRange(min=1), default=None, metavar="K",
              help="Write the flow (all levels) every K-th output frame as VTKHDF files for "
              "ParaView 5.12+, in <name>.flow/ beside the results.")
def simulate(sequence, output, preset, arch, precision, config_path, resume, quiet, rerun_mode,
             rerun_target, show_points, free, swum_path, six_dof, dry_run, flow_every) -> None:
    """Kinematics to bending moments: flow, skin stress, beam, power -> results.h5."""
    from tifish.run.loop import FlowDiverged
    from tifish.run.simulate import simulate as run

    if dry_run:
        _dry_run(sequence, preset, arch, precision, config_path, free=free)
        return

    rerun = None if rerun_mode is None else (rerun_mode, rerun_target)
    if rerun_mode == "save" and not rerun_target:
        raise InputError("--rerun save", "", "needs --rerun-target FILE.rrd")
    overrides = {"precision": precision} if precision else None
    try:
        out = run(sequence, output, preset=preset, arch=arch, config_path=config_path, resume=resume,
                  quiet=quiet, rerun=rerun, overrides=overrides, show_points=show_points,
                  notice=lambda line: click.echo(f"tifish: {line}", err=True),
                  free=free, swum_path=swum_path, six_dof=six_dof, flow_every=flow_every)
    except KeyboardInterrupt:
        click.echo("tifish: interrupted; checkpoint written, continue with --resume", err=True)
        sys.exit(130)
    except FlowDiverged as err:
        click.echo(f"tifish: simulate {sequence}: {err}", err=True)
        sys.exit(1)
    if out["status"] == "already done":
        click.echo(f"{out['output']} already holds the results of this run (same sequence and "
                   "configuration); nothing to do")
        return
    click.echo(f"wrote {out['output']}: {out['frames']} frames, {out['steps']} steps, "
               f"{out['cells']} cells, {out['wall_s']:.1f} s on {out['arch']}")
    if "regrid_s" in out:
        share = out["regrid_s"] / max(out["wall_s"], 1e-9)
        click.echo(f"regridding: {out['regrids']} rebuilds, {out['regrid_s']:.1f} s "
                   f"({100 * share:.1f} % of the wall time)")
    if "swum" in out:
        click.echo(f"wrote {out['swum']}: the swum motion (seq.h5)")
    if "flow" in out:
        click.echo(f"wrote {out['flow']}: flow snapshots (VTKHDF, ParaView 5.12+)")


@main.command()
@click.argument("results", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(), help="Output folder.")
@click.option("--effort", type=click.Choice(["M/T", "M/T^2"]), default="M/T", show_default=True,
              help="Swimming-effort formula.")
@click.option("--merge-gap-ms", type=float, default=0.5, show_default=True,
              help="Zero crossings closer than this are one (noise chatter).")
@click.option("--min-duration-ms", type=float, default=2.5, show_default=True, help="Shortest valid half-beat.")
@click.option("--min-amplitude", type=float, default=0.05, show_default=True,
              help="Smallest half-beat amplitude, fraction of the sequence's peak.")
@click.option("--min-crossings", type=int, default=4, show_default=True)
@click.option("--n-boot", type=int, default=1000, show_default=True, help="Bootstrap resamples for c's interval.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--water-density", type=float, default=1000.0, show_default=True, help="kg/m³, for C_d.")
@click.option("--periodicity-threshold", type=float, default=35.0, show_default=True)
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
def analyze(results, out_dir, effort, merge_gap_ms, min_duration_ms, min_amplitude, min_crossings, n_boot,
            seed, water_density, periodicity_threshold, no_figures) -> None:
    """Half-beats, effort and vigour, GLMs, patterns, figures and report of a study.

    Exit 0 when every file was analysed, 1 when some were skipped (named on stderr)."""
    from tifish.analysis.study import exit_status, run_analysis

    summary = run_analysis(list(results), out_dir, effort=effort, merge_gap=merge_gap_ms * 1e-3,
                           min_duration=min_duration_ms * 1e-3, min_amplitude_fraction=min_amplitude,
                           min_crossings=min_crossings, n_boot=n_boot, seed=seed,
                           water_density=water_density, periodicity_threshold=periodicity_threshold,
                           figures=not no_figures)
    for skipped in summary.get("skipped", []):
        click.echo(f"tifish: analyze: skipped {skipped['file']}: {skipped['reason']}", err=True)
    click.echo(f"wrote {out_dir}: {summary.get('counts', {})}")
    sys.exit(exit_status(summary))


@main.command()
@click.argument("results", type=click.Path())
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(), help="Folder for the PNGs.")
def plot(results, out_dir) -> None:
    """Heat maps of curvature, M and power over s/ℓ and time (paper Fig 2 style), and the
    refinement levels on the mid-plane of the last flow snapshot (--flow-every); RESULTS may
    also be one flow snapshot (.vtkhdf)."""
    from tifish.viz.plots import plot_results

    for path in plot_results(results, out_dir):
        click.echo(f"wrote {path}")


@main.command()
@click.argument("results", type=click.Path())
@click.option("--rerun", "rerun_mode", type=click.Choice(["spawn", "save", "connect", "serve"]), default="spawn",
              show_default=True)
@click.option("--rerun-target", default=None, help="File (.rrd) for save, URL for connect.")
def view(results, rerun_mode, rerun_target) -> None:
    """Replay a results file in rerun (body coloured by M, time series)."""
    from tifish.viz.stream import replay

    replay(results, rerun_mode, rerun_target)


@main.command()
@click.argument("sequences", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(), help="Folder for <name>.results.h5.")
@click.option("--preset", default="ci", show_default=True)
@click.option("--config", "config_path", type=click.Path(), default=None, help="TOML overriding preset fields.")
@click.option("--workers", type=int, default=None, help="LocalCluster worker processes (default: cores).")
@click.option("--scheduler", default=None, help="Address of a running Dask scheduler (tcp://host:port).")
@click.option("--gpus-per-task", type=int, default=0, show_default=True, help="Dask resource GPU per task.")
@click.option("--retries", type=int, default=1, show_default=True, help="Retries of a failed (non-input) task.")
@click.option("--analyze", is_flag=True, help="Run `tifish analyze` over the results into OUTDIR/report/.")
@click.option("--json", "as_json", is_flag=True, help="Print the final report as one JSON object.")
def batch(sequences, out_dir, preset, config_path, workers, scheduler, gpus_per_task, retries, analyze,
          as_json) -> None:
    """A study: every sequence one Dask task running simulate; skips finished ones.

    Exit 0 when all are done (or skipped), 1 when any failed."""
    from tifish.batch import run_batch

    report = run_batch(list(sequences), out_dir, preset=preset, workers=workers, scheduler=scheduler,
                       gpus_per_task=gpus_per_task, retries=retries, analyze=analyze,
                       config_path=config_path, quiet=as_json)
    if as_json:
        click.echo(json.dumps(report.to_dict()))
    sys.exit(report.exit_status)


@synth.command("study")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(), help="Folder for the results files.")
@click.option("--sequences", type=int, default=40, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--noise", type=float, default=0.02, show_default=True, help="Relative noise on M.")
@click.option("--periodic", type=int, default=2, show_default=True, help="Sequences with a periodic stretch.")
def synth_study_cmd(out_dir, sequences, seed, noise, periodic) -> None:
    """Synthetic results files with planted half-beats, c and power exponent (tests the analysis)."""
    from tifish.analysis.synthetic import synth_study

    for planted in synth_study(out_dir, n_sequences=sequences, seed=seed, noise=noise, n_periodic=periodic):
        click.echo(planted.path)


# Commands for tracked data (import, track, render, cameras) live in their own module.
for _command in cli_tracking.COMMANDS:
    main.add_command(_command)

if __name__ == "__main__":
    main()
