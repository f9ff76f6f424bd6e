"""``kneeopt zoo``: the published knee mechanisms shipped with kneeopt (:mod:`kneeopt.zoo`)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from . import add_overwrite, output_folder

WALKER = "walker1988/walker1988_polynomials_evaluated.csv"
MRI = "jam/dynamic_mri_passive_body_transformations.sto"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "zoo",
        help="published knee mechanisms: list them, write one's file, compare them side by side",
        description="Without arguments: list the zoo's models (name, source, degrees of freedom, driver range, "
        "closures). With NAME --write PATH: write that model's mechanism file. With --compare --out DIR: sweep "
        "every model that assembles over its range and write DIR/compare.csv, compare.png (every model's "
        "anatomical Grood-Suntay angles and translations against flexion, with Walker 1988 and the in-vivo MRI "
        "knee), compare.json (each model's largest closure residual) and one <name>.png per model.",
    )
    p.add_argument("name", nargs="?", help="a zoo model's name")
    p.add_argument("--write", metavar="PATH", help="with NAME: write its mechanism file (URDF) to PATH")
    p.add_argument("--compare", action="store_true", help="the side-by-side figure and CSV (needs --out)")
    p.add_argument("--out", help="output folder of --compare")
    p.add_argument("--step", type=float, default=2.0, help="flexion step of the sweeps [deg] (default 2)")
    p.add_argument("--walker", metavar="CSV", help=f"Walker 1988 table (default: the shared data's {WALKER})")
    p.add_argument("--mri", metavar="STO", help=f"in-vivo MRI motion (default: the shared data's {MRI})")
    add_overwrite(p)
    p.set_defaults(func=run)


def _shared(rel: str) -> Path:
    env = os.environ.get("KNEEOPT_SHARED_DATA")
    base = Path(env) if env else Path(__file__).resolve().parents[3] / "shared" / "data"
    return base / rel


def run(args: argparse.Namespace) -> int:
    from ..errors import DataError

    if args.compare:
        if args.name or args.write is not None:
            raise DataError("--compare compares every model: give no NAME and no --write")
        if not args.out:
            raise DataError("--compare needs --out DIR")
        return _compare(args)
    if args.out is not None:
        raise DataError("--out is for --compare")
    if args.write is not None and not args.name:
        raise DataError("--write needs the NAME of a zoo model")
    if args.name:
        return _one(args)
    return _list()


#: the listing's source column is cut to this many characters
SOURCE_WIDTH = 80


def _list() -> int:
    from ..zoo import catalogue

    models = catalogue()
    rows = [("name", "source", "DoF", "range [deg]", "closures")]
    for m in models.values():
        s = m.summary()
        lo, hi = m.driver_range_deg
        rng = f"{m.driver} {lo:g}..{hi:g}" if m.assembles else "no pose (does not assemble)"
        source = f"{m.title.split(':')[0]}, {m.citation.split(';')[0]}"
        if len(source) > SOURCE_WIDTH:  # the whole citation: `kneeopt zoo NAME`
            source = source[: SOURCE_WIDTH - 3].rstrip() + "..."
        rows.append((m.name, source, str(s.dof), rng,
                     f"{s.closures} ({', '.join(s.kinds)}; {s.equations} equations)"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    return 0


def _one(args: argparse.Namespace) -> int:
    from ..files import check_output_file, read_text, write_output_files
    from ..zoo import zoo_model

    out = check_output_file(args.write, "--write") if args.write is not None else None
    m = zoo_model(args.name)
    if out is None:
        s = m.summary()
        print(f"{m.name}: {m.title}\n  {m.citation}\n  file: {m.urdf}\n  data: {', '.join(p.name for p in m.data)}\n"
              f"  {s.dof} DoF, {s.closures} closures ({s.equations} equations), driver {m.driver} "
              f"{m.driver_range_deg[0]:g}..{m.driver_range_deg[1]:g} deg"
              f"{'' if m.assembles else ' (does not assemble)'}\n  {m.notes}")
        return 0
    write_output_files([(out, read_text(m.urdf, "mechanism file"), "--write")])
    print(f"wrote {out}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..errors import DataError
    from ..files import atomic_write_json, atomic_write_text
    from ..viz.figures import plot_grood_suntay, save
    from ..viz.zoo_figures import plot_zoo_comparison
    from ..zoo import catalogue, comparison_csv_text, model_curve, mri_curve, walker1988_curve

    if not args.step > 0:
        raise DataError(f"--step must be positive, got {args.step:g}")
    folder = output_folder(args, "zoo")
    walker = Path(args.walker) if args.walker else _shared(WALKER)
    mri = Path(args.mri) if args.mri else _shared(MRI)
    for path, given, flag in ((walker, args.walker, "--walker"), (mri, args.mri, "--mri")):
        if not given and not path.is_file():
            raise DataError(f"{path}: not found: the comparison draws the shared real data; set KNEEOPT_SHARED_DATA to "
                            f"its folder or give {flag} FILE")
        if given and not path.is_file():  # refused before the sweeps, not after them
            raise DataError(f"{flag} {path}: {'is a folder' if path.is_dir() else 'not found'}; give the file")
    references = [walker1988_curve(walker), mri_curve(mri)]  # read before the sweeps: a damaged file stops no work
    models = catalogue()
    curves, residuals, skipped, figures = [], {}, {}, {}
    for m in tqdm(list(models.values()), desc="zoo sweeps", unit="model", file=sys.stderr, disable=None):
        if not m.assembles:
            skipped[m.name] = "does not assemble (assembles = false in its catalogue file)"
            continue
        curve, res, motion = model_curve(m, args.step)
        curves.append(curve)
        residuals[m.name] = res * 1e3
        figures[m.name] = plot_grood_suntay({m.name: motion}, title=f"{m.name} ({m.citation}): passive motion "
                                            f"along {m.driver}, largest closure residual {res * 1e3:.1e} mm")
    fig = plot_zoo_comparison(curves + references)
    with folder as stage:
        atomic_write_text(Path(stage) / "compare.csv", comparison_csv_text(curves + references))
        save(fig, Path(stage) / "compare.png")
        for name, f in figures.items():
            save(f, Path(stage) / f"{name}.png")
        atomic_write_json(Path(stage) / "compare.json", {
            "models": {n: {"largest_closure_residual_mm": r, "range_deg": list(models[n].driver_range_deg),
                           "driver": models[n].driver, "step_deg": args.step} for n, r in residuals.items()},
            "not_swept": skipped, "walker1988": str(walker), "mri": str(mri),
            "translations": "compare.png draws translations as changes from their value at 30 deg of flexion; "
                            "compare.csv has both"})
    for name, r in residuals.items():
        lo, hi = models[name].driver_range_deg
        print(f"{name}: {models[name].driver} {lo:g}..{hi:g} deg, largest closure residual {r:.2e} mm")
    for name, why in skipped.items():
        print(f"{name}: not swept: {why}")
    print(f"wrote {folder.path}/compare.csv, compare.png, compare.json and {len(figures)} model figure(s)")
    return 0
