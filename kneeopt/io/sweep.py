"""Sweep result files: ``sweep.csv``, ``sweep.json`` (mm and degrees)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from ..files import StrPath, atomic_write_json, atomic_write_text
from ..units import display_unit, to_display

if TYPE_CHECKING:
    from ..geometry import Anatomy
    from ..kinematics.results import BranchEnd
    from ..kinematics.sweep import SweepResult


#: sweep.json's names of the assemblies (:attr:`kneeopt.kinematics.results.PoseSolution.assembly`)
_ASSEMBLY = {1: "reference", -1: "other", 0: "at a fold"}


def _end(end: BranchEnd, unit: str) -> dict[str, object]:
    """One end of the branch's interval for sweep.json."""
    return {"value": to_display(end.value, unit), "kind": end.kind, "joint": end.joint}


def sweep_summary(result: SweepResult, elapsed_s: float | None = None,
                  hold: Mapping[str, float] | None = None,
                  start_pose: Mapping[str, float] | None = None) -> dict[str, object]:
    """The content of ``sweep.json`` (``hold`` and ``start_pose``: the joints given, in deg or mm)."""
    unit = result.driver_unit
    branch = None if result.path is None else result.path.branch
    du = display_unit(unit)
    # Mechanism.__post_init__ fills in the anatomy: never None on a built mechanism
    anatomy = cast("Anatomy", result.mech.anatomy)
    summary: dict[str, object] = {
        "model": result.mech.name,
        "source": result.mech.source,
        "fixed_link": result.mech.fixed_link,
        "moving_link": result.mech.moving_link,
        "femur": anatomy.femur,
        "tibia": anatomy.tibia,
        "side": anatomy.side,
        "anatomy": "declared" if anatomy.declared else "assumed",
        "bone_axes": {b: {k: v.tolist() for k, v in anatomy.directions(b).items()} for b in ("femur", "tibia")},
        "driver": result.driver,
        "driver_unit": du,
        f"feasible_intervals_{du}": [[to_display(a, unit), to_display(b, unit)] for a, b in result.intervals],
        "interval_resolution": f"0.01 {du}",
        # an angle driver that wraps: the interval may pass 180 deg (hi > 180), or be the whole circle
        "interval_passes_180": bool(branch is not None and branch.circle and not branch.whole_circle
                                    and (branch.hi.value > np.pi + 1e-12 or branch.lo.value < -np.pi - 1e-12)),
        "whole_circle": bool(branch is not None and branch.whole_circle),
        "interval_ends": [] if branch is None else [_end(e, unit) for e in (branch.lo, branch.hi)],
        "samples_requested": int(result.requested.size),
        "samples_solved": int(result.feasible.sum()),
        f"infeasible_values_{du}": [to_display(v, unit) for v in result.infeasible_values],
        # one branch: the folds the sweep reached and the requested values past each (no rows)
        f"folds_{du}": [to_display(f.value, unit) for f in result.folds],
        "past_fold": [{f"fold_{du}": to_display(f.value, unit), "side": "above" if f.direction > 0 else "below",
                       "kind": f.kind, "joint": f.joint,
                       f"values_{du}": [to_display(v, unit) for v in f.past]} for f in result.folds],
        f"unsolved_values_{du}": [to_display(v, unit) for v in result.unsolved_values],
        "start": result.start,
        f"start_value_{du}": None if result.start_value is None else to_display(result.start_value, unit),
        "start_configuration": "reference" if not start_pose else {k: v for k, v in start_pose.items()},
        "assembly": "undetermined" if result.start_assembly is None else _ASSEMBLY[result.start_assembly],
        "rows_per_assembly": {name: int(np.sum(result.assembly == k)) for k, name in _ASSEMBLY.items()},
        "max_closure_residual_mm": float(np.max(result.residual) * 1e3),
        "newton_iterations": int(np.sum(result.iterations)),
        "held_joints": {k: v for k, v in (hold or {}).items()},
    }
    if elapsed_s is not None:
        summary["solve_time_s"] = elapsed_s
    return summary


def write_sweep(result: SweepResult, out_dir: StrPath, *, elapsed_s: float | None = None,
                hold_display: Mapping[str, float] | None = None,
                start_display: Mapping[str, float] | None = None) -> dict[str, Path]:
    """Write ``sweep.csv`` and ``sweep.json`` into ``out_dir``, each atomically.

    The figure ``sweep.png`` is a view: :func:`kneeopt.viz.figures.plot_sweep` draws it.
    """
    out = Path(out_dir)
    cols = result.columns()
    extra = {k: v for k, v in cols.items() if k not in ("alpha_deg", "beta_deg", "gamma_deg", "px_mm", "py_mm", "pz_mm")
             and not k.startswith("driver_")}
    csv_text = result.motion.to_csv_text(extra_columns=extra)
    summary = sweep_summary(result, elapsed_s, hold_display, start_display)
    return {"csv": atomic_write_text(out / "sweep.csv", csv_text),
            "json": atomic_write_json(out / "sweep.json", summary)}
