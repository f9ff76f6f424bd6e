"""Figures (matplotlib, PNG or SVG by the file's suffix), one function each.

Every function takes data, returns the ``matplotlib.figure.Figure`` and writes it
atomically when given a path. matplotlib is imported here and only here (:func:`new_figure`,
lazily), and pyplot not at all: a figure is a ``Figure`` of its own, with no window, no
backend to choose and nothing to close. The other figure modules of :mod:`kneeopt.viz` draw
on the figures and axes :func:`new_figure` and :func:`subplots` give and write them with
:func:`save`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from ..files import StrPath
from ..geometry.rotations import FloatArray
from ..motion import Motion
from ..units import DEG, MM

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.axes3d import Axes3D  # type: ignore[import-untyped]  # mpl_toolkits ships no py.typed

    #: a motion's poses ``T_fixed_moving``: a Motion or an (n, 4, 4) or (4, 4) array [m]
    Poses = Motion | npt.ArrayLike
    Curves = Mapping[str, npt.ArrayLike]


def new_figure(figsize: tuple[float, float]) -> Figure:
    """A matplotlib ``Figure`` of its own (not pyplot's: no window, no backend, nothing to close)."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)


def subplots(nrows: int, ncols: int, figsize: tuple[float, float]) -> tuple[Figure, list[Axes]]:
    """A new figure and its ``nrows`` x ``ncols`` axes, row by row."""
    fig = new_figure(figsize)
    grid = fig.subplots(nrows, ncols, squeeze=False)
    return fig, list(grid.flat)


def axes_3d(fig: Figure, nrows: int, ncols: int, index: int) -> Axes3D:
    """A 3D axes at ``index`` of an ``nrows`` x ``ncols`` grid of ``fig``."""
    from mpl_toolkits.mplot3d.axes3d import Axes3D

    ax = fig.add_subplot(nrows, ncols, index, projection="3d")
    assert isinstance(ax, Axes3D)
    return ax


#: the file formats (suffixes) kneeopt's figures are written in; a figure path without a suffix is a PNG
FIGURE_SUFFIXES = frozenset({"png", "svg", "pdf"})


def _save_options(dpi: int, tight: bool) -> dict[str, object]:
    return {"dpi": dpi, "bbox_inches": "tight"} if tight else {"dpi": dpi}


def save(fig: Figure, path: StrPath, *, dpi: int = 150, tight: bool = True) -> Path:
    """Write ``fig`` to ``path`` atomically (PNG or SVG by suffix); returns the path.

    ``tight`` crops the page to what is drawn (otherwise the figure's own size)."""
    from ..files import atomic_save_figure

    return atomic_save_figure(fig, path, **_save_options(dpi, tight))


def rendered(fig: Figure, path: StrPath, *, dpi: int = 150, tight: bool = True) -> bytes:
    """The bytes :func:`save` would write to ``path``, rendered in memory (nothing written): a command
    with several outputs renders its figure before it writes its first file."""
    from ..files import figure_bytes

    return figure_bytes(fig, path, **_save_options(dpi, tight))


#: Grood-Suntay components shown against flexion: (name, column of ``Motion.grood_suntay``, unit, its name)
GS_PANELS = ((r"$\beta$ adduction", 1, DEG, "deg"), (r"$\gamma$ internal rotation", 2, DEG, "deg"),
             ("$p_x$ anterior", 3, MM, "mm"), ("$p_y$ proximal", 4, MM, "mm"), ("$p_z$ lateral", 5, MM, "mm"))


def _gs_label(name: str, unit: str, signs: bool = False) -> str:
    return f"{name}{'(+)' if signs else ''} [{unit}]"


def plot_grood_suntay(curves: Mapping[str, Motion], path: StrPath | None = None, title: str | None = None) -> Figure:
    """Grood-Suntay angles and translations against flexion, as seed 000 Fig. 5.

    Parameters
    ----------
    curves : dict[str, Motion]
        Label -> motion (``T_fixed_moving``); each is plotted against its own flexion alpha.
        The first is drawn solid, the others dashed/dotted. The values are the motions'
        :meth:`~kneeopt.Motion.grood_suntay`: anatomical (the femur relative to the tibia, and
        the femur origin in the tibia frame) for a motion with an anatomy, whichever bone is fixed.
    path : str or Path, optional
        Where to write the figure.
    """
    fig, axes = subplots(2, 3, figsize=(11, 6))
    panels = [axes[0], axes[1], axes[3], axes[4], axes[5]]  # axes[2]: alpha against the driver
    styles = ["-", "--", ":", "-."]
    for k, (label, motion) in enumerate(curves.items()):
        gs = motion.grood_suntay()
        alpha = gs[:, 0] / DEG
        order = np.argsort(alpha) if _monotonic_like(alpha) else np.arange(len(alpha))
        for ax, (name, col, unit, unit_name) in zip(panels, GS_PANELS):
            ax.plot(alpha[order], gs[order, col] / unit, styles[k % 4], marker="o" if len(alpha) < 30 else None,
                    ms=3, label=label)
            ax.set_ylabel(_gs_label(name, unit_name))
    ax_alpha = axes[2]
    for k, (label, motion) in enumerate(curves.items()):
        gs = motion.grood_suntay()
        x = motion.driver / DEG if motion.driver is not None and motion.driver_unit == "rad" else np.arange(len(gs))
        ax_alpha.plot(x, gs[:, 0] / DEG, styles[k % 4], label=label)
    first = next(iter(curves.values()))
    ax_alpha.set_xlabel(f"{first.driver_name or 'sample'} [deg]" if first.driver is not None else "sample")
    ax_alpha.set_ylabel(r"$\alpha$ flexion [deg]")
    for ax in panels:
        ax.set_xlabel(r"flexion $\alpha$ [deg]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        _at_least_span(ax, 1e-3)
    if len(curves) > 1:
        axes[0].legend(fontsize=8)
    return finish_figure(fig, path, title)


def plot_fit(fitted: Motion, reference: Motion, path: StrPath | None = None, title: str | None = None,
             offset_mm: npt.ArrayLike | None = None, others: Mapping[str, Motion] | None = None,
             dense: Motion | None = None) -> Figure:
    """A fitted motion against its reference (seed 000 Fig. 5): beta, gamma, px, py, pz against alpha.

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

    The sixth panel is fitted minus reference per component, at the samples. Written at 130 dpi.
    """
    fig, axes = subplots(2, 3, figsize=(11, 6))
    ref = reference.grood_suntay()
    if offset_mm is not None:
        ref = ref.copy()
        ref[:, 3:] += np.asarray(offset_mm, dtype=float) * MM
    fit = fitted.grood_suntay()
    line = dense.grood_suntay() if dense is not None else fit
    curves = [("fitted", line, "-")] + [(k, m.grood_suntay(), "--") for k, m in (others or {}).items()]
    for ax, (name, col, unit, unit_name) in zip(axes, GS_PANELS):
        for label, gs, style in curves:
            o = np.argsort(gs[:, 0])
            ax.plot(gs[o, 0] / DEG, gs[o, col] / unit, style, label=label)
        if dense is not None:
            ax.plot(fit[:, 0] / DEG, fit[:, col] / unit, "x", ms=4, color="C0", label="fitted, samples")
        ax.plot(ref[:, 0] / DEG, ref[:, col] / unit, "o", ms=4, mfc="none", label="reference")
        ax.set_xlabel(r"flexion $\alpha$ [deg]")
        ax.set_ylabel(_gs_label(name, unit_name, signs=True))
        ax.grid(True, alpha=0.3)
    ax = axes[5]
    n = min(len(fit), len(ref))
    err = (fit[:n] - ref[:n]) / np.array([DEG, DEG, DEG, MM, MM, MM])
    for name, col, _, unit_name in GS_PANELS:
        ax.plot(ref[:n, 0] / DEG, err[:, col], ".-", label=f"{name.split()[0]} [{unit_name}]")
    ax.set_xlabel(r"flexion $\alpha$ [deg]")
    ax.set_ylabel("fitted - reference")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    axes[0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        save(fig, path, dpi=130)
    return fig


def _at_least_span(ax: Axes, span: float) -> None:
    """Widen the y range to ``span`` (deg or mm) around its middle where the data are constant to round-off,
    so that a quantity that does not change reads as a flat line, not as magnified 1e-11 noise."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - span / 2, mid + span / 2)


def _monotonic_like(x: FloatArray) -> bool:
    d = np.diff(x)
    return bool(np.all(d >= 0) or np.all(d <= 0))


# --------------------------------------------------------------------------- helpers


def _x_axis(x: npt.ArrayLike | None, x_label: str) -> tuple[FloatArray | None, str]:
    """(values, label) of the abscissa: ``x`` [rad] shown in degrees, or sample numbers."""
    if x is None:
        return None, "sample"
    return np.asarray(x, dtype=float).reshape(-1) / DEG, x_label


def _grid_of(n: int) -> tuple[int, int]:
    cols = 1 if n == 1 else 2
    rows = int(np.ceil(n / cols))
    return rows, cols


def finish_figure(fig: Figure, path: StrPath | None, title: str | None) -> Figure:
    """The last step of every figure: its title, a tight layout, and the file written (atomically) if asked."""
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path is not None:
        save(fig, path)
    return fig


def _poses(m: Poses) -> FloatArray:
    T = np.asarray(m.poses if isinstance(m, Motion) else m, dtype=float)
    if T.ndim == 2:
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        from ..errors import DataError

        raise DataError(f"poses must have shape (n, 4, 4), got {T.shape}")
    return T


# --------------------------------------------------------------------------- ligaments (seed 001 Fig. 6.17, 6.18)


def plot_ligament_lengths(x: npt.ArrayLike | None, lengths: Curves, prescribed: Curves | None = None,
                          path: StrPath | None = None, title: str | None = None,
                          x_label: str = r"flexion $\alpha$ [deg]", *, label: str = "obtained",
                          others: Mapping[str, Curves] | None = None) -> Figure:
    """Ligament lengths against the prescribed curves, one panel per ligament (seed 001 Fig. 6.17).

    Parameters
    ----------
    x : (n,) array [rad] or None
        Abscissa (usually flexion); None for sample numbers.
    lengths : dict[str, (n,) array]
        Obtained lengths [m] (e.g. by inverse position analysis).
    prescribed : dict[str, (n,) array], optional
        Prescribed lengths [m] at the same abscissa.
    label : str
        Legend of ``lengths``.
    others : dict[str, dict[str, (n,) array]], optional
        More sets of lengths [m] by legend (e.g. another method's), drawn as markers.
    """
    names = list(lengths)
    if not names:
        from ..errors import DataError

        raise DataError("plot_ligament_lengths: no ligament lengths given")
    rows, cols = _grid_of(len(names))
    fig, axes = subplots(rows, cols, figsize=(5.2 * cols, 3.4 * rows))
    xs, xl = _x_axis(x, x_label)
    for k, name in enumerate(names):
        ax = axes[k]
        L = np.asarray(lengths[name], dtype=float) / MM
        xx = np.arange(len(L)) if xs is None else xs
        o = np.argsort(xx, kind="stable")  # lines in the order of the abscissa
        if prescribed and name in prescribed:
            ax.plot(xx[o], np.asarray(prescribed[name], dtype=float)[o] / MM, "k--", lw=1.5, label="prescribed")
        ax.plot(xx[o], L[o], "-", color="C0", marker="o" if len(L) < 30 else None, ms=3, label=label)
        for j, (other, curves) in enumerate((others or {}).items()):
            ax.plot(xx, np.asarray(curves[name], dtype=float) / MM, "o", ms=3, color=f"C{j + 1}", label=other)
        ax.set_title(f"({chr(ord('a') + k)}) {name}")
        ax.set_xlabel(xl)
        ax.set_ylabel("length [mm]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    return finish_figure(fig, path, title)


def plot_ligament_errors(x: npt.ArrayLike | None, lengths: Curves, prescribed: Curves,
                         path: StrPath | None = None, title: str | None = None,
                         x_label: str = r"flexion $\alpha$ [deg]", *, label: str | None = None,
                         others: Mapping[str, Curves] | None = None) -> Figure:
    """Obtained minus prescribed ligament length [mm], one panel per ligament (seed 001 Fig. 6.18).

    Parameters are those of :func:`plot_ligament_lengths`; every name of ``lengths`` must be in
    ``prescribed``. Each panel's title gives the rms and largest absolute error of ``lengths``;
    ``others`` (sets of lengths by legend) are drawn as markers beside it.
    """
    from ..errors import DataError

    missing = [n for n in lengths if n not in prescribed]
    if missing or not lengths:
        raise DataError(f"plot_ligament_errors: no prescribed curve for {', '.join(missing) or 'any ligament'}; "
                        f"prescribed: {', '.join(prescribed) or '(none)'}")
    names = list(lengths)
    rows, cols = _grid_of(len(names))
    fig, axes = subplots(rows, cols, figsize=(5.2 * cols, 3.2 * rows))
    xs, xl = _x_axis(x, x_label)
    for k, name in enumerate(names):
        ax = axes[k]
        e = (np.asarray(lengths[name], dtype=float) - np.asarray(prescribed[name], dtype=float)) / MM
        xx = np.arange(len(e)) if xs is None else xs
        o = np.argsort(xx, kind="stable")
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.plot(xx[o], e[o], "-", color="C3", marker="o" if len(e) < 30 else None, ms=3, label=label)
        for j, (other, curves) in enumerate((others or {}).items()):
            eo = (np.asarray(curves[name], dtype=float) - np.asarray(prescribed[name], dtype=float)) / MM
            ax.plot(xx, eo, "o", ms=3, color=f"C{j}", label=other)
        if label is not None or others:
            ax.legend(fontsize=8)
        ax.set_title(f"({chr(ord('a') + k)}) {name}: rms {np.sqrt(np.mean(e * e)):.3g} mm, "
                     f"max {np.abs(e).max():.3g} mm", fontsize=9)
        ax.set_xlabel(xl)
        ax.set_ylabel("length error [mm]")
        ax.grid(True, alpha=0.3)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    return finish_figure(fig, path, title)


# --------------------------------------------------------------------------- closest poses (seed 001 Fig. 6.10, 6.11)


def pose_errors(goal: Poses, reached: Poses) -> tuple[FloatArray, FloatArray]:
    """Per-pose errors between goal and reached poses (n, 4, 4) or Motions.

    Returns
    -------
    axis_angles : (n, 3) [rad]
        Angle between each axis (x, y, z) of the reached pose and the same axis of the goal pose.
    distance : (n,) [m]
        Distance between the two origins.
    """
    G, R = _poses(goal), _poses(reached)
    if G.shape != R.shape:
        from ..errors import DataError

        raise DataError(f"goal has {len(G)} poses, reached {len(R)}")
    from ..geometry import axis_angles_and_distances

    return axis_angles_and_distances(G, R)


def plot_pose_errors(goal: Poses, reached: Poses, x: npt.ArrayLike | None = None, path: StrPath | None = None,
                     title: str | None = None, x_label: str = r"flexion $\alpha$ [deg]", *,
                     label: str | None = None, others: Mapping[str, Poses] | None = None) -> Figure:
    """Closest-pose errors: axis angles [deg] (seed 001 Fig. 6.10) and origin distance [mm] (Fig. 6.11).

    Parameters
    ----------
    goal, reached : Motion or (n, 4, 4) array
        Goal poses and the poses the mechanism reaches.
    x : (n,) array [rad], optional
        Abscissa; default the pose number.
    label : str, optional
        Legend prefix of ``reached`` (e.g. the method).
    others : dict[str, Motion or (n, 4, 4) array], optional
        Poses other methods reach, by legend, drawn dashed.
    """
    ang, dist = pose_errors(goal, reached)
    xs, xl = _x_axis(x, x_label)
    xx = np.arange(1, len(dist) + 1) if xs is None else xs
    if xs is None:
        xl = "pose"
    fig, (a1, a2) = subplots(1, 2, figsize=(11, 4))
    marker = "o" if len(dist) < 40 else None
    prefix = "" if label is None else f"{label}: "
    for k, (axis, colour) in enumerate(zip("xyz", ("C3", "C2", "C0"))):
        a1.plot(xx, ang[:, k] / DEG, "-", color=colour, marker=marker, ms=4, label=f"{prefix}${axis}$ axis")
    for other, poses in (others or {}).items():
        ang_o, dist_o = pose_errors(goal, poses)
        for k, (axis, colour) in enumerate(zip("xyz", ("C3", "C2", "C0"))):
            a1.plot(xx, ang_o[:, k] / DEG, "--", color=colour, label=f"{other}: ${axis}$ axis")
        a2.plot(xx, dist_o / MM, "--", color="0.5", label=other)
    a1.set_ylabel("orientation error [deg]")
    a1.set_title("angle between the axes of reached and goal pose", fontsize=9)
    a1.legend(fontsize=8)
    a2.plot(xx, dist / MM, "-", color="k", marker=marker, ms=4, label=label)
    if others:
        a2.legend(fontsize=8)
    a2.set_ylabel("position error [mm]")
    a2.set_title("distance between the origins of reached and goal pose", fontsize=9)
    for ax in (a1, a2):
        ax.set_xlabel(xl)
        ax.grid(True, alpha=0.3)
        ax.set_ylim(bottom=0.0)
    return finish_figure(fig, path, title)


# --------------------------------------------------------------------------- screw axes (seed 000 Fig. 4a)


def _equal_3d(ax: Axes3D, points: npt.ArrayLike) -> None:
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    P = P[np.isfinite(P).all(axis=1)]
    if not len(P):
        return
    c = 0.5 * (P.min(axis=0) + P.max(axis=0))
    r = 0.5 * max(float(np.ptp(P, axis=0).max()), 1e-9)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    try:
        ax.set_box_aspect((1, 1, 1))
    except AttributeError:  # pragma: no cover - old matplotlib
        pass


def plot_screw_axes(points: npt.ArrayLike, directions: npt.ArrayLike, angles: npt.ArrayLike,
                    centre: npt.ArrayLike | None = None, paths: Curves | None = None, path: StrPath | None = None,
                    title: str | None = None, frame: str = "tibia") -> Figure:
    """Screw axes with the hodograph and the paths of points (seed 000 Fig. 4a), in the fixed frame.

    Left: the axes (lines through ``points`` (k, 3) [m] along unit ``directions`` (k, 3)), the
    joint ``centre`` (3,) [m] and ``paths`` (name -> (n, 3) [m], e.g. B1 and B2). Right: the
    hodograph, the curve of the ends of ``direction * angle`` (``angles`` (k,) [rad]), in degrees.
    """
    P = np.asarray(points, dtype=float).reshape(-1, 3) / MM
    S = np.asarray(directions, dtype=float).reshape(-1, 3)
    A = np.asarray(angles, dtype=float).reshape(-1)
    if not (len(P) == len(S) == len(A)) or len(A) == 0:
        from ..errors import DataError

        raise DataError(f"plot_screw_axes: {len(P)} points, {len(S)} directions and {len(A)} angles; "
                        "need the same positive number of each")
    fig = new_figure(figsize=(11, 5))
    ax = axes_3d(fig, 1, 2, 1)
    extent = [P]
    paths = paths or {}
    for k, (name, X) in enumerate(paths.items()):
        X = np.asarray(X, dtype=float).reshape(-1, 3) / MM
        extent.append(X)
        ax.plot(X[:, 0], X[:, 1], X[:, 2], "-", color=f"C{k % 10}", lw=2, label=f"path of {name}")
        ax.scatter(*X[0], color=f"C{k % 10}", s=12)
    c = None if centre is None else np.asarray(centre, dtype=float) / MM
    span = max(float(np.ptp(np.concatenate(extent), axis=0).max()), 1.0)
    half = 0.6 * span
    for i, (p, s) in enumerate(zip(P, S)):
        base = p if c is None else p + np.dot(c - p, s) * s
        seg = np.array([base - half * s, base + half * s])
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], "-", color="purple", lw=0.7, alpha=0.6,
                label="screw axes" if i == 0 else None)
    if c is not None and np.all(np.isfinite(c)):
        ax.scatter(*c, color="gold", edgecolor="k", s=60, depthshade=False, label="joint centre", zorder=5)
        extent.append(c[None])
    _equal_3d(ax, np.concatenate(extent))
    ax.set_xlabel(f"$x_{{{frame}}}$ [mm]")
    ax.set_ylabel(f"$y_{{{frame}}}$ [mm]")
    ax.set_zlabel(f"$z_{{{frame}}}$ [mm]")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("screw axes and paths of points", fontsize=9)
    ax2 = axes_3d(fig, 1, 2, 2)
    H = S * (A / DEG)[:, None]
    ax2.plot(H[:, 0], H[:, 1], H[:, 2], "-o", color="C1", ms=2.5, label="hodograph")
    ax2.plot([0, H[0, 0]], [0, H[0, 1]], [0, H[0, 2]], "-", color="0.4", lw=0.8)
    ax2.scatter(0, 0, 0, color="k", s=10)
    _equal_3d(ax2, np.concatenate([H, np.zeros((1, 3))]))
    for setter, axis in ((ax2.set_xlabel, "x"), (ax2.set_ylabel, "y"), (ax2.set_zlabel, "z")):
        setter(rf"$\theta s_{axis}$ [deg]")
    ax2.set_title("hodograph: axis direction times rotation angle", fontsize=9)
    return finish_figure(fig, path, title)


# --------------------------------------------------------------------------- workspace (seed 001 Fig. 5.7)


def plot_workspace_frames(motion: Poses, path: StrPath | None = None, title: str | None = None, every: int = 1,
                          axis_length: float | None = None) -> Figure:
    """The frames of a motion's poses ``T_fixed_moving`` in the fixed frame (seed 001 Fig. 5.7).

    Each pose is drawn as its three axes (x red, y green, z blue) at its origin; the origins'
    path is drawn in grey. ``axis_length`` [m] defaults to a tenth of the workspace size.
    """
    T = _poses(motion)[:: max(1, int(every))]
    org = T[:, :3, 3] / MM
    span = max(float(np.ptp(org, axis=0).max()), 1.0)
    L = (axis_length / MM) if axis_length else 0.12 * span
    fig = new_figure(figsize=(6.5, 6))
    ax = axes_3d(fig, 1, 1, 1)
    ax.plot(org[:, 0], org[:, 1], org[:, 2], "-", color="0.5", lw=0.8)
    for k, colour in enumerate(("r", "g", "b")):
        E = org + L * T[:, :3, k]
        segs = np.stack([org, E], axis=1)
        for i, seg in enumerate(segs):
            ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], "-", color=colour, lw=1.0,
                    label=f"${'xyz'[k]}$ axis" if i == 0 else None)
    _equal_3d(ax, np.concatenate([org, org + L, org - L]))
    fixed, moving = (motion.fixed_frame, motion.moving_frame) if isinstance(motion, Motion) else ("fixed", "moving")
    ax.set_xlabel(f"$x_{{{fixed}}}$ [mm]")
    ax.set_ylabel(f"$y_{{{fixed}}}$ [mm]")
    ax.set_zlabel(f"$z_{{{fixed}}}$ [mm]")
    ax.legend(fontsize=8)
    ax.set_title(f"work-space of {moving} relative to {fixed}: {len(T)} poses", fontsize=9)
    return finish_figure(fig, path, title)


# --------------------------------------------------------------------------- motion tasks (seed 001 chapter 5)


def plot_motion_components(motion: Motion, path: StrPath | None = None, title: str | None = None) -> Figure:
    """The six Grood-Suntay components of a motion against time (or sample): a motion task at a glance.

    Angles alpha, beta, gamma [deg] on the left, translations px, py, pz [mm] on the right.
    """
    gs = motion.grood_suntay()
    t = motion.time if motion.time is not None else np.arange(len(gs))
    xl = "time [s]" if motion.time is not None else "sample"
    fig, (a1, a2) = subplots(1, 2, figsize=(11, 4))
    for k, name in enumerate((r"$\alpha$ flexion", r"$\beta$ adduction", r"$\gamma$ internal rotation")):
        a1.plot(t, gs[:, k] / DEG, label=name)
    for k, name in enumerate(("$p_x$", "$p_y$", "$p_z$")):
        a2.plot(t, gs[:, 3 + k] / MM, label=name)
    a1.set_ylabel("angle [deg]")
    a2.set_ylabel("translation [mm]")
    for ax in (a1, a2):
        ax.set_xlabel(xl)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return finish_figure(fig, path, title)
