"""Figures of a 'subject' run: her knee against her MRI, her cartilage along the motion, her ligaments' strain."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .figures import finish_figure, subplots

_LABELS = ("adduction [deg]", "internal rotation [deg]", "anterior px [mm]", "proximal py [mm]", "lateral pz [mm]")


def plot_prediction(res: Any, path: Path) -> Path:
    """The anatomical mechanism's coupled motions against the MRI's, and the calibrated ones, against flexion."""
    p = res.prediction
    order = np.argsort(p.flexion_deg)
    fig, axes = subplots(2, 3, (13, 7))
    for k, ax in enumerate(axes[:5]):
        ax.plot(p.flexion_deg, p.measured[:, k], "k.", label="MRI (in vivo)")
        ax.plot(p.flexion_deg[order], p.predicted[order, k], "C0-", label="anatomical mechanism")
        ax.set_xlabel("flexion [deg]")
        ax.set_ylabel(_LABELS[k])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    rows = [f"{m:>10}: " + "  ".join(f"{p.rms[m][c]:.2f}" for c in p.rms[m]) for m in p.rms]
    axes[5].axis("off")
    axes[5].text(0, 0.95, "rms vs MRI (add, rot deg; px, py, pz mm)\n" + "\n".join(rows), va="top", family="monospace",
                 fontsize=8)
    finish_figure(fig, path, f"{res.spec.name}: her knee built from her anatomy, against her MRI")
    return path


def plot_cartilage(res: Any, path: Path) -> Path:
    """Signed femoral-tibial cartilage distance per compartment along the mechanism, with the MRI frames."""
    c = res.cartilage
    fig, axes = subplots(2, 2, (12, 8))
    for j, name in enumerate(("medial", "lateral")):
        ax = axes[j]
        ax.plot(c.flexion_deg, c.distance_mm[:, j], "C0-", label="mechanism")
        ax.plot(c.mri_flexion_deg, c.mri_distance_mm[:, j], "k.", label="MRI frames")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xlabel("flexion [deg]")
        ax.set_ylabel(f"{name} gap (+) / penetration (-) [mm]")
        ax.grid(alpha=0.3)
        ax = axes[2 + j]  # where on the plateau: the closest tibial vertex, anterior (+x) and lateral (+z)
        ax.plot(c.flexion_deg, c.contact_mm[:, j, 0], "C0-", label="mechanism, anterior x")
        ax.plot(c.mri_flexion_deg, c.mri_contact_mm[:, j, 0], "k.", label="MRI, anterior x")
        ax.plot(c.flexion_deg, c.contact_mm[:, j, 2], "C1-", label="mechanism, lateral z")
        ax.plot(c.mri_flexion_deg, c.mri_contact_mm[:, j, 2], "C1.", label="MRI, lateral z")
        ax.set_xlabel("flexion [deg]")
        ax.set_ylabel(f"{name} contact on the plateau [mm]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[2].legend(fontsize=8)
    finish_figure(fig, path, f"{res.spec.name}: cartilage distance along the motion")
    return path


def plot_ligaments(res: Any, path: Path) -> Path:
    """Strain of every bundle along the mechanism (lines) and the MRI (dots), one panel per ligament."""
    from ..io.ligaments import ligament_of

    lg = res.ligaments
    groups: dict[str, list[int]] = {}
    for k, n in enumerate(lg.bundles):
        groups.setdefault(ligament_of(n), []).append(k)
    n = len(groups)
    cols = min(n, 4)
    rows = (n + cols - 1) // cols
    fig, axes = subplots(rows, cols, (4 * cols, 3.2 * rows))
    for ax, (lig, idx) in zip(axes, groups.items()):
        for i, k in enumerate(idx):
            ax.plot(lg.flexion_deg, lg.strain[:, k] * 100, f"C{i % 10}-", lw=1)
            ax.plot(lg.mri_flexion_deg, lg.mri_strain[:, k] * 100, f"C{i % 10}.", ms=3)
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_title(f"{lig} ({len(idx)} bundles)", fontsize=9)
        ax.set_xlabel("flexion [deg]")
        ax.set_ylabel("strain [%]")
        ax.grid(alpha=0.3)
    for ax in axes[n:]:
        ax.axis("off")
    finish_figure(fig, path, f"{res.spec.name}: ligament strain (straight lines, wrapping not modelled); "
                             "lines: mechanism, dots: MRI")
    return path


def subject_figures(res: Any, out_dir: Path) -> list[Path]:
    return [plot_prediction(res, out_dir / "prediction.png"), plot_cartilage(res, out_dir / "cartilage.png"),
            plot_ligaments(res, out_dir / "ligaments.png")]
