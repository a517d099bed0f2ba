"""Records to Dataset.

Parameters become ``ds.attrs["GROUP:NAME"]`` values in the netCDF-safe normal form of
:mod:`.attributes`, except those the Dataset's coordinates already say (counts, labels,
descriptions, analog scaling, frame range, events): storing them twice would give two sources
of truth.  The attribute ``c3d_parameters`` (JSON) records every group and parameter in file
order with its type, dimensions, lock flag and description, and which attribute or coordinate
holds its value, so that the encoder can rebuild the section.

Model layer; imports numpy, pandas, xarray (and its backend API), the record layer and the other model modules.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd
import xarray as xr
from xarray.backends import BackendArray
from xarray.core import indexing

from .._records.header import EVENT_SLOTS
from .._records.parameter import CHAR, Group, decode_text
from .._records.reader import C3DFile
from ..error import report
from .attributes import (
    POINT_TYPES,
    UNSIGNED_PARAMETERS,
    attribute_value,
    label_prefixes,
    split_prefix,
    unique_labels,
)
from .layout import HEADER_ATTR, LAYOUT_ATTR, dump_layout
from .lazy import FrameSource, lazy_variable, natural_frames
from .rotation import rotation_variables
from .words import SOURCE_ENCODING


def _fit(values: list[Any], count: int, fill: Any) -> list[Any]:
    return (list(values) + [fill] * count)[:count]


def _string_coord(values: list[str]) -> np.ndarray:
    return np.array(values, dtype=str)


class ChannelMeans(BackendArray):
    """Each channel's mean over the frames of a lazy (frame, subsample, channel) Variable,
    worked out (as float64) when first indexed."""

    def __init__(self, analogs: xr.Variable) -> None:
        self.analogs = analogs
        self.shape = (analogs.shape[2],)
        self.dtype = np.dtype(np.float64)
        self._means: np.ndarray | None = None

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(key, self.shape, indexing.IndexingSupport.BASIC, self._index)

    def _index(self, key: tuple[Any, ...]) -> np.ndarray:
        if self._means is None:
            self._means = np.asarray(self.analogs.values, np.float64).mean(axis=(0, 1))
        return self._means[key]


class _Builder:
    """Builds one Dataset from one open file."""

    def __init__(self, c3d: C3DFile) -> None:
        self.c3d = c3d
        self.consumed: dict[tuple[int, str], str] = {}  # (group id, name) -> coordinate

    def consume(self, group: str, names: Iterable[str], coordinate: str) -> None:
        """Mark parameters (with their NAME2, NAME3… continuations) as held by a coordinate."""
        for name in names:
            for part in self.c3d.parts(group, name):
                self.consumed[(part.group_id, part.name)] = coordinate

    def per_item(self, group: str, name: str, count: int, coordinate: str, fill: Any) -> list[Any]:
        """A per-point or per-channel list; consumed only when it has exactly ``count`` entries."""
        parts = self.c3d.parts(group, name)
        values: list[Any] = []
        for p in parts:
            values += p.strings() if p.type == CHAR else list(p.numbers())
        if parts and len(values) == count:
            self.consume(group, [name], coordinate)
        return _fit(values, count, fill)

    def build(self) -> xr.Dataset:
        c3d, d = self.c3d, self.c3d.data
        n_frames, n_points = d.frame_count, d.layout.point_count
        n_sub, n_channels = d.layout.subsamples, d.layout.channel_count

        point_labels = self.per_item("POINT", "LABELS", n_points, "point", "")
        point_desc = self.per_item("POINT", "DESCRIPTIONS", n_points, "point_description", "")
        channel_labels = self.per_item("ANALOG", "LABELS", n_channels, "channel", "")
        channel_desc = self.per_item("ANALOG", "DESCRIPTIONS", n_channels, "channel_description", "")
        units = self.per_item("ANALOG", "UNITS", n_channels, "units", "")
        if c3d.parameter("POINT", "USED") is not None:
            self.consume("POINT", ["USED"], "point")
        if c3d.parameter("ANALOG", "USED") is not None:
            self.consume("ANALOG", ["USED"], "channel")
        self._consume_scaling(n_channels)
        self.consume("POINT", ["FRAMES", "LONG_FRAMES", "DATA_START"], "frame")
        self.consume("TRIAL", ["ACTUAL_START_FIELD", "ACTUAL_END_FIELD"], "frame")

        source = FrameSource(c3d.source, d)
        point_units = c3d.strings("POINT", "UNITS")[:1] or [""]

        # a RangeIndex: opening takes the same time whatever the frame count (no array of numbers)
        frames = pd.RangeIndex(d.first_frame, d.first_frame + n_frames, name="frame")
        origin = 1 if d.first_frame >= 1 else 0
        steps = np.arange(d.first_frame - origin, d.first_frame - origin + n_frames, dtype=np.float64)
        time = steps / d.point_rate if d.point_rate > 0 else np.full(n_frames, np.nan)
        subjects = self._subjects(point_labels)
        point_index = unique_labels(subjects.pop("bare", point_labels), "point")
        channel_index = unique_labels(channel_labels, "channel")

        point_types = self._point_types(point_labels, point_units[0])
        coords: dict[str, Any] = {
            "frame": frames,
            "time": xr.Variable(
                "frame",
                time,
                {"units": "s", "long_name": "time of the frame on the EVENT:TIMES clock"},
                # chunked as the data variables are (xarray chunks every variable on its own)
                encoding={"preferred_chunks": {"frame": natural_frames(d)}},
            ),
            "point": ("point", _string_coord(point_index)),
            # right after point: a plot's title (the scalar coordinates of one point) names them first
            **point_types,
            "axis": ("axis", _string_coord(["x", "y", "z"])),
            "channel": ("channel", _string_coord(channel_index)),
            "subsample": ("subsample", np.arange(n_sub, dtype=np.int64)),
            "point_description": ("point", _string_coord(point_desc)),
            "channel_description": ("channel", _string_coord(channel_desc)),
            "units": ("channel", _string_coord(units)),
            "channel_scale": ("channel", d.analog_scale.astype(np.float32)),
            "channel_offset": ("channel", d.analog_offset.astype(np.float32)),
        }
        coords.update(subjects)
        if point_index != point_labels:
            coords["point_label"] = ("point", _string_coord(point_labels))
        if channel_index != channel_labels:
            coords["channel_label"] = ("channel", _string_coord(channel_labels))
        coords.update(self._events())
        coords.update(self._header_events())

        # one unit for the whole variable only when every point has it (CF units hold for all
        # values): with angles, forces, ... beside the markers, point_units says each point's
        kinds = set(point_types["point_units"][1].tolist())
        unit_attrs = {"units": point_units[0]} if kinds <= {point_units[0]} else {}
        data_vars = {
            "points": lazy_variable(source, "points", unit_attrs),
            "residuals": lazy_variable(source, "residuals", unit_attrs),
            "camera_masks": lazy_variable(source, "camera_masks"),
            "analogs": lazy_variable(source, "analogs"),
        }
        source_path = getattr(source.origin, "path", None)  # a local file: a float rewrite keeps its words
        if source_path is not None and d.layout.is_float:
            data_vars["analogs"].encoding[SOURCE_ENCODING] = str(source_path)
        baseline = self._channel_baseline(data_vars["analogs"], d.first_frame, n_frames)
        if baseline is not None:
            coords["channel_baseline"] = baseline
        rotations = self._rotations()
        if rotations is not None:
            rotation_vars, rotation_coords = rotations
            data_vars.update(rotation_vars)
            coords.update(rotation_coords)
        attrs = {
            "c3d_processor": c3d.processor.name,
            "c3d_storage": "float" if d.layout.is_float else "integer",
        }
        attrs.update(self._parameter_attrs())
        attrs[HEADER_ATTR] = self._header_json()
        return xr.Dataset(data_vars, coords, attrs)

    def _subjects(self, labels: list[str]) -> dict[str, Any]:
        """``point_subject`` and ``point_name`` (the label without its subject prefix) when
        SUBJECTS:USES_PREFIXES says labels carry SUBJECTS:LABEL_PREFIXES (``A22:LANK``); with
        one subject, ``bare`` too: the labels that make the ``point`` index (``LANK``).  The
        stored labels stay in ``point_label`` and are written back as they were."""
        c3d = self.c3d
        uses = c3d.numbers("SUBJECTS", "USES_PREFIXES")
        prefixes = label_prefixes(uses, c3d.strings("SUBJECTS", "LABEL_PREFIXES"))
        if not prefixes:
            return {}
        names = c3d.strings("SUBJECTS", "NAMES")
        which = [split_prefix(label, prefixes) for label in labels]
        subject = [
            (names[k] if k < len(names) and names[k] else prefixes[k].rstrip(":")) if k >= 0 else "" for k, _ in which
        ]
        out: dict[str, Any] = {
            "point_subject": ("point", _string_coord(subject)),
            "point_name": ("point", _string_coord([bare for _, bare in which])),
        }
        if len({k for k, _ in which if k >= 0}) == 1:
            out["bare"] = [bare for _, bare in which]
        return out

    def _point_types(self, labels: list[str], marker_units: str) -> dict[str, Any]:
        """``point_type`` (marker, angle, force, moment, power, scalar, reaction) and
        ``point_units`` per point, from the Vicon lists POINT:ANGLES, FORCES, … and their unit
        parameters.  A list is held by ``point_type`` when it names exactly the points of its
        type in point order (so slicing points keeps it right); otherwise it stays an attribute."""
        c3d = self.c3d
        types = ["marker"] * len(labels)
        units = [marker_units] * len(labels)
        for name, (kind, unit_name) in POINT_TYPES.items():
            p = c3d.parameter("POINT", name)
            if p is None or p.type != CHAR:
                continue
            members = c3d.strings("POINT", name)
            unit = (c3d.strings("POINT", unit_name) or [""])[0]
            chosen = set(members)
            for i, label in enumerate(labels):
                if label in chosen:
                    types[i], units[i] = kind, unit
            if [label for label in labels if label in chosen] == members:
                self.consume("POINT", [name], "point_type")
        return {"point_units": ("point", _string_coord(units)), "point_type": ("point", _string_coord(types))}

    def _channel_baseline(self, analogs: xr.Variable, first_frame: int, n_frames: int) -> Any:
        """``channel_baseline`` (channel): each channel's mean over the FORCE_PLATFORM:ZERO
        frames, with the frame numbers they span as the ``frames`` attribute and the ZERO value
        read as ``zero``.  Lazy like the data variables: opening reads no frame; the ZERO frames
        (those alone) are read when the coordinate's values are first asked for (by
        ``ds.c3d.platforms()``, ``.load()``, ...).  The force-platform baseline is a property
        of the recording: held by a coordinate, it survives any selection of frames
        (docs/analysis.md).  None without a usable ZERO range [first, last] (1-based positions
        in the file; first 0 means 1)."""
        zero = self.c3d.numbers("FORCE_PLATFORM", "ZERO")
        if zero.size < 2 or analogs.shape[2] == 0 or not np.isfinite(zero[:2]).all():
            return None
        first, last = max(int(zero[0]), 1), min(int(zero[1]), n_frames)
        if last < first:
            return None
        means = indexing.LazilyIndexedArray(ChannelMeans(analogs[first - 1 : last]))
        frames = np.array([first_frame + first - 1, first_frame + last - 1], np.int64)
        attrs = {
            "frames": frames,
            "zero": zero[:2].astype(np.int64),
            "long_name": "mean over the FORCE_PLATFORM:ZERO frames",
        }
        return ("channel", means, attrs)

    def _rotations(self) -> tuple[dict[str, Any], dict[str, Any]] | None:
        """``rotations`` (frame, rotation_subsample, segment, row, column): the 4x4 local-to-lab
        transforms of the ROTATION section, and ``rotation_reliability``; segments by
        ROTATION:LABELS (the stored ones in ``segment_label`` when cleaning changed them).  Lazy
        like the other variables; frames a short section lacks are NaN."""
        rotation = self.c3d.rotations
        if rotation is None:
            return None
        variables = rotation_variables(
            self.c3d.source, rotation, self.c3d.data.frame_count, natural_frames(self.c3d.data)
        )
        labels = self.per_item("ROTATION", "LABELS", rotation.segments, "segment", "")
        descriptions = self.per_item("ROTATION", "DESCRIPTIONS", rotation.segments, "segment_description", "")
        self.consume("ROTATION", ["USED", "DATA_START"], "segment")
        index = unique_labels(labels, "segment")
        coords = {
            "segment": ("segment", _string_coord(index)),
            "segment_description": ("segment", _string_coord(descriptions)),
        }
        if index != labels:
            coords["segment_label"] = ("segment", _string_coord(labels))
        return variables, coords

    def _consume_scaling(self, n_channels: int) -> None:
        for name in ("SCALE", "OFFSET"):
            parts = self.c3d.parts("ANALOG", name)
            if parts and sum(p.value.size for p in parts) == n_channels:
                self.consume("ANALOG", [name], f"channel_{name.lower()}")

    def _events(self) -> dict[str, Any]:
        c3d = self.c3d
        group = "EVENT" if c3d.parameters.group("EVENT") is not None else "EVENTS"
        count = c3d.count(group, "USED") or 0
        times = c3d.numbers(group, "TIMES")
        if len(times) < 2 * count:
            report(
                c3d.errors,
                f"{c3d.name}: {group}:USED says {count} events, {group}:TIMES holds times for {len(times) // 2}; keeping those",
            )
            count = len(times) // 2  # only events with a time can be placed; USED stays an attribute
        elif c3d.parameter(group, "USED") is not None and c3d.parameter(group, "TIMES") is not None:
            self.consume(group, ["USED"], "event_time")
        if count and len(times) == 2 * count:
            self.consume(group, ["TIMES"], "event_time")
        pairs = times[: 2 * count].reshape(count, 2)
        coords: dict[str, Any] = {
            "event_time": ("event", pairs[:, 0] * 60.0 + pairs[:, 1], {"units": "s"}),
        }
        for name, coord, fill in (
            ("LABELS", "event_label", ""),
            ("CONTEXTS", "event_context", ""),
            ("DESCRIPTIONS", "event_description", ""),
            ("SUBJECTS", "event_subject", ""),
        ):
            coords[coord] = ("event", _string_coord(self.per_item(group, name, count, coord, fill)))
        for name, coord in (("ICON_IDS", "event_icon_id"), ("GENERIC_FLAGS", "event_generic_flag")):
            p = c3d.parameter(group, name)
            if p is not None and p.type != CHAR and p.value.size == count:
                coords[coord] = ("event", p.numbers().astype(np.int16))
                self.consume(group, [name], coord)
        return coords

    def _header_events(self) -> dict[str, Any]:
        h = self.c3d.header
        n = min(max(h.event_count, 0), EVENT_SLOTS)
        if n != h.event_count:
            report(
                self.c3d.errors,
                f"{self.c3d.name}: header word 151 says {h.event_count} events; the table holds 0 to {EVENT_SLOTS}, kept {n}",
            )
        labels = [decode_text(b).rstrip(" \x00") for b in h.event_labels[:n]]
        return {
            "header_event_time": ("header_event", h.event_times[:n].astype(np.float32), {"units": "s"}),
            "header_event_label": ("header_event", _string_coord(labels)),
            "header_event_display": ("header_event", h.event_display[:n].astype(np.uint8)),
        }

    def _parameter_attrs(self) -> dict[str, Any]:
        """``GROUP:NAME`` attributes, and the ``c3d_parameters`` layout of the whole section."""
        section = self.c3d.parameters
        groups = {g.id: g.name for g in section.groups()}
        attrs: dict[str, Any] = {}
        repeats: dict[str, int] = {}  # how many of a GROUP:NAME came before: repeats cost O(1) each
        records: list[dict[str, Any]] = []
        for record in section.records:
            if isinstance(record, Group):
                records.append(
                    {"group": record.name, "id": record.id, "locked": record.locked, "description": record.description}
                )
                continue
            group = groups.get(record.group_id, f"GROUP{record.group_id}")
            entry: dict[str, Any] = {
                "parameter": record.name,
                "group_id": record.group_id,
                "type": record.type,
                "dims": list(record.dims),
                "locked": record.locked,
                "description": record.description,
            }
            coordinate = self.consumed.get((record.group_id, record.name))
            if coordinate is not None:
                entry["coordinate"] = coordinate
            else:
                base = key = f"{group}:{record.name}"
                k = repeats.get(base, 1)
                while key in attrs:
                    k += 1
                    key = f"{base}#{k}"
                repeats[base] = k
                attrs[key] = attribute_value(record, (group, record.name) in UNSIGNED_PARAMETERS)
                entry["attribute"] = key
            records.append(entry)
        preamble = {"first_byte": section.first_byte, "second_byte": section.second_byte}
        attrs[LAYOUT_ATTR] = dump_layout(preamble, records)
        return attrs

    def _header_json(self) -> str:
        h = self.c3d.header
        fields: dict[str, Any] = {
            "max_gap": h.max_gap,
            "label_range_key": h.label_range_key,
            "label_range_block": h.label_range_block,
            "event_label_key": h.event_label_key,
        }
        if any(h.reserved):
            fields["reserved"] = h.reserved.hex()
        # where POINT:SCALE or POINT:RATE is missing or holds no number, the header's copy is the one read
        if self.c3d.real("POINT", "SCALE") is None:
            fields["scale"] = self.c3d.data.scale
        if self.c3d.real("POINT", "RATE") is None:
            fields["frame_rate"] = self.c3d.data.point_rate
        return json.dumps(fields)


def dataset_from_file(c3d: C3DFile) -> xr.Dataset:
    """The Dataset of an open :class:`C3DFile`, its data variables lazy: they
    read the file (again) when indexed or loaded."""
    return _Builder(c3d).build()
