"""Problem files (TOML) and the registry of problem kinds.

A problem file is TOML with a top-level ``kind``; :func:`kneeopt.solve` (and ``kneeopt solve FILE
--out DIR``, which calls it) reads it, looks the kind up here and lets the kind build, solve and
write its outputs. Values a person types are in mm and degrees; keys are checked against what
the kind accepts, and errors name the file, the key and what is valid (:class:`ProblemFileError`).
How to add a kind is in :mod:`kneeopt.kinds`. Every sub-package of :mod:`kneeopt.kinds` with a
``kind`` module is a kind's room: importing that module registers the kind.
"""

from __future__ import annotations

import importlib
import math
import os
import tomllib
from abc import ABC, abstractmethod
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, Final, Generic, Literal, NoReturn, TypeVar, overload

from ..errors import DataError


def kind_modules() -> list[str]:
    """The modules that register problem kinds when imported: ``kneeopt.kinds.<room>.kind``, one per
    sub-package of :mod:`kneeopt.kinds` that has a ``kind`` module."""
    import pkgutil

    here = Path(__file__).resolve().parent
    return [f"{__package__}.{m.name}.kind" for m in sorted(pkgutil.iter_modules([str(here)]), key=lambda m: m.name)
            if m.ispkg and (here / m.name / "kind.py").is_file()]


_KINDS: dict[str, ProblemKind[Any]] = {}


class ProblemFileError(DataError):
    """A problem file that cannot be used: names the file and the key, lists what is valid."""


class _Missing(Enum):
    """The marker of a key given no default (a required key)."""

    MISSING = "missing"


_MISSING: Final = _Missing.MISSING
_D = TypeVar("_D")
#: a kind's validated spec (a dataclass)
SpecT = TypeVar("SpecT")
#: what a key's value may be checked against: one type or several
Types = type | tuple[type, ...]
#: a kind's progress callback: (done, total)
Progress = Callable[[int, int], None]


def closest_hint(word: str, valid: Collection[str]) -> str:
    """`` (did you mean 'x'?)`` for the entry of ``valid`` closest to ``word`` (difflib), or ''."""
    import difflib

    close = difflib.get_close_matches(word, list(valid), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


class Table:
    """A TOML table with its dotted path, for validated reading.

    Every read records the key; :meth:`done` refuses keys that were never read.
    """

    def __init__(self, data: dict[str, Any], source: Path, path: str = ""):
        self.data = data
        self.source = Path(source)
        self.path = path
        self._read: set[str] = set()
        self._allowed: set[str] = set()
        #: the sub-tables read through :meth:`table`, by key
        self.children: dict[str, Table] = {}

    def key(self, k: str) -> str:
        return f"{self.path}.{k}" if self.path else k

    def fail(self, key: str, message: str) -> NoReturn:
        raise ProblemFileError(f"{self.source}: key '{self.key(key)}': {message}")

    def __contains__(self, k: str) -> bool:
        self._allowed.add(k)
        return k in self.data

    def get(self, k: str, types: Types | None = None, default: Any = _MISSING,
            choices: Collection[object] | None = None) -> Any:
        """Value of key ``k`` (checked against ``types`` and ``choices``), or ``default``.

        The value is TOML's (any of its types) unless ``types`` is given: callers narrow it."""
        self._allowed.add(k)
        if k not in self.data:
            if default is _MISSING:
                self.fail(k, "missing")
            return default
        self._read.add(k)
        v = self.data[k]
        if types is not None:
            tt = types if isinstance(types, tuple) else (types,)
            if float in tt and isinstance(v, int) and not isinstance(v, bool):
                v = float(v)
            if not isinstance(v, tt) or (isinstance(v, bool) and bool not in tt):
                names = " or ".join(t.__name__ for t in tt)
                self.fail(k, f"must be {names}, got {type(v).__name__} {v!r}")
        if choices is not None and v not in choices:
            self.fail(k, f"'{v}' is not valid; valid: {', '.join(map(str, choices))}")
        return v

    def require(self, k: str, types: Types | None = None, choices: Collection[object] | None = None) -> Any:
        return self.get(k, types, _MISSING, choices)

    def _given_default(self, k: str, default: object) -> bool:
        """Whether key ``k`` is absent and has a default (which is then the value, unchecked)."""
        self._allowed.add(k)
        return k not in self.data and default is not _MISSING

    @overload
    def number(self, k: str, default: float | Literal[_Missing.MISSING] = ..., minimum: float | None = None,
               maximum: float | None = None) -> float: ...

    @overload
    def number(self, k: str, default: _D, minimum: float | None = None,
               maximum: float | None = None) -> float | _D: ...

    def number(self, k: str, default: object = _MISSING, minimum: float | None = None,
               maximum: float | None = None) -> object:
        """A finite number within [minimum, maximum], or ``default`` when the key is absent."""
        if self._given_default(k, default):
            return default
        v = float(self.get(k, (int, float)))
        if v != v or v in (float("inf"), float("-inf")):
            self.fail(k, "must be a finite number")
        if minimum is not None and v < minimum:
            self.fail(k, f"{v:g} is below the minimum {minimum:g}")
        if maximum is not None and v > maximum:
            self.fail(k, f"{v:g} is above the maximum {maximum:g}")
        return v

    def integer(self, k: str, default: int | Literal[_Missing.MISSING] = _MISSING, minimum: float | None = None,
                maximum: float | None = 2**31 - 1) -> int:
        """A whole number (``3`` or ``3.0``, not ``2.5``) within [minimum, maximum]."""
        if self._given_default(k, default):
            assert not isinstance(default, _Missing)
            return default
        v = self.number(k, minimum=minimum, maximum=maximum)
        if v != int(v):
            self.fail(k, f"{v:g} is not a whole number")
        raw = self.data[k]
        return raw if isinstance(raw, int) and not isinstance(raw, bool) else int(v)  # a TOML integer exactly

    def numbers(self, k: str, default: list[float] | Literal[_Missing.MISSING] = _MISSING) -> list[float]:
        """A list of finite numbers, or ``default`` when the key is absent."""
        if self._given_default(k, default):
            assert not isinstance(default, _Missing)
            return default
        v = self.get(k, list)
        out: list[float] = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                self.fail(k, f"entry {i} ({x!r}) is not a number")
            if not math.isfinite(x):
                self.fail(k, f"entry {i} ({x!r}) is not a finite number")
            out.append(float(x))
        return out

    def table(self, k: str, required: bool = False) -> Table:
        self._allowed.add(k)
        if k not in self.data:
            if required:
                self.fail(k, "missing table")
            return Table({}, self.source, self.key(k))
        self._read.add(k)
        v = self.data[k]
        if not isinstance(v, dict):
            self.fail(k, f"must be a table, got {type(v).__name__}")
        child = self.children[k] = Table(v, self.source, self.key(k))
        return child

    def valid_keys(self) -> list[str]:
        """The keys this table's reader asked for (read or given a default), sorted."""
        return sorted(self._allowed)

    def keys(self) -> list[str]:
        return list(self.data)

    def take_all(self) -> None:
        """Mark every key as read (for tables whose keys are names, e.g. per-parameter bounds)."""
        self._read.update(self.data)
        self._allowed.update(self.data)

    def done(self) -> None:
        """Refuse any key that was not read."""
        extra = [k for k in self.data if k not in self._read]
        if extra:
            valid = sorted(self._allowed)
            self.fail(extra[0], f"unknown key; valid here: {', '.join(valid) if valid else '(none)'}"
                      + closest_hint(extra[0], valid))

    @overload
    def path_value(self, k: str) -> Path: ...

    @overload
    def path_value(self, k: str, default: _D) -> Path | _D: ...

    def path_value(self, k: str, default: object = _MISSING) -> object:
        """A file path: relative to the problem file, or ``shared:REL`` for the real-data folder
        (``$KNEEOPT_SHARED_DATA/REL``, else ``../shared/data/REL`` next to the project, the
        project being the parent of the problem file's folder)."""
        if self._given_default(k, default):
            return default
        v: str = self.get(k, str)
        if v.startswith("shared:"):
            rel = v[len("shared:"):].lstrip("/")
            env = os.environ.get("KNEEOPT_SHARED_DATA")
            base = Path(env) if env else self.source.resolve().parent.parent.parent / "shared" / "data"
            return base / rel
        p = Path(v)
        return p if p.is_absolute() else (self.source.parent / p)


@dataclass
class RunReport:
    """What a kind's ``run`` returns: ``status`` ('solved' or the failure in words), the files
    written, lines for the terminal, and ``result``: the kind's typed result (a dataclass, e.g.
    :class:`~kneeopt.kinds.estimation.EstimationResult`), which the views draw from."""

    status: str
    files: list[Path] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)
    result: object = None

    @property
    def success(self) -> bool:
        return self.status == "solved"


class ProblemKind(ABC, Generic[SpecT]):
    """Base of a problem kind (see the module docstring), over the type of its spec."""

    name: str = ""
    #: what ``progress(done, total)`` counts, for the progress bar of ``kneeopt solve``
    progress_unit: str = "starts"

    @abstractmethod
    def load(self, table: Table, source: Path) -> SpecT:
        """The validated spec of a problem file's table (errors name the file and the key)."""

    @abstractmethod
    def run(self, spec: SpecT, out_dir: Path, progress: Progress | None = None) -> RunReport:
        """Solve ``spec``, write its result files into ``out_dir`` and report."""


def register_kind(kind: ProblemKind[SpecT]) -> ProblemKind[SpecT]:
    """Register a problem kind under ``kind.name`` (refuses a second kind with the same name)."""
    if not kind.name:
        raise ValueError("a problem kind needs a name")
    old = _KINDS.get(kind.name)
    if old is not None and type(old) is not type(kind):
        raise ValueError(f"problem kind '{kind.name}' is already registered by {type(old).__name__}")
    _KINDS[kind.name] = kind
    return kind


def _import_kinds() -> None:
    for m in kind_modules():
        importlib.import_module(m)


def registered_kinds() -> list[str]:
    _import_kinds()
    return sorted(_KINDS)


@dataclass
class LoadedProblem:
    """A problem file read and validated: its kind, the kind's spec, the file."""

    kind: ProblemKind[Any]
    spec: object
    source: Path


def read_problem_table(path: str | os.PathLike[str]) -> Table:
    from ..files import read_text

    path = Path(path)
    try:
        data = tomllib.loads(read_text(path, "problem file", ProblemFileError, "a problem file (TOML)"))
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(f"{path}: not valid TOML ({exc})") from None
    return Table(data, path)


def load_problem(path: str | os.PathLike[str]) -> LoadedProblem:
    """Read and validate a problem file; the kind is the file's top-level ``kind``."""
    return load_problem_table(read_problem_table(path))


def load_problem_table(t: Table) -> LoadedProblem:
    """Validate a problem file's table ``t`` (:func:`read_problem_table`) by the kind it names; ``t`` keeps
    the keys its kind read (:meth:`Table.valid_keys`, :attr:`Table.children`)."""
    _import_kinds()
    kind_name = t.require("kind", str, choices=sorted(_KINDS))
    kind = _KINDS[kind_name]
    spec = kind.load(t, t.source)
    t.done()
    return LoadedProblem(kind, spec, t.source)
