"""``kneeopt markers FILE``: what a C3D or TRC marker file holds (labels, frames, rate, gaps)."""

from __future__ import annotations

import argparse
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser(
        "markers",
        help="list the labels, frames, rate and gaps of a C3D or TRC marker file",
        description="Read a motion-capture marker file (C3D through ezc3d, or TRC) and print its labels, frame "
        "count, rate and every gap (frames where a marker is missing). With --marker-set, also list the set's markers "
        "and landmarks the file lacks and the frames in which a segment holds too few of its markers to be placed "
        "(they are reported, never guessed). A file whose markers span less or more in a frame than a body, with "
        "the unit it declares, is refused.",
    )
    p.add_argument("file", help="marker file (.c3d or .trc)")
    p.add_argument("--marker-set", metavar="TOML", help="marker set file: which markers sit on which link")
    p.add_argument("--max-gaps", type=int, default=40, help="gaps listed before the rest are counted (default 40)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..io.markers import read_markers
    from ..kinds.markers.checks import check_trial_span

    trial = read_markers(args.file)
    check_trial_span(trial)
    ms = None
    if args.marker_set:
        from ..kinds.markers.markerset import read_marker_set

        ms = read_marker_set(args.marker_set)
    for line in trial.summary_lines(max_gaps=max(0, args.max_gaps)):
        print(line)
    if trial.n_frames == 0:
        print("  the file holds zero frames: nothing to fit or calibrate on")
    if ms is not None:
        missing = [m.name for m in ms.markers if m.name not in trial.labels]
        if missing:
            print(f"  marker set markers absent from the file: {', '.join(missing)}")
        absent = [f"{role} ({lb})" for role, labels in ms.landmarks.items() for lb in labels
                  if lb not in trial.labels]
        if absent:
            print(f"  landmarks of the marker set absent from the file (a static trial must hold them): "
                  f"{', '.join(absent)}")
        short = trial.shortages(ms.segments(), needed=ms.min_markers)
        per = ms.min_markers_text()
        print(f"  frames with too few markers on a segment ({per}): {len({s.frame for s in short})}")
        for s in short[:max(0, args.max_gaps)]:
            shown = ", ".join(s.visible) or "none"
            print(f"    frame {s.frame + trial.first_frame}: {s.segment} has {len(s.visible)} of {s.needed} needed "
                  f"(visible: {shown})")
        if len(short) > args.max_gaps:
            print(f"    ... and {len(short) - args.max_gaps} more")
    return 0
