"""``kneeopt import-osim`` and ``kneeopt export``: OpenSim 4 models to and from mechanisms."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import DataError
from . import SubParsers


def register(sub: SubParsers) -> None:
    p = sub.add_parser(
        "import-osim",
        help="read a CustomJoint of an OpenSim model as a coupled mechanism",
        description="Read the CustomJoint NAME of an OpenSim 4 model (.osim XML; OpenSim is not needed) as a "
        "mechanism: each transform axis a joint, tied to the joint's coordinate by a coupling closure. Writes "
        "the mechanism file to --out, or lists the model's CustomJoints without --joint.",
    )
    p.add_argument("osim", help="OpenSim 4 model (.osim)")
    p.add_argument("--joint", help="name of the CustomJoint (without it: list them)")
    p.add_argument("--out", help="mechanism file to write (URDF); default: print a summary only")
    p.add_argument("--name", help="the mechanism's name (default: MODEL_JOINT)")
    p.set_defaults(func=run_import)

    e = sub.add_parser(
        "export",
        help="write a mechanism as an OpenSim 4 model",
        description="Write MECHANISM as an OpenSim 4 model (.osim): by default a CustomJoint whose six transform "
        "axes are SimmSplines of the driver through kneeopt's poses at the knots (any one-DoF mechanism; the "
        "spline error is measured between the knots and printed); with --exact the mechanism itself "
        "(spherical joints as BallJoints, distance closures as ConstantDistanceConstraints). Named points are "
        "markers.",
    )
    e.add_argument("mechanism", help="mechanism file (URDF with kneeopt closures)")
    e.add_argument("--osim", required=True, help="OpenSim model to write (.osim)")
    e.add_argument("--exact", action="store_true", help="the mechanism itself instead of splines")
    e.add_argument("--driver", help="driver of the splines (default: the file's <driver>, else its one joint with "
                   "limits, else 'flexion')")
    e.add_argument("--start", type=float, help="first knot [deg or mm] (default: the driver joint's lower limit)")
    e.add_argument("--stop", type=float, help="last knot [deg or mm] (default: the driver joint's upper limit)")
    e.add_argument("--knots", type=int, default=41, help="number of knots, >= 4 (default 41)")
    e.add_argument("--figure", help="also draw the six splines and their error to this PNG or SVG file")
    e.set_defaults(func=run_export)


def run_import(args: argparse.Namespace) -> int:
    from ..files import check_output_files, write_output_files
    from ..model import parse_mechanism
    from ..osim.read import custom_joint_names, read_custom_joint, urdf_from_custom_joint
    from ..units import display_unit, to_display

    out = check_output_files((args.out, "--out"), inputs=[(args.osim, "OpenSim model")])[0]
    if args.joint is None:
        if out is not None:
            raise DataError(f"--out {out}: give --joint NAME, the CustomJoint to write (without it the joints are "
                            f"only listed)")
        names = custom_joint_names(args.osim)
        print(f"{args.osim}: {len(names)} CustomJoint(s): {', '.join(names) or 'none'}")
        return 0
    cj = read_custom_joint(args.osim, args.joint)
    name = args.name or f"{Path(args.osim).stem}_{cj.name}"
    text = urdf_from_custom_joint(cj, name, comment=f"kneeopt import-osim: CustomJoint '{cj.name}' of "
                                  f"{Path(args.osim).name}")
    mech = parse_mechanism(text, f"{args.osim} (CustomJoint '{cj.name}' as a mechanism)")
    axes = ", ".join(f"{a.name} {a.function}" for a in cj.axes if not a.is_zero)
    ranges = "; ".join(
        f"{c.name} [{to_display(c.range[0], 'rad' if c.rotational else 'm'):.6g}, "
        f"{to_display(c.range[1], 'rad' if c.rotational else 'm'):.6g}] {display_unit('rad' if c.rotational else 'm')}"
        for c in cj.coordinates)
    print(f"{args.osim}: {cj.name} ({cj.parent.body} -> {cj.child.body}): {ranges}; axes: {axes}; "
          f"{len(mech.closures)} coupling closure(s)")
    if out is not None:
        write_output_files([(out, text, "--out")])
        print(f"wrote {out}")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from ..files import check_output_files, write_output_files
    from ..kinematics.drivers import make_driver
    from ..model import load_mechanism
    from ..osim.write import mechanism_model, spline_model
    from ..units import display_unit, from_display, to_display
    from ..viz.figures import FIGURE_SUFFIXES

    out, figure = check_output_files((args.osim, "--osim"), (args.figure, "--figure", FIGURE_SUFFIXES),
                                     inputs=[(args.mechanism, "mechanism")])
    assert out is not None  # --osim is required
    if args.exact and figure is not None:
        raise DataError("--figure draws the splines of a spline export; --exact writes no splines")
    mech = load_mechanism(args.mechanism)
    if args.exact:
        text = mechanism_model(mech)
        write_output_files([(out, text, "--osim")])
        print(f"{mech.name}: the mechanism itself as an OpenSim model ({len(mech.joints)} joint(s), "
              f"{len(mech.closures)} constraint(s), {len(mech.points)} marker(s)); wrote {out}")
        return 0
    limited = [j.name for j in mech.joints if j.lower is not None and j.upper is not None]
    driver = args.driver or (mech.drivers[0].name if mech.drivers else limited[0] if len(limited) == 1 else "flexion")
    d = make_driver(mech, driver)
    lo, hi = d.range
    if driver not in {j.name for j in mech.joints} and (args.start is None or args.stop is None):
        raise DataError(f"driver '{driver}' is not a joint with limits: give --start and --stop [deg or mm]")
    start = from_display(args.start, d.unit) if args.start is not None else lo
    stop = from_display(args.stop, d.unit) if args.stop is not None else hi
    for flag, v in (("--start", start), ("--stop", stop)):
        if not np.isfinite(v):
            raise DataError(f"{flag}: driver '{driver}' has no finite limit there; give {flag} [deg or mm]")
    if not stop > start:
        raise DataError(f"--stop must be above --start (driver '{driver}')")
    if args.knots < 4:
        raise DataError(f"--knots must be at least 4, got {args.knots}")
    import sys

    from tqdm import tqdm

    between = 4
    with tqdm(total=args.knots + (args.knots - 1) * between, unit="pose", desc="export", file=sys.stderr,
              disable=None) as bar:
        e = spline_model(mech, driver, np.linspace(start, stop, args.knots), between=between, progress=bar.update)
    files: list[tuple[Path, bytes | str, str]] = [(out, e.text, "--osim")]
    if figure is not None:  # drawn before either file is written
        from ..viz.figures import rendered
        from ..viz.osim_figures import plot_spline_export

        fig = plot_spline_export(e, None, title=f"{mech.name} as an OpenSim CustomJoint")
        files.append((figure, rendered(fig, figure), "--figure"))
    write_output_files(files)
    u = display_unit(e.unit)
    skipped = f"; points not on the two bones left out: {', '.join(e.skipped_points)}" if e.skipped_points else ""
    print(f"{mech.name}: CustomJoint of six SimmSplines of {driver} through {len(e.knots)} knots from "
          f"{to_display(start, e.unit):.6g} to {to_display(stop, e.unit):.6g} {u}; largest closure residual "
          f"{e.residual * 1e3:.2e} mm; spline error between the knots {e.error_mm:.3g} mm, {e.error_deg:.3g} deg"
          f"{skipped}; wrote {out}" + (f" and {figure}" if figure is not None else ""))
    return 0
