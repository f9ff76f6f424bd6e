"""Figures of the NLP layer (matplotlib with the Agg backend, imported lazily).

:func:`save_fit_figure` is seed 000 Fig. 5: the Grood-Suntay angles beta, gamma and the
translations px, py, pz against the flexion angle alpha, fitted model against reference.
"""

from __future__ import annotations

import numpy as np

from ..units import DEG, MM

_PANELS = ((r"$\beta$ adduction(+) [deg]", 1, DEG), (r"$\gamma$ internal rotation(+) [deg]", 2, DEG),
           ("$p_x$ anterior(+) [mm]", 3, MM), ("$p_y$ proximal(+) [mm]", 4, MM), ("$p_z$ lateral(+) [mm]", 5, MM))


def fit_figure(fitted, reference, title: str | None = None, offset_mm=None, others: dict | None = None,
               dense=None):
    """The figure (a ``matplotlib.figure.Figure``) of a fit.

    Parameters
    ----------
    fitted, reference : Motion
        ``T_fixed_moving``; each plotted against its own Grood-Suntay alpha [deg].
    offset_mm : (3,) array, optional
        A fitted offset of the reference origin [mm], added to the reference translations.
    others : dict[str, Motion], optional
        More curves (e.g. the initial model), drawn dashed.
    dense : Motion, optional
        The fitted mechanism's motion on a fine grid of the driver: drawn as the fitted line,
        with the fitted samples as crosses (the error panel stays at the samples).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(11, 6))
    ref = reference.grood_suntay()
    if offset_mm is not None:
        ref = ref.copy()
        ref[:, 3:] += np.asarray(offset_mm, dtype=float) * MM
    fit = fitted.grood_suntay()
    line = dense.grood_suntay() if dense is not None else fit
    curves = [("fitted", line, "-", None)] + [(k, m.grood_suntay(), "--", None) for k, m in (others or {}).items()]
    for ax, (label, col, unit) in zip(axes.flat, _PANELS):
        for name, gs, style, _ in curves:
            o = np.argsort(gs[:, 0])
            ax.plot(gs[o, 0] / DEG, gs[o, col] / unit, style, label=name)
        if dense is not None:
            ax.plot(fit[:, 0] / DEG, fit[:, col] / unit, "x", ms=4, color="C0", label="fitted, samples")
        ax.plot(ref[:, 0] / DEG, ref[:, col] / unit, "o", ms=4, mfc="none", label="reference")
        ax.set_xlabel(r"flexion $\alpha$ [deg]")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    ax = axes.flat[5]
    n = min(len(fit), len(ref))
    err = (fit[:n] - ref[:n]) / np.array([DEG, DEG, DEG, MM, MM, MM])
    for col, name in ((1, r"$\beta$ [deg]"), (2, r"$\gamma$ [deg]"), (3, "$p_x$ [mm]"), (4, "$p_y$ [mm]"), (5, "$p_z$ [mm]")):
        ax.plot(ref[:n, 0] / DEG, err[:, col], ".-", label=name)
    ax.set_xlabel(r"flexion $\alpha$ [deg]")
    ax.set_ylabel("fitted - reference")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    axes.flat[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def save_fit_figure(fitted, reference, path, title: str | None = None, offset_mm=None, others=None, dense=None):
    """Write :func:`fit_figure` atomically to ``path`` (PNG or SVG by suffix); returns the path."""
    import matplotlib.pyplot as plt

    from ..files import atomic_save_figure

    fig = fit_figure(fitted, reference, title, offset_mm, others, dense)
    try:
        return atomic_save_figure(fig, path, dpi=130, bbox_inches="tight")
    finally:
        plt.close(fig)
