"""Model layer: the ``c3d_parameters`` attribute, the JSON layout of a parameter section.

A Dataset read from a file records its whole parameter section in ``ds.attrs["c3d_parameters"]``
so that :func:`c3dxr.to_c3d` rebuilds it in its order: a JSON object ::

    {"version": 2,
     "section": {"first_byte": 1, "second_byte": 80},
     "records": [{"group": "POINT", "id": -1, "locked": false, "description": "..."},
                 {"parameter": "USED", "group_id": 1, "type": 2, "dims": [], "locked": true,
                  "description": "...", "coordinate": "point"},
                 {"parameter": "UNITS", ..., "attribute": "POINT:UNITS"}, ...]}

``section`` holds bytes 0-1 of the section (docs/format.md §5.1); each record is a group or a
parameter in file order, a parameter saying where the Dataset holds its value: a
``coordinate`` (the data-describing parameters, rebuilt from the variables on writing) or an
``attribute`` (``GROUP:NAME``, ``GROUP:NAME#2`` for a repeat).  Layouts written before the
``version`` key existed are version 1; version 2 holds an array of strings as a str of lines
(:func:`attribute_strings`), version 1 as a list.  This module is the only one that writes or parses the
JSON; it imports the standard library and :mod:`c3dxr.error` only, so the accessor and the
analysis modules can use it (and the name of the ``c3d_header`` attribute, ``HEADER_ATTR``)
without importing the record layer; :func:`attribute_strings` reads a text attribute's strings.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from ..error import C3DError

LAYOUT_ATTR = "c3d_parameters"
HEADER_ATTR = "c3d_header"  # the header words no parameter holds (JSON, written by the decoder)
# the layout this module writes; a layout without the key is version 1.  Version 2: an array of
# strings (a char parameter of rank 2 or more) is held by a str of lines (version 1: a list, or
# a str for a single string, which may hold a newline of its own)
LAYOUT_VERSION = 2
LINES_VERSION = 2  # the first version whose str attributes of string arrays are lines
PARAMETER_TYPES = (-1, 1, 2, 4)  # CHAR, BYTE, INT, FLOAT: the type codes of docs/format.md §5
DEFAULT_SECTION = {"first_byte": 1, "second_byte": 0x50}  # a new file's bytes 0-1 (docs/format.md §9.1)


def dump_layout(section: Mapping[str, int], records: list[dict[str, Any]]) -> str:
    """The JSON text of a layout, with the current version.

    Parameters
    ----------
    section
        ``{"first_byte": int, "second_byte": int}``: bytes 0-1 of the parameter section.
    records
        The groups and parameters in file order, as the module docstring shows them.

    Returns
    -------
    str
        The value for ``ds.attrs["c3d_parameters"]`` (non-ASCII text kept as it is).
    """
    return json.dumps({"version": LAYOUT_VERSION, "section": dict(section), "records": records}, ensure_ascii=False)


def load_layout(attrs: Mapping[str, Any]) -> dict[str, Any] | None:
    """The layout a Dataset's attributes carry, or None when they carry none.

    Parameters
    ----------
    attrs
        The Dataset's attributes.

    Returns
    -------
    dict or None
        ``{"version", "section", "records"}``; ``version`` is 1 for a layout without the key.

    Raises
    ------
    C3DError
        When ``c3d_parameters`` is not JSON, lacks ``section`` or ``records``, or has a version
        this c3dxr does not know (written by a newer one).
    """
    raw = attrs.get(LAYOUT_ATTR)
    if raw is None:
        return None
    try:
        layout = json.loads(raw)
        section, records = layout["section"], layout["records"]
        version = layout.setdefault("version", 1)
        if not isinstance(records, list) or set(section) != {"first_byte", "second_byte"}:
            raise TypeError("records must be a list, section hold first_byte and second_byte")
        for byte in section.values():
            check_whole(byte, 0, 255, "a section byte")
        for entry in records:
            _check_entry(entry)
    except (TypeError, ValueError, KeyError, AttributeError) as exc:
        raise C3DError(f"attribute {LAYOUT_ATTR} is not the JSON layout c3dxr writes: {exc}") from exc
    if not isinstance(version, int) or not 1 <= version <= LAYOUT_VERSION:
        raise C3DError(
            f"attribute {LAYOUT_ATTR} has layout version {version!r}; this c3dxr reads versions 1 to {LAYOUT_VERSION}"
        )
    return layout


def layout_records(attrs: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The records of a Dataset's layout in file order, or [] when it carries none.

    Raises
    ------
    C3DError
        As :func:`load_layout`.
    """
    layout = load_layout(attrs)
    return [] if layout is None else layout["records"]


def attribute_strings(value: Any) -> list[str]:
    """The strings of a text attribute (a char parameter such as EVENT_CONTEXT:LABELS).

    Parameters
    ----------
    value
        The attribute: one ``str`` holding one string or several separated by newlines (the
        form :func:`c3dxr.open_dataset` gives), a list of ``str``, or None.

    Returns
    -------
    list of str
        The strings; [] for None.
    """
    if value is None:
        return []
    if isinstance(value, str):
        return value.split("\n")
    try:
        return [str(v) for v in value]
    except TypeError:  # a number, or a 0-d array
        return [str(value)]


def check_whole(value: Any, low: int, high: int, what: str) -> None:
    """Refuse (ValueError) anything but an int from ``low`` to ``high``; ``what`` names it."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{what} must be a whole number from {low} to {high}, not {value!r}")


def _check_entry(entry: dict[str, Any]) -> None:
    """One record of the layout: its keys and their types (ValueError / KeyError / TypeError)."""
    if not isinstance(entry.get("locked"), bool) or not isinstance(entry.get("description"), str):
        raise ValueError(f"record {entry!r} needs a bool locked and a str description")
    if "group" in entry:
        check_whole(entry["id"], 1, 127, "a group id")
        if not isinstance(entry["group"], str):
            raise TypeError(f"group name {entry['group']!r} is not a str")
        return
    check_whole(entry["group_id"], -128, 127, "a group id")
    if entry["type"] not in PARAMETER_TYPES:
        raise ValueError(f"type {entry['type']!r} is not a C3D type code (-1, 1, 2, 4)")
    if not isinstance(entry["parameter"], str) or not isinstance(entry["dims"], list) or len(entry["dims"]) > 7:
        raise TypeError(f"record {entry!r} needs a str parameter and at most 7 dims")
    for d in entry["dims"]:
        check_whole(d, 0, 255, "a dimension")
    if not isinstance(entry.get("attribute", ""), str) or not isinstance(entry.get("coordinate", ""), str):
        raise TypeError(f"record {entry!r}: attribute and coordinate are names")
