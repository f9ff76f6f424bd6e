"""``kneeopt show``: a mechanism in meshcat, still or animated along a motion."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from . import SubParsers

if TYPE_CHECKING:
    from ..viz.viewer import Viewer


def register(sub: SubParsers) -> None:
    p = sub.add_parser(
        "show",
        help="the mechanism in meshcat (a live server, or one self-contained HTML file)",
        description="Draw the mechanism in meshcat: bodies, named points, links, ligaments coloured by length "
        "change, the fixed and moving frames. With --motion, animate it along the motion (a kneeopt sweep CSV "
        "or any motion CSV). Without --html, serve it on meshcat's embedded server and print the URL.",
    )
    p.add_argument("urdf", help="mechanism file (URDF with kneeopt closures), or the output folder of a 'markers' "
                   "problem (the leg, its knee and the markers, animated over the trial)")
    p.add_argument("--motion", metavar="FILE", help="motion CSV to animate (poses T_fixed_moving, driver column)")
    p.add_argument("--target", metavar="FILE", help="motion CSV of target poses, drawn as ghost frames")
    p.add_argument("--html", metavar="OUT.html", help="write one self-contained HTML file instead of serving")
    p.add_argument("--no-solve", action="store_true",
                   help="place the moving body by the motion's poses instead of solving along its driver")
    p.add_argument("--screw-axes", action="store_true",
                   help="with --motion: screw axes between successive poses, the joint centre and the hodograph")
    p.add_argument("--paths", action="store_true", help="with --motion: paths of the moving body's points")
    p.add_argument("--workspace", action="store_true", help="with --motion: the frames of every pose")
    p.add_argument("--fps", type=float, default=None,
                   help="animation frames per second (default 30; a markers run: the trial's rate, real time)")
    p.add_argument("--every", type=int, default=1, metavar="N", help="a markers run: show every N-th frame")
    p.add_argument("--zmq-url", help="an existing meshcat server's zmq URL (default: start one)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address the started server binds (default 127.0.0.1, this machine only; 0.0.0.0: every "
                        "network interface)")
    p.add_argument("--no-wait", action="store_true", help="with the server: return at once instead of waiting")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..errors import DataError
    from ..kinematics.centre import joint_centre
    from ..model import load_mechanism
    from ..motion import Motion
    from ..viz.viewer import Style, Viewer

    if args.html is not None:
        from ..files import check_output_files

        check_output_files((args.html, "--html"), inputs=_inputs(args))
    if args.fps is not None and not (args.fps > 0 and args.fps < float("inf")):
        raise DataError(f"--fps must be a positive finite number of frames per second, got {args.fps:g}")
    if Path(args.urdf).is_dir():
        return _show_markers_run(args)
    if not Path(args.urdf).exists():
        raise DataError(f"{args.urdf}: not found; give a mechanism file or the output folder of a 'markers' run")
    if args.every != 1:
        raise DataError("--every is for the output folder of a 'markers' run")
    mech = load_mechanism(args.urdf)
    motion = Motion.from_csv(args.motion) if args.motion else None
    target = Motion.from_csv(args.target) if args.target else None
    if motion is None and (args.screw_axes or args.paths or args.workspace or target is not None):
        raise DataError("--screw-axes, --paths, --workspace and --target need --motion FILE")
    fps = 30.0 if args.fps is None else args.fps
    viewer = Viewer(mech, motion=motion, target=target, solve=not args.no_solve, style=replace(Style(), fps=fps))
    if args.paths:
        viewer.add_points_paths()
    if args.workspace and motion is not None:
        viewer.add_workspace_frames(motion)
    if args.screw_axes:
        centre = joint_centre(Motion(viewer.placements.reached, fixed_frame=mech.fixed_link,
                                     moving_frame=mech.moving_link))
        ax, c = centre.axes_fixed, centre.fixed
        keep = ax.defined
        viewer.add_screw_axes(ax.points[keep], ax.directions[keep], ax.angles[keep],
                              None if c.ill_conditioned else c.point)
        print(f"joint centre from {int(keep.sum())} screw axes: "
              f"({', '.join(f'{v * 1e3:.3f}' for v in c.point)}) mm in the {mech.fixed_link} frame, "
              f"g = {c.g * 1e3:.3g} mm (seed 000 Eq. 2.20)")
    return _output(viewer, args)


#: the files of a 'markers' run that ``kneeopt show`` reads (none may be replaced by ``--html``)
RUN_FILES = ("result.json", "leg.urdf", "configurations.csv", "markers.csv", "kneeopt-manifest.json")


def _inputs(args: argparse.Namespace) -> list[tuple[str | None, str]]:
    """The files ``kneeopt show`` reads, as ``(path, what)``: its ``--html`` may be none of them."""
    if Path(args.urdf).is_dir():
        return [(str(Path(args.urdf) / name), f"run folder's {name}") for name in RUN_FILES]
    return [(args.urdf, "mechanism"), (args.motion, "--motion"), (args.target, "--target")]


def _show_markers_run(args: argparse.Namespace) -> int:
    """``kneeopt show OUT_DIR`` of a 'markers' run: the leg, the knee and the markers over the trial."""
    from dataclasses import replace

    from ..errors import DataError
    from ..viz.markers_scene import LEG_STYLE, is_markers_run, markers_viewer, read_markers_run

    if not is_markers_run(args.urdf):
        raise DataError(f"{args.urdf}: a folder, but not the output of a 'markers' problem (no result.json of "
                        f"kind 'markers')")
    given = [f for f, v in (("--motion", args.motion), ("--target", args.target), ("--no-solve", args.no_solve),
                            ("--screw-axes", args.screw_axes), ("--paths", args.paths),
                            ("--workspace", args.workspace)) if v]
    if given:
        raise DataError(f"{', '.join(given)}: not for a markers run (its motion is the run's own)")
    if args.every < 1:
        raise DataError(f"--every must be a whole number >= 1, got {args.every}")
    run = read_markers_run(args.urdf)
    style = None if args.fps is None else replace(LEG_STYLE, fps=args.fps)
    return _output(markers_viewer(run, style, every=args.every), args)


def _output(viewer: Viewer, args: argparse.Namespace) -> int:
    """Print the viewer's notes, then write the HTML file or serve the scene."""
    for note in viewer.notes:
        print(note)
    if args.html is not None:
        from ..files import write_output_files

        path = write_output_files([(Path(args.html), viewer.static_html(), "--html")])[0]
        print(f"wrote {path}")
        return 0
    url = viewer.serve(zmq_url=args.zmq_url, host=args.host)
    print(f"meshcat: {url}")
    sys.stdout.flush()
    if not args.no_wait:
        print("serving; press Ctrl-C to stop")
        while True:  # pragma: no cover - interactive
            time.sleep(3600)
    return 0
