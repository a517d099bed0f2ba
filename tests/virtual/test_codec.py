"""The c3dxr chunk codec: its configurations, its two registered forms (zarr v3, numcodecs),
and what it refuses.  Every processor x storage of one generated recording decodes, through
a virtual store, to what c3dxr.open_dataset gives and to the values written."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

import c3dxr
from tests.support.synthetic import c3d_bytes
from tests.virtual.compare import assert_same_as_open_dataset

zarr = pytest.importorskip("zarr", minversion="3", reason="virtual stores need zarr 3 (the virtual extra)")
numcodecs = pytest.importorskip("numcodecs", reason="virtual stores need numcodecs (the virtual extra)")

from c3dxr.virtual import chunk, kerchunk_references  # noqa: E402
from c3dxr.virtual.numcodec import C3DChunkFilter  # noqa: E402
from c3dxr.virtual.parser import manifest_group  # noqa: E402
from c3dxr.virtual.reference import describe_trial  # noqa: E402
from c3dxr.virtual.zarr_codec import C3DChunkCodec  # noqa: E402

FRAMES, POINTS, SUBSAMPLES, CHANNELS = 23, 4, 3, 2


def _recording(seed: int = 5) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    points = rng.normal(0, 400, (FRAMES, POINTS, 3))
    points[rng.random((FRAMES, POINTS)) < 0.2] = np.nan  # invalid points: NaN in the Dataset
    return {
        "points": points,
        "camera_masks": rng.integers(0, 128, (FRAMES, POINTS)).astype(np.uint8),
        "analogs": rng.normal(0, 3, (FRAMES, SUBSAMPLES, CHANNELS)),
    }


# a ManifestStore serves each array's metadata by writing its JSON at every request, and zarr
# then warns that its fixed-length strings (the labels) have no zarr v3 specification yet
UNSTABLE_STRINGS = "ignore::zarr.errors.UnstableSpecificationWarning"


@pytest.mark.filterwarnings(UNSTABLE_STRINGS)
@pytest.mark.parametrize("processor", ["intel", "dec", "mips"])
@pytest.mark.parametrize("storage", ["float", "int"])
def test_every_processor_and_storage_reads_as_open_dataset(tmp_path, processor, storage) -> None:
    """Chunks of 5 frames (the last one 3 frames: 23 = 4 x 5 + 3), through both forms of the
    codec: kerchunk references (zarr format 2, numcodecs) and a ManifestStore (zarr format 3)."""
    record = _recording()
    path = tmp_path / f"{processor}-{storage}.c3d"
    path.write_bytes(
        c3d_bytes(
            record["points"],
            camera_masks=record["camera_masks"],
            analogs=record["analogs"],
            processor=processor,
            storage=storage,
            analog_scale=[0.01, 0.5],
            analog_offset=[3, -2],
            gen_scale=0.25,
        )
    )
    direct = c3dxr.open_dataset(path, errors="raise")
    frame_bytes = direct.sizes["point"] * 4 * (4 if storage == "float" else 2) + SUBSAMPLES * CHANNELS * (
        4 if storage == "float" else 2
    )
    chunk_bytes = 5 * frame_bytes
    refs = kerchunk_references(path, chunk_bytes=chunk_bytes, errors="raise")
    assert len([k for k in refs["refs"] if k.startswith("points/") and not k.split("/")[1].startswith(".")]) == 5
    via_kerchunk = xr.open_zarr("reference://", storage_options={"fo": refs})
    assert_same_as_open_dataset(via_kerchunk, direct)

    virtualizarr = pytest.importorskip("virtualizarr.manifests", reason="VirtualiZarr (the virtual extra)")
    trial = describe_trial(path, chunk_bytes=chunk_bytes, errors="raise")
    store = virtualizarr.ManifestStore(group=manifest_group(trial), registry=_local_registry())
    assert_same_as_open_dataset(xr.open_zarr(store, consolidated=False, zarr_format=3), direct)

    # and the values are those written: float storage keeps float32(value) exactly, NaN where
    # invalid; camera masks as given where the point is valid, 0 where it is not
    valid = ~np.isnan(record["points"]).any(axis=-1)
    loaded = via_kerchunk.load()
    np.testing.assert_array_equal(np.isnan(loaded.points.values).any(axis=-1), ~valid)
    np.testing.assert_array_equal(loaded.camera_masks.values, np.where(valid, record["camera_masks"], 0))
    if storage == "float":
        np.testing.assert_array_equal(loaded.points.values[valid], record["points"][valid].astype(np.float32))


def _local_registry():
    obstore = pytest.importorskip("obstore.store", reason="obstore (VirtualiZarr's object stores)")
    registry = pytest.importorskip("obspec_utils.registry", reason="obspec-utils (VirtualiZarr's registry)")
    return registry.ObjectStoreRegistry({"file://": obstore.LocalStore()})


def _points_config(frames: int = 2) -> dict:
    return {
        "kind": "points",
        "processor": "intel",
        "storage": "float",
        "points": 1,
        "subsamples": 1,
        "channels": 0,
        "unsigned_analogs": False,
        "point_scale": -1.0,
        "frames": frames,
    }


def test_a_frame_chunk_decodes_by_the_format() -> None:
    """Two Intel float frames of one point (X, Y, Z, W as float32): the second has W = -1,
    invalid, and reads as NaN; a chunk of room for 3 frames pads the third with NaN."""
    stored = np.array([[1.5, -2.0, 3.25, 0.0], [7.0, 8.0, 9.0, -1.0]], dtype="<f4")
    decoded = chunk.ChunkDecoder(_points_config(frames=3)).decode(stored.tobytes())
    assert decoded.dtype == np.dtype("<f4") and decoded.shape == (3, 1, 3)
    np.testing.assert_array_equal(decoded[0, 0], [1.5, -2.0, 3.25])
    assert np.isnan(decoded[1:]).all()


def test_both_registries_find_the_codec_by_name() -> None:
    """The entry points of pyproject.toml: zarr's codec registry and numcodecs' give the classes."""
    from zarr.registry import get_codec_class

    assert get_codec_class("c3dxr") is C3DChunkCodec
    codec = numcodecs.get_codec({"id": "c3dxr", **_points_config()})
    assert isinstance(codec, C3DChunkFilter) and codec.get_config() == {"id": "c3dxr", **_points_config()}
    v3 = C3DChunkCodec.from_dict({"name": "c3dxr", "configuration": _points_config()})
    assert v3.to_dict() == {"name": "c3dxr", "configuration": _points_config()}


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"kind": "pixels"}, "kind 'pixels' is none of"),
        ({**_points_config(), "processor": "vax"}, "processor 'vax' is none of"),
        ({**_points_config(), "frames": 0}, "0 frames a chunk"),
        ({**_points_config(), "points": "4"}, "'points' is '4'; expected int"),
        (
            {
                **_points_config(),
                "kind": "analogs",
                "channels": 2,
                "analog_scale": [1.0],
                "analog_offset": [0.0],
                "gen_scale": 1,
            },
            "1 scales and 1 offsets for 2 channels",
        ),
    ],
)
def test_a_configuration_that_describes_no_chunk_is_refused(config, message) -> None:
    with pytest.raises(c3dxr.C3DError, match=message):
        chunk.ChunkDecoder(config)
    with pytest.raises(c3dxr.C3DError, match=message):
        numcodecs.get_codec({"id": "c3dxr", **config})


def test_bytes_that_are_not_the_referenced_frames_are_refused() -> None:
    """A reference into a file that changed: a length that is not whole frames, more frames than
    a chunk holds, or a coordinate chunk that is not a C3D header block."""
    decoder = chunk.ChunkDecoder(_points_config(frames=2))
    with pytest.raises(c3dxr.C3DError, match="not 1 to 2 whole frames of 16 bytes"):
        decoder.decode(bytes(24))
    with pytest.raises(c3dxr.C3DError, match="not 1 to 2 whole frames"):
        decoder.decode(bytes(48))
    labels = chunk.ChunkDecoder(chunk.values_config(np.array(["LASI", "RASI"])))
    header = bytes([2, 0x50]) + bytes(510)
    np.testing.assert_array_equal(labels.decode(header), ["LASI", "RASI"])
    with pytest.raises(c3dxr.C3DError, match="not the header block of a C3D file"):
        labels.decode(bytes(512))


def test_coordinates_are_held_exactly() -> None:
    """Numbers as their bytes (NaN, -0.0 and float32 values exact), ranges as numpy's arange."""
    header = bytes([2, 0x50]) + bytes(510)
    values = np.array([np.nan, -0.0, 1 / 3, 1e-40], dtype=np.float32)
    decoded = chunk.ChunkDecoder(chunk.values_config(values)).decode(header)
    assert decoded.tobytes() == values.astype("<f4").tobytes()
    times = chunk.ChunkDecoder(chunk.range_config(4, 9, np.dtype(np.float64), 120.0)).decode(header)
    np.testing.assert_array_equal(times, np.arange(4, 9) / 120.0)  # frame k at k / rate seconds


def test_writing_through_the_codec_is_refused(tmp_path) -> None:
    """A chunk holds every variable of its frames: no variable can be written alone."""
    with pytest.raises(c3dxr.C3DError, match="read-only"):
        numcodecs.get_codec({"id": "c3dxr", **_points_config()}).encode(np.zeros(6, np.float32))
    array = zarr.create_array(
        tmp_path / "a.zarr",
        shape=(2, 1, 3),
        chunks=(2, 1, 3),
        dtype="float32",
        serializer=zarr.codecs.BytesCodec(endian="little"),
        compressors=[C3DChunkCodec(configuration=_points_config())],
    )
    with pytest.raises(c3dxr.C3DError, match="read-only"):
        array[:] = 1.0


def test_more_than_65535_frames_in_many_chunks(tmp_path) -> None:
    """70 000 frames (POINT:LONG_FRAMES and the TRIAL fields) of one point, in runs of 4096
    frames (64 KiB of 16-byte frames): 18 chunks, the last of 368 frames (70 000 - 17 x 4096)."""
    rng = np.random.default_rng(8)
    points = rng.normal(0, 100, (70_000, 1, 3))
    path = tmp_path / "long.c3d"
    path.write_bytes(c3d_bytes(points))
    refs = kerchunk_references(path, chunk_bytes=64 << 10, errors="raise")
    chunks = sorted(k for k in refs["refs"] if k.startswith("points/") and not k.split("/")[1].startswith("."))
    assert len(chunks) == 18 and refs["refs"]["points/17.0.0"][2] == 368 * 16
    store = xr.open_zarr("reference://", storage_options={"fo": refs})
    assert_same_as_open_dataset(store, c3dxr.open_dataset(path, errors="raise"))
    np.testing.assert_array_equal(store.points.values, points.astype(np.float32))


def test_a_selection_reads_only_the_chunks_it_touches(tmp_path) -> None:
    """Over HTTP (a Range-honouring server on 127.0.0.1), 1% of a 20 000-frame trial from the
    middle reads the one chunk it falls in, per data variable, and the small coordinates'
    header blocks: not the file."""
    pytest.importorskip("aiohttp", reason="aiohttp (fsspec's https://)")
    from tests.support.servers import RangeServer

    rng = np.random.default_rng(4)
    data = c3d_bytes(rng.normal(0, 100, (20_000, 10, 3)), analogs=rng.normal(0, 1, (20_000, 2, 4)))
    frame_bytes = 4 * (4 * 10 + 2 * 4)  # float words: 4 per point, 1 per sample
    with RangeServer({"/t.c3d": data}) as server:
        url = f"{server.url}/t.c3d"
        refs = kerchunk_references(url, chunk_bytes=1000 * frame_bytes)  # chunks of 1000 frames
        store = xr.open_zarr("reference://", storage_options={"fo": refs, "remote_options": {"asynchronous": True}})
        server.served.reset()
        part = store[["points", "residuals", "camera_masks", "analogs"]].isel(frame=slice(10_100, 10_300)).load()
        # the four variables read chunk 10 (frames 10 000-10 999) each, and the coordinates loaded
        # with them their 512-byte header block each
        data_requests = [r for r in server.served.requests if r[1] != "bytes=0-511"]
        assert len(data_requests) == 4, server.served.requests
        assert server.served.bytes_sent <= 4 * 1000 * frame_bytes + 512 * len(store.variables)
        direct = c3dxr.open_dataset(data).isel(frame=slice(10_100, 10_300))
        assert_same_as_open_dataset(part, direct[["points", "residuals", "camera_masks", "analogs"]])


@settings(max_examples=150, deadline=None)
@given(
    kind=st.sampled_from(chunk.KINDS),
    processor=st.sampled_from(["intel", "dec", "mips"]),
    storage=st.sampled_from(["float", "integer"]),
    points=st.integers(0, 3),
    channels=st.integers(0, 3),
    frames=st.integers(1, 4),
    data=st.binary(max_size=300),
)
def test_any_bytes_decode_or_are_refused(kind, processor, storage, points, channels, frames, data) -> None:
    """Whatever bytes a reference points at, a decoder gives a chunk of its shape and dtype or
    raises C3DError: never another exception."""
    config = {
        "kind": kind,
        "processor": processor,
        "storage": storage,
        "points": points,
        "subsamples": 2,
        "channels": channels,
        "segments": 2,
        "frames": frames,
        "point_scale": -1.0 if storage == "float" else 0.1,
        "analog_scale": [0.5] * channels,
        "analog_offset": [1.0] * channels,
        "gen_scale": 2.0,
        **({"dtype": "<U3", "count": 2, "strings": ["ab", "c"]} if kind == "values" else {}),
        **({"dtype": "<f8", "start": 1, "stop": 4, "divisor": 50.0} if kind == "range" else {}),
    }
    decoder = chunk.ChunkDecoder(config)
    try:
        values = decoder.decode(data)
    except c3dxr.C3DError:
        return
    assert values.shape == decoder.shape and values.dtype == decoder.dtype
