"""A folder of corpus trials and generated ones as one virtual store: kerchunk references,
an Icechunk repository and VirtualiZarr's parser, each opened with xr.open_zarr to the values
of c3dxr.open_dataset of every file; no codec drops out of any of them, and a store read
without the codec fails instead of giving the stored words."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from tests.support.corpus import corpus_params, corpus_path, corpus_rows
from tests.support.synthetic import c3d_bytes
from tests.virtual.compare import assert_same_as_open_dataset

zarr = pytest.importorskip("zarr", minversion="3", reason="virtual stores need zarr 3 (the virtual extra)")
pytest.importorskip("numcodecs", reason="virtual stores need numcodecs (the virtual extra)")

from c3dxr.virtual import study_references  # noqa: E402

UNSTABLE_STRINGS = "ignore::zarr.errors.UnstableSpecificationWarning"  # see test_codec.py

# Intel / DEC / SGI (MIPS), integer and float storage, analogs, events, ROTATION, many channels
CHOSEN = [
    "c3d.org/sample01/Eb015pi.c3d",  # Intel, integer, 26 points, 16 channels
    "c3d.org/sample01/Eb015vr.c3d",  # DEC, float (VAX words)
    "c3d.org/sample01/Eb015si.c3d",  # SGI (MIPS), integer
    "c3d.org/sample06/MACsample.c3d",  # SGI, integer, Motion Analysis
    "c3d.org/sample07/16bitanalog.c3d",  # Intel, float, 40 channels
    "anybody/ADL_Gait/2014001_C1_01.c3d",  # Intel, float, events, force plates
    "ezc3d/C3DRotationExample.c3d",  # a ROTATION section, no points or analogs
]


def _quiet_open(path: Path) -> xr.Dataset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return c3dxr.open_dataset(path)


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    """A study folder: links to the chosen corpus files under two subject folders, and two
    generated trials (one with spaces in its name, and more than one chunk of frames)."""
    rows = {row["file"]: row for row in corpus_rows()}
    missing = [name for name in CHOSEN if name not in rows or not corpus_path(rows[name]).is_file()]
    if missing:
        pytest.skip(f"corpus files not found: {missing}")
    folder = tmp_path_factory.mktemp("study")
    for k, name in enumerate(CHOSEN):
        link = folder / f"subject{k % 2 + 1}" / Path(name).name
        link.parent.mkdir(exist_ok=True)
        link.symlink_to(corpus_path(rows[name]))
    rng = np.random.default_rng(11)
    points = rng.normal(0, 500, (3000, 12, 3))
    points[rng.random((3000, 12)) < 0.1] = np.nan
    (folder / "generated").mkdir()
    (folder / "generated" / "walk one.c3d").write_bytes(
        c3d_bytes(points, analogs=rng.normal(0, 1, (3000, 4, 6)), storage="int", processor="dec")
    )
    (folder / "generated" / "static.c3d").write_bytes(c3d_bytes(points[:40], storage="float", processor="mips"))
    return folder


def _trials(folder: Path) -> dict[str, Path]:
    return {p.relative_to(folder).with_suffix("").as_posix(): p for p in sorted(folder.rglob("*.c3d"))}


CHUNK_BYTES = 64 << 10  # small chunks: the generated 3000-frame trial spans many


@pytest.fixture(scope="module")
def references(study) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        return study_references(study, chunk_bytes=CHUNK_BYTES)


@pytest.mark.parametrize("row", corpus_params())
def test_every_corpus_file_reads_the_same_through_its_references(row) -> None:
    """Beyond the study's seven: each file of the corpus, quirks repaired, through kerchunk
    references with 256 KiB chunks (several chunks for the larger files)."""
    from c3dxr.virtual import kerchunk_references

    direct = _quiet_open(corpus_path(row))
    refs = kerchunk_references(corpus_path(row), chunk_bytes=256 << 10, errors="ignore")
    assert_same_as_open_dataset(xr.open_zarr("reference://", storage_options={"fo": refs}), direct)


def test_kerchunk_references_of_a_folder_open_to_each_file(study, references) -> None:
    trials = _trials(study)
    assert json.loads(references["refs"][".zattrs"])["c3dxr_trials"] == list(trials)
    json.loads(json.dumps(references))  # plain JSON all the way down
    for name, path in trials.items():
        store = xr.open_zarr("reference://", storage_options={"fo": references}, group=name)
        assert_same_as_open_dataset(store, _quiet_open(path))
    tree = xr.open_datatree("reference://", engine="zarr", storage_options={"fo": references})
    assert {node.path.lstrip("/") for node in tree.leaves} == set(trials)


def test_saved_references_and_a_1_percent_read(study, references, tmp_path) -> None:
    """Saved as JSON and named by path; a selection of frames across chunk boundaries reads
    the same frames as open_dataset's."""
    saved = tmp_path / "study.json"
    saved.write_text(json.dumps(references))
    name = "generated/walk one"
    store = xr.open_zarr("reference://", storage_options={"fo": str(saved)}, group=name)
    direct = _quiet_open(_trials(study)[name])
    part = slice(1470, 1500)  # 1% of 3000 frames, across a chunk boundary (64 KiB / 140 bytes = 468 frames)
    for variable in ("points", "residuals", "camera_masks", "analogs"):
        ours = store[variable].isel(frame=part).values
        assert ours.tobytes() == direct[variable].isel(frame=part).values.tobytes(), variable


def test_no_codec_drops_out_of_the_references(references) -> None:
    """Every array that references bytes of a C3D file names the c3dxr filter, with the kind
    that decodes it: the data variables their own, frame numbers and times a range.  The only
    arrays without it are the small coordinates held inline (plain zarr, base64 chunks), none
    of which references the file."""
    refs = references["refs"]
    arrays = {k[: -len("/.zarray")]: json.loads(v) for k, v in refs.items() if k.endswith("/.zarray")}
    data_variables = ("points", "residuals", "camera_masks", "analogs", "rotations", "rotation_reliability")
    seen = set()
    for key, zarray in arrays.items():
        variable = key.rsplit("/", 1)[-1]
        seen.add(variable)
        chunks = {k: v for k, v in refs.items() if k.startswith(key + "/") and not k.rsplit("/", 1)[-1].startswith(".")}
        assert zarray["compressor"] is None, key
        if zarray["filters"] is None:  # held inline: one base64 chunk, or none for an empty array
            assert variable not in data_variables + ("frame",), key
            assert all(isinstance(v, str) and v.startswith("base64:") for v in chunks.values()), key
            assert len(chunks) == (1 if zarray["shape"][0] else 0), key
            continue
        (codec,) = zarray["filters"]
        assert codec["id"] == "c3dxr", key
        assert codec["kind"] == (variable if variable in data_variables else "range"), key
        assert all(isinstance(v, list) and len(v) == 3 for v in chunks.values()), key  # [url, offset, length]
    assert {"points", "residuals", "camera_masks", "analogs", "rotations", "frame", "time", "point"} <= seen


# A Python whose registries lack c3dxr's entry points (as where c3dxr is not installed); c3dxr
# itself is not imported, so its modules do not register the codec either
WITHOUT_THE_CODEC = """
import importlib.metadata as metadata
every = metadata.entry_points()  # EntryPoints, or before Python 3.12 a dict of them by group
every = every if isinstance(every, metadata.EntryPoints) else [e for group in every.values() for e in group]
others = metadata.EntryPoints([e for e in every if not e.value.startswith("c3dxr.")])
metadata.entry_points = lambda **select: others.select(**select) if select else others
import xarray as xr
try:
    ds = {opener}
    ds.points.values
except Exception as error:
    print("refused:", type(error).__name__, error)
else:
    print("read")
"""


def _without_the_codec(opener: str, cwd: Path) -> str:
    code = WITHOUT_THE_CODEC.format(opener=opener)
    child = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=cwd)
    assert child.returncode == 0, child.stderr
    return child.stdout.strip().splitlines()[-1]  # the last line: Icechunk logs to stdout before it


def test_references_read_without_the_codec_fail_loudly(references, tmp_path) -> None:
    """Zarr format 2 (numcodecs): reading fails and names the missing codec; it does not hand
    out the stored words as values."""
    saved = tmp_path / "refs.json"
    saved.write_text(json.dumps(references))
    opener = f'xr.open_zarr("reference://", storage_options={{"fo": {str(saved)!r}}}, group="subject1/Eb015pi")'
    out = _without_the_codec(opener, tmp_path)
    assert out.startswith("refused:") and "c3dxr" in out, out


def test_icechunk_read_without_the_codec_fails_loudly(tmp_path) -> None:
    """Zarr format 3 (zarr's registry), the same."""
    folder = tmp_path / "trials"
    folder.mkdir()
    (folder / "t.c3d").write_bytes(c3d_bytes(np.ones((20, 2, 3))))
    _icechunk_repository(folder, tmp_path / "repo")
    prefix = f"file://{folder.resolve().as_posix()}/"
    opener = (
        "__import__('icechunk').Repository.open(__import__('icechunk').local_filesystem_storage("
        f"{str(tmp_path / 'repo')!r}), authorize_virtual_chunk_access=__import__('icechunk')"
        f".containers_credentials({{{prefix!r}: None}})).readonly_session('main').store\n"
        "    ds = xr.open_zarr(ds, group='t', consolidated=False)"
    )
    out = _without_the_codec(opener, tmp_path)
    assert out.startswith("refused:") and "c3dxr" in out, out


def test_a_bad_file_is_skipped_and_named(study, tmp_path) -> None:
    folder = tmp_path / "with-a-bad-one"
    folder.mkdir()
    (folder / "good.c3d").symlink_to(study / "generated" / "static.c3d")
    (folder / "bad.c3d").write_bytes(b"\x02\x50" + bytes(100))  # a header, cut short
    with pytest.raises(c3dxr.C3DError, match="bad.c3d"):
        study_references(folder)
    refs = study_references(folder, on_error="skip")
    root = json.loads(refs["refs"][".zattrs"])
    assert root["c3dxr_trials"] == ["good"]
    assert list(root["c3dxr_skipped"]) == [str(folder / "bad.c3d")]
    assert root["c3dxr_skipped"][str(folder / "bad.c3d")].startswith("C3DError: ")


def test_a_store_writes_back_the_same_c3d_file(study, references, tmp_path) -> None:
    """c3dxr.to_c3d of a store's Dataset writes the bytes that to_c3d of open_dataset's Dataset
    does once its link to the file is dropped: the attributes, plain lists in the store, still
    carry every parameter.  (With the link, ``encoding["c3d_source_path"]``, the writer keeps the
    file's own float words where several decode to the same value: a store has no such link.)"""
    for name, path in _trials(study).items():
        store = xr.open_zarr("reference://", storage_options={"fo": references}, group=name)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", c3dxr.C3DWarning)
            c3dxr.to_c3d(store, tmp_path / "from-store.c3d", overwrite=True)
            c3dxr.to_c3d(_quiet_open(path).load().drop_encoding(), tmp_path / "from-file.c3d", overwrite=True)
        assert (tmp_path / "from-store.c3d").read_bytes() == (tmp_path / "from-file.c3d").read_bytes(), name


def _icechunk_repository(folder: Path, at: Path, chunk_bytes: int = CHUNK_BYTES):
    """A repository at ``at`` holding the study ``folder`` as virtual references, committed,
    opened again for reading (the repository and the names written)."""
    icechunk = pytest.importorskip("icechunk", reason="Icechunk (the virtual extra)")
    from c3dxr.virtual import study_to_icechunk

    folder = folder.resolve()
    prefix = f"file://{folder.as_posix()}/"
    config = icechunk.RepositoryConfig.default()
    config.set_virtual_chunk_container(
        icechunk.VirtualChunkContainer(prefix, icechunk.local_filesystem_store(str(folder)))
    )
    credentials = icechunk.containers_credentials({prefix: None})
    storage = icechunk.local_filesystem_storage(str(at))
    repo = icechunk.Repository.create(storage, config, authorize_virtual_chunk_access=credentials)
    session = repo.writable_session("main")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", c3dxr.C3DWarning)
        names = study_to_icechunk(folder, session.store, chunk_bytes=chunk_bytes)
    session.commit("the study, as virtual references")
    return icechunk.Repository.open(storage, authorize_virtual_chunk_access=credentials), names


def test_icechunk_refuses_a_file_modified_after_writing(tmp_path) -> None:
    folder = tmp_path / "trials"
    folder.mkdir()
    (folder / "t.c3d").write_bytes(c3d_bytes(np.zeros((20, 2, 3))))
    repo, _ = _icechunk_repository(folder, tmp_path / "repo")
    np.testing.assert_array_equal(xr.open_zarr(repo.readonly_session("main").store, group="t").points.values, 0)
    later = time.time() + 100
    os.utime(folder / "t.c3d", (later, later))  # as if rewritten after the repository was
    with pytest.raises(Exception, match="checksum"):
        xr.open_zarr(repo.readonly_session("main").store, group="t").points.load()


def test_icechunk_repository_of_a_folder(study, tmp_path) -> None:
    repo, names = _icechunk_repository(study, tmp_path / "repo")
    assert names == list(_trials(study))
    store = repo.readonly_session("main").store
    for name, path in _trials(study).items():
        opened = xr.open_zarr(store, group=name, consolidated=False)
        assert_same_as_open_dataset(opened, _quiet_open(path))
        for variable in opened.variables:  # the codec is in every array that references the file
            codecs = [c.to_dict()["name"] for c in zarr.open_array(store, path=f"{name}/{variable}").metadata.codecs]
            referenced = variable in opened.data_vars or variable in ("frame", "time")
            assert codecs == (["bytes", "c3dxr"] if referenced else ["bytes"]), (name, variable)


@pytest.mark.filterwarnings(UNSTABLE_STRINGS)
def test_virtualizarr_parser(study, tmp_path) -> None:
    """open_virtual_dataset with C3DParser: its ManifestStore opens with xr.open_zarr to the
    file's values; VirtualiZarr's own kerchunk writer (zarr format 2) keeps the codec (a
    bytes-to-bytes codec, which its conversion keeps: it drops array-to-bytes ones)."""
    virtualizarr = pytest.importorskip("virtualizarr", reason="VirtualiZarr (the virtual extra)")
    obstore = pytest.importorskip("obstore.store", reason="obstore (VirtualiZarr's object stores)")
    from obspec_utils.registry import ObjectStoreRegistry

    from c3dxr.virtual import C3DParser

    registry = ObjectStoreRegistry({"file://": obstore.LocalStore()})
    for name in ("subject1/Eb015pi", "subject1/C3DRotationExample", "generated/walk one"):
        path = _trials(study)[name].resolve()
        url = f"file://{path.as_posix()}"
        direct = _quiet_open(path)
        parser = C3DParser(chunk_bytes=CHUNK_BYTES, errors="ignore")
        assert_same_as_open_dataset(xr.open_zarr(parser(url, registry), consolidated=False, zarr_format=3), direct)
        vds = virtualizarr.open_virtual_dataset(url, parser=parser, registry=registry)
        assert vds.points.data.metadata.codecs[-1].to_dict()["name"] == "c3dxr"
        refs = vds.vz.to_kerchunk(format="dict")
        assert json.loads(refs["refs"]["points/.zarray"])["filters"][0]["id"] == "c3dxr"
        # VirtualiZarr writes zarr v3's fill values into format 2, where xarray takes them as
        # masks (a camera mask of 0 as missing, the masks then float): read with masking off
        back = xr.open_zarr("reference://", storage_options={"fo": refs}, consolidated=False, mask_and_scale=False)
        for variable in ("points", "residuals", "camera_masks", "analogs"):
            assert back[variable].values.tobytes() == direct[variable].values.tobytes(), (name, variable)
    (tmp_path / "not.c3d").write_bytes(b"hello world" * 10)
    with pytest.raises(c3dxr.C3DError, match="not the C3D key 0x50"):
        C3DParser()(f"file://{(tmp_path / 'not.c3d').as_posix()}", registry)
    with pytest.raises(FileNotFoundError, match="no such file"):
        C3DParser()(f"file://{(tmp_path / 'missing.c3d').as_posix()}", registry)


def test_attributes_are_plain_json(study, references) -> None:
    """The Dataset's attributes, parameters included, are JSON values in the references (no
    numpy types that a reference tool would turn into strings), and the parameter layout is
    the one open_dataset gives."""
    attrs = json.loads(references["refs"]["subject1/Eb015pi/.zattrs"])
    assert attrs["POINT:RATE"] == 50.0 and attrs["c3d_processor"] == "intel"
    assert isinstance(attrs["ANALOG:SCALE"], list) and all(isinstance(v, float) for v in attrs["ANALOG:SCALE"])
    with c3dxr.open_dataset(study / "subject1" / "Eb015pi.c3d") as direct:
        assert attrs["c3d_parameters"] == direct.attrs["c3d_parameters"]


def test_references_of_a_bucket(tmp_path) -> None:
    """Trials in an S3 bucket (moto's server on 127.0.0.1): the references name their s3:// URLs
    and open, with the bucket's options, to the values of the files."""
    pytest.importorskip("s3fs", reason="s3fs (the remote extra)")
    pytest.importorskip("moto", reason="moto's S3 server")
    import fsspec

    from tests.support.servers import s3_server

    rng = np.random.default_rng(2)
    files = {
        "a": c3d_bytes(rng.normal(0, 100, (120, 3, 3)), analogs=rng.normal(0, 1, (120, 2, 2)), storage="int"),
        "b": c3d_bytes(rng.normal(0, 100, (80, 5, 3)), processor="dec"),
    }
    with s3_server() as (options, _):
        fs = fsspec.filesystem("s3", **options)
        fs.mkdir("lab")
        for name, data in files.items():
            fs.pipe(f"lab/trials/{name}.c3d", data)
            (tmp_path / f"{name}.c3d").write_bytes(data)
        refs = study_references([f"s3://lab/trials/{name}.c3d" for name in files], storage_options=options)
        assert refs["refs"]["a/points/0.0.0"][0] == "s3://lab/trials/a.c3d"
        # zarr 3 reads the reference file system asynchronously, and fsspec wants its target
        # filesystem to be asynchronous too
        bucket = {**{k: v for k, v in options.items() if k != "skip_instance_cache"}, "asynchronous": True}
        remote = {"fo": refs, "remote_protocol": "s3", "remote_options": bucket}
        for name in files:
            store = xr.open_zarr("reference://", storage_options=remote, group=name)
            assert_same_as_open_dataset(store, c3dxr.open_dataset(tmp_path / f"{name}.c3d"))
