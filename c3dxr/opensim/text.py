"""Text handling shared by the TRC and MOT/STO modules: reading a file's lines, turning table
cells into numbers with errors that name the line, formatting numbers, and writing a file
safely (surface layer: numpy and c3dxr's errors only)."""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

import numpy as np

from ..error import C3DError

#: Significant digits that give back a float32 exactly (a float64 gets 17).
FLOAT32_DIGITS = 9
#: Empty tab-separated cells made "nan" (twice for runs of them; then at a line's ends).
EMPTY_CELLS = (("\t\t", "\tnan\t"), ("\t\t", "\tnan\t"), ("\n\t", "\nnan\t"), ("\t\n", "\tnan\n"))


def read_lines(path: str | os.PathLike[str]) -> list[str]:
    """The file's lines without their line ends (UTF-8, else Latin-1).

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    list of str
        Line k of the file at index k - 1.

    Raises
    ------
    FileNotFoundError
        When there is no such file.
    """
    raw = Path(path).read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return text.splitlines()


def numbers(
    cells: list[list[str]], line_numbers: list[int], labels: list[str], path: str | os.PathLike[str]
) -> np.ndarray:
    """Rows of equal length of text cells as float64; an empty cell or ``nan`` is NaN.

    Parameters
    ----------
    cells
        The rows, each a list of ``len(labels)`` cells (white space around a number is allowed).
    line_numbers
        The 1-based line of each row, for the error message.
    labels
        What each column holds, for the error message.
    path
        The file, for the error message.

    Returns
    -------
    numpy.ndarray
        (rows, columns) float64, each number correctly rounded.

    Raises
    ------
    C3DError
        For a cell that is not a number, naming its line and column.
    """
    if not cells:
        return np.zeros((0, len(labels)))
    text = "\n" + "\n".join("\t".join(row) for row in cells) + "\n"
    for empty, nan in EMPTY_CELLS:
        text = text.replace(empty, nan)
    try:  # numpy's C reader: fast, and correctly rounded
        table = np.loadtxt(io.StringIO(text), delimiter="\t", dtype=np.float64, ndmin=2, comments=None)
        if table.shape == (len(cells), len(labels)):
            return table
    except ValueError:
        pass
    out = np.empty((len(cells), len(labels)), dtype=np.float64)  # find the cell, or convert one by one
    for i, (row, line) in enumerate(zip(cells, line_numbers, strict=True)):
        for j, (cell, label) in enumerate(zip(row, labels, strict=True)):
            try:
                out[i, j] = float(cell) if cell.strip() else np.nan
            except ValueError:
                raise C3DError(f"{path}: line {line}: {cell!r} in column {label} is not a number") from None
    return out


def formatted_rows(values: np.ndarray, *, float32: bool, missing: str) -> list[str]:
    """Each row of a 2-D array as tab-separated numbers.

    Parameters
    ----------
    values
        (rows, columns), converted to float64.
    float32
        Whether the values came from float32: ``%.9g``, enough to give the float32 back;
        otherwise ``%.17g``, the float64 itself.
    missing
        The text of a NaN ("" for an empty cell, or "nan").

    Returns
    -------
    list of str
        One line per row, without a line end.
    """
    values = np.asarray(values, dtype=np.float64) + 0.0  # -0.0 becomes 0.0
    if values.ndim != 2:
        raise ValueError(f"rows of numbers need a 2-D array, not {values.ndim}-D")
    digits = FLOAT32_DIGITS if float32 else 17
    template = "\t".join([f"%.{digits}g"] * values.shape[1])
    rows = [template % tuple(row) for row in values.tolist()]
    return [row.replace("nan", missing) for row in rows] if missing != "nan" else rows


def write_text(path: str | os.PathLike[str], lines: list[str], *, overwrite: bool) -> None:
    """Write the lines (each ended by a newline) to a temporary file beside ``path`` and rename
    it over ``path``, so a failure leaves ``path`` as it was.

    Parameters
    ----------
    path
        The file to write.
    lines
        Its lines, without line ends; written as UTF-8.
    overwrite
        Replace an existing file.

    Raises
    ------
    FileExistsError
        When ``path`` exists and ``overwrite`` is false.
    """
    target = Path(path)
    if target.exists() and not overwrite:
        raise FileExistsError(f"{target}: exists; pass overwrite=True to replace it")
    fd, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write("\n".join(lines))
            f.write("\n")
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
