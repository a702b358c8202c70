"""`tifish import`, `track`, `render` and `cameras`: the commands for tracked data (pose
tracks from other trackers, multi-camera video, its calibration), registered on the `tifish`
group by `tifish.cli` (same rules: parse, one library call, message)."""
from __future__ import annotations

import click

from tifish.errors import InputError


def _frames(value: str | None):
    if value is None:
        return None
    try:
        a, b = value.split(":")
        return (int(a) if a else None, int(b) if b else None)
    except ValueError:
        raise InputError("--frames", "", f"expected A:B (frame numbers, either may be empty), got {value!r}") from None


@click.command("import")
@click.argument("kind", type=click.Choice(["dlc", "sleap", "angles"]))
@click.argument("file", type=click.Path())
@click.option("--fps", type=float, default=None, help="Frames per second of the video (required).")
@click.option("--spine", default=None, help="dlc, sleap: keypoints along the spine in order, snout first (Head,...,Tail).")
@click.option("--min-likelihood", type=float, default=0.5, show_default=True, help="dlc, sleap: drop points below.")
@click.option("--track", "track_index", type=int, default=0, show_default=True, help="sleap: track number.")
@click.option("--head-length", type=float, default=None, help="angles: head point to first tail point, m.")
@click.option("--segment-length", type=float, default=None, help="angles: length of each tail segment, m.")
@click.option("--scale", type=float, default=None, help="Metres per pixel (angles: per table unit; default mm).")
@click.option("--length", type=float, default=None, help="Body length, m (the scale then follows from the spine).")
@click.option("--age", "age_dpf", type=float, default=None, help="Age, dpf (metadata; morphology is scaled to the length).")
@click.option("--frames", "frames", default=None, help="A:B, the rows of the file to use (Python slice).")
@click.option("--bouts", is_flag=True, help="Split into swim bouts: -o is then a folder (bout_NNN.h5, bouts.csv).")
@click.option("--max-gap", type=float, default=0.02, show_default=True, help="Longest gap bridged, s.")
@click.option("--smooth", type=float, default=None,
              help="Temporal smoothing bandwidth, s (default: keeps 99.7 % of the fastest tail beat).")
@click.option("-o", "--output", required=True, type=click.Path(), help="Output seq.h5 (a folder with --bouts).")
def import_(kind, file, fps, spine, min_likelihood, track_index, head_length, segment_length, scale, length,
            age_dpf, frames, bouts, max_gap, smooth, output) -> None:
    """Pose tracks from DeepLabCut, SLEAP or a tail-angle table -> seq.h5 (planar, z = 0)."""
    from tifish.pose.convert import import_file

    summary = import_file(kind, file, output, fps=fps, spine=spine, min_likelihood=min_likelihood,
                          track=track_index, head_length=head_length, segment_length=segment_length,
                          scale=scale, length=length, age_dpf=age_dpf, frames=_frames(frames), bouts=bouts,
                          max_gap=max_gap, smooth=smooth)
    for bout in summary["bouts"]:
        hz = bout["tail_beat_hz"]
        click.echo(f"wrote {bout['file']}: frames {bout['start_frame']}+{bout['frames']}, "
                   f"{bout['duration_s'] * 1e3:.1f} ms" + (f", tail beat {hz:.1f} Hz" if bouts else ""))
    c = summary["counts"]
    click.echo(f"length {summary['length'] * 1e3:.2f} mm; points dropped: {c['low_likelihood']} low likelihood, "
               f"{c['outside_image']} outside, {c['off_body']} off body, {c['rejected_far_from_curve']} off the "
               f"curve; frames bridged {c['frames_bridged']}, dropped {c['frames_dropped']}")


@click.command()
@click.argument("sequence", type=click.Path())
@click.option("--cameras", required=True, type=click.Path(), help="Calibration JSON.")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(), help="Folder for the videos.")
@click.option("--format", "video_format", type=click.Choice(["avi", "png"]), default="avi", show_default=True)
def render(sequence, cameras, out_dir, video_format) -> None:
    """Synthetic multi-camera video of the body model."""
    from tifish.track.render import render_videos

    render_videos(sequence, cameras, out_dir, video_format=video_format)
    click.echo(f"wrote {out_dir}")


@click.command()
@click.argument("videos", type=click.Path())
@click.option("--cameras", required=True, type=click.Path(), help="Calibration JSON.")
@click.option("--age", "age_dpf", type=float, default=3.0, show_default=True)
@click.option("--morphology", "morphology_path", type=click.Path(), default=None,
              help="HDF5 with /morphology and attr length (e.g. a seq.h5).")
@click.option("--fps", type=float, default=None, help="Frame rate when the videos do not carry it.")
@click.option("--smooth", type=int, default=0, show_default=True, help="Savitzky-Golay window, frames.")
@click.option("-o", "--output", required=True, type=click.Path(), help="Output seq.h5.")
def track(videos, cameras, age_dpf, morphology_path, fps, smooth, output) -> None:
    """Fit the body model to multi-camera video -> seq.h5."""
    from tifish.track.pipeline import track_videos

    out = track_videos(videos, cameras, output, age_dpf=age_dpf, morphology_path=morphology_path,
                       fps=fps, smooth=smooth)
    click.echo(f"wrote {output}: {out.get('frames')} frames at {out.get('frames_per_s', 0):.1f} frames/s")


@click.command()
@click.option("-o", "--output", required=True, type=click.Path(), help="Calibration JSON to write.")
@click.option("--image-size", type=int, default=1024, show_default=True, help="Square image size, pixels.")
@click.option("--field-of-view", type=float, default=12e-3, show_default=True, help="Field of view, m.")
def cameras(output, image_size, field_of_view) -> None:
    """Write a paper-like three-camera calibration (roughly orthogonal views)."""
    from tifish.track.cameras import three_camera_setup

    three_camera_setup(output, image_size=(image_size, image_size), field_of_view=field_of_view)
    click.echo(f"wrote {output}")


COMMANDS = (import_, render, track, cameras)
