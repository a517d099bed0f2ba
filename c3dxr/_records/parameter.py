"""The parameter section: decode_parameters / encode_parameters.

Records are groups and parameters in file order (docs/format.md §5).  A record's position of the
next record comes from its offset field, read unsigned; parsing stops on a zero offset, a zero
name length, or the end of the bytes it may use.  Values are numpy arrays in the parameter's
own shape (Fortran order), char arrays as ``bytes`` strings with the first dimension as the
string length.  Nothing here knows about xarray.

Record layer; imports numpy, :mod:`.processor`, :mod:`.header` and :mod:`c3dxr.error`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from ..error import C3DError, ErrorPolicy, report
from .header import BLOCK
from .processor import Processor

CHAR, BYTE, INT, FLOAT = -1, 1, 2, 4
TYPE_SIZES = {CHAR: 1, BYTE: 1, INT: 2, FLOAT: 4}
TYPE_NAMES = {CHAR: "char", BYTE: "byte", INT: "int16", FLOAT: "float32"}
MAX_BLOCKS = 255
EMPTY_STRINGS = 1 << 16  # empty strings (dims (0, ...)) any section may declare: 0.5 MiB of references


@dataclass
class Group:
    """A group record: id (positive), name, lock flag and description."""

    id: int
    name: str
    locked: bool = False
    description: str = ""


@dataclass
class Parameter:
    """A parameter record.  ``value`` has shape ``dims`` (chars: ``dims[1:]`` of bytes strings)."""

    group_id: int
    name: str
    type: int
    dims: tuple[int, ...]
    value: np.ndarray
    locked: bool = False
    description: str = ""

    def strings(self) -> list[str]:
        """A char parameter as a flat list of decoded strings, trailing blanks and NULs removed."""
        if self.type != CHAR:
            raise C3DError(f"parameter {self.name} is {TYPE_NAMES.get(self.type)}, not char")
        return [decode_text(b).rstrip(" \x00") for b in np.ravel(self.value, order="F")]

    def numbers(self) -> np.ndarray:
        """A numeric parameter as a flat array in Fortran order."""
        if self.type == CHAR:
            raise C3DError(f"parameter {self.name} is char, not a number")
        return np.ravel(self.value, order="F")


@dataclass
class ParameterSection:
    """All records of a parameter section, in file order, with the section's 4-byte preamble."""

    records: list[Group | Parameter] = field(default_factory=list)
    first_byte: int = 1  # historic bytes 0 and 1 of the section, kept for rewriting
    second_byte: int = 0x50
    block_count: int = 0  # as stored in byte 2

    def groups(self) -> Iterator[Group]:
        return (r for r in self.records if isinstance(r, Group))

    def parameters(self) -> Iterator[Parameter]:
        return (r for r in self.records if isinstance(r, Parameter))

    def group(self, name: str) -> Group | None:
        """First group of that name (case-insensitive)."""
        name = name.upper()
        return next((g for g in self.groups() if g.name == name), None)

    def get(self, group: str, name: str) -> Parameter | None:
        """First parameter GROUP:NAME (case-insensitive), or None."""
        g = self.group(group)
        if g is None:
            return None
        name = name.upper()
        return next((p for p in self.parameters() if p.group_id == g.id and p.name == name), None)


def decode_text(raw: bytes) -> str:
    """Decode stored text: UTF-8 when valid, else Latin-1 (which never fails)."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def value_dtype(type_: int, processor: Processor) -> np.dtype:
    """Stored dtype of one element of a numeric parameter."""
    return {BYTE: np.dtype("i1"), INT: processor.int16, FLOAT: processor.float_word}[type_]


def _decode_value(data: bytes, type_: int, dims: tuple[int, ...], processor: Processor, limit: int) -> np.ndarray:
    """The value of a record stored in ``data``; ``limit`` bounds the strings of a char array
    whose stored length is 0 (they take no byte, so nothing else bounds their count)."""
    if type_ == CHAR:
        length, shape = (dims[0], dims[1:]) if dims else (1, ())
        count = int(np.prod(shape, dtype=np.int64))
        if length == 0:
            if count > max(limit, EMPTY_STRINGS):
                raise C3DError(
                    f"dimensions {dims} declare {count} empty strings, more than the {limit} bytes of the "
                    f"parameter section (or {EMPTY_STRINGS}) justify"
                )
            return np.full(shape, b"", dtype=object)
        raw = np.frombuffer(data, dtype=f"V{length}", count=count)
        strings = np.empty(count, dtype=object)
        strings[:] = [bytes(x) for x in raw]
        return strings.reshape(shape, order="F")
    raw = np.frombuffer(data, dtype=value_dtype(type_, processor))
    if type_ == FLOAT:
        values = processor.decode_float(raw)
    elif type_ == INT:
        values = raw.astype(np.int16)
    else:
        values = raw.astype(np.int8)
    return values.reshape(dims, order="F")


def _encode_value(param: Parameter, processor: Processor) -> bytes:
    if param.type == CHAR:
        if not param.dims:
            return bytes(np.ravel(param.value)[0])[:1].ljust(1, b" ")
        length = param.dims[0]
        items = [bytes(b) for b in np.ravel(param.value, order="F")]
        return b"".join(b[:length].ljust(length, b" ") for b in items)
    flat = np.ravel(np.asarray(param.value), order="F")
    if param.type == FLOAT:
        return processor.encode_float(flat).tobytes()
    if param.type == INT:
        return flat.astype(np.int64).astype(np.uint16).astype(processor.uint16).tobytes()
    return flat.astype(np.int64).astype(np.uint8).tobytes()


class _Cursor:
    """Bounds-checked reads from the parameter bytes, with offsets reported file-relative."""

    def __init__(self, data: bytes, base: int, processor: Processor, where: str) -> None:
        self.data, self.base, self.processor, self.where = data, base, processor, where

    def need(self, pos: int, size: int, what: str) -> None:
        if pos < 0 or pos + size > len(self.data):
            raise C3DError(
                f"{self.where}: parameter {what} at byte {self.base + pos} runs past the end of "
                f"the bytes the parameter section may use (byte {self.base + len(self.data)})"
            )

    def int8(self, pos: int, what: str) -> int:
        self.need(pos, 1, what)
        return int(np.frombuffer(self.data, "i1", 1, pos)[0])

    def uint8(self, pos: int, what: str) -> int:
        self.need(pos, 1, what)
        return self.data[pos]

    def uint16(self, pos: int, what: str) -> int:
        self.need(pos, 2, what)
        return int(np.frombuffer(self.data, self.processor.uint16, 1, pos)[0])

    def bytes(self, pos: int, size: int, what: str) -> bytes:
        self.need(pos, size, what)
        return self.data[pos : pos + size]


def _decode_record(cur: _Cursor, pos: int, errors: ErrorPolicy) -> tuple[Group | Parameter, int, int, int, str] | None:
    """Decode the record at ``pos``: (record, offset field, own size, offset position, name)."""
    name_len = cur.int8(pos, "name length")
    if name_len == 0:
        return None
    group_id = cur.int8(pos + 1, "group id")
    n = abs(name_len)
    name = cur.bytes(pos + 2, n, "name").decode("latin-1").upper()
    where = f"record {name!r} at byte {cur.base + pos}"
    if group_id == 0:
        report(errors, f"{cur.where}: parameter section {where} has group id 0; parsing stopped there")
        return None
    offset_pos = pos + 2 + n
    offset = cur.uint16(offset_pos, f"offset of {where}")
    body = offset_pos + 2
    if group_id < 0:
        desc_len = cur.uint8(body, f"description length of {where}")
        desc = cur.bytes(body + 1, desc_len, f"description of {where}")
        record: Group | Parameter = Group(-group_id, name, name_len < 0, decode_text(desc))
        size = 2 + 1 + desc_len
    else:
        type_ = cur.int8(body, f"type of {where}")
        if type_ not in TYPE_SIZES:
            raise C3DError(f"{cur.where}: parameter {where} has unknown type code {type_}")
        ndims = cur.uint8(body + 1, f"dimension count of {where}")
        if ndims > 7:  # beyond the format, and (above 64) beyond numpy: the record is garbage
            raise C3DError(f"{cur.where}: parameter {where} declares {ndims} dimensions; the format allows at most 7")
        dims = tuple(cur.bytes(body + 2, ndims, f"dimensions of {where}"))
        nbytes = TYPE_SIZES[type_] * int(np.prod(dims, dtype=np.int64))
        value_pos = body + 2 + ndims
        raw = cur.bytes(value_pos, nbytes, f"value of {where}")
        desc_len = cur.uint8(value_pos + nbytes, f"description length of {where}")
        desc = cur.bytes(value_pos + nbytes + 1, desc_len, f"description of {where}")
        try:
            value = _decode_value(raw, type_, dims, cur.processor, len(cur.data))
        except C3DError as exc:
            raise C3DError(f"{cur.where}: parameter {where}: {exc}") from None
        record = Parameter(group_id, name, type_, dims, value, name_len < 0, decode_text(desc))
        size = 2 + 2 + ndims + nbytes + 1 + desc_len
    return record, offset, size, offset_pos, where


def decode_parameters(
    data: bytes,
    processor: Processor,
    *,
    base: int = 0,
    errors: ErrorPolicy = "warn",
    where: str = "parameter section",
) -> ParameterSection:
    """Decode the records of a parameter section.

    ``data`` starts at the section's first byte and holds every byte the section may use (up to
    the data section or the end of the file); ``base`` is its file offset and ``where`` names
    the file, for messages.  A record that runs past the end is refused under
    ``errors="raise"``; otherwise the records before it are kept.
    """
    cur = _Cursor(data, base, processor, where)
    section = ParameterSection(
        first_byte=cur.uint8(0, "section preamble"),
        second_byte=cur.uint8(1, "section preamble"),
        block_count=cur.uint8(2, "block count"),
    )
    pos = 4
    while pos < len(data):
        try:
            parsed = _decode_record(cur, pos, errors)
        except C3DError as exc:
            report(errors, f"{exc}; the {len(section.records)} records before it are kept")
            break
        if parsed is None:
            break
        record, offset, size, offset_pos, where = parsed
        section.records.append(record)
        if offset == 0:
            break
        if offset != size:
            report(
                errors,
                f"{cur.where}: {where} says the next record is {offset} bytes on, but its "
                f"contents take {size}; following the offset",
            )
        pos = offset_pos + offset
    _check_names(section, cur.where, errors)
    return section


def _check_names(section: ParameterSection, where: str, errors: ErrorPolicy) -> None:
    """Report repeated group names or ids, repeated parameters in a group, and parameters of no
    group, once per kind.  All records are kept (a rewrite must not drop them); lookups find
    the first of a name."""
    groups: dict[int, str] = {}
    repeated_groups = []
    for g in section.groups():
        if g.name in groups.values() or g.id in groups:
            repeated_groups.append(f"{g.name} (id {g.id})")
        groups.setdefault(g.id, g.name)
    seen: set[tuple[int, str]] = set()
    repeated, orphans = [], []
    for p in section.parameters():
        if p.group_id not in groups:
            orphans.append(f"{p.name} (group id {p.group_id})")
        elif (p.group_id, p.name) in seen:
            repeated.append(f"{groups[p.group_id]}:{p.name}")
        seen.add((p.group_id, p.name))
    for items, what in (
        (repeated_groups, "groups repeat a group name or id"),
        (repeated, "parameters repeat a name within their group"),
        (orphans, "parameters belong to no group record"),
    ):
        if items:
            shown = ", ".join(items[:5]) + (", …" if len(items) > 5 else "")
            report(errors, f"{where}: {len(items)} {what} ({shown}); all are kept, lookups use the first")


def encode_parameters(section: ParameterSection, processor: Processor) -> bytes:
    """Encode records into a parameter section, zero-padded to whole blocks.

    The block count byte is computed; the last record's offset is 0, which ends the section.
    A record larger than its 16-bit offset can reach (65535 bytes) is written last, where no
    offset is needed; two such records are refused.
    """
    chunks = []
    for record in section.records:
        try:
            name = record.name.encode("ascii")
        except UnicodeEncodeError:
            raise C3DError(f"parameter section: name {record.name!r} is not ASCII, as C3D names are") from None
        desc = record.description.encode("utf-8")
        if not 0 < len(name) <= 127:
            raise C3DError(f"parameter section: name {record.name!r} must have 1 to 127 characters")
        if len(desc) > 255:
            raise C3DError(f"parameter section: description of {record.name!r} exceeds 255 bytes")
        length = -len(name) if record.locked else len(name)
        if isinstance(record, Group):
            head = np.array([length, -record.id], dtype="i1").tobytes()
            body = bytes([len(desc)]) + desc
        else:
            if len(record.dims) > 7 or any(not 0 <= d <= 255 for d in record.dims):
                raise C3DError(f"parameter {record.name}: dimensions {record.dims} out of range")
            head = np.array([length, record.group_id], dtype="i1").tobytes()
            value = _encode_value(record, processor)
            body = bytes([record.type & 0xFF, len(record.dims), *record.dims]) + value + bytes([len(desc)]) + desc
        chunks.append((head + name, body))
    # a record's 16-bit offset cannot reach past 65535 bytes: a larger one can only be the last
    large = [i for i, (_, body) in enumerate(chunks) if len(body) + 2 > 0xFFFF]
    if len(large) > 1:
        names = ", ".join(repr(chunks[i][0][2:].decode()) for i in large[:5])
        raise C3DError(f"parameter section: records {names} are larger than 65535 bytes; only the last one may be")
    if large:
        chunks.append(chunks.pop(large[0]))
    out = bytearray(b"\x00\x00\x00\x00")
    for i, (head, body) in enumerate(chunks):
        offset = 0 if i == len(chunks) - 1 else len(body) + 2
        out += head + np.array([offset], dtype=processor.uint16).tobytes() + body
    blocks = max(1, -(-len(out) // BLOCK))
    if blocks > MAX_BLOCKS:
        raise C3DError(f"parameter section needs {blocks} blocks; the format allows {MAX_BLOCKS}")
    out[:4] = bytes([section.first_byte, section.second_byte, blocks, processor.code])
    return bytes(out.ljust(blocks * BLOCK, b"\x00"))


def fits_type(value: float, type_: int) -> bool:
    """Whether a number is stored exactly by a numeric parameter type: a whole number of
    -128..255 for BYTE and -32768..65535 for INT (counts and pointers above the signed range
    are stored as their unsigned bits), a float32 for FLOAT."""
    value = float(value)
    if not np.isfinite(value):
        return type_ == FLOAT
    if type_ == FLOAT:
        return abs(value) <= float(np.finfo(np.float32).max)
    low, high = (-128, 255) if type_ == BYTE else (-32768, 65535)
    return value == round(value) and low <= value <= high


NUMBER_DTYPES: dict[int, np.dtype] = {
    BYTE: np.dtype(np.int8),
    INT: np.dtype(np.int16),
    FLOAT: np.dtype(np.float32),
}  # as decoded


def stored_number(value: float, type_: int) -> float:
    """The number a parameter of ``type_`` stores for ``value`` (as :meth:`Parameter.numbers`
    gives it back): float32, or the signed bits of an unsigned count."""
    if type_ == FLOAT:
        return float(np.float32(value))
    unsigned, signed = (np.uint8, np.int8) if type_ == BYTE else (np.uint16, np.int16)
    return float(np.array(int(round(value))).astype(np.int64).astype(unsigned).view(signed))
