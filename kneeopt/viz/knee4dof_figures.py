"""Figures of a 'knee4dof' run (seed 001 Figs. 6.10-6.12, 6.17, 6.18), drawn from its typed result.

The drawing is :mod:`kneeopt.viz.figures`' (one function per figure, shared with every other
caller); this module only chooses, from a :class:`~kneeopt.kinds.knee4dof.kind.Knee4dofResult`,
which curves each figure shows.
"""

from __future__ import annotations

from pathlib import Path

from . import figures


def write_knee4dof_figures(res, out_dir) -> list[Path]:
    """``pose_error.png``, ``ligament_lengths.png``, ``adjustment.png``, ``adjustment_error.png``."""
    out_dir = Path(out_dir)
    flexion, prescribed = res.flexion, res.prescribed
    written = []

    def draw(name, plot, *args, **kw):
        path = out_dir / name
        plot(*args, path=path, **kw)
        written.append(path)

    draw("pose_error.png", figures.plot_pose_errors, res.goals, res.nlp.poses, label="NLP",
         others={"sequential": res.sequential.poses}, title="closest reachable poses (Figs. 6.10, 6.11)")
    draw("ligament_lengths.png", figures.plot_ligament_lengths, flexion, res.lengths_before, label="start points",
         title="ligament lengths along the reached poses (Fig. 6.12)")
    draw("adjustment.png", figures.plot_ligament_lengths, flexion, res.lengths_after, prescribed, label="IPOPT",
         others={"before": res.lengths_before, "Gauss-Newton": res.lengths_gauss_newton},
         title="adjusted insertion points (Fig. 6.17)")
    draw("adjustment_error.png", figures.plot_ligament_errors, flexion, res.lengths_after, prescribed, label="IPOPT",
         others={"Gauss-Newton": res.lengths_gauss_newton}, title="length minus prescribed (Fig. 6.18)")
    return written
