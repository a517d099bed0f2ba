"""The header section (block 1): decode_header / encode_header.

The header is one 512-byte block of 16-bit words (docs/format.md §3).  Its layout is one numpy
structured dtype per processor type, so decoding and encoding are the same table read in two
directions.  Reserved words are kept as raw bytes so that a rewrite preserves them.

Record layer; imports numpy, :mod:`.processor` and :mod:`c3dxr.error`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..error import C3DError
from .processor import Processor

BLOCK = 512
HEADER_KEY = 0x50
EVENT_SLOTS = 18
LABEL_KEY = 12345  # words 148 and 150: "label/range section" and "4-char event labels"


def header_dtype(processor: Processor) -> np.dtype:
    """Structured dtype of the 512-byte header in the given processor format."""
    u2, i2, f4 = processor.uint16, processor.int16, processor.float_word
    return np.dtype(
        [
            ("parameter_block", "u1"),  # word 1, low byte
            ("key", "u1"),  # word 1, high byte: 0x50
            ("point_count", u2),  # word 2
            ("analog_count", u2),  # word 3: channels x samples per frame
            ("first_frame", u2),  # word 4
            ("last_frame", u2),  # word 5
            ("max_gap", u2),  # word 6
            ("scale", f4),  # words 7-8
            ("data_start", u2),  # word 9
            ("analog_per_frame", u2),  # word 10
            ("frame_rate", f4),  # words 11-12
            ("reserved1", "V270"),  # words 13-147
            ("label_range_key", u2),  # word 148
            ("label_range_block", u2),  # word 149
            ("event_label_key", u2),  # word 150
            ("event_count", i2),  # word 151
            ("reserved2", "V2"),  # word 152
            ("event_times", f4, (EVENT_SLOTS,)),  # words 153-188
            ("event_display", "u1", (EVENT_SLOTS,)),  # words 189-197
            ("reserved3", "V2"),  # word 198
            ("event_labels", "S4", (EVENT_SLOTS,)),  # words 199-234
            ("reserved4", "V44"),  # words 235-256
        ]
    )


@dataclass
class Header:
    """Decoded header block.  Counts are as stored; nothing here is cross-checked."""

    parameter_block: int = 2
    key: int = HEADER_KEY
    point_count: int = 0
    analog_count: int = 0
    first_frame: int = 1
    last_frame: int = 0
    max_gap: int = 0
    scale: float = -1.0
    data_start: int = 0
    analog_per_frame: int = 0
    frame_rate: float = 0.0
    label_range_key: int = 0
    label_range_block: int = 0
    event_label_key: int = LABEL_KEY
    event_count: int = 0
    event_times: np.ndarray = field(default_factory=lambda: np.zeros(EVENT_SLOTS, np.float32))
    event_display: np.ndarray = field(default_factory=lambda: np.zeros(EVENT_SLOTS, np.uint8))
    event_labels: list[bytes] = field(default_factory=lambda: [b""] * EVENT_SLOTS)
    reserved: bytes = bytes(270 + 2 + 2 + 44)  # reserved1..4 concatenated


_RESERVED = ("reserved1", "reserved2", "reserved3", "reserved4")
_SCALARS = (
    "parameter_block",
    "key",
    "point_count",
    "analog_count",
    "first_frame",
    "last_frame",
    "max_gap",
    "data_start",
    "analog_per_frame",
    "label_range_key",
    "label_range_block",
    "event_label_key",
    "event_count",
)


def decode_header(block: bytes, processor: Processor) -> Header:
    """Decode the 512 bytes of block 1."""
    if len(block) < BLOCK:
        raise C3DError(f"header: the file holds {len(block)} bytes, less than one 512-byte block")
    rec = np.frombuffer(block[:BLOCK], dtype=header_dtype(processor))[0]
    values = {name: int(rec[name]) for name in _SCALARS}
    return Header(
        **values,
        scale=float(processor.decode_float(np.array([rec["scale"]]))[0]),
        frame_rate=float(processor.decode_float(np.array([rec["frame_rate"]]))[0]),
        event_times=processor.decode_float(rec["event_times"]),
        event_display=np.array(rec["event_display"], dtype=np.uint8),
        event_labels=[bytes(x) for x in rec["event_labels"]],
        reserved=b"".join(bytes(rec[name]) for name in _RESERVED),
    )


def encode_header(header: Header, processor: Processor) -> bytes:
    """Encode a header into its 512 bytes."""
    dtype = header_dtype(processor)
    rec = np.zeros(1, dtype=dtype)
    for name in _SCALARS:
        rec[name] = getattr(header, name)
    rec["scale"] = processor.encode_float(np.array([header.scale]))
    rec["frame_rate"] = processor.encode_float(np.array([header.frame_rate]))
    rec["event_times"] = processor.encode_float(np.asarray(header.event_times))
    rec["event_display"] = header.event_display
    rec["event_labels"] = [label[:4] for label in header.event_labels]
    start = 0
    for name in _RESERVED:
        size = dtype[name].itemsize
        rec[name] = np.void(header.reserved[start : start + size])
        start += size
    return rec.tobytes()
