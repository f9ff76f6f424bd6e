"""Typed errors of kneeopt, all from one root.

Every message says what was wrong and, where there is a finite set of valid
choices, lists them. The CLI prints ``str(error)`` on one line and exits 1.
"""

from __future__ import annotations


class KneeoptError(Exception):
    """Root of every error kneeopt raises on purpose."""


class ModelError(KneeoptError):
    """A mechanism description (URDF with closures) is malformed."""

    def __init__(self, message: str, *, source: str | None = None, element: str | None = None):
        where = []
        if source:
            where.append(str(source))
        if element:
            where.append(element)
        prefix = ": ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)
        self.source = source
        self.element = element


class UnknownNameError(KneeoptError, KeyError):
    """A frame, point, joint, parameter or driver name that does not exist."""

    def __init__(self, kind: str, name: str, valid: list[str] | tuple[str, ...]):
        self.kind = kind
        self.name = name
        self.valid = list(valid)
        shown = ", ".join(self.valid) if self.valid else "(none)"
        super().__init__(f"unknown {kind} '{name}'; valid: {shown}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class DataError(KneeoptError, ValueError):
    """Input data (a motion file, a table) is malformed or holds NaN."""


class DriverRangeError(KneeoptError, ValueError):
    """A driver value outside the driver's admissible range."""


class InfeasiblePoseError(KneeoptError):
    """No real solution of the closure equations at the requested value."""

    def __init__(self, message: str, *, driver_value: float | None = None, residual: float | None = None,
                 fold: float | None = None):
        super().__init__(message)
        self.driver_value = driver_value
        self.residual = residual
        self.fold = fold  # driver value [SI] of the fold a continuation reached before the value, if any


class SolverError(KneeoptError):
    """A numerical solver (IPOPT, Newton) failed; the problem is kept for inspection."""

    def __init__(self, message: str, *, problem: object = None, status: str | None = None):
        super().__init__(message)
        self.problem = problem
        self.status = status


class KneeoptWarning(UserWarning):
    """Root of the warnings kneeopt issues on purpose; the CLI prints each once on stderr."""


class AnatomyWarning(KneeoptWarning):
    """A mechanism file does not name its bones: the message says the convention assumed."""


class OutputError(KneeoptError):
    """An output folder or file that cannot be written, or would lose files kneeopt did not write."""
