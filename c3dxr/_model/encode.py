"""Dataset to records: the decoder run backwards.

The parameter section is rebuilt from the ``c3d_parameters`` layout in its original order:
attribute-held parameters from ``ds.attrs`` (a deleted attribute drops its parameter, an added
``GROUP:NAME`` attribute adds one), and the parameters that describe the data (counts, labels,
descriptions, units, analog scaling, frame counts, data start, TRIAL fields, events) computed
from the Dataset's variables and coordinates, so that a sliced, edited or new Dataset writes a
consistent file.  A Dataset without any C3D attribute gets the groups the format requires.

Model layer; imports numpy, xarray, the record layer and the other model modules.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from .._records.frames import FrameLayout, PointData
from .._records.header import EVENT_SLOTS, LABEL_KEY, Header
from .._records.parameter import BYTE, CHAR, FLOAT, INT, Group, Parameter, ParameterSection, fits_type, stored_number
from .._records.processor import PROCESSORS, VAX_MAX
from .._records.rotation import encode_rotations
from .._records.writer import FileRecords
from ..error import C3DError, C3DWarning, user_stack_level
from .attributes import (
    POINT_TYPES,
    label_prefixes,
    numbers_value,
    parameter_from_attribute,
    split_prefix,
    strings_value,
    unique_labels,
)
from .layout import DEFAULT_SECTION, HEADER_ATTR, LAYOUT_ATTR, LINES_VERSION, check_whole, load_layout
from .pieces import FramePieces, ValueRanges, held_in_memory
from .words import source_words

SPLIT = 255  # entries per LABELS, LABELS2, … (docs/format.md §7.1)
INT16_FIT = 32000  # |stored| aimed at when a scale is chosen (docs/format.md §6.2)
STORAGES = ("float", "integer")
STREAMED = ("points", "residuals", "camera_masks", "analogs")  # read a run of frames at a time when lazy


@dataclass(frozen=True)
class Scales:
    """Scales chosen beforehand (by :class:`c3dxr.C3DWriter` when it starts a file): POINT:SCALE
    as written (negative for float storage), and per-channel ANALOG:SCALE and OFFSET."""

    point: float
    analog: np.ndarray
    offset: np.ndarray


class _Pending(Parameter):
    """A coordinate-held parameter of the layout, awaiting its value (type, dims, lock and
    description are the layout's); one still pending at the end is dropped."""


@dataclass
class _Section:
    """A parameter section under construction: records in order, lookups by name."""

    records: list[Group | Parameter | None] = field(default_factory=list)
    ids: dict[str, int] = field(default_factory=dict)  # group name -> id of its first record

    def add_group(self, group: Group) -> None:
        self.ids.setdefault(group.name, group.id)
        self.records.append(group)

    def group_id(self, name: str) -> int:
        """Id of a group, created (with the next free id) when the section lacks it."""
        if name not in self.ids:
            new = max((r.id for r in self.records if isinstance(r, Group)), default=0) + 1
            if new > 127:
                raise C3DError(f"group {name}: a parameter section holds at most 127 groups")
            self.add_group(Group(new, name))
        return self.ids[name]

    def index(self, group: str, name: str) -> int | None:
        gid = self.ids.get(group)
        for i, r in enumerate(self.records):
            if isinstance(r, Parameter) and r.group_id == gid and r.name == name:
                return i
        return None

    def get(self, group: str, name: str) -> Parameter | None:
        i = self.index(group, name)
        return None if i is None else self.records[i]  # type: ignore[return-value]

    def parts(self, group: str, name: str) -> list[Parameter]:
        """NAME, NAME2, NAME3, … as far as they go."""
        out, k = [], 2
        p = self.get(group, name)
        while p is not None:
            out.append(p)
            p, k = self.get(group, f"{name}{k}"), k + 1
        return out

    def put(self, group: str, param: Parameter) -> None:
        """Replace the record of that name in place (keeping its lock and description), or
        append it to the section."""
        param.group_id = self.group_id(group)
        i = self.index(group, param.name)
        if i is None:
            self.records.append(param)
            return
        old = self.records[i]
        assert isinstance(old, Parameter)
        param.locked, param.description = old.locked, old.description
        self.records[i] = param

    def drop(self, group: str, name: str) -> None:
        i = self.index(group, name)
        if i is not None:
            self.records[i] = None

    def section(self, first_byte: int, second_byte: int) -> ParameterSection:
        kept = [r for r in self.records if r is not None and not isinstance(r, _Pending)]
        return ParameterSection(kept, first_byte, second_byte)


def _layout(ds: xr.Dataset) -> dict[str, Any]:
    layout = load_layout(ds.attrs)
    return {"section": dict(DEFAULT_SECTION), "records": []} if layout is None else layout


HEADER_FIELDS = {  # c3d_header: the header words no parameter holds, and their ranges
    "max_gap": (0, 0xFFFF),
    "label_range_key": (0, 0xFFFF),
    "label_range_block": (0, 0xFFFF),
    "event_label_key": (0, 0xFFFF),
}


def _header_fields(ds: xr.Dataset) -> dict[str, Any]:
    """The ``c3d_header`` attribute, checked: a JSON object of the header words above, the
    reserved bytes as hex, and the scale and rate of a file whose POINT:SCALE / POINT:RATE is
    missing or holds no number."""
    raw = ds.attrs.get(HEADER_ATTR, "{}")
    try:
        fields = json.loads(raw)
        if not isinstance(fields, dict):
            raise TypeError("not a JSON object")
        for name, value in fields.items():
            if name in HEADER_FIELDS:
                check_whole(value, *HEADER_FIELDS[name], name)
            elif name == "reserved":
                if len(bytes.fromhex(value)) != len(Header().reserved):
                    raise ValueError(f"reserved must be {len(Header().reserved)} bytes of hex")
            elif name in ("scale", "frame_rate"):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise TypeError(f"{name} must be a number, not {value!r}")
            else:
                raise KeyError(f"unknown field {name!r}")
    except (TypeError, ValueError, KeyError) as exc:
        raise C3DError(f"attribute {HEADER_ATTR} is not the JSON c3dxr writes: {exc!r}") from exc
    return fields


def _scalar(value: Any, key: str, *, strict: bool) -> float | None:
    """A number attribute (POINT:RATE, POINT:SCALE, ANALOG:GEN_SCALE, …) as a float; None when
    missing.  Text or an array raises C3DError when ``strict``; else (a file's Dataset keeps
    such a value as the file had it) an array gives its first number and text None, as the
    reader took them."""
    if value is None:
        return None
    array = np.asarray(value)
    if array.size != 1 or array.dtype.kind not in "iuf":
        if strict:
            raise C3DError(f"{key}: {value!r} is not a single number")
        return float(array.reshape(-1)[0]) if array.size and array.dtype.kind in "iuf" else None
    return float(array.reshape(()))


def _strings(ds: xr.Dataset, name: str, dim: str, fill: str = "") -> list[str]:
    if name in ds.coords and ds.variables[name].dims == (dim,):  # the Variable: no DataArray built
        return [str(v) for v in ds.variables[name].values]
    return [fill] * ds.sizes.get(dim, 0)


def _labels(ds: xr.Dataset, dim: str, stored: str) -> list[str]:
    """Labels to write: the stored ones when they still make the index (directly, or without
    their subject prefixes: SUBJECTS:LABEL_PREFIXES), else the index."""
    index = _strings(ds, dim, dim)
    if stored in ds.coords:
        labels = _strings(ds, stored, dim)
        prefixes = label_prefixes(ds.attrs.get("SUBJECTS:USES_PREFIXES"), ds.attrs.get("SUBJECTS:LABEL_PREFIXES"))
        if unique_labels(labels, dim) == index:
            return labels
        if prefixes:  # each stored label whose bare form still names its entry, else the index's
            bare = unique_labels([split_prefix(label, prefixes)[1] for label in labels], dim)
            merged = [label if b == i else i for label, b, i in zip(labels, bare, index, strict=True)]
            if len(set(merged)) == len(merged):
                return merged
    if len(set(index)) != len(index):
        raise C3DError(f"the {dim} labels are not unique")
    return index


class _Encoder:
    """Builds the records of one Dataset."""

    def __init__(
        self,
        ds: xr.Dataset,
        processor: str | None,
        storage: str | None,
        fit_scales: bool,
        scales: Scales | None = None,
    ) -> None:
        self.ds = ds
        self.fit_scales = fit_scales
        self.scales = scales
        name = processor or str(ds.attrs.get("c3d_processor", "intel"))
        if name not in PROCESSORS:
            raise C3DError(f"processor must be one of {tuple(PROCESSORS)}, not {name!r}")
        self.processor = PROCESSORS[name]
        self.layout = _layout(ds)
        self.section = _Section()
        self.from_scratch = LAYOUT_ATTR not in ds.attrs
        self.header_fields = _header_fields(ds)
        self.n_frames = ds.sizes.get("frame", 0)
        self.n_points = ds.sizes.get("point", 0)
        self.n_sub = ds.sizes.get("subsample", 1)
        self.n_channels = ds.sizes.get("channel", 0)
        if not 1 <= self.n_sub <= 0xFFFF:  # header word 10 is 16-bit; a frame holds at least one sample
            raise C3DError(f"dimension subsample has length {self.n_sub}; a C3D frame holds 1 to 65535 analog samples")
        storage = storage or str(ds.attrs.get("c3d_storage", "float"))
        if storage not in STORAGES:
            raise C3DError(f"storage must be one of {STORAGES}, not {storage!r}")
        self.is_float = storage == "float"
        self.vax = self.is_float and self.processor.name == "dec"  # VAX floats: no infinity
        self.overflowing = self._overflowing(VAX_MAX if self.is_float else 65535)

    def _overflowing(self, largest_word: float) -> np.ndarray:
        """Per channel: whether its factor (``channel_scale`` x ANALOG:GEN_SCALE in float32,
        GEN_SCALE as the reader takes it) is not finite, or makes the largest stored word
        decode past float32.  A file c3dxr read holds infinities there (and NaN, in integer
        storage), which only the same factor writes back: frames.py picks the integer words
        that decode to them, and a VAX float clamps to its largest."""
        if not self._has_channel_numbers("channel_scale"):
            return np.zeros(self.n_channels, dtype=bool)
        with np.errstate(over="ignore", invalid="ignore"):
            factor = (self._channel_numbers("channel_scale", 1.0) * self.gen_scale()).astype(np.float32)
            past = ~np.isfinite(factor * np.float32(largest_word))
        # float storage replaces a factor that is itself not finite (by 1), so its values stand alone
        return past & np.isfinite(factor) if self.is_float else past

    def gen_scale(self) -> float:
        """ANALOG:GEN_SCALE as the reader uses it: 1 when missing, 0 or not finite (docs/format.md §6.6)."""
        value = _scalar(self.ds.attrs.get("ANALOG:GEN_SCALE"), "ANALOG:GEN_SCALE", strict=self.from_scratch)
        return value if value is not None and np.isfinite(value) and value != 0 else 1.0

    # -- data -----------------------------------------------------------------------------

    def _array(
        self,
        name: str,
        dims: tuple[str, ...],
        shape: tuple[int, ...],
        fill: float,
        prepare: Callable[[np.ndarray], np.ndarray] = lambda values: values,
    ) -> Any:
        """Variable ``name`` in the file's order, through ``prepare`` (which converts and
        checks values): a numpy array when it is in memory, else :class:`FramePieces` that
        read it a run of frames at a time (a lazy or dask-backed variable along ``frame``).
        A missing variable is ``fill`` everywhere (a broadcast array: no memory)."""
        if name not in self.ds:
            return prepare(np.broadcast_to(np.asarray(fill), shape))
        var = self.ds.variables[name]  # the Variable: a DataArray would rebuild every coordinate
        if set(var.dims) != set(dims):
            raise C3DError(f"variable {name} has dims {var.dims}; c3dxr writes {dims}")
        var = var.transpose(*dims)
        orders = [(axis, order) for axis, dim in enumerate(dims) if (order := self._order(dim)) is not None]
        if name in STREAMED and not held_in_memory(var):
            return FramePieces(var, orders, prepare)
        values = np.asarray(var.values)
        for axis, order in orders:
            values = np.take(values, order, axis=axis)
        return prepare(values)

    def _order(self, dim: str) -> np.ndarray | None:
        """Positions that put ``axis`` in x, y, z order, or ``subsample`` in 0..n-1 order, by their
        labels (None when already in order or unlabelled): the file's order is the labels'."""
        if dim not in ("axis", "subsample") or dim not in self.ds.coords:
            return None
        labels = self.ds.variables[dim].values
        wanted: np.ndarray = np.array(["x", "y", "z"]) if dim == "axis" else np.arange(len(labels))
        if sorted(map(str, labels)) != sorted(map(str, wanted)):
            shown = ", ".join(map(str, labels[:8]))
            raise C3DError(f"{dim} labels are {shown}; a C3D file stores {dim} {', '.join(map(str, wanted[:8]))}")
        position = {label: i for i, label in enumerate(map(str, labels))}
        order = np.array([position[str(w)] for w in wanted])
        return None if np.array_equal(order, np.arange(len(order))) else order

    def point_data(self) -> PointData:
        f, p = self.n_frames, self.n_points
        if "axis" in self.ds.dims and self.ds.sizes["axis"] != 3:
            raise C3DError(f"dimension axis has length {self.ds.sizes['axis']}; points need x, y, z")
        points = self._array("points", ("frame", "point", "axis"), (f, p, 3), np.nan, self._point_values)
        residuals = self._array("residuals", ("frame", "point"), (f, p), 0.0, self._residual_values)
        masks = self._array("camera_masks", ("frame", "point"), (f, p), np.uint8(0), _camera_masks)
        return PointData(points, residuals, masks)

    def _point_values(self, values: np.ndarray) -> np.ndarray:
        """Coordinates as floats; infinite ones refused (naming the points): a C3D point is valid
        with finite coordinates or invalid, which NaN says (docs/format.md §9.9), and an infinity
        means neither, in either storage."""
        values = _floating(values)
        if not values.size or not np.isinf(values).any():  # one pass, about 1 ms for 24 MB
            return values
        points = np.flatnonzero(np.isinf(values).any(axis=(0, 2)))
        names = ", ".join(_strings(self.ds, "point", "point")[i] for i in points[:5])
        raise C3DError(
            f"points {names} hold infinite coordinates ({int(np.isinf(values).any(axis=-1).sum())} in all); a C3D "
            "point is valid with finite coordinates, or invalid (NaN): set them to NaN to write them as "
            "invalid, e.g. ds['points'] = ds.points.where(np.isfinite(ds.points))"
        )

    def _residual_values(self, values: np.ndarray) -> np.ndarray:
        """Residuals as floats; infinite ones refused (naming the points), unless the stated
        POINT:SCALE is so large that the residual byte decodes to an infinity (what such a file
        reads as): the byte holds 0..255 x |POINT:SCALE|, and larger values are clamped to it."""
        values = _floating(values)
        if not values.size or not np.isinf(values).any():
            return values
        stated = self.scales.point if self.scales is not None else self.stated_point_scale()
        magnitude = abs(stated) if stated is not None and np.isfinite(stated) and stated != 0 else 1.0
        with np.errstate(over="ignore"):
            held = np.float32(255) * np.float32(magnitude)
        infinite = np.isneginf(values) if np.isinf(held) else np.isinf(values)
        if not infinite.any():
            return values
        names = ", ".join(_strings(self.ds, "point", "point")[i] for i in np.flatnonzero(infinite.any(axis=0))[:5])
        raise C3DError(
            f"residuals of points {names} are infinite ({int(infinite.sum())} in all); the residual byte "
            f"holds 0 to 255 x |POINT:SCALE| = {held:g}: clip them, or make the points invalid (NaN coordinates)"
        )

    def analogs(self) -> Any:
        shape = (self.n_frames, self.n_sub, self.n_channels)
        return self._array("analogs", ("frame", "subsample", "channel"), shape, 0.0, self._analog_values)

    def _analog_values(self, values: np.ndarray) -> np.ndarray:
        """Analog samples as floats; integer storage refuses NaN and infinities, DEC float
        storage infinities (naming the channels), except where the channel's factor overflows
        (what such a file reads as).  IEEE floats hold both, and a VAX float NaN."""
        values = _floating(values)
        if self.is_float and not self.vax or not values.size:
            return values
        unheld = np.isinf(values) if self.vax else ~np.isfinite(values)
        if unheld.any():
            channels = np.flatnonzero(unheld.any(axis=(0, 1)) & ~self.overflowing)
            if len(channels):
                names = ", ".join(_strings(self.ds, "channel", "channel")[i] for i in channels[:5])
                held, advice = ("infinite", "processor='intel'") if self.vax else ("NaN or infinite", "storage='float'")
                raise C3DError(
                    f"analogs of channel(s) {names} hold {held} samples, which "
                    f"{'DEC float' if self.vax else 'integer'} storage cannot hold; write with {advice}, or fill them"
                )
        return values

    # -- scales ---------------------------------------------------------------------------

    def stated_point_scale(self) -> float | None:
        """POINT:SCALE as the Dataset states it: the attribute, or where it is missing or text
        the header's (which the reader took)."""
        value = _scalar(self.ds.attrs.get("POINT:SCALE"), "POINT:SCALE", strict=self.from_scratch)
        if value is None:
            value = _scalar(self.header_fields.get("scale"), "c3d_header scale", strict=True)
        return value

    def point_scale(self, ranges: ValueRanges) -> float:
        """POINT:SCALE: the Dataset's when it suits the storage, else max|value| / 32000."""
        if self.scales is not None:
            return self.scales.point
        value = self.stated_point_scale()
        magnitude = abs(value) if value is not None and np.isfinite(value) else 0.0
        if magnitude == 0 and value is not None and not self.from_scratch:
            magnitude = 1.0  # a file's POINT:SCALE of 0 or NaN: the reader used 1 (docs/format.md §6.6)
        # float storage keeps any positive scale; integer storage too, unless fitting the scales
        if magnitude == 0 or not self.is_float and self.fit_scales:
            largest = ranges.largest_point()
            fits = magnitude > 0 and round(largest / magnitude) <= 32767
            if magnitude == 0 or not fits:
                magnitude = largest / INT16_FIT if largest > 0 else 1.0
        return -magnitude if self.is_float else magnitude

    def analog_scaling(self, ranges: ValueRanges, gen_scale: float, unsigned: bool) -> tuple[np.ndarray, np.ndarray]:
        """Per-channel SCALE and OFFSET: the Dataset's where the samples fit the storage.  A
        Dataset without ``channel_scale`` (built from scratch, values in physical units) gets
        scales fitted to its values in integer storage, not steps of 1."""
        if self.scales is not None:
            return self.scales.analog.copy(), self.scales.offset.copy()
        n = self.n_channels
        given = self._has_channel_numbers("channel_scale")
        scale = self._channel_numbers("channel_scale", 1.0)
        offset = self._channel_numbers("channel_offset", 0.0)
        with np.errstate(over="ignore", invalid="ignore"):
            factor = (scale * gen_scale).astype(np.float32).astype(np.float64)
        broken = ~np.isfinite(factor) | ~np.isfinite(offset)  # would read back NaN: replaced
        usable = given and bool(not broken.any() and (factor != 0).all())
        if self.is_float or n == 0:
            scale[broken], offset[broken] = 1.0 / gen_scale, 0.0  # float storage holds any value at factor 1
            return scale, offset
        if usable and not self.fit_scales:
            return scale, offset
        low, high = (0, 65535) if unsigned else (-32768, 32767)
        # the stored range per channel follows from the value range: (v / factor + offset) is monotonic
        least, most = ranges.channel_extrema()
        empty = ~np.isfinite(least) & ~np.isfinite(most)  # no sample, or only NaN
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            ends = np.rint(np.stack([least, most]) / factor + offset)
        zero = factor == 0  # every sample decodes to 0 whatever is stored: fine when all are 0
        fits = np.isfinite(ends).all(axis=0) & (ends.min(axis=0) >= low) & (ends.max(axis=0) <= high)
        fits = np.where(zero, (least == 0) & (most == 0), fits) | empty
        fits &= ~broken
        # an overflowing factor with the infinities it decodes to: kept, the only one that writes them
        fits |= self.overflowing & given & ~(np.isfinite(least) & np.isfinite(most))
        largest = np.maximum(np.abs(least), np.abs(most))
        refit = ~fits if given else np.ones(n, dtype=bool)
        offset[refit] = 32768.0 if unsigned else 0.0
        scale[refit] = np.where(largest[refit] > 0, largest[refit] / INT16_FIT, 1.0) / gen_scale
        return scale, offset

    def _has_channel_numbers(self, name: str) -> bool:
        return name in self.ds.coords and self.ds.variables[name].dims == ("channel",)

    def _channel_numbers(self, name: str, fill: float) -> np.ndarray:
        if self._has_channel_numbers(name):
            return np.asarray(self.ds.variables[name].values, dtype=np.float64).copy()
        return np.full(self.n_channels, fill)

    # -- parameters -----------------------------------------------------------------------

    def copy_layout(self) -> None:
        """Groups and attribute-held parameters in their order, with pending records for the
        coordinate-held ones; then parameters a user added as GROUP:NAME attributes."""
        attrs = self.ds.attrs
        lines = self.layout.get("version", LINES_VERSION) >= LINES_VERSION  # strings arrays as lines
        for entry in self.layout["records"]:
            if "group" in entry:
                self.section.add_group(Group(entry["id"], entry["group"], entry["locked"], entry["description"]))
            elif "attribute" not in entry:
                self.section.records.append(
                    _Pending(
                        entry["group_id"],
                        entry["parameter"],
                        entry["type"],
                        tuple(entry["dims"]),
                        np.empty(0),
                        entry["locked"],
                        entry["description"],
                    )
                )
            elif entry["attribute"] in attrs:  # a deleted attribute drops its parameter
                key = entry["attribute"]
                self.section.records.append(
                    parameter_from_attribute(attrs[key], entry["group_id"], entry["parameter"], entry, key, lines=lines)
                )
        known = {entry.get("attribute") for entry in self.layout["records"]}
        for key, value in attrs.items():
            if ":" in key and key not in known:
                group, name = key.split(":", 1)
                if not group or not name or "#" in name:
                    raise C3DError(f"attribute {key!r} is not a GROUP:NAME parameter name")
                self.section.put(group, parameter_from_attribute(value, 0, name, None, key))

    def wants(self, group: str, name: str, needed: bool = False) -> bool:
        """Whether to write a data-describing parameter: when the source had it, when the data
        needs it, or always for a Dataset built from scratch (the format's required set).  So a
        file's round trip adds no parameter it did not have."""
        return self.from_scratch or needed or self.section.get(group, name) is not None

    def put_list(self, group: str, name: str, strings: list[str], needed: bool = False) -> None:
        """A per-point, per-channel or per-event list; absent ones are written when not blank."""
        if self.wants(group, name, needed or any(strings)):
            self.put_strings(group, name, strings)

    def put_strings(self, group: str, name: str, strings: list[str], *, vector: bool = True) -> None:
        """NAME, NAME2, … holding ``strings``; stored parts are kept when they start with them
        (blank strings stand for the ones a too-short list lacks)."""
        parts = self.section.parts(group, name)
        stored = [s for p in parts if p.type == CHAR for s in p.strings()]
        stored += [""] * (len(strings) - len(stored))
        if parts and stored[: len(strings)] == strings and not _pending(parts):
            return
        self.put_split(
            group, name, strings, lambda piece, dims: strings_value(piece, dims, f"{group}:{name}", vector=vector)
        )

    def put_numbers(self, group: str, name: str, values: np.ndarray, type_: int, fill: float | None = None) -> None:
        """NAME, NAME2, … holding ``values`` (the stored type kept); stored parts are kept when
        they start with the values, or fall short of them only by ``fill`` entries."""
        parts = self.section.parts(group, name)
        if parts and parts[0].type != CHAR and all(fits_type(v, parts[0].type) for v in np.ravel(values)):
            type_ = parts[0].type
        if parts and not _pending(parts) and type_ != CHAR:
            stored = np.concatenate([p.numbers().astype(np.float64) for p in parts])
            if fill is not None and len(stored) < len(values):
                stored = np.concatenate([stored, np.full(len(values) - len(stored), fill)])
            expected = np.float32(values).astype(np.float64) if type_ == FLOAT else values
            if len(stored) >= len(values) and np.array_equal(stored[: len(values)], expected):
                return
        self.put_split(
            group,
            name,
            values,
            lambda piece, dims: numbers_value(piece, type_, dims, f"{group}:{name}", vector=True),
            type_,
        )

    def put_split(self, group: str, name: str, values: Any, encode: Callable, type_: int = CHAR) -> None:
        """NAME, NAME2, … with 255 entries each, each part keeping its stored dimensions when
        they still fit; stored parts beyond the new count are dropped."""
        old = self.section.parts(group, name)
        pieces = [values[i : i + SPLIT] for i in range(0, len(values), SPLIT)] or [values[:0]]
        for k, piece in enumerate(pieces):
            dims = tuple(old[k].dims) if k < len(old) else None
            array, shape = encode(list(piece) if type_ == CHAR else np.asarray(piece), dims)
            self.section.put(group, Parameter(0, f"{name}{k + 1}" if k else name, type_, shape, array))
        for extra in old[len(pieces) :]:
            self.section.drop(group, extra.name)

    def put_value(self, group: str, name: str, value: float, type_: int, *, header_holds: bool = False) -> None:
        """A scalar: the stored one kept when equal (an array when its first number is, the one
        readers take), else replaced; the stored numeric type is kept when the value fits it (a
        BYTE count stays BYTE), else ``type_`` is used.  ``header_holds``: the header carries
        the value too, so stored text (which readers pass over for the header's) is kept."""
        old = self.section.get(group, name)
        if old is not None and not isinstance(old, _Pending) and old.type == CHAR and header_holds:
            return
        if old is not None and old.type in (BYTE, INT, FLOAT) and fits_type(value, old.type):
            type_ = old.type
            if (
                not isinstance(old, _Pending)
                and old.value.size >= 1
                and float(old.numbers()[0]) == float(stored_number(value, type_))
            ):
                return
        array, shape = numbers_value(
            np.array([value]), type_, tuple(old.dims) if old is not None else (), f"{group}:{name}"
        )
        self.section.put(group, Parameter(0, name, type_, shape, array))

    # -- the whole file -------------------------------------------------------------------

    def encode(self) -> FileRecords:
        ds = self.ds
        points = self.point_data()
        analogs = self.analogs()
        self.copy_layout()
        first, step = self.frame_numbers()
        rate = self.point_rate() / step
        if not rate * self.n_sub <= float(np.finfo(np.float32).max):
            raise C3DError(f"POINT:RATE {rate:g} Hz x {self.n_sub} subsamples overflows the float32 ANALOG:RATE")
        ranges = ValueRanges(points.points, analogs)
        scale = self.point_scale(ranges)
        last = first + self.n_frames - 1
        long = self.n_frames > 65535 or last > 65535

        has_points, has_channels = self.n_points > 0, self.n_channels > 0
        if self.wants("POINT", "USED", has_points and "POINT" in self.section.ids):
            self.put_value("POINT", "USED", self.n_points, INT)
        if self.wants("POINT", "SCALE"):
            self.put_value("POINT", "SCALE", scale, FLOAT, header_holds=True)
        if self.wants("POINT", "RATE"):
            self.put_value("POINT", "RATE", rate, FLOAT, header_holds=True)
        if self.wants("POINT", "DATA_START"):
            self.put_value("POINT", "DATA_START", 0, INT)  # set when the section size is known
        if self.wants("POINT", "FRAMES", long):
            self.put_value("POINT", "FRAMES", 65535 if long else self.n_frames, INT)
        if long or self.section.get("POINT", "LONG_FRAMES") is not None:
            self.put_value("POINT", "LONG_FRAMES", self.n_frames, FLOAT)
        point_labels = _labels(ds, "point", "point_label")
        self.put_list("POINT", "LABELS", point_labels)
        self._point_types(point_labels)
        self.put_list("POINT", "DESCRIPTIONS", _strings(ds, "point_description", "point"))
        if self.from_scratch:
            units = ds["points"].attrs.get("units", "mm") if "points" in ds else "mm"
            self.put_strings("POINT", "UNITS", [str(units)], vector=False)

        gen_scale = self.gen_scale()
        unsigned = str(ds.attrs.get("ANALOG:FORMAT", "")).strip().upper() == "UNSIGNED"
        analog_scale, analog_offset = self.analog_scaling(ranges, gen_scale, unsigned)
        if self.wants("ANALOG", "USED", has_channels and "ANALOG" in self.section.ids):
            self.put_value("ANALOG", "USED", self.n_channels, INT)
        self.put_list("ANALOG", "LABELS", _labels(ds, "channel", "channel_label"))
        self.put_list("ANALOG", "DESCRIPTIONS", _strings(ds, "channel_description", "channel"))
        self.put_list("ANALOG", "UNITS", _strings(ds, "units", "channel"))
        if self.wants("ANALOG", "SCALE", bool((analog_scale != 1).any())):
            self.put_numbers("ANALOG", "SCALE", analog_scale, FLOAT, fill=1.0)
        if self.wants("ANALOG", "OFFSET", bool((analog_offset != 0).any())):
            self.put_numbers("ANALOG", "OFFSET", analog_offset, INT, fill=0.0)
        if self.wants("ANALOG", "GEN_SCALE", gen_scale != 1):
            self.put_value("ANALOG", "GEN_SCALE", gen_scale, FLOAT)
        if rate > 0 and (has_channels and self.wants("ANALOG", "RATE") or self.from_scratch):
            if not self._keeps_analog_rate(rate):
                self.put_value("ANALOG", "RATE", rate * self.n_sub, FLOAT)

        if self.wants("TRIAL", "ACTUAL_START_FIELD", long) and not self.from_scratch or long:
            for name, frame in (("ACTUAL_START_FIELD", first), ("ACTUAL_END_FIELD", last)):
                self.put_numbers("TRIAL", name, np.array([frame & 0xFFFF, frame >> 16]), INT)
        self._events()
        self._baseline_zero(first, last)

        rotations = self._rotations()
        layout = FrameLayout(self.processor, self.is_float, self.n_points, self.n_sub, self.n_channels, unsigned)
        factor = (analog_scale * gen_scale).astype(np.float32)  # as encode_analogs divides
        section = self.section.section(**self.layout["section"])
        return FileRecords(
            header=self._header(first, last, scale, rate),
            parameters=section,
            processor=self.processor,
            layout=layout,
            scale=scale,
            points=points,
            analogs=analogs,
            analog_scale=analog_scale,
            analog_offset=analog_offset,
            gen_scale=gen_scale,
            rotations=rotations,
            source_analogs=source_words(ds, layout, factor, analog_offset),
        )

    def _point_types(self, labels: list[str]) -> None:
        """POINT:ANGLES, FORCES, … from ``point_type``: the lists the coordinate holds, and new
        ones for types a list did not name yet."""
        if "point_type" not in self.ds.coords:
            return
        types = _strings(self.ds, "point_type", "point")
        for name, (kind, _) in POINT_TYPES.items():
            members = [label for label, t in zip(labels, types, strict=True) if t == kind]
            stored = self.section.get("POINT", name)
            if isinstance(stored, _Pending) or (stored is None and members):
                self.put_strings("POINT", name, members)

    def _baseline_zero(self, first: int, last: int) -> None:
        """FORCE_PLATFORM:ZERO pointing at the frames ``channel_baseline`` came from, counted
        from the first frame written; [0, 0] (no baseline) with a warning when the frames
        written no longer hold them.  Kept as stored when the frames did not move, or when ZERO
        was edited after the file was read."""
        stored = self.section.get("FORCE_PLATFORM", "ZERO")
        if "channel_baseline" not in self.ds.coords or stored is None or isinstance(stored, _Pending):
            return
        attrs = self.ds["channel_baseline"].attrs
        frames, made_from = np.ravel(attrs.get("frames", [])), np.ravel(attrs.get("zero", []))
        zero = stored.numbers()
        if frames.size != 2 or zero.size < 2 or not np.array_equal(zero[:2], made_from):
            return  # ZERO edited since the baseline was read: written as it is now
        if first <= frames[0] and frames[1] <= last:
            positions = np.array([frames[0] - first + 1, frames[1] - first + 1], np.float64)
            if positions[0] == max(int(zero[0]), 1):  # the same frames, as the file counted them
                return
        else:
            positions = np.zeros(2)
            warnings.warn(
                f"FORCE_PLATFORM:ZERO: the baseline frames {frames[0]}-{frames[1]} are not among the frames written ({first}-{last}); written as [0, 0] (no baseline)",
                C3DWarning,
                stacklevel=user_stack_level(),
            )
        self.put_numbers("FORCE_PLATFORM", "ZERO", np.concatenate([positions, zero[2:]]), stored.type)

    def _rotations(self) -> np.ndarray | None:
        """The ROTATION section's words, and its parameters (USED, LABELS, DESCRIPTIONS, a
        DATA_START placeholder set by encode_file; RATIO when there are subsamples)."""
        ds = self.ds
        if "rotations" not in ds:
            return None
        matrices = self._array("rotations", ("frame", "rotation_subsample", "segment", "row", "column"), (), 0)
        if matrices.shape[-2:] != (4, 4):
            raise C3DError(f"rotations must hold 4 x 4 matrices, not {matrices.shape[-2:]}")
        shape = matrices.shape[:-2]
        reliability = self._array("rotation_reliability", ("frame", "rotation_subsample", "segment"), shape, 0.0)
        segments = _labels(ds, "segment", "segment_label")
        self.put_value("ROTATION", "USED", len(segments), INT)
        self.put_value("ROTATION", "DATA_START", 0, INT)
        if self.wants("ROTATION", "RATIO", shape[1] != 1):
            self.put_value("ROTATION", "RATIO", shape[1], INT)
        self.put_strings("ROTATION", "LABELS", segments)
        self.put_list("ROTATION", "DESCRIPTIONS", _strings(ds, "segment_description", "segment"))
        return encode_rotations(matrices, reliability, self.processor)

    def frame_numbers(self) -> tuple[int, int]:
        """(first frame number to write, step between the Dataset's frames).  A file's frames
        are consecutive: frames taken every ``step`` (``ds.isel(frame=slice(None, None, 2))``)
        are written at 1/step of the rate, numbered so that every frame keeps its time;
        descending, repeated or unevenly spaced frame numbers are refused."""
        if "frame" not in self.ds.coords or not self.n_frames:
            return 1, 1
        variable = self.ds.variables["frame"]
        if variable.dtype.kind not in "iu":
            raise C3DError(f"frame numbers must be whole numbers, not {variable.dtype}")
        first = int(variable[0].values)
        if first < 0:
            raise C3DError(f"frame numbers start at {first}; C3D frame numbers are not negative")
        steps = _steps(self.ds)
        if len(steps) > 1 or len(steps) and steps[0] <= 0:
            raise C3DError(
                "frame numbers must ascend by a constant step (a file's frames are evenly spaced, in "
                f"order); these step by {', '.join(map(str, steps[:5]))}: use ds.sortby('frame') or renumber them"
            )
        step = int(steps[0]) if len(steps) else 1
        if step == 1:
            return first, 1
        origin = 1 if first >= 1 else 0  # the reader's clock: time = (frame - origin) / rate
        if (first - origin) % step:
            raise C3DError(
                f"frames {first}, {first + step}, … every {step}: at 1/{step} of the rate no frame number "
                f"keeps their times (frame {first} is not {origin} plus a multiple of {step}); renumber them"
            )
        if self.n_sub > 1 and self.n_channels:
            raise C3DError(
                f"frames every {step} with {self.n_sub} analog samples each: those samples are not evenly "
                "spaced, so no ANALOG:RATE describes them; select frames with step 1"
            )
        if "rotation_subsample" in self.ds.dims and self.ds.sizes["rotation_subsample"] > 1:
            raise C3DError(f"frames every {step} with several rotation samples each: select frames with step 1")
        return (first - origin) // step + origin, step

    def point_rate(self) -> float:
        """POINT:RATE: the Dataset's, else the time coordinate's.  An analog-only file may store
        a point rate of 0 and its rate in ANALOG:RATE alone (ezc3d writes such files): that 0
        is kept, and ANALOG:RATE with it."""
        stored = _scalar(self.ds.attrs.get("POINT:RATE"), "POINT:RATE", strict=self.from_scratch)
        if stored is None:  # missing, or text: the reader took the header's
            stored = _scalar(self.header_fields.get("frame_rate"), "c3d_header frame_rate", strict=True)
        if stored is not None and np.isfinite(stored) and stored > 0:
            return stored
        if "time" in self.ds.coords and self.n_frames >= 2:
            step = float(np.median(np.diff(self.ds["time"].values.astype(np.float64))))
            if step > 0:
                return 1.0 / step
        analog_rate = _scalar(self.ds.attrs.get("ANALOG:RATE"), "ANALOG:RATE", strict=self.from_scratch)
        if stored == 0 and analog_rate is not None and analog_rate > 0 or not self.from_scratch:
            return 0.0  # as the file said (or had no usable rate at all: the reader's times are NaN)
        raise C3DError("the point rate is unknown: set ds.attrs['POINT:RATE'] or a time coordinate along frame")

    def _events(self) -> None:
        ds = self.ds
        group = "EVENTS" if "EVENTS" in self.section.ids and "EVENT" not in self.section.ids else "EVENT"
        n = ds.sizes.get("event", 0)
        if n == 0 and self.section.get(group, "TIMES") is None:
            return  # no event to write, and a group without TIMES (if any) is kept as it is
        times = np.asarray(ds["event_time"].values, dtype=np.float64) if "event_time" in ds.coords else np.zeros(n)
        minutes = np.floor(times / 60.0)  # [minutes, seconds] pairs (docs/format.md §7.5)
        pairs = np.stack([minutes, times - 60.0 * minutes], axis=1).reshape(-1)
        self.put_value(group, "USED", n, INT)
        if self.wants(group, "TIMES", n > 0):
            array, shape = numbers_value(pairs, FLOAT, (2, n), f"{group}:TIMES")
            self.section.put(group, Parameter(0, "TIMES", FLOAT, shape, array))
        for name, coord in (
            ("LABELS", "event_label"),
            ("CONTEXTS", "event_context"),
            ("DESCRIPTIONS", "event_description"),
            ("SUBJECTS", "event_subject"),
        ):
            strings = _strings(ds, coord, "event")
            if self.wants(group, name, any(strings)):
                self.put_strings(group, name, strings)
        for name, coord in (("ICON_IDS", "event_icon_id"), ("GENERIC_FLAGS", "event_generic_flag")):
            if coord in ds.coords:
                self.put_numbers(group, name, np.asarray(ds[coord].values, dtype=np.float64), INT)

    def _keeps_analog_rate(self, rate: float) -> bool:
        """Whether the stored ANALOG:RATE is written back unchanged although it is not
        ``rate`` x subsamples: the reader gets the same subsamples from it (it rounds a ratio
        within 0.1% of a whole number), or it is not a whole multiple of ``rate``, so the reader
        lays the samples out by header word 10 (written as the subsamples)."""
        stored = self.section.get("ANALOG", "RATE")
        if stored is None or isinstance(stored, _Pending) or stored.type != FLOAT or stored.value.size != 1:
            return False
        ratio = float(stored.numbers()[0]) / rate
        if not (np.isfinite(ratio) and ratio > 0):
            return False
        return bool(abs(ratio - round(ratio)) > 1e-3 * ratio or round(ratio) == self.n_sub)

    def _analog_per_frame(self) -> int:
        """Header word 10, equal to ANALOG:RATE / POINT:RATE as written (docs/format.md §9.2): the
        subsamples, or 0 for a file without channels or subsamples whose ANALOG:RATE is 0 or
        absent (such files store 0; readers take it for 1)."""
        stored = self.section.get("ANALOG", "RATE")
        positive = stored is not None and stored.type != CHAR and stored.value.size > 0 and stored.numbers()[0] > 0
        if self.n_channels or self.n_sub > 1 or positive:
            return self.n_sub
        return 0

    def _header(self, first: int, last: int, scale: float, rate: float) -> Header:
        ds = self.ds
        fields = self.header_fields
        n = ds.sizes.get("header_event", 0)
        if n > EVENT_SLOTS:
            raise C3DError(f"{n} header events; the header holds at most {EVENT_SLOTS}")
        times = np.zeros(EVENT_SLOTS, np.float32)
        display = np.zeros(EVENT_SLOTS, np.uint8)
        labels = [b""] * EVENT_SLOTS
        if n:
            times[:n] = ds["header_event_time"].values
            display[:n] = ds["header_event_display"].values
            for i, label in enumerate(_strings(ds, "header_event_label", "header_event")):
                encoded = label.encode("ascii", "replace")
                if len(encoded) > 4:
                    raise C3DError(f"header event label {label!r} is longer than 4 characters")
                labels[i] = encoded.ljust(4, b" ")
        reserved = bytes.fromhex(fields["reserved"]) if "reserved" in fields else Header().reserved
        return Header(
            point_count=self.n_points,
            analog_count=min(self.n_channels * self.n_sub, 0xFFFF),
            first_frame=min(first, 0xFFFF),
            last_frame=min(last, 0xFFFF),
            max_gap=fields.get("max_gap", 0),
            scale=scale,
            analog_per_frame=self._analog_per_frame(),
            frame_rate=rate,
            label_range_key=fields.get("label_range_key", 0),
            label_range_block=fields.get("label_range_block", 0),
            event_label_key=fields.get("event_label_key", LABEL_KEY),
            event_count=n,
            event_times=times,
            event_display=display,
            event_labels=labels,
            reserved=reserved,
        )


def _floating(values: np.ndarray) -> np.ndarray:
    """Values as floats, keeping their precision (float32 stays float32, integers become float64)."""
    return values if values.dtype.kind == "f" else values.astype(np.float64)


def _steps(ds: xr.Dataset, run: int = 1 << 20) -> np.ndarray:
    """The distinct steps between consecutive frame numbers, sorted: a range index's own
    step, else worked out ``run`` numbers at a time (no array of differences of every frame)."""
    index = ds.indexes.get("frame")
    if isinstance(index, pd.RangeIndex):
        return np.array([index.step] if len(index) > 1 else [], np.int64)
    numbers = np.asarray(ds.variables["frame"].values)
    found: set[int] = set()
    for start in range(0, max(len(numbers) - 1, 0), run):
        found.update(np.unique(np.diff(numbers[start : start + run + 1])).tolist())
    return np.array(sorted(found), np.int64)


def _camera_masks(masks: np.ndarray) -> np.ndarray:
    """Camera masks as uint8, refused outside 0..127 (NaN counts as 0)."""
    if masks.dtype != np.uint8:  # as decoded, uint8 needs no conversion
        masks = np.nan_to_num(masks.astype(np.float64)).astype(np.int64)
    if masks.size and (masks.min() < 0 or masks.max() > 0x7F):
        raise C3DError("camera_masks must lie in 0..127 (7 cameras fit the residual word)")
    return masks.astype(np.uint8, copy=False)


def _pending(parts: list[Parameter]) -> bool:
    return any(isinstance(p, _Pending) for p in parts)


def frame_values(ds: xr.Dataset, *, storage: str) -> tuple[PointData, Any]:
    """The data variables of ``ds`` as they are encoded: in the file's order, converted and
    checked (numpy arrays, or :class:`~c3dxr._model.pieces.FramePieces` for lazy ones), for
    ``storage``; raises :class:`C3DError` for values the file cannot hold."""
    encoder = _Encoder(ds, None, storage, fit_scales=False)
    return encoder.point_data(), encoder.analogs()


def records_from_dataset(
    ds: xr.Dataset,
    *,
    processor: str | None = None,
    storage: str | None = None,
    fit_scales: bool = True,
    scales: Scales | None = None,
) -> FileRecords:
    """The records that write ``ds`` as a C3D file (raises :class:`C3DError` when it cannot).

    Integer storage keeps the Dataset's POINT:SCALE and per-channel scales and offsets where
    its values fit them, and chooses new ones where they do not: that takes passes over the
    values for their ranges.  ``fit_scales=False`` keeps the Dataset's usable scales without
    those passes; :func:`~c3dxr._records.writer.encode_file` then raises
    :class:`~c3dxr._records.writer.ScaleMisfit` at a value they cannot store.  ``scales``
    chosen beforehand are used as they are."""
    return replace(_Encoder(ds, processor, storage, fit_scales, scales).encode(), scales_fitted=fit_scales)
