"""Declarative NLPs over mechanisms: a problem is data, built once into a CasADi ``nlpsol`` and solved by IPOPT.

A :class:`Problem` says

- which mechanism parameters are free (:class:`FreeParameter`, SI bounds);
- the samples (:class:`Sample`): one configuration each, free (a variable) or fixed,
  with the driver's value at that sample;
- the residual terms (:mod:`kneeopt.nlp.terms`) whose squares make the objective;
- the hard constraints: every closure of the mechanism at every free sample and the
  driver at its sample value (and joints held at given values);
- solver options (:class:`SolverOptions`) and a seeded multi-start (:class:`MultiStart`).

:func:`build_nlp` turns it into a :class:`BuiltNLP` that can be inspected (variables with
names, units and bounds, constraints with names, the constraint Jacobian's sparsity)
before :func:`solve_nlp` runs IPOPT and returns a :class:`NLPSolution`.

NLP variables and scaling: a free parameter is a variable in mm (or deg); a free sample's
configuration is a tangent vector ``dx`` (nv,) [rad, m] in the twin's chart around the
sample's guess ``q0`` (:meth:`~kneeopt.nlp.twin.CasadiTwin.chart`), so there is no unit
quaternion constraint; auxiliary variables that terms add are in their display unit.
Closure constraints are in mm, drivers in rad (or mm).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..errors import DataError, SolverError, UnknownNameError
from ..geometry.symbolic import relative_pose
from ..kinematics.closures import closure_term
from ..model.mechanism import Mechanism
from ..units import DEG, MM, display_unit
from .expressions import driver_expression, probe_length
from .terms import ResidualTerm
from .twin import CasadiTwin

# --------------------------------------------------------------------------- problem data


@dataclass(frozen=True)
class FreeParameter:
    """A mechanism parameter that the NLP may change.

    Attributes
    ----------
    name : str
    lower, upper : float
        Bounds, SI (m or rad).
    initial : float or None
        Start value, SI (default: the mechanism's value).
    """

    name: str
    lower: float
    upper: float
    initial: float | None = None


@dataclass(frozen=True)
class Sample:
    """One configuration of the problem.

    Attributes
    ----------
    q0 : (nq,) array
        Initial guess of a free configuration (and the origin of its chart), or the value of a
        fixed one.
    driver_value : float or None
        SI value the driver is held at (a hard constraint), when the problem has a driver.
    free : bool
        False: the configuration is data, not a variable.
    label : str
    """

    q0: np.ndarray
    driver_value: float | None = None
    free: bool = True
    label: str = ""


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT settings.

    Attributes
    ----------
    max_iter : int
    tol : float
        IPOPT's overall tolerance on the scaled NLP error.
    constr_viol_tol : float
        Constraint violation tolerance (constraints in mm / rad).
    hessian : {'exact', 'limited-memory'}
    print_level : int
        IPOPT's own output, 0-12.
    extra : dict
        Any other IPOPT option, passed as is.
    """

    max_iter: int = 500
    tol: float = 1e-12
    constr_viol_tol: float = 1e-10
    hessian: str = "exact"
    print_level: int = 0
    extra: dict = field(default_factory=dict)

    def ipopt(self) -> dict:
        if self.hessian not in ("exact", "limited-memory"):
            raise UnknownNameError("hessian approximation", self.hessian, ["exact", "limited-memory"])
        o = {"max_iter": int(self.max_iter), "tol": float(self.tol), "constr_viol_tol": float(self.constr_viol_tol),
             "hessian_approximation": self.hessian, "print_level": int(self.print_level), "sb": "yes"}
        o.update(self.extra)
        return o


@dataclass(frozen=True)
class MultiStart:
    """Seeded multi-start: ``starts`` extra starts with free parameters drawn uniformly inside
    ``spread`` times their bounds around the initial value (1: the whole box), seed ``seed``.
    Two local minima are the same when every free parameter differs by less than ``tol_mm``
    (mm or deg) and the objectives by less than ``tol_objective`` (relative, plus 1e-12)."""

    starts: int = 0
    seed: int = 0
    spread: float = 1.0
    tol_mm: float = 1e-3
    tol_objective: float = 1e-6


@dataclass
class Problem:
    """An NLP over a mechanism (see the module docstring).

    Attributes
    ----------
    mechanism : Mechanism
    samples : list[Sample]
    free_parameters : list[FreeParameter]
    terms : list[ResidualTerm]
    driver : str or None
        Driver name (as :func:`kneeopt.kinematics.drivers.make_driver`); held at each sample's
        ``driver_value``.
    hold : dict[str, float]
        One-coordinate joints held at SI values at every free sample.
    closures : bool
        Impose the mechanism's closures at every free sample.
    options : SolverOptions
    multistart : MultiStart
    name : str
    """

    mechanism: Mechanism
    samples: list
    free_parameters: list
    terms: list
    driver: str | None = None
    hold: dict = field(default_factory=dict)
    closures: bool = True
    options: SolverOptions = field(default_factory=SolverOptions)
    multistart: MultiStart = field(default_factory=MultiStart)
    name: str = "problem"

    def validate(self) -> None:
        """Check names, bounds and shapes; raise typed errors that name what is wrong."""
        mech = self.mechanism
        seen = set()
        for fp in self.free_parameters:
            p = mech.parameter(fp.name)  # UnknownNameError lists the valid names
            if fp.name in seen:
                raise DataError(f"free parameter '{fp.name}' is listed twice")
            seen.add(fp.name)
            x0 = p.value if fp.initial is None else fp.initial
            u = display_unit(p.unit)
            s = MM if p.unit == "m" else DEG
            if not (np.isfinite(fp.lower) and np.isfinite(fp.upper)) or fp.lower > fp.upper:
                raise DataError(f"parameter '{fp.name}': bounds [{fp.lower / s:g}, {fp.upper / s:g}] {u} are not an interval")
            if x0 < fp.lower - 1e-15:
                raise DataError(f"parameter '{fp.name}': lower bound {fp.lower / s:g} {u} is above its initial value {x0 / s:g} {u}")
            if x0 > fp.upper + 1e-15:
                raise DataError(f"parameter '{fp.name}': upper bound {fp.upper / s:g} {u} is below its initial value {x0 / s:g} {u}")
        nq = mech.pinocchio.model.nq
        for k, s in enumerate(self.samples):
            q = np.asarray(s.q0, dtype=float)
            if q.shape != (nq,) or not np.isfinite(q).all():
                raise DataError(f"sample {k}: configuration must be {nq} finite numbers, got shape {q.shape}")
            if self.driver is not None and s.free and s.driver_value is None:
                raise DataError(f"sample {k}: the problem has driver '{self.driver}' but the sample has no driver value")
        for name in self.hold:
            js = mech.pinocchio.joints.get(name)
            if js is None or js.nq != 1:
                raise UnknownNameError("joint to hold", name, [n for n, j in mech.pinocchio.joints.items() if j.nq == 1])
        names = [t.name for t in self.terms]
        if len(set(names)) != len(names):
            raise DataError(f"residual term names must be unique, got {names}")


# --------------------------------------------------------------------------- building


@dataclass(frozen=True)
class Variable:
    """One NLP variable: ``kind`` is 'parameter', 'configuration' or 'auxiliary'; ``lower``,
    ``upper``, ``initial`` in ``unit`` (the NLP's own scaling)."""

    name: str
    kind: str
    unit: str
    lower: float
    upper: float
    initial: float


class BuildContext:
    """What a residual term sees while the problem is built (see :mod:`kneeopt.nlp.terms`).

    Attributes
    ----------
    mech : Mechanism
    twin : CasadiTwin
    theta : CasADi column
        Every parameter of the mechanism (SI), free ones as expressions of the NLP variables.
    n_samples : int
    free_names : list[str]
    """

    def __init__(self, problem: Problem, twin: CasadiTwin, theta, configurations, initial_theta):
        self.problem = problem
        self.mech = problem.mechanism
        self.twin = twin
        self.theta = theta
        self._q = configurations
        self.n_samples = len(configurations)
        self.free_names = [fp.name for fp in problem.free_parameters]
        self._initial = initial_theta
        self._frames: dict[int, dict] = {}
        self._aux: list = []
        self._data: list = []

    def parameter(self, name: str):
        """SI value of a parameter, as an expression."""
        return self.theta[self.twin.index(name)]

    def initial_value(self, name: str) -> float:
        """SI start value of a parameter."""
        return float(self._initial[self.twin.index(name)])

    def q(self, i: int):
        """Configuration (nq,) of sample ``i`` as an expression (a constant for fixed samples)."""
        return self._q[i]

    def frames(self, i: int) -> dict:
        """World placements of every link and point at sample ``i`` (cached)."""
        f = self._frames.get(i)
        if f is None:
            f = self.twin.placements(self._q[i], self.theta)
            self._frames[i] = f
        return f

    def pose(self, i: int, fixed: str | None = None, moving: str | None = None):
        """``T_fixed_moving`` at sample ``i`` (default: the mechanism's fixed and moving links)."""
        return relative_pose(self.frames(i), fixed or self.mech.fixed_link, moving or self.mech.moving_link)

    def probe_length(self, i: int, name: str):
        """Length [m] of probe ``name`` at sample ``i``."""
        return probe_length(self.mech, name, self.frames(i))

    def data(self, name: str, value):
        """A CasADi parameter holding data (reference values, targets, prescribed curves) of the shape
        of ``value``, whose value a built NLP can change between solves (:meth:`BuiltNLP.set_data`)."""
        value = np.asarray(value, dtype=float)
        if any(name == n for n, _, _ in self._data):
            raise DataError(f"data '{name}' is declared twice")
        rows = int(value.size)
        sym = ca.SX.sym(name, rows)
        self._data.append((name, sym, value.copy()))
        return sym if value.ndim else sym[0]

    def add_variable(self, name: str, lower: float, upper: float, initial: float, unit: str):
        """Add an auxiliary NLP variable (in ``unit``, e.g. mm) and return its symbol."""
        s = ca.SX.sym(name)
        self._aux.append((s, Variable(name, "auxiliary", unit, float(lower), float(upper), float(initial))))
        return s


@dataclass
class BuiltNLP:
    """A problem turned into CasADi expressions, ready for IPOPT, open to inspection.

    Attributes
    ----------
    problem : Problem
    variables : list[Variable]
    constraints : list[str]
        One name per row of ``g`` (e.g. ``'s3.d11 [mm]'``).
    x, f, g : CasADi expressions
    lbx, ubx, x0, lbg, ubg : arrays
    term_errors : dict[str, (CasADi column, unit)]
        ``'<term>.<group>'`` -> unweighted errors, for RMS reports.
    term_objectives : dict[str, CasADi scalar]
    build_time_s : float
    """

    problem: Problem
    twin: CasadiTwin
    variables: list
    constraints: list
    x: object
    f: object
    g: object
    lbx: np.ndarray
    ubx: np.ndarray
    x0: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    term_errors: dict
    term_objectives: dict
    build_time_s: float
    _layout: dict
    _functions: dict = field(default_factory=dict)
    p: object = None
    p_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _data_slices: dict = field(default_factory=dict)

    # ------------------------------------------------------------------ data
    @property
    def data_names(self) -> list[str]:
        """Names of the data the NLP takes as CasADi parameters (:meth:`BuildContext.data`)."""
        return list(self._data_slices)

    def data(self, name: str) -> np.ndarray:
        """Current value of data ``name``, in its shape."""
        sl, shape = self._slice(name)
        return self.p_values[sl].reshape(shape).copy()

    def _slice(self, name: str):
        try:
            return self._data_slices[name]
        except KeyError:
            raise UnknownNameError("NLP data", name, self.data_names) from None

    def set_data(self, **values) -> BuiltNLP:
        """Give data new values (same shapes) for the next solves: the same build serves many solves."""
        for name, v in values.items():
            sl, shape = self._slice(name)
            v = np.asarray(v, dtype=float)
            if v.shape != shape:
                raise DataError(f"NLP data '{name}' has shape {shape}, got {v.shape}")
            self.p_values[sl] = v.reshape(-1)
        for k in [k for k in self._functions if not k.startswith("_")]:
            del self._functions[k]
        return self

    # ------------------------------------------------------------------ inspection
    @property
    def n_variables(self) -> int:
        return int(self.x.numel())

    @property
    def n_constraints(self) -> int:
        return int(self.g.numel())

    def variable_names(self) -> list[str]:
        return [v.name for v in self.variables]

    def jacobian_sparsity(self):
        """Constraint Jacobian sparsity as a scipy CSR matrix of booleans (n_constraints x n_variables)."""
        import scipy.sparse as sp

        S = ca.jacobian_sparsity(self.g, self.x)
        r, c = S.get_triplet()
        return sp.csr_matrix((np.ones(len(r), dtype=bool), (r, c)), shape=(S.size1(), S.size2()))

    def summary(self) -> str:
        """A readable description of the variables, bounds and constraints."""
        lines = [f"problem '{self.problem.name}': {self.n_variables} variables, {self.n_constraints} constraints, "
                 f"{self.jacobian_sparsity().nnz} constraint Jacobian non-zeros"]
        for v in self.variables:
            if v.kind != "configuration":
                lines.append(f"  {v.kind:<13} {v.name:<24} [{v.lower:.6g}, {v.upper:.6g}] {v.unit}, start {v.initial:.6g}")
        nconf = sum(v.kind == "configuration" for v in self.variables)
        lines.append(f"  configuration variables: {nconf} (tangent coordinates, rad or m)")
        return "\n".join(lines)

    # ------------------------------------------------------------------ numbers
    def function(self, name: str) -> ca.Function:
        """Cached CasADi functions of x: 'f', 'g', 'grad_f', 'jac_g', 'errors', 'theta', 'q'."""
        fn = self._functions.get(name)
        if fn is None:
            fn = self._function_xp(name)
            p = ca.DM(self.p_values)
            x = ca.SX.sym("x", self.x.numel())
            fn = ca.Function(name, [x], fn.call([x, p]))
            self._functions[name] = fn
        return fn

    def _function_xp(self, name: str) -> ca.Function:
        """The function ``name`` of (x, p), cached across data changes."""
        key = f"_xp_{name}"
        fn = self._functions.get(key)
        if fn is None:
            x, p = self.x, self.p
            if name == "f":
                fn = ca.Function("f", [x, p], [self.f])
            elif name == "g":
                fn = ca.Function("g", [x, p], [self.g])
            elif name == "grad_f":
                fn = ca.Function("grad_f", [x, p], [ca.gradient(self.f, x)])
            elif name == "jac_g":
                fn = ca.Function("jac_g", [x, p], [ca.jacobian(self.g, x)])
            elif name == "errors":
                keys = list(self.term_errors)
                fn = ca.Function("errors", [x, p], [self.term_errors[k][0] for k in keys] or [ca.SX.zeros(0, 1)])
            elif name == "theta":
                fn = ca.Function("theta", [x, p], [self._layout["theta"]])
            elif name == "q":
                fn = ca.Function("q", [x, p], [ca.horzcat(*self._layout["q"]).T if self._layout["q"] else ca.SX.zeros(0, 1)])
            else:
                raise UnknownNameError("function", name, ["f", "g", "grad_f", "jac_g", "errors", "theta", "q"])
            self._functions[key] = fn
        return fn

    def objective(self, x) -> float:
        return float(self.function("f")(x))

    def theta(self, x) -> np.ndarray:
        """Every mechanism parameter (SI, twin order) at NLP point ``x``."""
        return np.array(self.function("theta")(x)).reshape(-1)

    def configurations(self, x) -> np.ndarray:
        """(n_samples, nq) configurations at ``x`` (quaternions normalised)."""
        Q = np.array(self.function("q")(x)).reshape(len(self.problem.samples), -1)
        return _normalise_quaternions(self.twin, Q)

    def parameters(self, x) -> dict[str, float]:
        """Free parameter values (SI) at ``x``."""
        th = self.theta(x)
        return {fp.name: float(th[self.twin.index(fp.name)]) for fp in self.problem.free_parameters}

    def auxiliary(self, x) -> dict[str, float]:
        x = np.asarray(x, dtype=float).reshape(-1)
        return {v.name: float(x[k]) for k, v in enumerate(self.variables) if v.kind == "auxiliary"}

    def rms_errors(self, x) -> dict[str, dict]:
        """Per term and group: ``{'value': RMS, 'max': max abs, 'unit': ...}``."""
        if not self.term_errors:
            return {}
        out = self.function("errors")(x)
        out = out if isinstance(out, (list, tuple)) else [out]
        res = {}
        for (k, (_, unit)), e in zip(self.term_errors.items(), out):
            e = np.array(e).reshape(-1)
            res[k] = {"value": float(np.sqrt(np.mean(e * e))) if e.size else 0.0,
                      "max": float(np.abs(e).max()) if e.size else 0.0, "unit": unit}
        return res

    def constraint_violation(self, x) -> float:
        g = np.array(self.function("g")(x)).reshape(-1)
        if g.size == 0:
            return 0.0
        return float(np.max(np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0)))

    def start_point(self, parameter_values: dict[str, float] | None = None) -> np.ndarray:
        """``x0`` with some free parameters (SI) replaced."""
        x0 = self.x0.copy()
        for name, v in (parameter_values or {}).items():
            k = self._layout["param_index"][name]
            x0[k] = v / self._layout["param_scale"][name]
        return x0

    def solver(self) -> ca.Function:
        """The IPOPT ``nlpsol`` (created on first use)."""
        s = self._functions.get("_solver")
        if s is None:
            opts = {"ipopt": self.problem.options.ipopt(), "print_time": False}
            s = _nlpsol_checked(self.problem.name, {"x": self.x, "p": self.p, "f": self.f, "g": self.g}, opts)
            self._functions["_solver"] = s
        return s


class IpoptOptionError(SolverError):
    """IPOPT refused a solver option; the message holds IPOPT's own words."""


def _nlpsol_checked(name: str, nlp: dict, opts: dict) -> ca.Function:
    """``casadi.nlpsol`` with IPOPT; when IPOPT refuses an option, raise :class:`IpoptOptionError`
    with what IPOPT printed about it. IPOPT prints from C++ to the process's standard output (or,
    through CasADi's Python module, to ``sys.stdout``), so both are captured while the solver is
    created; on success anything captured is passed on to ``sys.stdout``."""
    import contextlib
    import io
    import os
    import sys
    import tempfile

    def create():
        try:
            return ca.nlpsol("solver", "ipopt", nlp, opts), None
        except RuntimeError as exc:
            return None, exc

    sys.stdout.flush()
    python_side = io.StringIO()
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        try:
            saved = os.dup(1)
        except OSError:  # no standard output at all: nothing to capture there
            saved = None
        if saved is not None:
            os.dup2(tmp.fileno(), 1)
        try:
            with contextlib.redirect_stdout(python_side):
                solver, failure = create()
        finally:
            if saved is not None:
                os.dup2(saved, 1)
                os.close(saved)
        tmp.seek(0)
        printed = tmp.read().decode("utf-8", "replace") + python_side.getvalue()
    if failure is None:
        if printed:
            sys.stdout.write(printed)
        return solver
    words = _ipopt_option_words(printed) or " ".join(str(failure).split())
    raise IpoptOptionError(f"IPOPT refused the solver options of problem '{name}': {words}") from None


def _ipopt_option_words(printed: str) -> str:
    """IPOPT's lines about a refused option: the refusal, then the valid range or settings it documents."""
    lines = [ln.strip() for ln in printed.splitlines() if ln.strip()]
    out = []
    for k, ln in enumerate(lines):
        if "is not a valid setting for Option" not in ln and not ln.lower().startswith("unknown option"):
            continue
        out.append(ln)
        doc = lines[k + 1:k + 14]
        rng = next((d for d in doc if "<" in d and "(" in d and ")" in d), None)
        if rng is not None:
            out.append(f"valid: {rng}")
        elif "Valid Settings:" in doc:
            i = doc.index("Valid Settings:") + 1
            settings = []
            for d in doc[i:]:
                if d.startswith("Default") or d.startswith("###"):
                    break
                settings.append(d.split(" ")[0])
            out.append("valid: " + ", ".join(settings))
    return "; ".join(out)


def _normalise_quaternions(twin: CasadiTwin, Q: np.ndarray) -> np.ndarray:
    Q = Q.copy()
    for j in twin.joints.values():
        if j.type == "spherical":
            sl = slice(j.idx_q, j.idx_q + 4)
        elif j.type == "floating":
            sl = slice(j.idx_q + 3, j.idx_q + 7)
        else:
            continue
        Q[:, sl] /= np.linalg.norm(Q[:, sl], axis=1, keepdims=True)
    return Q


def build_nlp(problem: Problem) -> BuiltNLP:
    """Turn a :class:`Problem` into CasADi expressions and bounds (no solve).

    Raises
    ------
    UnknownNameError, DataError
        From :meth:`Problem.validate` and from the terms.
    """
    t0 = time.perf_counter()
    problem.validate()
    mech = problem.mechanism
    twin = CasadiTwin(mech)
    theta0 = twin.theta0()
    variables: list[Variable] = []
    xs: list = []
    # free parameters, in mm / deg
    theta = ca.SX(ca.DM(theta0))
    param_index, param_scale = {}, {}
    for fp in problem.free_parameters:
        p = mech.parameter(fp.name)
        s = MM if p.unit == "m" else DEG
        sym = ca.SX.sym(fp.name)
        init = p.value if fp.initial is None else fp.initial
        theta0[twin.index(fp.name)] = init
        theta[twin.index(fp.name)] = sym * s
        param_index[fp.name] = len(variables)
        param_scale[fp.name] = s
        variables.append(Variable(fp.name, "parameter", display_unit(p.unit), fp.lower / s, fp.upper / s, init / s))
        xs.append(sym)
    # configurations, as tangent vectors in the twin's chart
    configurations = []
    rot_v = _rotational_tangent(twin)
    for k, smp in enumerate(problem.samples):
        q0 = np.asarray(smp.q0, dtype=float)
        if not smp.free or twin.nv == 0:
            configurations.append(ca.SX(ca.DM(q0)))
            continue
        dx = ca.SX.sym(f"dx{k}", twin.nv)
        configurations.append(twin.chart(q0, dx))
        for a in range(twin.nv):
            lim = np.pi if rot_v[a] else np.inf
            variables.append(Variable(f"s{k}.dx{a}", "configuration", "rad" if rot_v[a] else "m", -lim, lim, 0.0))
        xs.append(dx)
    ctx = BuildContext(problem, twin, theta, configurations, theta0)
    # residual terms
    f = ca.SX(0)
    term_errors, term_objectives = {}, {}
    for t in problem.terms:
        if not isinstance(t, ResidualTerm):
            raise DataError(f"term {t!r} is not a ResidualTerm")
        out = t.build(ctx)
        r = out.residual
        ft = ca.sumsqr(r) if r.numel() else ca.SX(0)
        term_objectives[t.name] = ft
        f = f + ft
        for g_name, e in out.errors.items():
            term_errors[f"{t.name}.{g_name}"] = (e, out.units.get(g_name, ""))
    for s, v in ctx._aux:
        xs.append(s)
        variables.append(v)
    x = ca.vertcat(*xs) if xs else ca.SX.zeros(0, 1)
    # hard constraints
    g_rows, g_names = [], []
    pin_joints = mech.pinocchio.joints
    closure_terms = [closure_term(c, mech) for c in mech.closures] if problem.closures else []
    for k, smp in enumerate(problem.samples):
        frames = ctx.frames(k)
        rows, names = [], []
        for t in closure_terms:
            e = t.expression(frames, theta, twin.index, configurations[k]) / (MM if t.unit == "m" else 1.0)
            rows.append(e)
            u = "mm" if t.unit == "m" else t.unit
            names += [f"s{k}.{t.name}[{a}] [{u}]" for a in range(e.numel())] if e.numel() > 1 else [f"s{k}.{t.name} [{u}]"]
        if problem.driver is not None and smp.driver_value is not None:
            v, unit = driver_expression(mech, problem.driver, frames, configurations[k], pin_joints)
            scale = MM if unit == "m" else 1.0
            rows.append((v - ctx.data(f"s{k}.driver_value", smp.driver_value)) / scale)
            names.append(f"s{k}.{problem.driver} [{'mm' if unit == 'm' else 'rad'}]")
        for jn, val in problem.hold.items():
            js = pin_joints[jn]
            rows.append(configurations[k][js.idx_q] - val)
            names.append(f"s{k}.hold_{jn}")
        for e, nm in zip(_split_rows(rows), names):
            if smp.free or ca.depends_on(e, x):
                g_rows.append(e)
                g_names.append(nm)
    g = ca.vertcat(*g_rows) if g_rows else ca.SX.zeros(0, 1)
    lbx = np.array([v.lower for v in variables])
    ubx = np.array([v.upper for v in variables])
    x0 = np.array([v.initial for v in variables])
    layout = {"theta": theta, "q": configurations, "param_index": param_index, "param_scale": param_scale}
    slices, offset = {}, 0
    for name, _, value in ctx._data:
        slices[name] = (slice(offset, offset + value.size), value.shape)
        offset += value.size
    p = ca.vertcat(*[sym for _, sym, _ in ctx._data]) if ctx._data else ca.SX.zeros(0, 1)
    p_values = np.concatenate([v.reshape(-1) for _, _, v in ctx._data]) if ctx._data else np.zeros(0)
    return BuiltNLP(problem, twin, variables, g_names, x, f, g, lbx, ubx, x0, np.zeros(len(g_names)),
                    np.zeros(len(g_names)), term_errors, term_objectives, time.perf_counter() - t0, layout,
                    p=p, p_values=p_values, _data_slices=slices)


def _split_rows(rows):
    out = []
    for r in rows:
        for i in range(r.numel()):
            out.append(r[i])
    return out


def _rotational_tangent(twin: CasadiTwin) -> np.ndarray:
    rot = np.zeros(twin.nv, dtype=bool)
    for j in twin.joints.values():
        if j.type in ("revolute", "continuous"):
            rot[j.idx_v] = True
        elif j.type == "spherical":
            rot[j.idx_v:j.idx_v + 3] = True
        elif j.type == "floating":
            rot[j.idx_v + 3:j.idx_v + 6] = True
    return rot


# --------------------------------------------------------------------------- solving


IPOPT_SOLVED = ("Solve_Succeeded",)


@dataclass(frozen=True)
class StartResult:
    """One start of a multi-start: its objective, IPOPT status, iterations and free parameters (SI)."""

    index: int
    status: str
    objective: float
    iterations: int
    parameters: dict
    solve_time_s: float


@dataclass
class NLPSolution:
    """The result of :func:`solve_nlp`.

    Attributes
    ----------
    status : str
        'solved', or IPOPT's failure in words (e.g. 'maximum iterations exceeded').
    objective : float
    iterations : int
        IPOPT iterations of the best start.
    solve_time_s : float
        Wall time of all starts (IPOPT only, the build excluded).
    build_time_s : float
    x : (n,) array
    parameters, initial_parameters : dict[str, float]
        Free parameters, SI.
    configurations : (n_samples, nq) array
    auxiliary : dict[str, float]
    rms_errors : dict[str, dict]
        See :meth:`BuiltNLP.rms_errors`.
    constraint_violation : float
        Largest violation (mm or rad).
    mechanism : Mechanism
        The mechanism with the solution's parameters.
    starts : list[StartResult]
    distinct_minima : int
        Distinct local minima among the successful starts.
    """

    status: str
    objective: float
    iterations: int
    solve_time_s: float
    build_time_s: float
    x: np.ndarray
    parameters: dict
    initial_parameters: dict
    configurations: np.ndarray
    auxiliary: dict
    rms_errors: dict
    constraint_violation: float
    mechanism: Mechanism
    starts: list
    distinct_minima: int
    built: BuiltNLP | None = None

    @property
    def success(self) -> bool:
        return self.status == "solved"


def _status_words(stats: dict) -> str:
    rs = stats.get("return_status", "unknown")
    if rs in IPOPT_SOLVED:
        return "solved"
    return rs.replace("_", " ").lower()


def _run(built: BuiltNLP, x0: np.ndarray):
    solver = built.solver()
    t0 = time.perf_counter()
    sol = solver(x0=x0, p=built.p_values, lbx=built.lbx, ubx=built.ubx, lbg=built.lbg, ubg=built.ubg)
    dt = time.perf_counter() - t0
    stats = solver.stats()
    x = np.array(sol["x"]).reshape(-1)
    return x, float(sol["f"]), _status_words(stats), int(stats.get("iter_count", -1)), dt


def solve_nlp(built: BuiltNLP, progress=None, raise_on_failure: bool = False) -> NLPSolution:
    """Solve a built problem with IPOPT (with the problem's multi-start, if any).

    Parameters
    ----------
    built : BuiltNLP
    progress : callable, optional
        Called as ``progress(done, total)`` after every start.
    raise_on_failure : bool
        Raise :class:`~kneeopt.errors.SolverError` (keeping the problem) when no start is solved.

    Returns
    -------
    NLPSolution
        The best solved start (or the best start when none is solved).
    """
    problem = built.problem
    ms = problem.multistart
    starts = [built.x0]
    rng = np.random.default_rng(ms.seed)
    pk = [k for k, v in enumerate(built.variables) if v.kind == "parameter"]
    for _ in range(int(ms.starts)):
        x = built.x0.copy()
        for k in pk:
            v = built.variables[k]
            lo = v.initial + ms.spread * (v.lower - v.initial)
            hi = v.initial + ms.spread * (v.upper - v.initial)
            x[k] = rng.uniform(lo, hi)
        starts.append(x)
    results, xs = [], []
    total = 0.0
    for i, x0 in enumerate(starts):
        x, fval, status, iters, dt = _run(built, x0)
        total += dt
        results.append(StartResult(i, status, fval, iters, built.parameters(x), dt))
        xs.append(x)
        if progress:
            progress(i + 1, len(starts))
    ok = [i for i, r in enumerate(results) if r.status == "solved"]
    pool = ok or list(range(len(results)))
    best = min(pool, key=lambda i: results[i].objective)
    x = xs[best]
    distinct = _count_distinct([xs[i] for i in ok], [results[i].objective for i in ok], pk, ms)
    init = {fp.name: (problem.mechanism.value(fp.name) if fp.initial is None else fp.initial) for fp in problem.free_parameters}
    params = built.parameters(x)
    sol = NLPSolution(
        status=results[best].status, objective=results[best].objective, iterations=results[best].iterations,
        solve_time_s=total, build_time_s=built.build_time_s, x=x, parameters=params, initial_parameters=init,
        configurations=built.configurations(x), auxiliary=built.auxiliary(x), rms_errors=built.rms_errors(x),
        constraint_violation=built.constraint_violation(x), mechanism=problem.mechanism.with_parameters(params),
        starts=results, distinct_minima=distinct, built=built,
    )
    if raise_on_failure and not sol.success:
        raise SolverError(f"IPOPT did not solve problem '{problem.name}': {sol.status}", problem=built, status=sol.status)
    return sol


def _count_distinct(xs, fs, pk, ms: MultiStart) -> int:
    reps: list[tuple[np.ndarray, float]] = []
    for x, fv in zip(xs, fs):
        p = x[pk]
        same = any(np.max(np.abs(p - rp)) < ms.tol_mm and abs(fv - rf) <= ms.tol_objective * max(abs(rf), abs(fv)) + 1e-12
                   for rp, rf in reps)
        if not same:
            reps.append((p, fv))
    return len(reps)
