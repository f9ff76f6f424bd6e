"""Commented CSV tables (lines starting with '#' are comments): one reader, errors that name
the file, the row and the column."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..errors import DataError


def read_text(path, what: str, error=DataError, kind: str | None = None) -> str:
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


def read_table(path, what: str = "table") -> tuple[list[str], list[list[str]]]:
    """Header (stripped names) and data rows of a CSV file, blank and '#' lines left out.

    Rows are numbered from 2 in messages (the header is row 1).
    """
    path = Path(path)
    lines = [ln for ln in read_text(path, what).splitlines() if ln.strip() and not ln.startswith("#")]
    rows = list(csv.reader(lines))
    if not rows:
        raise DataError(f"{path}: empty {what}")
    return [h.strip() for h in rows[0]], rows[1:]


def column_index(path, header: list[str], column: str, what: str = "table") -> int:
    """Index of ``column`` in ``header``; the error lists the columns there are."""
    if column not in header:
        raise DataError(f"{path}: {what} has no column '{column}'; columns: {', '.join(header)}")
    return header.index(column)


def number(path, row: list[str], k: int, column: str, index: int) -> float:
    """The finite number in ``row[index]`` (data row ``k``, counted from 0)."""
    try:
        v = float(row[index])
    except (ValueError, IndexError):
        raise DataError(f"{path}: row {k + 2}, column {column}: not a number") from None
    if not np.isfinite(v):
        raise DataError(f"{path}: row {k + 2}, column {column}: value is {row[index].strip()}")
    return v


def numeric_column(path, header: list[str], rows: list[list[str]], column: str, what: str = "table") -> np.ndarray:
    """A whole column as finite floats (n,)."""
    j = column_index(path, header, column, what)
    return np.array([number(path, r, k, column, j) for k, r in enumerate(rows)])
