"""A two-column CSV table with a header row (a road's x [m], scale [-]), read whole and checked."""

from __future__ import annotations

import csv
import io
import os

from mjtraction.files.inputfile import read_input

__all__ = ["read_two_columns"]


def read_two_columns(
    path: str | os.PathLike, header: tuple[str, str], *, limit: int, max_rows: int, what: str
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The two float columns of a CSV whose first row is ``header``.

    The file must be a regular file of at most ``limit`` bytes (a FIFO, a device or a folder
    is refused before anything is read), UTF-8 text (a leading byte-order mark is allowed)
    and hold at most ``max_rows`` rows; a ValueError names ``what``, the path and the line."""
    path = os.fspath(path)
    data = read_input(path, limit=limit, what=what)
    try:
        text = data.decode("utf-8-sig")  # a BOM (Excel's "CSV UTF-8") is not a header
    except UnicodeDecodeError:
        raise ValueError(f"{what} {str(path)!r} is not a UTF-8 text CSV") from None
    rows = list(csv.reader(io.StringIO(text, newline="")))
    if not rows or [c.strip() for c in rows[0][:2]] != list(header):
        raise ValueError(
            f"{what} {str(path)!r} must start with the header row '{','.join(header)}'"
        )
    body = [r for r in rows[1:] if any(c.strip() for c in r)]
    if len(body) > max_rows:
        raise ValueError(f"{what} {str(path)!r} has over {max_rows} rows")
    xs, ss = [], []
    for i, row in enumerate(body, start=2):
        if len(row) != 2:
            raise ValueError(f"{what} {str(path)!r}, line {i}: expected 2 columns")
        try:
            xs.append(float(row[0]))
            ss.append(float(row[1]))
        except ValueError:
            raise ValueError(f"{what} {str(path)!r}, line {i}: not numbers: {row}") from None
    return tuple(xs), tuple(ss)
