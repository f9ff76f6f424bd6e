"""Commented CSV tables (lines starting with '#' are comments): one reader, errors that name
the file, the row and the column."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..files import StrPath, read_text
from ..geometry.rotations import FloatArray


def read_table(path: StrPath, what: str = "table") -> tuple[list[str], list[list[str]]]:
    """Header (stripped names) and data rows of a CSV file, blank and '#' lines left out.

    Rows are numbered from 2 in messages (the header is row 1).
    """
    path = Path(path)
    lines = [ln for ln in read_text(path, what).splitlines() if ln.strip() and not ln.startswith("#")]
    rows = list(csv.reader(lines))
    if not rows:
        raise DataError(f"{path}: empty {what}")
    return [h.strip() for h in rows[0]], rows[1:]


def column_index(path: StrPath, header: list[str], column: str, what: str = "table") -> int:
    """Index of ``column`` in ``header``; the error lists the columns there are."""
    if column not in header:
        raise DataError(f"{path}: {what} has no column '{column}'; columns: {', '.join(header)}")
    return header.index(column)


def number(path: StrPath, row: list[str], k: int, column: str, index: int) -> float:
    """The finite number in ``row[index]`` (data row ``k``, counted from 0)."""
    try:
        v = float(row[index])
    except (ValueError, IndexError):
        raise DataError(f"{path}: row {k + 2}, column {column}: not a number") from None
    if not np.isfinite(v):
        raise DataError(f"{path}: row {k + 2}, column {column}: value is {row[index].strip()}")
    return v


def numeric_column(path: StrPath, header: list[str], rows: list[list[str]], column: str, what: str = "table") -> FloatArray:
    """A whole column as finite floats (n,)."""
    j = column_index(path, header, column, what)
    values: FloatArray = np.array([number(path, r, k, column, j) for k, r in enumerate(rows)])
    return values
