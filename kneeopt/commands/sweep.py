"""``kneeopt sweep``: the passive motion of a mechanism along a driver."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DataError, KneeoptError, UnknownNameError
from . import SubParsers, add_overwrite, output_folder

if TYPE_CHECKING:
    from ..files import OutputFolder
    from ..kinematics.solver import ClosedLoopSolver
    from ..kinematics.sweep import SweepResult
    from ..model import Mechanism


def register(sub: SubParsers) -> None:
    p = sub.add_parser(
        "sweep",
        help="passive motion of a 1-DoF mechanism along a driver",
        description="Solve the closures along a driver and write DIR/sweep.csv, sweep.json and sweep.png. "
        "Driver values are in degrees (angles) or millimetres (prismatic joints).",
    )
    p.add_argument("urdf", help="mechanism file (URDF with kneeopt closures)")
    p.add_argument("--driver", required=True, help="driver name: a <driver> of the file, a 1-DoF joint, or 'flexion'")
    p.add_argument("--start", type=float, required=True, help="first driver value [deg or mm]")
    p.add_argument("--stop", type=float, required=True, help="last driver value [deg or mm]")
    p.add_argument("--step", type=float, required=True, help="driver step [deg or mm], > 0")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--set", action="append", default=[], metavar="JOINT=VALUE",
                   help="hold a 1-DoF joint at VALUE [deg or mm] (repeatable)")
    p.add_argument("--start-pose", action="append", default=[], metavar="JOINT=VALUE",
                   help="start the branch from the reference configuration with this 1-DoF joint at VALUE [deg or "
                        "mm] (repeatable): the sweep follows the assembly of that pose (sweep.json says which)")
    p.add_argument("--max-poses", type=int, default=MAX_POSES, metavar="N",
                   help=f"refuse a sweep of more than N poses (default {MAX_POSES:,})")
    p.add_argument("--no-figure", action="store_true", help="skip sweep.png")
    add_overwrite(p)
    p.set_defaults(func=run)


#: the largest sweep ``kneeopt sweep`` runs unless ``--max-poses`` allows more
MAX_POSES = 1_000_000


def driver_values(start: float, stop: float, step: float, max_poses: int = MAX_POSES) -> np.ndarray:
    """Values from ``start`` to ``stop`` inclusive in steps of ``step`` (> 0), either direction,
    at most ``max_poses`` of them (counted before anything is allocated)."""
    for name, v in (("--start", start), ("--stop", stop), ("--step", step)):
        if not np.isfinite(v):
            raise DataError(f"{name} must be a finite number, got {v}")
    if step <= 0:
        raise DataError(f"--step must be positive, got {step:g}")
    if max_poses < 1:
        raise DataError(f"--max-poses must be at least 1, got {max_poses}")
    count = abs(stop - start) / step + 1e-9
    if not count < max_poses:  # also catches an overflow to inf
        raise DataError(f"--start {start:g} --stop {stop:g} --step {step:g} is a sweep of {count + 1:.4g} poses, more "
                        f"than --max-poses {max_poses:,}; use a larger --step or raise --max-poses")
    n = int(np.floor(count))
    direction = 1.0 if stop >= start else -1.0
    return start + direction * step * np.arange(n + 1)


def parse_sets(items: Iterable[str], mech: Mechanism, driver: str | None = None,
               option: str = "--set") -> dict[str, float]:
    """``NAME=VALUE`` pairs of ``option`` -> {joint: SI value} (degrees for rotations, mm for prismatic joints).

    Refused: the driver itself (when given), a joint given twice, a value that is not finite or
    outside the joint's ``<limit>``.
    """
    from ..units import display_unit, from_display, to_display

    joints = {j.name: j for j in mech.joints}
    out: dict[str, float] = {}
    for item in items:
        if "=" not in item:
            raise DataError(f"{option} expects JOINT=VALUE, got '{item}'")
        name, raw = item.split("=", 1)
        name = name.strip()
        js = mech.pinocchio.joints.get(name)
        if js is None or js.nq != 1:
            raise UnknownNameError(f"joint for {option}", name, [n for n, s in mech.pinocchio.joints.items() if s.nq == 1])
        if name == driver:
            raise DataError(f"{option} {name}: '{name}' is the driver; its values come from --start, --stop and --step")
        if name in out:
            raise DataError(f"{option} {name} is given twice")
        try:
            value = float(raw)
        except ValueError:
            raise DataError(f"{option} {name}: '{raw}' is not a number") from None
        unit = "m" if js.type == "prismatic" else "rad"
        du = display_unit(unit)
        if not np.isfinite(value):
            raise DataError(f"{option} {name}: {raw.strip()} is not a finite number [{du}]")
        si = from_display(value, unit)
        j = joints.get(name)
        lo = None if j is None else j.lower
        hi = None if j is None else j.upper
        if (lo is not None and si < lo - 1e-12) or (hi is not None and si > hi + 1e-12):
            shown = (f"[{'-inf' if lo is None else f'{to_display(lo, unit):g}'}, "
                     f"{'inf' if hi is None else f'{to_display(hi, unit):g}'}] {du}")
            raise DataError(f"{option} {name}={value:g} {du} is outside the joint's limit {shown}")
        out[name] = si
    return out


def _shown(values: Sequence[float] | np.ndarray, unit: str, first: int = 10) -> str:
    """The first values [SI] for a person, in deg or mm."""
    from ..units import to_display

    return ", ".join(f"{to_display(v, unit):g}" for v in values[:first]) + (" ..." if len(values) > first else "")


def run(args: argparse.Namespace) -> int:
    from ..kinematics.solver import ClosedLoopSolver
    from ..model import load_mechanism
    from ..units import from_display

    folder = output_folder(args, "sweep")
    mech = load_mechanism(args.urdf)
    display_values = driver_values(args.start, args.stop, args.step, args.max_poses)
    hold = parse_sets(args.set, mech, args.driver)
    start_pose = parse_sets(args.start_pose, mech, None, "--start-pose")
    for name in start_pose:
        if name in hold:
            raise DataError(f"--start-pose {name}: '{name}' is held by --set; its value is the --set one")
    solver = ClosedLoopSolver(mech, args.driver, hold=hold)
    driver = solver.driver
    assert driver is not None  # a solver made with a driver has it
    unit = driver.unit
    values = np.array([from_display(v, unit) for v in display_values])
    for v in values:
        driver.check(v)
    q_start = None
    if start_pose:
        q_start = solver.q_reference.copy()
        for name, v in start_pose.items():
            q_start[mech.pinocchio.joints[name].idx_q] = v
    t0 = time.perf_counter()
    try:
        result = _solve_along(mech, args.driver, values, hold, solver, q_start)
    except KneeoptError as exc:
        folder.report_failure(str(exc))
        raise
    elapsed = time.perf_counter() - t0
    _write(folder, args, result, elapsed, hold, start_pose)
    _report(args, result, values, unit, elapsed, folder.path)
    return 0


def _solve_along(mech: Mechanism, driver: str, values: np.ndarray, hold: dict[str, float],
                 solver: ClosedLoopSolver, q_start: np.ndarray | None = None) -> SweepResult:
    """The sweep, with a progress bar beyond 200 poses."""
    from ..kinematics.sweep import sweep

    bar = None
    if len(values) > 200:
        from tqdm import tqdm

        bar = tqdm(total=len(values), unit="pose", desc="sweep", file=sys.stderr, disable=None)
    try:
        return sweep(mech, driver, values, hold=hold, q_start=q_start, solver=solver,
                     progress=None if bar is None else bar.update)
    finally:
        if bar is not None:
            bar.close()


def _write(folder: OutputFolder, args: argparse.Namespace, result: SweepResult, elapsed: float,
           hold: dict[str, float], start_pose: dict[str, float]) -> None:
    """``sweep.csv``, ``sweep.json`` and (unless ``--no-figure``) ``sweep.png``, as one transaction."""
    from ..io.sweep import write_sweep
    from ..units import to_display

    mech = result.mech
    def shown(given: dict[str, float]) -> dict[str, float]:
        return {k: to_display(v, "m" if mech.joint(k).type == "prismatic" else "rad") for k, v in given.items()}

    hold_display, start_display = shown(hold), shown(start_pose)
    fig = None
    if not args.no_figure:  # drawn before any file is written: an error leaves no partial set
        from ..viz.figures import plot_grood_suntay

        fig = plot_grood_suntay({mech.name: result.motion}, title=f"{mech.name}: passive motion along {args.driver}")
    with folder as stage:
        write_sweep(result, stage, elapsed_s=elapsed, hold_display=hold_display, start_display=start_display)
        if fig is not None:
            from ..viz.figures import save

            save(fig, Path(stage) / "sweep.png")


def _report(args: argparse.Namespace, result: SweepResult, values: np.ndarray, unit: str, elapsed: float,
            out: Path) -> None:
    """The summary and the branch followed on stdout; values with no row and the ends past which they lie on stderr."""
    from ..units import display_unit, to_display

    du = display_unit(unit)
    name = result.mech.name
    print(f"{name}: {int(result.feasible.sum())}/{len(values)} poses solved along {args.driver} "
          f"in {elapsed:.3f} s; feasible {args.driver} interval(s) {_intervals(result, unit)}; "
          f"largest closure residual {result.residual.max() * 1e3:.2e} mm")
    print(_branch_line(args, result, unit))
    # One branch: values past a fold (or a joint's limit) of the followed branch get no row and are named with
    # it here and in sweep.json; that is a valid result (exit 0), since nothing past it is reported as solved.
    bad = result.unsolved_values  # values with no row that are not past a fold
    if bad.size:
        print(f"no real solution at {bad.size} value(s) of {args.driver} [{du}] on the followed branch: "
              f"{_shown(bad, unit)}", file=sys.stderr)
    for f in result.folds:
        print(f"{f.past.size} value(s) past {f.describe(f'{to_display(f.value, unit):.2f} {du}')}: "
              f"{_shown(f.past, unit)}", file=sys.stderr)
    print(f"wrote {out}/sweep.csv, sweep.json" + ("" if args.no_figure else ", sweep.png"))


def _intervals(result: SweepResult, unit: str) -> str:
    """The branch's interval for a person: an angle that wraps may pass 180 deg, or go round the whole circle."""
    from ..units import display_unit, to_display

    text = ", ".join(f"[{to_display(a, unit):.2f}, {to_display(b, unit):.2f}]" for a, b in result.intervals)
    text += f" {display_unit(unit)}"
    branch = None if result.path is None else result.path.branch
    if branch is not None and branch.lo.kind == "rigid":
        return text + " (the closures leave the mechanism no motion from the start pose)"
    if branch is not None and branch.whole_circle:
        return text + " (the whole circle: -180 and 180 deg are one pose)"
    if branch is not None and branch.circle and (branch.hi.value > np.pi or branch.lo.value < -np.pi):
        return text + " (passing 180 deg: a value v outside [-180, 180] is v -+ 360)"
    return text


def _branch_line(args: argparse.Namespace, result: SweepResult, unit: str) -> str:
    """Which branch the rows are on and how the first was reached."""
    from ..units import display_unit, to_display

    du = display_unit(unit)
    where = "the start pose given by --start-pose" if args.start_pose else "the reference configuration"
    at = "" if result.start_value is None else f" ({args.driver} = {to_display(result.start_value, unit):.6g} {du})"
    assembly = {1: "the reference configuration's assembly", -1: "the other assembly (not the reference configuration's)",
                0: "an assembly at a fold"}.get(result.start_assembly if result.start_assembly is not None else 2,
                                                 "an assembly the solver cannot tell")
    how = ("the first value is its own" if result.start == "newton"
           else "every value reached from it by continuation along the driver")
    return f"branch of {where}{at}, on {assembly}; {how}"
