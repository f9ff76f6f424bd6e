"""File output: atomic files, strict JSON, and output folders that never lose a good run.

A file is written atomically (complete or absent, never half-written). JSON is strict:
NaN and infinities become ``null`` (JSON has no such numbers; ``json.dumps`` is called with
``allow_nan=False``, so nothing non-finite can slip through).

An output file named by a flag (``--write``, ``--osim``, ``--figure``, ``--html``, a file
``--out``) is checked by :func:`check_output_file` before any work, every output of a command
before its first is written (:func:`check_output_files`), and the files of one command are
written together by :func:`write_output_files`. "Writable" is found out, not assumed from the
permission bits: a temporary file is made and removed in the folder (or its first existing
ancestor), so a file system that takes no new files is refused even for root.

An output folder (``--out DIR``) is written as a transaction, :class:`OutputFolder`:

- before any work, the folder is checked: ``''``, a file, an unwritable folder, a folder under
  a file, and a non-empty folder kneeopt did not write (no ``kneeopt-manifest.json``) are
  refused with one line naming the folder (the last unless ``overwrite``). Missing folders are
  created, parents included, like ``mkdir -p``.
- the run writes into a hidden staging folder inside DIR (same file system, so every move is
  an atomic rename, and only DIR itself must be writable);
- on success the staged files are moved in, the files the previous manifest listed and this
  run did not write are removed (nothing else: a user's own files stay), and a new manifest
  lists the files with their sizes and sha256;
- on failure DIR's files are left exactly as they were; the run's report goes to
  ``DIR/failed/result.json`` (``status``, ``reason``, ``command``) with whatever the run had
  staged, for diagnosis; the next successful run removes ``failed/``;
- on an interrupt (Ctrl-C) the staging folder is removed and nothing else changes.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Callable, Collection, Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, TypeAlias

import numpy as np

from .errors import DataError, OutputError

#: a file or folder name as the caller gives it
StrPath: TypeAlias = "str | os.PathLike[str]"
#: a manifest (the JSON document of ``kneeopt-manifest.json``) as read
Manifest: TypeAlias = dict[str, Any]

#: the file listing what a run wrote into its output folder
MANIFEST = "kneeopt-manifest.json"
#: the folder inside an output folder that holds the report of the last failed run
FAILED = "failed"
#: the folder inside a study's output folder that holds its task store (kneeopt.kinds.study.store), outside
#: the transaction, and the file that marks it as kneeopt's
TASK_STORE = "tasks"
TASK_STORE_MARK = "kneeopt-tasks.json"
_STAGING_PREFIX = ".kneeopt-staging-"
#: the temporary file made and removed to find out whether a folder takes new files
_PROBE_PREFIX = ".kneeopt-probe-"
_MANIFEST_FORMAT = "kneeopt-manifest/1"


def read_text(path: StrPath, what: str, error: type[Exception] = DataError, kind: str | None = None) -> str:
    """The text of a UTF-8 file; an unreadable or undecodable file raises ``error`` naming the file.

    ``what`` names the file in "cannot read WHAT", ``kind`` (default "a WHAT") what it should be.

    Every text reader of kneeopt (URDF, problem files, CSV tables, motions, ``.sto``) reads through
    here, so a binary file, a file in another encoding or a folder is one clear error.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a {what}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise error(f"{path}: line {line}: byte 0x{raw[exc.start]:02x} is not UTF-8 text; {kind or 'a ' + what} is "
                    f"a UTF-8 text file") from None
    if "\x00" in text:
        line = text[: text.index("\x00")].count("\n") + 1
        raise error(f"{path}: line {line}: NUL character; {kind or 'a ' + what} is a text file") from None
    return text


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _stage_file(path: Path, data: bytes) -> str:
    """``data`` in a complete temporary file beside ``path`` (missing folders made); returns its name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; results are meant to be shared
    except BaseException:
        os.unlink(tmp)
        raise
    return tmp


def atomic_write_bytes(path: StrPath, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and an atomic rename."""
    path = Path(path)
    tmp = _stage_file(path, data)
    try:
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_text(path: StrPath, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def _key(k: object) -> object:
    if isinstance(k, np.generic):
        k = k.item()
    if isinstance(k, Path):
        return str(k)
    if isinstance(k, float) and not math.isfinite(k):
        return str(k)
    return k


def strict_json_value(o: object) -> object:
    """``o`` with numpy arrays and scalars as Python values, paths as text and every NaN or
    infinity as ``None``; raises ``TypeError`` for anything JSON cannot hold."""
    if o is None or isinstance(o, (bool, str)):
        return o
    if isinstance(o, int):
        return o
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, np.ndarray):
        return strict_json_value(o.tolist())
    if isinstance(o, np.generic):
        return strict_json_value(o.item())
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, dict):
        return {_key(k): strict_json_value(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [strict_json_value(v) for v in o]
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def strict_json_text(obj: object) -> str:
    """Strict JSON text of ``obj`` (NaN and infinities written as ``null``), indented, with a final newline."""
    return json.dumps(strict_json_value(obj), indent=2, allow_nan=False) + "\n"


def atomic_write_json(path: StrPath, obj: object) -> Path:
    """Write ``obj`` as strict JSON (:func:`strict_json_text`) atomically to ``path``."""
    return atomic_write_text(path, strict_json_text(obj))


def figure_bytes(fig: Any, path: StrPath, **kwargs: Any) -> bytes:
    """A matplotlib figure rendered in memory in the format of ``path``'s suffix (PNG without one)."""
    import io as _io

    buf = _io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".").lower() or "png", **kwargs)
    return buf.getvalue()


def atomic_save_figure(fig: Any, path: StrPath, **kwargs: Any) -> Path:
    """Save a matplotlib figure atomically (format from the suffix)."""
    return atomic_write_bytes(path, figure_bytes(fig, path, **kwargs))


# --------------------------------------------------------------------------- output folders


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _probe_file(folder: Path) -> bool:
    """A temporary file can be made (then removed) in the existing ``folder``: the atomic writer's first step."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=_PROBE_PREFIX, suffix=".tmp", dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(tmp)
    return True


def _writable_dir(folder: Path) -> bool:
    """Files can be written into the existing folder ``folder``.

    The permission bits (``os.access``) say no for an ordinary user's read-only folder; a folder whose
    file system refuses new files whatever the bits say (``/proc``, ``/sys``, a read-only mount, and
    every folder root may "write") is found by making, then removing, a temporary file in it."""
    return os.access(folder, os.W_OK | os.X_OK) and _probe_file(folder)


def _name_max(folder: Path) -> int:
    """The longest file name the file system of the existing ``folder`` takes [characters]."""
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return 255


#: the characters the atomic writer's temporary file adds to a file's name: a leading dot, a dot, mkstemp's 8 random
#: characters and ".tmp"
_TEMP_NAME_EXTRA = 14


def _kind(path: Path) -> str:
    """What is at ``path``: 'folder', 'file', 'other' (a device, a pipe, a socket, a broken symbolic link)
    or 'missing' (also when the path cannot be looked at: a name too long, a folder that may not be searched)."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return "other" if os.path.islink(path) else "missing"
    if stat.S_ISDIR(mode):
        return "folder"
    return "file" if stat.S_ISREG(mode) else "other"


def _first_existing(path: Path) -> Path:
    """``path`` itself or its nearest ancestor that exists."""
    while _kind(path) == "missing" and path != path.parent:
        path = path.parent
    return path


def _check_name_fits(name: str, folder: Path, what: str, path: Path, extra: int = 0) -> None:
    """``name`` (plus ``extra`` characters of a temporary file's name) fits the file system of ``folder``."""
    longest = _name_max(folder) - extra
    size = len(name.encode("utf-8", "surrogateescape"))
    if size > longest:
        raise OutputError(f"{what} {path}: the name '{name[:40]}...' has {size} bytes, more than the {longest} "
                          f"a name may have here")


def _check_creatable(path: Path, what: str) -> None:
    """``path`` does not exist: its first existing ancestor must be a writable folder, and every
    missing name must fit its file system."""
    parent = _first_existing(path.parent)
    if _kind(parent) != "folder":
        raise OutputError(f"{what} {path}: cannot be created, {parent} is a file, not a folder")
    if not _writable_dir(parent):
        raise OutputError(f"{what} {path}: cannot be created, folder {parent} is not writable")
    for name in path.relative_to(parent).parts:
        _check_name_fits(name, parent, what, path)


def _check_path_text(path: StrPath | None, flag: str, what: str) -> Path:
    """The path of an output flag, refused when it is empty or holds a NUL character."""
    if path is None or str(path).strip() == "":
        raise OutputError(f"{flag} is empty; give a {what} name")
    if "\x00" in str(path):
        raise OutputError(f"{flag} {str(path)!r}: a path may not hold a NUL character")
    return Path(path)


def _check_target(p: Path, text: str, flag: str, suffixes: Collection[str] | None) -> None:
    """An output file's own path: refused unless it names a file of an accepted suffix where there is
    nothing yet or a writable regular file."""
    kind = _kind(p)
    if kind == "folder" or p.name in ("", ".", ".."):
        raise OutputError(f"{flag} {p}: is a folder; give a file name")
    if text.endswith(("/", os.sep)):
        raise OutputError(f"{flag} {text}: ends in '{text[-1]}', so it names a folder; give a file name")
    if suffixes is not None and p.suffix.lstrip(".").lower() not in suffixes:
        raise OutputError(f"{flag} {p}: '{p.suffix or 'no suffix'}' is not a format it writes; give a file "
                          f"ending in {', '.join('.' + s for s in sorted(suffixes))}")
    if kind == "other":
        raise OutputError(f"{flag} {p}: exists and is not a regular file (a device, a pipe, a socket or a broken "
                          f"link); give a file name")
    if kind == "file" and not os.access(p, os.W_OK):
        raise OutputError(f"{flag} {p}: the file exists and is not writable")


def check_output_file(path: StrPath | None, flag: str = "--out", suffixes: Collection[str] | None = None) -> Path:
    """Check, without writing anything, that a single output file can be written at ``path``.

    This is the one check of every flag that names an output file (``--write``, ``--osim``,
    ``--figure``, ``--html``, a file ``--out``), made before any work. Refused, with one line
    naming the path and what is wrong: ``''`` or a NUL character; a path that names a folder
    (an existing one, or text ending in ``/``); with ``suffixes`` (e.g. ``{"png", "svg"}``), a
    suffix not in it; an existing file that is not writable or not a regular file (a device
    such as ``/dev/null``, a pipe); a folder part that is a file; a folder that exists and cannot
    be written (permission bits, or a file system that takes no new files: a temporary file is
    made and removed to find out) or cannot be created (its first existing ancestor likewise);
    a name longer than the file system allows. Missing folders are created when the file is
    written. Returns the path.
    """
    p = _check_path_text(path, flag, "file")
    _check_target(p, str(path), flag, suffixes)
    folder = p.parent
    kind = _kind(folder)
    if kind == "missing":
        _check_creatable(folder, f"{flag} folder")
        base = _first_existing(folder)
    elif kind != "folder":
        raise OutputError(f"{flag} {p}: {folder} is a file, not a folder")
    elif not _writable_dir(folder):
        raise OutputError(f"{flag} {p}: folder {folder} is not writable")
    else:
        base = folder
    _check_name_fits(p.name, base, flag, p, extra=_TEMP_NAME_EXTRA)
    return p


#: one output of a command for :func:`check_output_files`: ``(path, flag)`` or ``(path, flag, suffixes)``
OutputSpec: TypeAlias = "tuple[StrPath | None, str] | tuple[StrPath | None, str, Collection[str] | None]"


def check_output_files(*outputs: OutputSpec, inputs: Sequence[tuple[StrPath | None, str]] = ()) -> list[Path | None]:
    """:func:`check_output_file` for every output of one command (a path ``None``: the flag was not
    given), all before the command writes its first; two flags naming the same file, and an output
    that is one of the command's ``inputs`` (``(path, what)``), are refused.
    Returns the paths (``None`` kept)."""
    checked: list[Path | None] = []
    seen: dict[str, str] = {os.path.realpath(p): f"input {what}" for p, what in inputs
                            if p is not None and str(p).strip() and "\x00" not in str(p)}
    for path, flag, *rest in outputs:
        if path is None:
            checked.append(None)
            continue
        p = check_output_file(path, flag, rest[0] if rest else None)
        key = os.path.realpath(p)
        if key in seen:
            raise OutputError(f"{flag} {p}: is also the {seen[key]} file; give each output a name of its own")
        seen[key] = flag
        checked.append(p)
    return checked


def write_output_files(files: Sequence[tuple[Path, bytes | str, str]]) -> list[Path]:
    """Write the output files ``(path, content, flag)`` of one command, each atomically, as one step.

    Every file's content goes first to a temporary file in its own folder; only when all of them
    are written are they renamed onto their paths. A failure to write any (a full disk, a folder
    removed since the check) removes the temporary files and leaves every path as it was, and is
    one :class:`OutputError` naming the path and the reason. (Only a failure of the renames
    themselves, after every byte is on disk, could leave some files new and some old.)
    """
    staged: list[tuple[str, Path, str]] = []
    try:
        for path, content, flag in files:
            data = content.encode("utf-8") if isinstance(content, str) else content
            try:
                staged.append((_stage_file(path, data), path, flag))
            except OSError as exc:
                raise OutputError(f"{flag} {path}: cannot write the file ({exc.strerror or exc})") from None
        for tmp, path, flag in staged:
            try:
                os.replace(tmp, path)
            except OSError as exc:
                raise OutputError(f"{flag} {path}: cannot put the file in place ({exc.strerror or exc})") from None
    except BaseException:
        for tmp, _, _ in staged:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        raise
    return [path for path, _, _ in files]


def _safe_relative(rel: object) -> str | None:
    """A manifest entry as a relative POSIX path inside the folder, or None if it points elsewhere."""
    if not isinstance(rel, str) or not rel:
        return None
    parts = Path(rel).parts
    if Path(rel).is_absolute() or ".." in parts or not parts:
        return None
    return Path(rel).as_posix()


def read_manifest(folder: StrPath) -> Manifest | None:
    """The manifest of an output folder (``kneeopt-manifest.json``), or None when there is none.

    Raises :class:`OutputError` for a manifest that is not one of kneeopt's.
    """
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise OutputError(f"{path}: not a readable kneeopt manifest ({exc}); remove it or use another folder") from None
    if not isinstance(doc, dict) or doc.get("format") != _MANIFEST_FORMAT or not isinstance(doc.get("files"), list):
        raise OutputError(f"{path}: not a kneeopt manifest (format '{_MANIFEST_FORMAT}' with a 'files' list); "
                          f"remove it or use another folder")
    files: dict[str, Any] = {}
    for entry in doc["files"]:
        rel = _safe_relative(entry.get("path")) if isinstance(entry, dict) else None
        if rel is not None:
            files[rel] = entry
    doc["files_by_path"] = files
    return doc


def _files_under(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file() or p.is_symlink())


def _file_entries(folder: Path, rels: Iterable[str]) -> list[dict[str, object]]:
    return [{"path": rel, "bytes": (folder / rel).stat().st_size, "sha256": _sha256(folder / rel)} for rel in rels]


def _remove_listed(folder: Path, manifest: Manifest | None, keep: Collection[str] = (),
                   warn: Callable[[str], object] | None = None) -> None:
    """Remove the files ``manifest`` lists (except ``keep``) whose content is still what kneeopt wrote,
    then the folders this empties. A listed file changed since is kept (and named to ``warn``)."""
    if manifest is None:
        return
    dirs: set[Path] = set()
    for rel, entry in manifest["files_by_path"].items():
        if rel in keep:
            continue
        p = folder / rel
        if not p.is_file() or p.is_symlink():
            continue
        if entry.get("sha256") and _sha256(p) != entry["sha256"]:
            if warn is not None:
                warn(f"kept {p}: changed since kneeopt wrote it")
            continue
        p.unlink()
        dirs.update(q for q in p.parents if q != folder and folder in q.parents)
    for d in sorted(dirs, key=lambda q: len(q.parts), reverse=True):
        try:
            d.rmdir()
        except OSError:
            pass  # not empty: it holds something else


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _version() -> str:
    from .version import __version__

    return __version__


class OutputFolder:
    """An output folder written as a transaction (see the module docstring).

    >>> out = OutputFolder(args.out, "sweep", overwrite=args.overwrite)   # checks, writes nothing
    >>> with out as stage:                     # stage: the folder to write into
    ...     write_sweep(result, stage)
    >>> out.final(stage / "sweep.csv")          # the committed path

    Any exception inside the ``with`` block (and :meth:`fail`) leaves the folder's files as they
    were and writes ``failed/result.json``; the exception propagates. ``KeyboardInterrupt``
    only removes the staging folder.

    Parameters
    ----------
    path : str or Path
        The output folder (``--out``).
    command : str
        The command that writes it (recorded in the manifest and in a failure report).
    overwrite : bool
        Allow a folder without a manifest that is not empty, and replacing files of the same
        names that no manifest lists. Files are still never removed unless a manifest lists them.
    flag : str
        How the folder was given, for messages.
    """

    def __init__(self, path: StrPath | None, command: str, *, overwrite: bool = False, flag: str = "--out",
                 argv: Sequence[str] | None = None, warn: Callable[[str], object] | None = None):
        if path is None or str(path).strip() == "":
            raise OutputError(f"{flag} is empty; give a folder name (use '{flag} .' for the working folder)")
        self.path = _check_path_text(path, flag, "folder")
        self.command = command
        self.overwrite = overwrite
        self.flag = flag
        self.argv = list(sys.argv[1:] if argv is None else argv)
        self.warn = warn if warn is not None else (lambda msg: print(f"kneeopt {command}: {msg}", file=sys.stderr))
        self.stage: Path | None = None
        self.files: list[Path] = []  # committed files (final paths)
        self.failure: str | None = None
        self.committed = False
        self.check()

    # ---- checks, before any work
    def check(self) -> None:
        """Refuse (:class:`OutputError`, one line naming the folder) a folder this run cannot write."""
        p, flag = self.path, self.flag
        kind = _kind(p)
        if kind != "missing":
            if kind != "folder":
                raise OutputError(f"{flag} {p}: is a file, not a folder")
            if not _writable_dir(p):
                raise OutputError(f"{flag} {p}: folder is not writable")
            self._previous = read_manifest(p)
            if self._previous is None and not self.overwrite:
                foreign = [e.name for e in sorted(p.iterdir()) if not self._ours(e)]
                if foreign:
                    shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
                    raise OutputError(f"{flag} {p}: folder is not empty and has no {MANIFEST} (it holds {shown}); "
                                      f"kneeopt writes only into new or empty folders or its own, "
                                      f"unless given --overwrite")
        else:
            _check_creatable(p, f"{flag} folder")
            self._previous = None

    @staticmethod
    def _ours(entry: Path) -> bool:
        if entry.name.startswith((_STAGING_PREFIX, _PROBE_PREFIX)):
            return True
        if entry.name == TASK_STORE and (entry / TASK_STORE_MARK).is_file():
            return True
        return entry.name == FAILED and (entry / MANIFEST).is_file()

    # ---- the transaction
    def __enter__(self) -> Path:
        existed = self.path.is_dir()
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self.stage = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=self.path))
        except OSError as exc:
            doing = "cannot write into the folder" if existed else "cannot create the folder"
            raise OutputError(f"{self.flag} {self.path}: {doing} ({exc.strerror or exc})") from None
        return self.stage

    def fail(self, reason: str) -> None:
        """Mark the run failed (without an exception): on exit the folder is left as it was."""
        self.failure = reason

    def report_failure(self, reason: str) -> None:
        """Write ``failed/result.json`` for a run that failed before its ``with`` block (files untouched)."""
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self.warn(f"could not write the failure report into {self.path} ({exc.strerror or exc})")
            return
        self._write_failure(reason)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> Literal[False]:
        try:
            if exc_type is not None and not issubclass(exc_type, Exception):
                return False  # KeyboardInterrupt, SystemExit: only the staging folder goes (finally)
            if exc is not None:
                self._write_failure(self._reason(exc))
                if isinstance(exc, OSError) and not isinstance(exc, OutputError):
                    name = getattr(exc, "filename", None)
                    shown = self.final(name) if name else self.path
                    raise OutputError(f"{self.flag} {self.path}: cannot write {shown} ({exc.strerror or exc})") from exc
                return False
            if self.failure is not None:
                self._write_failure(self.failure)
                return False
            try:
                self._commit()
            except OutputError as err:
                self._write_failure(str(err))
                raise
            except OSError as err:
                self._write_failure(f"could not move the results in: {err}")
                raise OutputError(f"{self.flag} {self.path}: could not move the results in ({err.strerror or err}); "
                                  f"the run's files are in {self.path / FAILED}") from err
            return False
        finally:
            if self.stage is not None:
                shutil.rmtree(self.stage, ignore_errors=True)

    def _reason(self, exc: BaseException) -> str:
        from .errors import KneeoptError

        if isinstance(exc, KneeoptError):
            return str(exc)
        return f"{type(exc).__name__}: {exc}"

    @staticmethod
    def folder_of(stage: StrPath) -> Path:
        """The output folder of a staging folder (a path that is not one: itself)."""
        p = Path(stage)
        return p.parent if p.name.startswith(_STAGING_PREFIX) else p

    def final(self, path: StrPath) -> Path:
        """The path in the output folder of a path written into the staging folder (others unchanged)."""
        p = Path(path)
        if self.stage is not None:
            try:
                return self.path / p.relative_to(self.stage)
            except ValueError:
                pass
        return p

    def _commit(self) -> None:
        out, stage, prev = self.path, self.stage, self._previous
        assert stage is not None, "commit outside the with block"  # __enter__ made the staging folder
        new = _files_under(stage)
        if MANIFEST in new or any(rel.split("/")[0] == FAILED for rel in new):
            raise OutputError(f"{self.flag} {out}: a run may not write {MANIFEST} or {FAILED}/")
        listed = set(prev["files_by_path"]) if prev else set()
        for rel in new:
            dest = out / rel
            if dest.is_dir() and not dest.is_symlink():
                raise OutputError(f"{self.flag} {out}: cannot replace folder {dest} by a file; "
                                  f"the run's files are in {out / FAILED}")
            if (dest.exists() or dest.is_symlink()) and rel not in listed and not self.overwrite:
                raise OutputError(f"{self.flag} {out}: would replace {dest}, which no {MANIFEST} lists; "
                                  f"the run's files are in {out / FAILED}; rerun with --overwrite to replace it")
        entries = _file_entries(stage, new)
        doc = {"format": _MANIFEST_FORMAT, "command": self.command, "argv": self.argv, "time": _now(),
               "kneeopt_version": _version(), "status": "ok"}
        # while files move, the manifest lists both sets, so no file kneeopt wrote is ever unlisted
        old_entries = [e for r, e in (prev["files_by_path"].items() if prev else []) if r not in set(new)]
        atomic_write_json(out / MANIFEST, {**doc, "status": "committing", "files": entries + old_entries})
        for rel in new:
            dest = out / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / rel, dest)
        _remove_listed(out, prev, keep=set(new), warn=self.warn)
        self._clear_failed()
        atomic_write_json(out / MANIFEST, {**doc, "files": entries})
        self.files = [out / rel for rel in new]
        self.committed = True

    def _clear_failed(self) -> None:
        failed = self.path / FAILED
        if not failed.is_dir():
            return
        try:
            man = read_manifest(failed)
        except OutputError:
            return  # not ours in a form we know: leave it
        if man is None:
            return
        _remove_listed(failed, man, warn=self.warn)
        (failed / MANIFEST).unlink(missing_ok=True)
        try:
            failed.rmdir()
        except OSError:
            pass

    def _write_failure(self, reason: str) -> None:
        """``failed/result.json`` and what the run staged, in ``failed/`` (replacing an earlier failure's files)."""
        failed = self.path / FAILED
        try:
            self._clear_failed()
            failed.mkdir(parents=True, exist_ok=True)
            report = {"status": "failed", "reason": reason, "command": self.command, "argv": self.argv,
                      "time": _now(), "kneeopt_version": _version(), "out": str(self.path)}
            kept = []
            if self.stage is not None and self.stage.is_dir():
                staged_result = self.stage / "result.json"
                if staged_result.is_file():
                    try:
                        report["run_result"] = json.loads(staged_result.read_text(encoding="utf-8"))
                    except ValueError:
                        pass
                    staged_result.unlink()
                for rel in _files_under(self.stage):
                    dest = failed / rel
                    if rel == MANIFEST:
                        continue
                    dest.parent.mkdir(parents=True, exist_ok=True)
                    os.replace(self.stage / rel, dest)
                    kept.append(rel)
            report["kept_files"] = kept
            atomic_write_json(failed / "result.json", report)
            entries = _file_entries(failed, kept + ["result.json"])
            atomic_write_json(failed / MANIFEST, {"format": _MANIFEST_FORMAT, "command": self.command,
                                                  "argv": self.argv, "time": report["time"],
                                                  "kneeopt_version": report["kneeopt_version"], "status": "failed",
                                                  "files": entries})
        except OSError as exc:
            self.warn(f"could not write the failure report into {failed} ({exc.strerror or exc})")
