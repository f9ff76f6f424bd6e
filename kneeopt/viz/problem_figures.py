"""The figures of each problem kind, drawn after a solve by the face (``kneeopt solve``, :func:`kneeopt.solve`).

The kinds write result files only; figures are views. A kind's figure writer takes the typed
``result`` of its :class:`~kneeopt.kinds.registry.RunReport` (it reads the result's fields,
never names of NLP variables) and the output folder, and returns the paths it wrote. The
drawing is :mod:`kneeopt.viz.figures`' (one function per figure, shared with every other
caller); a writer here only chooses which curves each figure shows. A kind without a writer
here simply has no figures.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..files import StrPath
from . import figures

if TYPE_CHECKING:
    from ..kinds.estimation.kind import EstimationResult
    from ..kinds.knee4dof.kind import Knee4dofResult
    from ..motion import Motion


def _dense_fit(res: EstimationResult, n: int = 121) -> Motion | None:
    """The fitted mechanism's motion on a fine grid between its first and last samples, or None."""
    import numpy as np

    from ..errors import KneeoptError
    from ..kinematics.sweep import sweep

    values = res.spec.driver_values()
    order = np.argsort(values)
    grid = np.linspace(values[order[0]], values[order[-1]], n)
    try:
        out = sweep(res.solution.mechanism, res.spec.driver, grid,
                    q_start=res.solution.configurations[order[0]], find_intervals=False)
    except KneeoptError:
        return None
    return out.motion


def estimation_figures(res: EstimationResult, out_dir: Path) -> list[Path]:
    """``fit.png``: the fitted motion against the reference (seed 000 Fig. 5)."""
    path = out_dir / "fit.png"
    figures.plot_fit(res.fitted_motion, res.spec.reference, path,
                     title=f"{res.spec.name}: fitted (solid) vs reference (dots)",
                     offset_mm=res.translation_offset_mm, dense=_dense_fit(res))
    return [path]


def knee4dof_figures(res: Knee4dofResult, out_dir: Path) -> list[Path]:
    """A 'knee4dof' run (seed 001 Figs. 6.10-6.12, 6.17, 6.18): ``pose_error.png``, ``ligament_lengths.png``,
    ``adjustment.png``, ``adjustment_error.png``."""
    flexion, prescribed = res.flexion, res.prescribed
    written = [out_dir / name for name in ("pose_error.png", "ligament_lengths.png", "adjustment.png",
                                           "adjustment_error.png")]
    figures.plot_pose_errors(res.goals, res.nlp.poses, path=written[0], label="NLP",
                             others={"sequential": res.sequential.poses},
                             title="closest reachable poses (Figs. 6.10, 6.11)")
    figures.plot_ligament_lengths(flexion, res.lengths_before, path=written[1], label="start points",
                                  title="ligament lengths along the reached poses (Fig. 6.12)")
    figures.plot_ligament_lengths(flexion, res.lengths_after, prescribed, path=written[2], label="IPOPT",
                                  others={"before": res.lengths_before, "Gauss-Newton": res.lengths_gauss_newton},
                                  title="adjusted insertion points (Fig. 6.17)")
    figures.plot_ligament_errors(flexion, res.lengths_after, prescribed, path=written[3], label="IPOPT",
                                 others={"Gauss-Newton": res.lengths_gauss_newton},
                                 title="length minus prescribed (Fig. 6.18)")
    return written


def markers_figures(res: Any, out_dir: Path) -> list[Path]:
    """A 'markers' run: ``knee_angles.png`` and ``marker_residuals.png``."""
    from .markers_figures import write_markers_figures

    return write_markers_figures(res, out_dir)


def study_figures(res: Any, out_dir: Path) -> list[Path]:
    """A study's figures (:mod:`kneeopt.viz.study_figures`)."""
    from .study_figures import write_study_figures

    return write_study_figures(res, out_dir)


def subject_figures(res: Any, out_dir: Path) -> list[Path]:
    """A subject run's figures (:mod:`kneeopt.viz.subject_figures`)."""
    from .subject_figures import subject_figures as write

    return write(res, out_dir)


#: kind name -> figure writer (the kind's typed result, output folder) -> paths written. Each writer takes its own
#: kind's result type, so the table's common type of a result is Any; :func:`write_problem_figures` picks by kind.
FIGURE_WRITERS: dict[str, Callable[[Any, Path], list[Path]]] = {"estimation": estimation_figures,
                                                                "knee4dof": knee4dof_figures,
                                                                "markers": markers_figures,
                                                                "study": study_figures,
                                                                "subject": subject_figures}


def write_problem_figures(kind: str, result: object, out_dir: StrPath) -> list[Path]:
    """Draw and write the figures of a solved problem of ``kind``; returns the paths written."""
    writer = FIGURE_WRITERS.get(kind)
    if writer is None or result is None:
        return []
    return writer(result, Path(out_dir))
