"""Figures of the 4-DoF knee in the style of seed 001 Figs. 6.10, 6.11, 6.12, 6.17 and 6.18 (mm, deg).

matplotlib is imported inside the functions, with the Agg backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..units import DEG, MM

LIGAMENTS = ("ACL", "PCL", "MCL", "LCL")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def pose_error_figure(errors: dict, flexion_rad: np.ndarray):
    """Figs. 6.10 and 6.11: axis angles [deg] and origin distance [mm] per pose, one line style per method."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    x = np.arange(len(flexion_rad))
    for method, style in (("sequential", "--"), ("nlp", "-")):
        e = errors[method]
        for k, ax_name in enumerate("xyz"):
            axes[0].plot(x, e.axis_angle[:, k] / DEG, style, label=f"{method}: {ax_name} axis")
        axes[1].plot(x, e.distance / MM, style, label=method)
    axes[0].set(xlabel="pose", ylabel="angle between axes (deg)", title="orientation error (Fig. 6.10)")
    axes[1].set(xlabel="pose", ylabel="distance between origins (mm)", title="position error (Fig. 6.11)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def ligament_length_figure(flexion_rad, lengths: dict, prescribed: dict | None = None, title: str = ""):
    """Fig. 6.12 (lengths [mm] against flexion [deg]); with ``prescribed``, Fig. 6.17 style."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    th = np.asarray(flexion_rad) / DEG
    order = np.argsort(th, kind="stable")
    for ax, lig in zip(axes.ravel(), LIGAMENTS):
        for label, curves in lengths.items():
            ax.plot(th, curves[lig] / MM, "o", ms=3, label=label)
        if prescribed is not None:
            ax.plot(th[order], prescribed[lig][order] / MM, "k-", lw=1, label="prescribed L*")
        ax.set(xlabel="flexion (deg)", ylabel="length (mm)", title=lig)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def length_error_figure(flexion_rad, lengths: dict, prescribed: dict):
    """Fig. 6.18: length minus prescribed [mm] against flexion [deg]."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    th = np.asarray(flexion_rad) / DEG
    for ax, lig in zip(axes.ravel(), LIGAMENTS):
        for label, curves in lengths.items():
            ax.plot(th, (curves[lig] - prescribed[lig]) / MM, "o", ms=3, label=label)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set(xlabel="flexion (deg)", ylabel="L - L* (mm)", title=lig)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_knee4dof_figures(res, out_dir) -> list[Path]:
    """``pose_error.png``, ``ligament_lengths.png``, ``adjustment.png``, ``adjustment_error.png`` of a
    :class:`~kneeopt.kinds.knee4dof.kind.Knee4dofResult`."""
    import matplotlib.pyplot as plt

    from ..io.files import atomic_save_figure

    out_dir = Path(out_dir)
    flexion, prescribed = res.flexion, res.prescribed
    before, after, gauss_newton = res.lengths_before, res.lengths_after, res.lengths_gauss_newton
    figs = {
        "pose_error.png": pose_error_figure({"sequential": res.sequential.errors, "nlp": res.nlp.errors}, flexion),
        "ligament_lengths.png": ligament_length_figure(flexion, {"start points": before},
                                                       title="ligament lengths along the reached poses (Fig. 6.12)"),
        "adjustment.png": ligament_length_figure(flexion, {"before": before, "IPOPT": after,
                                                           "Gauss-Newton": gauss_newton}, prescribed,
                                                 title="adjusted insertion points (Fig. 6.17)"),
        "adjustment_error.png": length_error_figure(flexion, {"IPOPT": after, "Gauss-Newton": gauss_newton}, prescribed),
    }
    files = []
    for name, fig in figs.items():
        files.append(atomic_save_figure(fig, out_dir / name, dpi=110))
        plt.close(fig)
    return files
