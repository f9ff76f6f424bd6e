"""Figures (matplotlib, PNG or SVG by the file's suffix), one function each.

Every function takes data, returns the ``matplotlib.figure.Figure`` and writes it
atomically when given a path. matplotlib is imported here and only here (and in
the other modules of :mod:`kneeopt.viz`), with the Agg backend: no screen needed.
"""

from __future__ import annotations

import numpy as np

from ..units import DEG, MM


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def save(fig, path) -> None:
    """Write ``fig`` to ``path`` atomically (PNG or SVG by suffix) and close it."""
    from ..io.files import atomic_save_figure

    atomic_save_figure(fig, path, dpi=150, bbox_inches="tight")
    _plt().close(fig)


def plot_grood_suntay(curves: dict, path=None, title: str | None = None):
    """Grood-Suntay angles and translations against flexion, as seed 000 Fig. 5.

    Parameters
    ----------
    curves : dict[str, Motion]
        Label -> motion (``T_fixed_moving``); each is plotted against its own flexion alpha.
        The first is drawn solid, the others dashed/dotted.
    path : str or Path, optional
        Where to write the figure.
    """
    plt = _plt()
    fig, axes = plt.subplots(2, 3, figsize=(11, 6))
    labels = [(r"$\beta$ adduction [deg]", 1, DEG), (r"$\gamma$ internal rotation [deg]", 2, DEG),
              (None, None, None), ("$p_x$ [mm]", 3, MM), ("$p_y$ [mm]", 4, MM), ("$p_z$ [mm]", 5, MM)]
    styles = ["-", "--", ":", "-."]
    for k, (label, motion) in enumerate(curves.items()):
        gs = motion.grood_suntay()
        alpha = gs[:, 0] / DEG
        order = np.argsort(alpha) if _monotonic_like(alpha) else np.arange(len(alpha))
        for ax, (ylabel, col, unit) in zip(axes.flat, labels):
            if col is None:
                continue
            ax.plot(alpha[order], gs[order, col] / unit, styles[k % 4], marker="o" if len(alpha) < 30 else None,
                    ms=3, label=label)
            ax.set_ylabel(ylabel)
    ax_alpha = axes.flat[2]
    for k, (label, motion) in enumerate(curves.items()):
        gs = motion.grood_suntay()
        x = motion.driver / DEG if motion.driver is not None and motion.driver_unit == "rad" else np.arange(len(gs))
        ax_alpha.plot(x, gs[:, 0] / DEG, styles[k % 4], label=label)
    first = next(iter(curves.values()))
    ax_alpha.set_xlabel(f"{first.driver_name or 'sample'} [deg]" if first.driver is not None else "sample")
    ax_alpha.set_ylabel(r"$\alpha$ flexion [deg]")
    for ax in (axes[0, 0], axes[0, 1], *axes[1]):
        ax.set_xlabel(r"flexion $\alpha$ [deg]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    if len(curves) > 1:
        axes[0, 0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        save(fig, path)
    return fig


def _monotonic_like(x) -> bool:
    d = np.diff(x)
    return bool(np.all(d >= 0) or np.all(d <= 0))
