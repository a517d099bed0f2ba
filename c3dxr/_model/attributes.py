"""The attribute forms shared by decoding and encoding: how a parameter value looks in
``ds.attrs`` and how index labels are made unique.

Model layer; imports numpy, the record layer's :mod:`~c3dxr._records.parameter`, :mod:`.layout` and :mod:`c3dxr.error`.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from .._records.parameter import BYTE, CHAR, FLOAT, INT, TYPE_NAMES, Parameter
from ..error import C3DError
from .layout import attribute_strings

# Vicon's lists of which points are model outputs: POINT:<list> -> (point_type, POINT:<units>)
POINT_TYPES = {
    "ANGLES": ("angle", "ANGLE_UNITS"),
    "FORCES": ("force", "FORCE_UNITS"),
    "MOMENTS": ("moment", "MOMENT_UNITS"),
    "POWERS": ("power", "POWER_UNITS"),
    "SCALARS": ("scalar", "SCALAR_UNITS"),
    "REACTIONS": ("reaction", "REACTION_UNITS"),
}

# Parameters stored as unsigned 16-bit numbers (counts and pointers, docs/format.md §5.4).
UNSIGNED_PARAMETERS = {
    ("POINT", "USED"),
    ("POINT", "FRAMES"),
    ("POINT", "DATA_START"),
    ("ANALOG", "USED"),
    ("EVENT", "USED"),
    ("EVENT_CONTEXT", "USED"),
    ("FORCE_PLATFORM", "USED"),
    ("TRIAL", "ACTUAL_START_FIELD"),
    ("TRIAL", "ACTUAL_END_FIELD"),
    ("ROTATION", "USED"),
    ("ROTATION", "DATA_START"),
}


def attribute_value(param: Parameter, unsigned: bool = False) -> Any:
    """A parameter's value in a form every netCDF engine stores and gives back unchanged
    (netCDF-3 too: one string, or a 1-D array of signed numbers).

    Char arrays become one ``str`` with trailing blanks and NULs removed: one string, none
    (``""``), or several separated by newlines (``"Left\nRight\nGeneral"``).  Only an array
    of strings that themselves hold a newline stays a list of ``str`` (netCDF-4 only).  Numbers become a
    numpy scalar when there is one element and a 1-D array (Fortran order) otherwise, of dtype
    int8 (byte), int16 or, for the unsigned counts, int32 (int), or float32 (float).  The
    dimensions needed to rebuild the array are in ``c3d_parameters``.
    """
    if param.type == CHAR:
        strings = [s.replace("\x00", "") for s in param.strings()]
        if len(param.dims) >= 2 and any("\n" in s for s in strings):
            return strings  # newlines of their own: joined, they would read back as more strings
        return "\n".join(strings)
    flat = param.numbers()
    if param.type == INT:
        flat = flat.astype(np.int16)
        if unsigned:
            flat = flat.view(np.uint16).astype(np.int32)
    elif param.type == BYTE:
        flat = flat.astype(np.int8)
    else:
        flat = flat.astype(np.float32)
    return flat[0] if flat.size == 1 else flat


def unique_labels(labels: Iterable[str], kind: str) -> list[str]:
    """Labels made unique for an index: blanks become ``{kind}{n}``, repeats get ``.1``, ``.2``…

    ``n`` is the 1-based position; the suffix scheme is pandas' for duplicate column names.
    """
    out: list[str] = []
    seen: set[str] = set()
    tried: dict[str, int] = {}  # suffixes already taken per base: repeats cost O(1) each, not O(n)
    for i, label in enumerate(labels):
        candidate = label if label else f"{kind}{i + 1}"
        base, k = candidate, tried.get(candidate, 0)
        while candidate in seen:
            k += 1
            candidate = f"{base}.{k}"
        tried[base] = k
        seen.add(candidate)
        out.append(candidate)
    return out


def label_prefixes(uses_prefixes: Any, prefixes: Any) -> list[str]:
    """The subject prefixes of point labels (Vicon's SUBJECTS:LABEL_PREFIXES, ``A22:``) when
    SUBJECTS:USES_PREFIXES is non-zero; [] otherwise."""
    if uses_prefixes is None or not np.size(uses_prefixes) or not np.ravel(uses_prefixes)[0]:
        return []
    return [p for p in attribute_strings(prefixes) if p]


def split_prefix(label: str, prefixes: list[str]) -> tuple[int, str]:
    """(index of the longest prefix ``label`` starts with, or -1; the label without it)."""
    best = max((k for k, p in enumerate(prefixes) if label.startswith(p)), key=lambda k: len(prefixes[k]), default=-1)
    return best, label[len(prefixes[best]) :] if best >= 0 else label


def infer_type(value: Any) -> int:
    """The C3D type of an attribute value that no layout describes."""
    if isinstance(value, str) or (isinstance(value, (list, tuple)) and value and isinstance(value[0], str)):
        return CHAR
    array = np.asarray(value)
    if array.dtype.kind in "iub":
        return BYTE if array.dtype.itemsize == 1 else INT
    if array.dtype.kind == "f":
        return FLOAT
    raise C3DError(f"attribute value {value!r} is neither text nor numbers")


def strings_value(
    strings: list[str], dims: tuple[int, ...] | None, key: str, *, vector: bool = False
) -> tuple[np.ndarray, tuple[int, ...]]:
    """Encode strings (UTF-8) as a char parameter value and its dimensions.

    The stored string length is the layout's when every string fits in it, else the longest
    string's; the other dimensions are the layout's when they hold this many strings, else
    ``(n,)``, or none for one string unless ``vector`` (a per-point or per-channel list).  A
    rank-0 layout (one character) is kept when it fits.
    """
    encoded = []
    for s in strings:
        try:
            encoded.append(s.encode("utf-8"))
        except UnicodeEncodeError as exc:  # lone surrogates have no UTF-8 form
            raise C3DError(f"{key}: {s!r} cannot be encoded as UTF-8") from exc
    n, longest = len(encoded), max((len(b) for b in encoded), default=0)
    if dims == () and n == 1 and longest <= 1:
        return np.array(encoded[0].ljust(1, b" "), dtype=object), ()
    if dims and int(np.prod(dims[1:], dtype=np.int64)) == n:
        rest = tuple(dims[1:])
    elif n == 1 and not vector and (dims is None or len(dims) <= 1):
        rest = ()
    else:
        rest = (n,)
    length = dims[0] if dims and dims[0] >= longest else longest
    if length > 255 or any(d > 255 for d in rest):
        raise C3DError(f"{key}: {n} strings of up to {longest} bytes exceed the 255-per-dimension limit")
    value = np.empty(n, dtype=object)
    value[:] = [b.ljust(length, b" ") for b in encoded]
    return value.reshape(rest, order="F"), (length, *rest)


def numbers_value(
    values: Any, type_: int, dims: tuple[int, ...] | None, key: str, *, vector: bool = False
) -> tuple[np.ndarray, tuple[int, ...]]:
    """Encode numbers as a numeric parameter value and dimensions (Fortran order).

    The layout's dimensions are kept when they hold this many numbers; otherwise a single number
    is a scalar (a 1-element array if ``vector``) and more are a 1-D array, or the layout's
    leading dimensions with a new last one.
    """
    flat = np.ravel(np.asarray(values))
    if flat.dtype.kind not in "iufb":
        raise C3DError(f"{key}: {values!r} is not numeric")
    n = flat.size
    if dims is not None and int(np.prod(dims, dtype=np.int64)) == n:
        shape = tuple(dims)
    elif dims and len(dims) >= 2 and 0 not in dims[:-1] and n % int(np.prod(dims[:-1], dtype=np.int64)) == 0:
        shape = (*dims[:-1], n // int(np.prod(dims[:-1], dtype=np.int64)))
    else:
        shape = () if n == 1 and not vector else (n,)
    if any(d > 255 for d in shape):
        raise C3DError(f"{key}: {n} values do not fit the 255-per-dimension limit of a parameter")
    if type_ == FLOAT:
        stored = flat.astype(np.float32)
    else:
        low, high, unsigned, signed = (
            (-128, 255, np.uint8, np.int8) if type_ == BYTE else (-32768, 65535, np.uint16, np.int16)
        )
        if n and (not np.all(np.isfinite(flat)) or flat.min() < low or flat.max() > high):
            raise C3DError(f"{key}: values {flat.min()}..{flat.max()} do not fit a {TYPE_NAMES[type_]} parameter")
        stored = np.rint(flat).astype(np.int64).astype(unsigned).view(signed)
    return stored.reshape(shape, order="F"), shape


def parameter_from_attribute(
    value: Any, group_id: int, name: str, layout: dict[str, Any] | None, key: str, *, lines: bool = True
) -> Parameter:
    """The parameter record of an attribute value: the inverse of :func:`attribute_value`.

    ``layout`` is the parameter's ``c3d_parameters`` entry (type, dims, lock, description), or
    None for an attribute a user added; then the type follows the value.  ``lines``: a str for
    an array of strings holds a string per line (layout version 2); False for a version-1
    layout, where such a str is one string.
    """
    type_ = layout["type"] if layout else infer_type(value)
    dims = tuple(layout["dims"]) if layout else None
    if type_ == CHAR:
        if lines and isinstance(value, str) and dims is not None and len(dims) >= 2:  # an array of strings
            strings = value.split("\n") if value or int(np.prod(dims[1:], dtype=np.int64)) else []
        elif isinstance(value, str):
            strings = [value] if value or not dims or int(np.prod(dims[1:], dtype=np.int64)) else []
        elif isinstance(value, (list, tuple, np.ndarray)) and all(isinstance(s, str) for s in value):
            strings = [str(s) for s in value]
        else:
            raise C3DError(f"{key}: a char parameter needs a str or a list of str, not {value!r}")
        array, shape = strings_value(strings, dims, key)
    else:
        array, shape = numbers_value(value, type_, dims, key)
    locked = bool(layout["locked"]) if layout else False
    description = layout["description"] if layout else ""
    return Parameter(group_id, name, type_, shape, array, locked, description)
