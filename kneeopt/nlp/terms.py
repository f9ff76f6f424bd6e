"""Residual terms of an NLP: a small base and the terms kneeopt ships.

Every objective in kneeopt is a sum of squares. A term contributes a vector of
dimensionless *weighted residuals* ``r`` (objective ``sum(r**2)``) and, for
reports, its *errors* in display units (mm, deg), grouped by name.

How to add a residual term
--------------------------
Subclass :class:`ResidualTerm`, give it a ``name``, and write one method,
``build(ctx)``, that returns a :class:`TermOutput`. ``ctx`` is the
:class:`~kneeopt.nlp.problem.BuildContext` of the problem being built: it hands
out CasADi expressions of everything the mechanism knows at every sample
(``ctx.frames(i)``, ``ctx.pose(i)``, ``ctx.probe_length(i, name)``,
``ctx.q(i)``), of its parameters (``ctx.theta``, ``ctx.parameter(name)``), and
can add auxiliary variables (``ctx.add_variable``). Jacobians and Hessians come
from CasADi's automatic differentiation of these expressions, so a term never
writes derivatives by hand; the contract test in ``tests/test_nlp_terms.py``
checks every shipped term's gradient against finite differences. Example::

    class ProbeAtLeast(ResidualTerm):
        def __init__(self, probe, length_m, weight_per_mm=1.0):
            self.name, self.probe, self.length, self.w = f"{probe}_min", probe, length_m, weight_per_mm

        def build(self, ctx):
            e = [(ctx.probe_length(i, self.probe) - self.length) / MM for i in range(ctx.n_samples)]
            e = ca.vertcat(*e)
            return TermOutput(self.w * ca.fmin(e, 0), {"length": e}, {"length": "mm"})
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import DataError, UnknownNameError
from ..geometry.symbolic import anatomical_grood_suntay, vee
from ..motion import Motion
from ..units import DEG, MM

GS_QUANTITIES = ("alpha", "beta", "gamma", "px", "py", "pz")
GS_UNITS = {"alpha": "deg", "beta": "deg", "gamma": "deg", "px": "mm", "py": "mm", "pz": "mm"}
_SCALE = {"deg": DEG, "mm": MM}


@dataclass
class TermOutput:
    """What a term contributes.

    Attributes
    ----------
    residual : CasADi column (k,)
        Weighted, dimensionless residuals; the term adds ``sum(residual**2)`` to the objective.
    errors : dict[str, CasADi column]
        Unweighted errors per group, in the group's unit, for RMS reports.
    units : dict[str, str]
        Unit of each group ('mm', 'deg', ...).
    """

    residual: object
    errors: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)


class ResidualTerm(ABC):
    """Base of every residual term: a ``name`` and ``build(ctx) -> TermOutput``."""

    name: str = "term"

    @abstractmethod
    def build(self, ctx) -> TermOutput:
        """Residual expressions of this term for the problem being built (see :class:`TermOutput`)."""


# --------------------------------------------------------------------------- Grood-Suntay error (seed 000 Eq. 2.21)


class GroodSuntayTerm(ResidualTerm):
    """Grood-Suntay angle and translation errors against a reference motion (seed 000 Eq. 2.21-2.23).

    For each quantity x in beta, gamma, px, py, pz (alpha too, if weighted) the seed's indicator is
    ``Delta_x = 1 / (n z_x^2) sum_i (x_s(alpha_i) - x_r(alpha_i))^2`` with ``z_x`` the range of x in
    the reference; the term's objective is ``sum_x w_x Delta_x`` (Eq. 2.23 without the penalty: here
    feasibility is a hard constraint). Residuals: ``sqrt(w_x / n) (x_s - x_r) / z_x``.

    Parameters
    ----------
    reference : Motion
        ``T_fixed_moving`` of the reference, one pose per sample of the problem, in order; its
        :meth:`~kneeopt.Motion.grood_suntay` values are compared with the mechanism's anatomical
        ones (femur relative to tibia in the bones' anatomical frames, whichever is fixed).
    weights : dict[str, float]
        w_x per quantity (names in ``GS_QUANTITIES``); missing quantities have weight 0.
    normalise : {'range', 'none'}
        'range': divide by the reference range z_x (Eq. 2.21); 'none': z_x = 1 deg or 1 mm.
    translation_offset : {'fixed', 'free'}
        'free' adds three variables ``offset_x/y/z`` [mm] to the reference translation: for
        references given relative to an unknown origin (displacements from full extension).
    offset_bound_mm : float
        Bound of the free offset, +-.
    samples : sequence of int, optional
        Problem samples the reference poses belong to (default: all, in order).
    """

    def __init__(self, reference: Motion, weights: dict, normalise: str = "range",
                 translation_offset: str = "fixed", offset_bound_mm: float = 50.0, samples=None, name="grood_suntay"):
        self.name = name
        for k in weights:
            if k not in GS_QUANTITIES:
                raise UnknownNameError("Grood-Suntay quantity", k, GS_QUANTITIES)
        self.weights = {k: float(v) for k, v in weights.items() if float(v) != 0.0}
        if normalise not in ("range", "none"):
            raise UnknownNameError("normalisation", normalise, ["range", "none"])
        if translation_offset not in ("fixed", "free"):
            raise UnknownNameError("translation offset mode", translation_offset, ["fixed", "free"])
        self.reference = reference
        self.normalise = normalise
        self.translation_offset = translation_offset
        self.offset_bound_mm = float(offset_bound_mm)
        self.samples = None if samples is None else list(samples)
        ref = self.reference_values()
        self.ranges = {}
        for k in self.weights:
            if normalise == "range":
                z = float(ref[k].max() - ref[k].min())
                if not np.isfinite(z) or z <= 1e-12:
                    raise DataError(f"reference range z_{k} is zero: {k} is constant in the reference; "
                                    f"give it weight 0 or use normalise = 'none'")
            else:
                z = 1.0
            self.ranges[k] = z

    def reference_values(self) -> dict[str, np.ndarray]:
        """Reference quantities per sample in display units (deg, mm)."""
        gs = self.reference.grood_suntay()
        return {k: gs[:, j] / _SCALE[GS_UNITS[k]] for j, k in enumerate(GS_QUANTITIES)}

    def offset_variable_names(self) -> dict[str, str]:
        """The auxiliary variables [mm] of a free offset by axis (``'x'``...): one per weighted translation."""
        if self.translation_offset != "free":
            return {}
        return {k[1]: f"{self.name}.offset_{k[1]}" for k in ("px", "py", "pz") if k in self.weights}

    def offset_mm(self, auxiliary: dict) -> np.ndarray | None:
        """The fitted offset (3,) [mm] from a solution's ``auxiliary`` values (an unweighted axis: 0), or None
        when the offset is fixed."""
        names = self.offset_variable_names()
        if not names:
            return None
        return np.array([float(auxiliary[names[a]]) if a in names else 0.0 for a in "xyz"])

    def build(self, ctx) -> TermOutput:
        idx = list(range(ctx.n_samples)) if self.samples is None else self.samples
        if len(idx) != len(self.reference):
            raise DataError(f"term '{self.name}': the reference has {len(self.reference)} poses for {len(idx)} samples")
        ref = self.reference_values()
        offset = None
        if self.translation_offset == "free":
            b = self.offset_bound_mm
            offset = {f"p{axis}": ctx.add_variable(name, -b, b, 0.0, "mm")
                      for axis, name in self.offset_variable_names().items()}
        n = len(idx)
        residual, errors, units = [], {}, {}
        model = {k: [] for k in GS_QUANTITIES}
        for i in idx:
            gs = anatomical_grood_suntay(ctx.frames(i), ctx.mech.anatomy)
            for k in GS_QUANTITIES:
                model[k].append(gs[k] / _SCALE[GS_UNITS[k]])
        for k in GS_QUANTITIES:
            xs = ca.vertcat(*model[k])
            xr = ctx.data(f"{self.name}.reference_{k}", ref[k])  # a CasADi parameter: re-solvable with new data
            if offset is not None and k in offset:
                xr = xr + offset[k]
            e = xs - xr
            if k in self.weights:
                residual.append(np.sqrt(self.weights[k] / n) / self.ranges[k] * e)
                errors[k] = e
                units[k] = GS_UNITS[k]
        return TermOutput(ca.vertcat(*residual) if residual else ca.SX.zeros(0, 1), errors, units)


# --------------------------------------------------------------------------- pose error on SE(3)


class PoseTerm(ResidualTerm):
    """Pose error on SE(3) against target poses ``T_fixed_moving``, one per sample.

    Residual per sample: ``w_rot * e_R / 1 deg`` and ``w_pos * e_p / 1 mm`` with
    ``e_R = vee(R_t^T R - R^T R_t) / 2`` (the rotation vector of ``R_t^T R`` to first order,
    in the moving frame; exactly ``sin(angle) * axis``) and ``e_p = p - p_t`` in the fixed
    frame. So ``w_rot`` is per degree, ``w_pos`` per millimetre: ``w_rot = w_pos = 1`` weighs
    1 deg like 1 mm. Either may be a 3-vector (per axis).

    Parameters
    ----------
    targets : Motion
    w_rot, w_pos : float or (3,) array
    fixed, moving : str, optional
        Frames of the pose (default: the mechanism's fixed and moving links).
    samples : sequence of int, optional
    """

    def __init__(self, targets: Motion, w_rot=1.0, w_pos=1.0, fixed=None, moving=None, samples=None, name="pose"):
        self.name = name
        self.targets = targets
        self.w_rot = np.broadcast_to(np.asarray(w_rot, dtype=float), (3,)).copy()
        self.w_pos = np.broadcast_to(np.asarray(w_pos, dtype=float), (3,)).copy()
        self.fixed, self.moving = fixed, moving
        self.samples = None if samples is None else list(samples)

    def build(self, ctx) -> TermOutput:
        idx = list(range(ctx.n_samples)) if self.samples is None else self.samples
        if len(idx) != len(self.targets):
            raise DataError(f"term '{self.name}': {len(self.targets)} target poses for {len(idx)} samples")
        res, erot, epos = [], [], []
        for k, i in enumerate(idx):
            T = ctx.pose(i, self.fixed, self.moving)
            # the targets stay constants: as CasADi parameters they change IPOPT's rounding on the shipped
            # 4-DoF problems (arredondo2019_mri: 1e-6 relative in the Gauss-Newton baseline that follows)
            Rt = ca.DM(self.targets.poses[k, :3, :3])
            pt = ca.DM(self.targets.poses[k, :3, 3])
            er = vee(Rt.T @ T.R) / DEG
            ep = (T.p - pt) / MM
            res += [ca.DM(self.w_rot) * er, ca.DM(self.w_pos) * ep]
            erot.append(er)
            epos.append(ep)
        return TermOutput(ca.vertcat(*res), {"rotation": ca.vertcat(*erot), "translation": ca.vertcat(*epos)},
                          {"rotation": "deg", "translation": "mm"})


# --------------------------------------------------------------------------- probe length against a curve


class ProbeLengthTerm(ResidualTerm):
    """A probe's (ligament's) length against a prescribed curve: ``w (L_i - L*_i) / 1 mm``.

    Parameters
    ----------
    probe : str
        Probe name of the mechanism.
    lengths_m : (n,) array
        Prescribed length per sample [m]; NaN is refused.
    weight : float
        Per millimetre.
    samples : sequence of int, optional
    """

    def __init__(self, probe: str, lengths_m, weight: float = 1.0, samples=None, name=None):
        self.probe = probe
        self.name = name or f"probe_{probe}"
        self.lengths = np.asarray(lengths_m, dtype=float).reshape(-1)
        bad = ~np.isfinite(self.lengths)
        if bad.any():
            raise DataError(f"term '{self.name}': prescribed length {int(np.flatnonzero(bad)[0])} is not finite")
        self.weight = float(weight)
        self.samples = None if samples is None else list(samples)

    def build(self, ctx) -> TermOutput:
        idx = list(range(ctx.n_samples)) if self.samples is None else self.samples
        if len(idx) != len(self.lengths):
            raise DataError(f"term '{self.name}': {len(self.lengths)} lengths for {len(idx)} samples")
        target = ctx.data(f"{self.name}.lengths", self.lengths)  # [m], a CasADi parameter
        e = ca.vertcat(*[(ctx.probe_length(i, self.probe) - target[k]) / MM for k, i in enumerate(idx)])
        return TermOutput(self.weight * e, {"length": e}, {"length": "mm"})


# --------------------------------------------------------------------------- regularisation


class RegularisationTerm(ResidualTerm):
    """Pull free parameters toward their initial values: ``sqrt(w) (theta - theta_0) / 1 mm (or deg)``.

    Parameters
    ----------
    weight : float
        Per mm^2 (or deg^2) of squared deviation; 0 disables the term.
    names : sequence of str, optional
        Parameters (default: every free parameter).
    """

    def __init__(self, weight: float, names=None, name="regularisation"):
        self.name = name
        self.weight = float(weight)
        self.names = None if names is None else list(names)

    def build(self, ctx) -> TermOutput:
        names = ctx.free_names if self.names is None else self.names
        e, shown = [], set()
        for n in names:
            p = ctx.mech.parameter(n)
            scale = MM if p.unit == "m" else DEG
            shown.add("mm" if p.unit == "m" else "deg")
            e.append((ctx.parameter(n) - ctx.initial_value(n)) / scale)
        e = ca.vertcat(*e) if e else ca.SX.zeros(0, 1)
        unit = "mm or deg" if len(shown) > 1 else (shown.pop() if shown else "mm")
        return TermOutput(np.sqrt(self.weight) * e, {"deviation": e}, {"deviation": unit})
