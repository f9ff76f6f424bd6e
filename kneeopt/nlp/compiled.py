"""CasADi functions generated to C and compiled once, kept in a cache: the speed-up of a function evaluated
millions of times (a frame solver's derivatives), with CasADi's own evaluation as the fallback.

:func:`compiled_functions` writes the functions into one C file (``casadi.CodeGenerator``), names the library
after a hash of that source and of the CasADi version, and compiles it with the C compiler found (``$CC``, else
``cc``, ``gcc`` or ``clang`` on the path) into the cache folder (``$KNEEOPT_CACHE``, else ``~/.cache/kneeopt``),
unless it is there already; the library is written under a temporary name and renamed, so a half-written one is
never loaded. Without a compiler, or when compiling fails, it returns None and says why
(:func:`compiler` names the compiler it would use): the caller keeps CasADi's evaluation, whose numbers are the
same to rounding.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

#: what the compiler is given: optimised code, position-independent, one shared library
FLAGS = ("-O2", "-fPIC", "-shared")


def cache_dir() -> Path:
    """The folder of compiled libraries: ``$KNEEOPT_CACHE``, else ``~/.cache/kneeopt``."""
    env = os.environ.get("KNEEOPT_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "kneeopt"


def compiler() -> str | None:
    """The C compiler: ``$CC``, else the first of ``cc``, ``gcc``, ``clang`` on the path; None when none is found."""
    env = os.environ.get("CC")
    if env:
        return shutil.which(env)
    for name in ("cc", "gcc", "clang"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _source(functions: Sequence[ca.Function], name: str) -> str:
    """The C source of ``functions`` in one file (written in a temporary folder: CasADi writes to a path)."""
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for fn in functions:
        gen.add(fn)
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            gen.generate()
            return (Path(tmp) / f"{name}.c").read_text()
        finally:
            os.chdir(cwd)


def library_path(functions: Sequence[ca.Function], name: str) -> Path:
    """Where the library of ``functions`` is (or would be) cached: named after a hash of their serialised form
    (CasADi's own, which holds every operation and constant), of CasADi's version and of the compiler's flags."""
    text = "\n".join([ca.CasadiMeta.version(), " ".join(FLAGS), *(fn.serialize() for fn in functions)])
    return cache_dir() / f"{name}_{hashlib.sha256(text.encode()).hexdigest()[:20]}.so"


#: libraries loaded in this process, by path
_LOADED: dict[Path, list[ca.Function]] = {}


def compiled_functions(functions: Sequence[ca.Function], name: str) -> tuple[list[ca.Function] | None, str]:
    """The same functions (same names, inputs and outputs) from a compiled C library, compiling it when it is not
    cached; or None and the reason (no compiler, the compiler's own words) when that cannot be done."""
    path = library_path(functions, name)
    if path in _LOADED:
        return _LOADED[path], ""
    if not path.is_file():
        src = _source(functions, name)
        cc = compiler()
        if cc is None:
            return None, "no C compiler found ($CC, cc, gcc, clang)"
        from ..files import atomic_write_text

        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
                c_file = atomic_write_text(Path(tmp) / f"{name}.c", src)
                lib = Path(tmp) / path.name
                run = subprocess.run([cc, *FLAGS, "-o", str(lib), str(c_file), "-lm"], capture_output=True, text=True)
                if run.returncode != 0 or not lib.is_file():
                    words = " ".join((run.stderr or run.stdout).split())[:300]
                    return None, f"{Path(cc).name} failed on {name}.c: {words}"
                os.replace(lib, path)
        except OSError as exc:  # a cache folder that cannot be written: evaluate without the library
            return None, f"cannot write the cache folder {path.parent} ({exc.strerror or exc})"
    try:
        _LOADED[path] = [ca.external(fn.name(), str(path)) for fn in functions]
        return _LOADED[path], ""
    except RuntimeError as exc:
        return None, f"the compiled library {path} does not load: {' '.join(str(exc).split())[:300]}"
