"""Domain assertion helpers shared by the tests."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parents[1]
SPHERICAL_URDF = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"


def assert_loop_closed(solver, q, tol_m: float = 1e-12):
    """Every closure residual of ``solver``'s mechanism at ``q`` is below ``tol_m`` [m]."""
    res = float(solver.closure_residual(np.atleast_2d(q)).max())
    assert res < tol_m, f"closure residual {res:.3e} m exceeds {tol_m:.1e} m"


def random_configuration(model, rng, scale=0.6):
    """A configuration near neutral: ``pin.integrate(neutral, scale * N(0, 1))``."""
    return pin.integrate(model, pin.neutral(model), scale * rng.standard_normal(model.nv))


def fd_jacobian_on_manifold(f, model, q, h=1e-7):
    """Central finite differences of ``f(q)`` along the tangent space: columns d f / d v_k."""
    f0 = np.asarray(f(q))
    J = np.empty((f0.size, model.nv))
    for k in range(model.nv):
        e = np.zeros(model.nv)
        e[k] = h
        fp = np.asarray(f(pin.integrate(model, q, e))).reshape(-1)
        fm = np.asarray(f(pin.integrate(model, q, -e))).reshape(-1)
        J[:, k] = (fp - fm) / (2 * h)
    return J


# --------------------------------------------------------------------------- text that holds numbers

#: a decimal number as written in a file or a message (an integer, a decimal, an exponent)
NUMBER = r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?"
_NUMBER_RE = re.compile(NUMBER)


def split_numbers(text: str) -> tuple[list[str], list[str]]:
    """``text`` cut at its numbers: the words between them (n + 1) and the numbers' literals (n)."""
    return _NUMBER_RE.split(text), _NUMBER_RE.findall(text)


def assert_same_text_and_numbers(actual: str, expected: str, rtol: float = 1e-12, atol: float = 1e-15) -> None:
    """``actual`` has ``expected``'s words (every character between two numbers) and its numbers, each
    within ``|a - e| <= rtol * max(|a|, |e|) + atol``: floating-point text compared by value, not digits."""
    wa, na = split_numbers(actual)
    we, ne = split_numbers(expected)
    for k, (a, e) in enumerate(zip(wa, we)):
        assert a == e, f"the texts differ after {k} number(s): {a[:80]!r} != {e[:80]!r}"
    assert len(wa) == len(we), f"{len(na)} numbers != {len(ne)}"
    for k, (a, e) in enumerate(zip(na, ne)):
        x, y = float(a), float(e)
        assert abs(x - y) <= rtol * max(abs(x), abs(y)) + atol, f"number {k}: {a} != {e} (rtol {rtol}, atol {atol})"


def _last_digit(literal: str) -> float | None:
    """One unit of the last digit a decimal literal shows (None for an integer: compared exactly)."""
    m = re.fullmatch(r"[-+]?(\d*)(?:\.(\d*))?(?:[eE]([-+]?\d+))?", literal)
    assert m, literal
    if m.group(2) is None and m.group(3) is None:
        return None
    return 10.0 ** (-len(m.group(2) or "") + int(m.group(3) or 0))


def assert_says(text: str, fragment: str, digits: float = 1.0) -> None:
    """``text`` holds ``fragment``'s words with numbers near its numbers: a decimal within ``digits`` units of
    the last digit it is written with (0.0127 -> 1e-4; a value on a rounding boundary may print either way),
    an integer exactly."""
    words, literals = split_numbers(fragment)
    pattern = f"({NUMBER})".join(re.escape(w) for w in words)
    found = list(re.finditer(pattern, text))
    assert found, f"{fragment!r} (numbers aside) not in {text!r}"
    problems = []
    for m in found:
        bad = []
        for lit, got in zip(literals, m.groups()):
            unit = _last_digit(lit)
            ok = float(got) == float(lit) if unit is None else abs(float(got) - float(lit)) <= digits * unit * (1 + 1e-9)
            if not ok:
                bad.append(f"{got} (expected {lit})")
        if not bad:
            return
        problems.append(", ".join(bad))
    raise AssertionError(f"{fragment!r}: numbers differ: {'; '.join(problems)}")


def assert_one_error_line(command: str, code, out: str, err: str, expect=(), *, warnings: bool = True) -> str:
    """The judge of a refused damaged input: exit 1, no traceback, one ``kneeopt COMMAND: error: ...`` line, last,
    holding every string of ``expect``; before it only kneeopt's own one-line warnings (none where ``warnings`` is
    False). Returns the error line."""
    assert "Traceback" not in err
    assert code == 1, f"exit {code}; stdout: {out[-500:]!r}; stderr: {err[-500:]!r}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    warning = f"kneeopt {command}: warning: "
    others = [ln for ln in lines[:-1] if not (warnings and ln.startswith(warning))]
    assert lines and not others, f"stderr has {len(lines)} lines: {err!r}"
    line = lines[-1]
    assert line.startswith(f"kneeopt {command}: error: "), line
    for s in expect:
        assert s in line, f"{s!r} not in {line!r}"
    return line
