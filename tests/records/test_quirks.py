"""The real-world quirks of docs/format.md §8: repaired with a C3DWarning under errors="warn",
repaired silently under "ignore", refused with a C3DError under "raise".

Each case doctors a clean corpus file (c3d.org sample01, Intel integer storage, whose decoding
the peers confirm in test_corpus_peers) and compares the repaired Dataset with the clean one,
or with what the format says the repair gives.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Callable

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.header import BLOCK, encode_header
from c3dxr._records.parameter import FLOAT, INT, Group, Parameter, ParameterSection, encode_parameters
from c3dxr._records.reader import C3DFile
from tests.support.corpus import CORPUS

SAMPLE = CORPUS / "c3d.org/sample01/Eb015pi.c3d"
pytestmark = pytest.mark.skipif(not SAMPLE.is_file(), reason="corpus not available")

Edit = Callable[[ParameterSection], None]


def rebuild(raw: bytes, edit: Edit | None = None, after: Edit | None = None, header_edit=None) -> bytes:
    """The file with its parameter section edited: parameters at block 2, data right after,
    header word 9 and POINT:DATA_START pointing at it; ``after`` edits once pointers are set."""
    c3d = C3DFile(raw, errors="ignore")
    section, header, proc = copy.deepcopy(c3d.parameters), copy.copy(c3d.header), c3d.processor
    if edit:
        edit(section)
    start = 2 + len(encode_parameters(section, proc)) // BLOCK
    header.parameter_block, header.data_start = 2, start
    pointer = section.get("POINT", "DATA_START")
    if pointer is not None:
        pointer.value = np.array(start, dtype=np.int16).reshape(pointer.dims)
    if after:
        after(section)
    if header_edit:
        header_edit(header)
    return encode_header(header, proc) + encode_parameters(section, proc) + raw[c3d.data.data_offset :]


def set_value(group: str, name: str, value, type_: int | None = None) -> Edit:
    def edit(section: ParameterSection) -> None:
        p = section.get(group, name)
        assert p is not None
        p.type = p.type if type_ is None else type_
        p.value = np.asarray(value, dtype={INT: np.int16, FLOAT: np.float32}[p.type])
        p.dims = p.value.shape

    return edit


def remove(group: str, name: str) -> Edit:
    def edit(section: ParameterSection) -> None:
        p = section.get(group, name)
        section.records.remove(p)

    return edit


def open_bytes(tmp_path, raw: bytes, errors: str = "warn") -> xr.Dataset:
    # a new file each time: rewriting a file in place under a lazy Dataset is refused at its next read
    path = tmp_path / f"doctored-{len(list(tmp_path.iterdir()))}.c3d"
    path.write_bytes(raw)
    return c3dxr.open_dataset(path, errors=errors)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def raw() -> bytes:
    return SAMPLE.read_bytes()


@pytest.fixture(scope="module")
def clean(raw) -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("error", c3dxr.C3DWarning)  # the clean file has no quirk
        return c3dxr.open_dataset(SAMPLE, errors="raise")


def check_policies(tmp_path, doctored: bytes, message: str) -> xr.Dataset:
    """raise → C3DError; warn → C3DWarning, both naming the quirk; ignore → silence, same result."""
    with pytest.raises(c3dxr.C3DError, match=message):
        open_bytes(tmp_path, doctored, "raise")
    with pytest.warns(c3dxr.C3DWarning, match=message):
        repaired = open_bytes(tmp_path, doctored, "warn")
    with warnings.catch_warnings():
        warnings.simplefilter("error", c3dxr.C3DWarning)
        xr.testing.assert_identical(open_bytes(tmp_path, doctored, "ignore"), repaired)
    return repaired


def same_data(a: xr.Dataset, b: xr.Dataset) -> None:
    for name in ("points", "residuals", "camera_masks", "analogs"):
        xr.testing.assert_identical(a[name].reset_coords(drop=True), b[name].reset_coords(drop=True))


def test_rebuild_without_edit_is_clean(tmp_path, raw, clean) -> None:
    """The test's own rebuild changes no decoded value (so each case below tests one quirk)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", c3dxr.C3DWarning)
        same_data(open_bytes(tmp_path, rebuild(raw), "raise"), clean)


def test_leading_zero_bytes(tmp_path, raw, clean) -> None:
    same_data(check_policies(tmp_path, bytes(BLOCK) + raw, "zero bytes precede the header"), clean)


def test_processor_code_without_83(tmp_path, raw, clean) -> None:
    doctored = bytearray(raw)
    doctored[(raw[0] - 1) * BLOCK + 3] = 1  # Intel as 1 instead of 84
    same_data(check_policies(tmp_path, bytes(doctored), "processor byte"), clean)


def test_parameter_preamble_and_block_count_are_ignored(tmp_path, raw, clean) -> None:
    """Bytes 0-1 of the section are historic and byte 2 is not a parsing bound (docs/format.md §5.1)."""
    doctored = bytearray(raw)
    start = (raw[0] - 1) * BLOCK
    doctored[start : start + 3] = b"\x00\x00\x01"
    with warnings.catch_warnings():
        warnings.simplefilter("error", c3dxr.C3DWarning)
        same_data(open_bytes(tmp_path, bytes(doctored), "raise"), clean)


def test_data_start_zero_falls_back_to_header(tmp_path, raw, clean) -> None:
    doctored = rebuild(raw, after=set_value("POINT", "DATA_START", 0))
    same_data(check_policies(tmp_path, doctored, "POINT:DATA_START is 0"), clean)


def test_header_data_start_unusable(tmp_path, raw, clean) -> None:
    def past_eof(header):
        header.data_start = 60000

    doctored = rebuild(raw, header_edit=past_eof)
    same_data(check_policies(tmp_path, doctored, "header word 9"), clean)


def test_data_start_above_32767_is_unsigned(tmp_path, raw, clean) -> None:
    """A DATA_START stored as int16 bits of 40000 points past block 32767 (docs/format.md §6.5)."""
    c3d = C3DFile(raw, errors="raise")
    params_end = 2 + len(encode_parameters(c3d.parameters, c3d.processor)) // BLOCK
    gap = bytes((40000 - params_end) * BLOCK)  # 20 MB of padding before the data section

    def point_far(section):
        section.get("POINT", "DATA_START").value = np.array(40000, dtype=np.uint16).view(np.int16)

    def header_far(header):
        header.data_start = 40000

    doctored = rebuild(raw, after=point_far, header_edit=header_far)
    data_offset = (params_end - 1) * BLOCK  # where rebuild put the data: block params_end
    doctored = doctored[:data_offset] + gap + doctored[data_offset:]
    with warnings.catch_warnings():
        warnings.simplefilter("error", c3dxr.C3DWarning)
        same_data(open_bytes(tmp_path, doctored, "raise"), clean)


def test_header_frame_range_disagrees(tmp_path, raw, clean) -> None:
    def short(header):
        header.last_frame = 400

    repaired = check_policies(tmp_path, rebuild(raw, header_edit=short), "header frames")
    same_data(repaired, clean)  # POINT:FRAMES (450) wins


def test_frames_stored_as_float(tmp_path, raw, clean) -> None:
    """The format allows POINT:FRAMES as a float (docs/format.md §5.4); it is no quirk."""
    doctored = rebuild(raw, set_value("POINT", "FRAMES", 450.0, FLOAT))
    with warnings.catch_warnings():
        warnings.simplefilter("error", c3dxr.C3DWarning)
        same_data(open_bytes(tmp_path, doctored, "raise"), clean)


def test_truncated_data_keeps_complete_frames(tmp_path, raw, clean) -> None:
    c3d = C3DFile(raw, errors="raise")
    frame_bytes = c3d.data.layout.frame_bytes
    cut = c3d.data.data_offset + 100 * frame_bytes + frame_bytes // 2
    repaired = check_policies(tmp_path, raw[:cut], "keeping the 100 complete frames")
    same_data(repaired, clean.isel(frame=slice(0, 100)))


def test_zero_scale_takes_storage_from_file_size(tmp_path, raw, clean) -> None:
    def zero_header(header):
        header.scale = 0.0

    doctored = rebuild(raw, set_value("POINT", "SCALE", 0.0), header_edit=zero_header)
    repaired = check_policies(tmp_path, doctored, "POINT:SCALE is 0")
    scale = float(clean.attrs["POINT:SCALE"])
    # integer storage is kept (the file size fits int16 frames) with scale magnitude 1: the
    # coordinates come out as the stored integers, i.e. the clean values divided by the scale
    np.testing.assert_allclose(repaired.points, clean.points / scale, rtol=1e-6, atol=1e-3)
    assert repaired.attrs["c3d_storage"] == "integer"


def test_header_scale_differs(tmp_path, raw, clean) -> None:
    def other(header):
        header.scale = 0.5

    same_data(check_policies(tmp_path, rebuild(raw, header_edit=other), "header scale"), clean)


def test_short_analog_scale_is_padded_with_one(tmp_path, raw, clean) -> None:
    scale = C3DFile(raw, errors="raise").numbers("ANALOG", "SCALE")[:16]  # 16 channels used
    repaired = check_policies(tmp_path, rebuild(raw, set_value("ANALOG", "SCALE", scale[:10])), "ANALOG:SCALE has 10")
    xr.testing.assert_identical(repaired.analogs[..., :10], clean.analogs[..., :10])
    # padded channels: (stored - offset) * 1 * GEN_SCALE = clean value / SCALE
    expected = clean.analogs[..., 10:] / scale[10:].astype(np.float32)
    np.testing.assert_allclose(repaired.analogs[..., 10:], expected, rtol=1e-5)


def test_zero_gen_scale_becomes_one(tmp_path, raw, clean) -> None:
    gen = float(clean.attrs["ANALOG:GEN_SCALE"])
    repaired = check_policies(tmp_path, rebuild(raw, set_value("ANALOG", "GEN_SCALE", 0.0)), "GEN_SCALE is 0")
    np.testing.assert_allclose(repaired.analogs, clean.analogs / gen, rtol=1e-5)


def test_missing_point_rate_uses_header(tmp_path, raw, clean) -> None:
    same_data(check_policies(tmp_path, rebuild(raw, remove("POINT", "RATE")), "POINT:RATE is missing"), clean)


def test_missing_analog_rate_uses_header(tmp_path, raw, clean) -> None:
    repaired = check_policies(tmp_path, rebuild(raw, remove("ANALOG", "RATE")), "ANALOG:RATE is missing")
    same_data(repaired, clean)
    assert repaired.sizes["subsample"] == 4


def test_header_point_count_differs(tmp_path, raw, clean) -> None:
    def fewer(header):
        header.point_count = 25

    same_data(check_policies(tmp_path, rebuild(raw, header_edit=fewer), "header says 25 points"), clean)


def test_duplicate_parameter_keeps_both_first_wins(tmp_path, raw, clean) -> None:
    def duplicate(section):
        units = section.get("POINT", "UNITS")
        copy_ = copy.deepcopy(units)
        copy_.value = np.array(b"m ", dtype=object).reshape(())
        copy_.dims = (2,)
        section.records.append(copy_)

    repaired = check_policies(tmp_path, rebuild(raw, duplicate), "repeat a name within their group")
    assert repaired.attrs["POINT:UNITS"] == "mm" and repaired.attrs["POINT:UNITS#2"] == "m"


def test_duplicate_group_is_kept(tmp_path, raw) -> None:
    def duplicate(section):
        section.records.append(Group(99, "POINT", False, "a second POINT group"))
        section.records.append(Parameter(99, "EXTRA", INT, (), np.array(7, dtype=np.int16)))

    repaired = check_policies(tmp_path, rebuild(raw, duplicate), "repeat a group name")
    assert repaired.attrs["POINT:EXTRA"] == 7


def test_bad_parameter_offsets(tmp_path) -> None:
    """btk badParameterOffset.c3d: offsets disagree with the records' contents (BTK re-syncs)."""
    path = CORPUS / "btk/others/badParameterOffset.c3d"
    with pytest.raises(c3dxr.C3DError, match="says the next record is"):
        c3dxr.open_dataset(path, errors="raise")
    with pytest.warns(c3dxr.C3DWarning, match="following the offset"):
        ds = c3dxr.open_dataset(path, errors="warn")
    assert ds.sizes["point"] == 41 and ds.sizes["frame"] == 111  # MANIFEST counts


def test_labels_blank_duplicate_and_padded(tmp_path, raw, clean) -> None:
    """Duplicates and blanks become unique index labels; the stored labels stay in point_label."""
    labels = [s.ljust(4).encode() for s in ["A", "A", "", "B\x00\x00"]] + [b"X%03d" % i for i in range(22)]

    def relabel(section):
        p = section.get("POINT", "LABELS")
        p.value = np.array(labels, dtype=object)
        p.dims = (6, 26)
        p.value = np.array([b.ljust(6) for b in labels], dtype=object)

    ds = open_bytes(tmp_path, rebuild(raw, relabel), "raise")
    assert list(ds.point.values[:4]) == ["A", "A.1", "point3", "B"]
    assert list(ds.point_label.values[:4]) == ["A", "A", "", "B"]
    same_data(ds.assign_coords(point=clean.point), clean)


def test_events_group_named_events(tmp_path) -> None:
    """BKIN Dexterit-E writes EVENTS instead of EVENT (BTK accepts it)."""
    path = CORPUS / "cgm2-uploader/ClinicalGaitExample/with_events/Gait - CGM2 1.c3d"
    original = c3dxr.open_dataset(path)

    def rename(section):
        section.group("EVENT").name = "EVENTS"

    ds = open_bytes(tmp_path, rebuild(path.read_bytes(), rename), "raise")
    assert ds.sizes["event"] == original.sizes["event"] > 0
    np.testing.assert_array_equal(ds.event_time, original.event_time)
    np.testing.assert_array_equal(ds.event_label, original.event_label)


def test_event_count_beyond_times(tmp_path) -> None:
    path = CORPUS / "cgm2-uploader/ClinicalGaitExample/with_events/Gait - CGM2 1.c3d"
    original = c3dxr.open_dataset(path)
    n = original.sizes["event"]
    doctored = rebuild(path.read_bytes(), set_value("EVENT", "USED", n + 3))
    repaired = check_policies(tmp_path, doctored, f"EVENT:USED says {n + 3} events")
    np.testing.assert_array_equal(repaired.event_time, original.event_time)


def test_header_event_count_beyond_18(tmp_path, raw) -> None:
    def many(header):
        header.event_count = 40

    repaired = check_policies(tmp_path, rebuild(raw, header_edit=many), "header word 151 says 40 events")
    assert repaired.sizes["header_event"] == 18


def test_trial_start_differs_from_header(tmp_path, raw, clean) -> None:
    def add_trial(section):
        trial = Group(60, "TRIAL")
        start = Parameter(60, "ACTUAL_START_FIELD", INT, (2,), np.array([5, 0], dtype=np.int16))
        end = Parameter(60, "ACTUAL_END_FIELD", INT, (2,), np.array([454, 0], dtype=np.int16))
        section.records += [trial, start, end]

    repaired = check_policies(tmp_path, rebuild(raw, add_trial), "TRIAL:ACTUAL_START_FIELD says the first frame is 5")
    assert repaired.frame.values[0] == 5  # the TRIAL field wins (py-c3d and BTK do the same)
    same_data(repaired.assign_coords(frame=clean.frame, time=clean.time), clean)
