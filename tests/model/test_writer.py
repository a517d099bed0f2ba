"""The writer: round trips over the corpus, conversions, edits, from-scratch Datasets, limits
and safe writes."""

from __future__ import annotations

import io
import json
import os
import warnings

import numpy as np
import pytest
import xarray as xr

import c3dxr
from c3dxr._records.reader import C3DFile
from tests.support.corpus import corpus_params, corpus_path, corpus_rows


def _open(path, errors: str = "ignore") -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(path, errors=errors)  # type: ignore[arg-type]


def _row(name: str) -> dict[str, str]:
    rows = [r for r in corpus_rows() if r["file"] == name]
    if not rows:
        pytest.skip("corpus not available")
    return rows[0]


@pytest.mark.parametrize("row", corpus_params())
def test_corpus_round_trip_is_identical(row, tmp_path) -> None:
    """open_dataset → to_c3d → open_dataset gives the same Dataset: data, coordinates, every
    parameter with its type, dimensions, lock and description, the header's event table."""
    ds = _open(corpus_path(row))
    c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    xr.testing.assert_identical(_open(tmp_path / "out.c3d"), ds)


@pytest.mark.parametrize("row", corpus_params())
def test_corpus_netcdf_then_c3d_is_identical(row, tmp_path) -> None:
    """C3D → to_netcdf → open_dataset → to_c3d → open_dataset is the first Dataset."""
    ds = _open(corpus_path(row))
    from_netcdf = xr.open_dataset(io.BytesIO(ds.to_netcdf(engine="h5netcdf")), engine="h5netcdf").load()
    c3dxr.to_c3d(from_netcdf, tmp_path / "out.c3d")
    xr.testing.assert_identical(_open(tmp_path / "out.c3d"), ds)


def test_rewrite_keeps_every_record_and_the_frame_bytes(tmp_path) -> None:
    """Unmodified, every parameter record is written back equal (only the DATA_START pointer
    differs: the data moves to block 2 + n) and the frames byte for byte (c3d.org sample01)."""
    path = corpus_path(_row("c3d.org/sample01/Eb015pi.c3d"))
    c3dxr.to_c3d(_open(path), tmp_path / "out.c3d")
    with C3DFile.open(path) as a, C3DFile.open(tmp_path / "out.c3d") as b:
        assert [r for r in a.parameters.records if r.name != "DATA_START"].__repr__() == [
            r for r in b.parameters.records if r.name != "DATA_START"
        ].__repr__()
        assert np.array_equal(a.raw_frames(), b.raw_frames())


CONVERSIONS = [(p, s) for p in ("intel", "dec", "mips") for s in ("float", "integer")]


@pytest.mark.parametrize(("processor", "storage"), CONVERSIONS)
def test_conversion_to_every_format(processor, storage, tmp_path) -> None:
    """Any processor × storage: floats carry over exactly; integer storage rounds points to
    within half a POINT:SCALE step and analogs to within half a SCALE·GEN_SCALE step."""
    ds = _open(corpus_path(_row("ezc3d/Vicon.c3d")))  # Intel float, events, force plates
    c3dxr.to_c3d(ds, tmp_path / "out.c3d", processor=processor, storage=storage)
    back = _open(tmp_path / "out.c3d", errors="raise")
    assert (back.attrs["c3d_processor"], back.attrs["c3d_storage"]) == (processor, storage)
    np.testing.assert_array_equal(np.isnan(back.points), np.isnan(ds.points))
    if storage == "float":
        xr.testing.assert_identical(back.points, ds.points)
        xr.testing.assert_identical(back.analogs, ds.analogs)
    else:
        # rounding to the step, plus the float32 rounding of the decoded values (2 ulps)
        step = abs(float(back.attrs["POINT:SCALE"]))
        ulp = 2 * float(np.spacing(np.nanmax(np.abs(ds.points.values))))
        assert float(np.nanmax(np.abs(back.points - ds.points))) <= step / 2 + ulp
        factor = np.abs((back.channel_scale * back.attrs["ANALOG:GEN_SCALE"]).astype(np.float32))
        ulp = 2 * np.spacing(np.abs(ds.analogs).max("frame").max("subsample"))
        assert bool((np.abs(back.analogs - ds.analogs) <= factor / 2 + ulp).all())
    np.testing.assert_array_equal(back.event_time, ds.event_time)
    assert list(back.point.values) == list(ds.point.values)


def test_slice_of_frames_writes_a_consistent_file(tmp_path) -> None:
    ds = _open(corpus_path(_row("cgm2-uploader/ClinicalGaitExample/with_events/Gait - CGM2 1.c3d")))
    part = ds.isel(frame=slice(20, 120))
    c3dxr.to_c3d(part, tmp_path / "part.c3d")
    with warnings.catch_warnings():
        warnings.simplefilter("error", c3dxr.C3DWarning)  # header and parameters agree
        back = c3dxr.open_dataset(tmp_path / "part.c3d", errors="raise")
    xr.testing.assert_identical(back.drop_dims(["event"]), part.drop_dims(["event"]))
    assert back.frame.values[0] == ds.frame.values[20]  # frame numbers (and so time) carry over
    np.testing.assert_array_equal(back.event_time, ds.event_time)


def test_dropping_adding_and_renaming_points(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    kept = ds.drop_sel(point=["RFT2", "LFT1"])
    extra = kept.isel(point=[0]).assign_coords(point=["NEW"], point_description=("point", ["added"]))
    extra["points"] = extra.points + 10
    edited = xr.concat([kept, extra], dim="point", data_vars="minimal", coords="minimal", compat="override")
    edited = edited.assign_coords(point=[p.lower() if p == "RFT1" else p for p in edited.point.values])
    edited["points"].loc[{"point": "RFT3", "frame": slice(10, 20)}] = np.nan
    c3dxr.to_c3d(edited, tmp_path / "edited.c3d")
    back = c3dxr.open_dataset(tmp_path / "edited.c3d", errors="raise")
    assert list(back.point.values) == list(edited.point.values)
    assert back.point_description.values[-1] == "added"
    np.testing.assert_array_equal(back.points, edited.points)  # integer storage: exact multiples
    assert np.isnan(back.points.sel(point="RFT3", frame=slice(10, 20))).all()
    assert np.isnan(back.residuals.sel(point="RFT3", frame=slice(10, 20))).all()
    peer = C3DFile.open(tmp_path / "edited.c3d")
    assert peer.count("POINT", "USED") == edited.sizes["point"] == peer.header.point_count


def test_dropping_channels_recomputes_analog_parameters(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    part = ds.isel(channel=[0, 3, 5])
    c3dxr.to_c3d(part, tmp_path / "part.c3d")
    back = c3dxr.open_dataset(tmp_path / "part.c3d", errors="raise")
    xr.testing.assert_identical(back.analogs, part.analogs)
    with C3DFile.open(tmp_path / "part.c3d") as c3d:
        assert c3d.count("ANALOG", "USED") == 3
        assert c3d.strings("ANALOG", "LABELS")[:3] == list(part.channel.values)


def test_edited_parameter_attribute_is_written(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    ds.attrs["POINT:X_SCREEN"] = "-X"  # edited
    ds.attrs["SUBJECT:NAME"] = "Anonymous"  # added: a new group and parameter
    del ds.attrs["POINT:Y_SCREEN"]  # removed
    c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    back = c3dxr.open_dataset(tmp_path / "out.c3d", errors="raise")
    assert back.attrs["POINT:X_SCREEN"] == "-X"
    assert back.attrs["SUBJECT:NAME"] == "Anonymous"
    assert "POINT:Y_SCREEN" not in back.attrs


def test_from_scratch_is_read_by_the_peers(tmp_path) -> None:
    """The minimal Dataset: points and analogs with labels and a rate, nothing else."""
    rng = np.random.default_rng(0)
    points = rng.uniform(-1000, 1000, (30, 4, 3)).astype(np.float32)
    points[5, 1] = np.nan
    analogs = rng.normal(0, 1, (30, 5, 2)).astype(np.float32)
    ds = xr.Dataset(
        {"points": (("frame", "point", "axis"), points), "analogs": (("frame", "subsample", "channel"), analogs)},
        coords={"point": ["A", "B", "C", "D"], "channel": ["EMG1", "EMG2"]},
        attrs={"POINT:RATE": 100.0},
    )
    c3dxr.to_c3d(ds, tmp_path / "new.c3d")
    back = c3dxr.open_dataset(tmp_path / "new.c3d", errors="raise")
    np.testing.assert_array_equal(back.points, points)
    np.testing.assert_array_equal(back.analogs, analogs)
    assert back.attrs["ANALOG:RATE"] == np.float32(500.0)

    import c3d  # py-c3d reads it, to the same values
    import ezc3d

    with open(tmp_path / "new.c3d", "rb") as f:
        reader = c3d.Reader(f)
        frames = list(reader.read_frames())
    assert [label.strip() for label in reader.point_labels] == ["A", "B", "C", "D"]
    np.testing.assert_array_equal(np.stack([p[:, :3] for _, p, _ in frames])[:, [0, 2, 3]], points[:, [0, 2, 3]])
    assert all(p[1, 3] == -1 for i, p, _ in frames if i == 6)  # frame 6 (1-based) invalid
    ez = ezc3d.c3d(str(tmp_path / "new.c3d"))
    np.testing.assert_allclose(ez["data"]["analogs"][0].T.reshape(30, 5, 2), analogs, rtol=1e-6)


def test_from_scratch_analogs_in_integer_storage_get_fitted_scales(tmp_path) -> None:
    """A Dataset without channel_scale holds its analogs in physical units: integer storage
    gives each channel the scale that spreads its largest magnitude over 32000 steps (not a
    step of 1, which would round volts to whole numbers), so a sample reads back within half
    a step of it."""
    rng = np.random.default_rng(1)
    analogs = (rng.normal(0, 1, (50, 4, 3)) * [[0.002, 1.5, 40.0]]).astype(np.float32)  # mV, V, N
    ds = xr.Dataset(
        {"analogs": (("frame", "subsample", "channel"), analogs)},
        coords={"channel": ["EMG", "SYNC", "FZ"]},
        attrs={"POINT:RATE": 100.0},
    )
    c3dxr.to_c3d(ds, tmp_path / "new.c3d", storage="integer")
    back = c3dxr.open_dataset(tmp_path / "new.c3d", errors="raise").load()
    largest = np.abs(analogs).max(axis=(0, 1))
    np.testing.assert_allclose(back.channel_scale.values, largest / 32000, rtol=1e-6)
    error = np.abs(back.analogs.values - analogs).max(axis=(0, 1))
    assert (error <= back.channel_scale.values / 2 * 1.001).all(), error


def _zeros(n_frames: int, n_points: int, n_channels: int) -> xr.Dataset:
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), np.zeros((n_frames, n_points, 3), np.float32)),
            "analogs": (("frame", "subsample", "channel"), np.zeros((n_frames, 1, n_channels), np.float32)),
        },
        coords={"point": [f"M{i:03d}" for i in range(n_points)], "channel": [f"C{i:03d}" for i in range(n_channels)]},
        attrs={"POINT:RATE": 1000.0},
    )


def test_more_than_255_points_and_channels(tmp_path) -> None:
    """LABELS2, SCALE2, … split at 255 entries, read back by c3dxr and ezc3d in order."""
    ds = _zeros(3, 260, 300)
    ds["points"][-1, -1] = [1.0, 2.0, 3.0]
    ds["analogs"][-1, 0, -1] = 4.0
    c3dxr.to_c3d(ds, tmp_path / "wide.c3d")
    back = c3dxr.open_dataset(tmp_path / "wide.c3d", errors="raise")
    assert list(back.point.values) == list(ds.point.values) and list(back.channel.values) == list(ds.channel.values)
    np.testing.assert_array_equal(back.points[-1, -1], [1.0, 2.0, 3.0])
    assert float(back.analogs[-1, 0, -1]) == 4.0
    with C3DFile.open(tmp_path / "wide.c3d") as c3d:
        assert [len(c3d.parameter("POINT", n).strings()) for n in ("LABELS", "LABELS2")] == [255, 5]
        assert [c3d.parameter("ANALOG", n).value.size for n in ("SCALE", "SCALE2")] == [255, 45]
    import ezc3d

    ez = ezc3d.c3d(str(tmp_path / "wide.c3d"))
    assert ez["parameters"]["POINT"]["LABELS"]["value"] + ez["parameters"]["POINT"]["LABELS2"]["value"] == list(
        ds.point.values
    )


def test_more_than_65535_frames(tmp_path) -> None:
    """POINT:FRAMES 65535 + LONG_FRAMES + TRIAL fields, header words 4-5 clipped (docs/format.md §9.7);
    c3dxr and py-c3d read the true count back."""
    n_frames = 65540
    ds = _zeros(n_frames, 1, 1)
    ds["points"][:, 0, 0] = np.arange(n_frames, dtype=np.float32) / 100
    c3dxr.to_c3d(ds, tmp_path / "long.c3d")
    back = c3dxr.open_dataset(tmp_path / "long.c3d", errors="raise")
    assert back.sizes["frame"] == n_frames and back.frame.values[-1] == n_frames
    np.testing.assert_array_equal(back.points[:, 0, 0], ds.points[:, 0, 0])
    with C3DFile.open(tmp_path / "long.c3d") as c3d:
        assert c3d.count("POINT", "FRAMES") == 65535 and c3d.real("POINT", "LONG_FRAMES") == n_frames
        assert (c3d.header.first_frame, c3d.header.last_frame) == (1, 65535)
        end = c3d.parameter("TRIAL", "ACTUAL_END_FIELD").numbers()
        assert list(end.astype(np.int16).view(np.uint16)) == [n_frames % 65536, n_frames // 65536]  # [low, high]
    import c3d

    with open(tmp_path / "long.c3d", "rb") as f:
        reader = c3d.Reader(f)
        assert reader.last_frame - reader.first_frame + 1 == n_frames


def test_non_ascii_labels_are_utf8(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    ds = ds.assign_coords(point=["Genou_gauche_é", *ds.point.values[1:]])
    c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    assert c3dxr.open_dataset(tmp_path / "out.c3d").point.values[0] == "Genou_gauche_é"


def test_existing_file_is_kept_without_overwrite(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    target = tmp_path / "out.c3d"
    target.write_bytes(b"precious")
    with pytest.raises(FileExistsError):
        c3dxr.to_c3d(ds, target)
    assert target.read_bytes() == b"precious"
    c3dxr.to_c3d(ds, target, overwrite=True)
    xr.testing.assert_identical(_open(target), ds)


def test_invalid_dataset_leaves_the_target_untouched(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    target = tmp_path / "out.c3d"
    target.write_bytes(b"precious")
    broken = ds.assign_coords(point=["same"] * ds.sizes["point"])  # labels must be unique
    with pytest.raises(c3dxr.C3DError, match="not unique"):
        c3dxr.to_c3d(broken, target, overwrite=True)
    bad_attr = ds.assign_attrs({"POINT:WEIRD": {"a": 1}.__repr__().encode()})
    with pytest.raises(c3dxr.C3DError):
        c3dxr.to_c3d(bad_attr, target, overwrite=True)
    assert target.read_bytes() == b"precious"
    assert os.listdir(tmp_path) == ["out.c3d"]  # no temporary file left behind


def test_interrupted_write_leaves_no_partial_file(tmp_path, monkeypatch) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    target = tmp_path / "out.c3d"
    target.write_bytes(b"precious")

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", fail)
    with pytest.raises(OSError, match="disk full"):
        c3dxr.to_c3d(ds, target, overwrite=True)
    assert target.read_bytes() == b"precious"
    assert os.listdir(tmp_path) == ["out.c3d"]


def test_fsync_false_skips_only_the_flush(tmp_path, monkeypatch) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    durable, quick = tmp_path / "durable.c3d", tmp_path / "quick.c3d"
    c3dxr.to_c3d(ds, durable)

    def fail(*args, **kwargs):
        raise AssertionError("fsync called")

    monkeypatch.setattr(os, "fsync", fail)
    c3dxr.to_c3d(ds, quick, fsync=False)
    assert quick.read_bytes() == durable.read_bytes()


@pytest.mark.parametrize("threads", [1, 2])
def test_data_section_written_in_pieces_is_the_same_file(threads, tmp_path, monkeypatch) -> None:
    """The data section is encoded a piece at a time into two reused buffers (on threads, the
    next piece while the last is written): pieces of a few frames give the same bytes as one
    piece for the whole section."""
    from c3dxr._records import threads as pool
    from c3dxr._records import writer

    monkeypatch.setattr(pool, "THREADS", threads)
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    whole, pieces = tmp_path / "whole.c3d", tmp_path / "pieces.c3d"
    monkeypatch.setattr(writer, "ENCODE_BYTES", 1 << 40)
    c3dxr.to_c3d(ds, whole, storage="integer")
    monkeypatch.setattr(writer, "ENCODE_BYTES", 3 * C3DFile.open(whole).data.layout.frame_bytes + 1)
    c3dxr.to_c3d(ds, pieces, storage="integer")
    assert pieces.read_bytes() == whole.read_bytes()


def test_failure_in_a_later_piece_leaves_the_target_untouched(tmp_path, monkeypatch) -> None:
    """A piece of the data section that cannot be encoded fails the write after the first
    pieces went to the temporary file: the target stays as it was and the temporary file goes
    (and no piece after it was started)."""
    from c3dxr._records import writer

    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    target = tmp_path / "out.c3d"
    target.write_bytes(b"precious")
    monkeypatch.setattr(writer, "ENCODE_BYTES", 1)  # a piece per frame
    calls = []
    encode = writer.encode_analogs

    def fail_third(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise ValueError("analog samples exceed the range")
        return encode(*args, **kwargs)

    monkeypatch.setattr(writer, "encode_analogs", fail_third)
    with pytest.raises(c3dxr.C3DError, match="data section: analog samples exceed"):
        c3dxr.to_c3d(ds, target, overwrite=True)
    assert len(calls) == 3
    assert target.read_bytes() == b"precious"
    assert os.listdir(tmp_path) == ["out.c3d"]


def test_values_past_the_datasets_scales_are_written_at_fitted_scales(tmp_path) -> None:
    """to_c3d tries a Dataset's own integer scales without checking the values' ranges first.
    Where a point or an analog sample exceeds them, the encoding raises ScaleMisfit and the
    file is written at scales fitted to the values: the same bytes as records built with the
    ranges checked, and the values read back within half a step of the new scales."""
    from c3dxr._model.encode import records_from_dataset
    from c3dxr._records.writer import ScaleMisfit, encode_file

    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d"))).load()
    for grown in (
        ds.assign(points=ds.points * 1000),  # beyond the int16 range at this POINT:SCALE
        ds.assign(analogs=ds.analogs.where(ds.channel != ds.channel[2], ds.analogs * 1e4)),
    ):
        unchecked = records_from_dataset(grown, storage="integer", fit_scales=False)
        with pytest.raises(ScaleMisfit, match="exceed"):
            b"".join(encode_file(unchecked))
        target = tmp_path / "grown.c3d"
        c3dxr.to_c3d(grown, target, storage="integer", overwrite=True)
        fitted = records_from_dataset(grown, storage="integer")
        assert target.read_bytes() == b"".join(encode_file(fitted))
        back = _open(target).load()
        step = abs(float(back.attrs["POINT:SCALE"]))
        np.testing.assert_allclose(back.points, grown.points, atol=step / 2 * 1.001, rtol=1e-6)
        steps = np.abs(back.channel_scale.values * float(back.attrs.get("ANALOG:GEN_SCALE", 1.0)))
        error = np.abs(back.analogs - grown.analogs).max(("frame", "subsample"))
        np.testing.assert_array_less(
            error, steps / 2 * 1.001 + 1e-6 * np.abs(grown.analogs).max(("frame", "subsample"))
        )
    assert not list(tmp_path.glob(".*.part"))


def test_layout_attribute_must_be_c3dxr_json(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d"))).assign_attrs(c3d_parameters="{not json")
    with pytest.raises(c3dxr.C3DError, match="c3d_parameters"):
        c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    assert json.loads(_open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d"))).attrs["c3d_parameters"])


def test_long_label_grows_the_stored_length(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))  # LABELS stored 4 characters long
    long_name = "RIGHT_FOREFOOT_LATERAL_MARKER"
    ds = ds.assign_coords(point=[long_name, *ds.point.values[1:]])
    c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    with C3DFile.open(tmp_path / "out.c3d") as c3d:
        assert c3d.parameter("POINT", "LABELS").dims == (len(long_name), 26)
    assert c3dxr.open_dataset(tmp_path / "out.c3d").point.values[0] == long_name


def test_concatenated_trials(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    both = xr.concat([ds, ds.assign_coords(frame=ds.frame + ds.sizes["frame"])], dim="frame", data_vars="minimal")
    c3dxr.to_c3d(both, tmp_path / "both.c3d")
    back = c3dxr.open_dataset(tmp_path / "both.c3d", errors="raise")
    assert back.sizes["frame"] == 2 * ds.sizes["frame"]
    xr.testing.assert_identical(
        back.points.isel(frame=slice(ds.sizes["frame"], None)).drop_vars(["frame", "time"]),
        ds.points.drop_vars(["frame", "time"]),
    )


def test_parameter_section_over_127_blocks(tmp_path) -> None:
    """Up to 255 blocks (127.5 KiB) of parameters are written; more is refused before writing."""
    ds = _zeros(2, 1, 0)
    text = ["x" * 250] * 250  # a char parameter of 62.5 KB
    ds.attrs.update({"BIG:A": text, "BIG:B": text})  # ~125 KB: 250 blocks
    c3dxr.to_c3d(ds, tmp_path / "big.c3d")
    with C3DFile.open(tmp_path / "big.c3d") as c3d:
        assert c3d.parameters.block_count > 127
        assert c3d.strings("BIG", "B") == text
    ds.attrs["BIG:C"] = text
    with pytest.raises(c3dxr.C3DError, match="255"):
        c3dxr.to_c3d(ds, tmp_path / "bigger.c3d")
    assert not (tmp_path / "bigger.c3d").exists()


def test_written_file_has_the_usual_permissions(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))
    umask = os.umask(0o022)
    try:
        c3dxr.to_c3d(ds, tmp_path / "out.c3d")
    finally:
        os.umask(umask)
    assert (tmp_path / "out.c3d").stat().st_mode & 0o777 == 0o644


def test_accessor_writes_and_shapes_parameters(tmp_path) -> None:
    ds = _open(corpus_path(_row("c3d.org/sample01/Eb015pi.c3d")))  # 2 force plates
    ds.c3d.to_c3d(tmp_path / "out.c3d")
    xr.testing.assert_identical(_open(tmp_path / "out.c3d"), ds)
    corners = ds.c3d.parameter("FORCE_PLATFORM:CORNERS")
    assert corners.shape == (3, 4, 2)  # x/y/z of 4 corners of 2 plates (docs/format.md §7.4)
    flat = ds.attrs["FORCE_PLATFORM:CORNERS"]
    np.testing.assert_array_equal(corners[:, 1, 0], flat[3:6])  # element (i, j, k) at i + 3j + 12k
    np.testing.assert_array_equal(corners[:, 0, 1], flat[12:15])
    assert ds.c3d.parameter("POINT:UNITS") == "mm"
    with pytest.raises(KeyError):
        ds.c3d.parameter("POINT:NOPE")


def test_point_type_lists_follow_the_points(tmp_path) -> None:
    ds = _open(corpus_path(_row("btk/PiG/PiG_Motion3_FF.c3d")))
    angles = [p for p, t in zip(ds.point.values, ds.point_type.values, strict=True) if t == "angle"]
    kept = ds.drop_sel(point=angles[:2])
    c3dxr.to_c3d(kept, tmp_path / "out.c3d")
    with C3DFile.open(tmp_path / "out.c3d") as c3d:
        assert c3d.strings("POINT", "ANGLES") == angles[2:]
    back = c3dxr.open_dataset(tmp_path / "out.c3d")
    assert list(back.point_type.values) == list(kept.point_type.values)
