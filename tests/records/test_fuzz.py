"""Fuzzed inputs (docs/internals.md §6): malformed bytes give a Dataset or a ``C3DError``, never another
exception, a hang or a huge allocation.

Seed files are a few small synthetic files (so the module runs without the corpus) and a few
small corpus files of every processor type.  Each case is one seeded mutation of one seed:

- ``flip``: random bytes of the header, the parameter section or the data section replaced;
- ``truncate``: the file cut at a random offset (and at the section boundaries);
- ``insert`` / ``delete``: a few bytes inserted or removed somewhere;
- ``poke``: one element of a numeric parameter set to an extreme (0xFFFF, 0x8000, inf, NaN…);
- ``hostile``: a value chosen to hurt: 2**31 frames by POINT:LONG_FRAMES or the TRIAL fields
  in a 10 KB file, infinite or NaN rates, counts of 65535, record offsets of 0xFFFF,
  DATA_START past the end of the file, a parameter section of 255 blocks, 70 or 255**7
  dimensions, …

Every case is opened with ``c3dxr.open_dataset`` from a temporary file under each ``errors=``
policy.  A case fails on any exception other than ``C3DError``, on a Dataset whose variables
do not fit its dimensions, on a numpy warning (overflow, invalid value: findings too), on more
than ``TIME_LIMIT`` seconds, or when the Python/numpy allocations (tracemalloc, which numpy
reports to) peak above ``MEMORY_BASE + MEMORY_PER_BYTE * file size``.  The lazy variables are
loaded, so the frames are decoded too.
"""

from __future__ import annotations

import random
import signal
import struct
import tracemalloc
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import c3dxr
from tests.support.corpus import CORPUS, corpus_rows
from tests.support.synthetic import c3d_bytes, patch_header

CASES_PER_SEED = 24  # random mutations of each seed (plus the hostile cases)
TIME_LIMIT = 10  # seconds for one case under one policy
MEMORY_BASE = 64 * 2**20  # bytes: labels, per-channel arrays and the like of up to 65535 items (~33 MB)
MEMORY_PER_BYTE = 40  # decoded frames are a small multiple of the stored bytes
POLICIES = ("warn", "ignore", "raise")

CORPUS_SEEDS = [
    "btk/others/MyCube.c3d",  # Intel float, 1 frame
    "anybody/AnyMocapTests/type2a.c3d",  # Intel float, analog only
    "c3d.org/sample27/kyowadengyo.c3d",  # DEC int, header and POINT:USED disagree
    "btk/others/Analysis.c3d",  # DEC float
    "c3d.org/sample06/MACsample.c3d",  # MIPS int
    "btk/others/badParameterOffset.c3d",  # a wrong parameter offset
]


def _synthetic_seeds() -> dict[str, bytes]:
    rng = np.random.default_rng(0)
    xyz = rng.uniform(-1000, 1000, (30, 4, 3))
    xyz[3, 1] = np.nan
    analogs = rng.uniform(-1, 1, (30, 2, 3))
    events = {
        "EVENT:USED": 2,
        "EVENT:TIMES": np.array([[0.0, 0.05], [0.0, 0.15]], np.float32),
        "EVENT:LABELS": ["Foot Strike", "Foot Off"],
        "EVENT:CONTEXTS": ["Left", "Right"],
    }
    return {
        "intel-float": c3d_bytes(xyz, analogs=analogs, analog_scale=[0.01, 0.02, 0.03], extra=events),
        "dec-int": c3d_bytes(xyz, analogs=analogs, processor="dec", storage="int", analog_scale=[0.001] * 3),
        "mips-int-unsigned": c3d_bytes(
            xyz,
            analogs=analogs + 1,
            processor="mips",
            storage="int",
            analog_scale=[0.001] * 3,
            analog_offset=[32768] * 3,
            unsigned=True,
        ),
        "analog-only": c3d_bytes(np.zeros((50, 0, 3)), analogs=rng.uniform(-1, 1, (50, 4, 2))),
    }


SYNTHETIC = _synthetic_seeds()


def _seed(name: str) -> bytes:
    if name in SYNTHETIC:
        return SYNTHETIC[name]
    if not any(row["file"] == name for row in corpus_rows()):
        pytest.skip(f"corpus file {name} not available")
    return (CORPUS / name).read_bytes()


# -- mutations -------------------------------------------------------------------------------


def _sections(data: bytes) -> tuple[int, int]:
    """(parameter offset, data offset) as the header claims them, clamped to the file."""
    parameter = min(max(data[0] - 1, 1) * 512, len(data)) if data else 0
    endian = ">" if len(data) > parameter + 3 and data[parameter + 3] == 86 else "<"
    block = struct.unpack(endian + "H", data[16:18])[0] if len(data) >= 18 else 0
    return parameter, min(max((block - 1) * 512, parameter), len(data))


def _flip(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    parameter, start = _sections(data)
    region = rng.choice(["header", "parameters", "data"])
    low, high = {"header": (0, min(512, len(data))), "parameters": (parameter, start), "data": (start, len(data))}[
        region
    ]
    if high <= low:
        low, high = 0, len(data)
    out = bytearray(data)
    positions = [rng.randrange(low, high) for _ in range(rng.randint(1, 8))]
    for pos in positions:
        out[pos] = rng.randrange(256)
    return f"flip {region} at {positions}", bytes(out)


def _truncate(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    parameter, start = _sections(data)
    at = rng.choice(
        [rng.randrange(len(data)), 1, 2, 511, 512, 513, parameter + 3, parameter + 5, start, start + 1, len(data) - 1]
    )
    return f"truncate at {at}", data[: max(at, 0)]


def _insert(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    pos, count = rng.randrange(len(data)), rng.randint(1, 16)
    return f"insert {count} bytes at {pos}", data[:pos] + bytes(rng.randrange(256) for _ in range(count)) + data[pos:]


def _delete(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    pos, count = rng.randrange(len(data)), rng.randint(1, 16)
    return f"delete {count} bytes at {pos}", data[:pos] + data[pos + count :]


def _records(data: bytes) -> Iterator[tuple[int, int]]:
    """(start, offset field position) of each parameter record, walked by hand (docs/format.md §5)."""
    parameter, _ = _sections(data)
    endian = ">" if len(data) > parameter + 3 and data[parameter + 3] == 86 else "<"
    pos = parameter + 4
    while pos + 4 <= len(data) and data[pos] != 0:
        field = pos + 2 + abs(struct.unpack("b", data[pos : pos + 1])[0])
        if field + 2 > len(data):
            return
        yield pos, field
        offset = struct.unpack(endian + "H", data[field : field + 2])[0]
        if offset == 0:
            return
        pos = field + offset


EXTREMES = {  # stored values that hurt, by parameter type: int16 words, then float32 (Intel)
    2: [b"\xff\xff", b"\x00\x80", b"\xff\x7f", b"\x00\x00"],
    4: [struct.pack("<f", v) for v in (0.0, -1.0, np.inf, -np.inf, np.nan, 3e38, 1e-45, 2**31)],
}


def _poke(data: bytes, rng: random.Random) -> tuple[str, bytes]:
    """One element of a numeric parameter set to an extreme value (counts of 65535, inf, NaN…)."""
    numeric = []
    for start, field in _records(data):
        if data[start + 1] < 128 and field + 5 <= len(data):  # group id > 0: a parameter
            type_, ndims = struct.unpack("bB", data[field + 2 : field + 4])
            count = int(np.prod(list(data[field + 4 : field + 4 + ndims]), dtype=np.int64))
            if type_ in EXTREMES and count:
                numeric.append((field + 4 + ndims, type_, count))
    if not numeric:
        return _flip(data, rng)
    value_pos, type_, count = rng.choice(numeric)
    at = value_pos + type_ * rng.randrange(count)
    value = rng.choice(EXTREMES[type_])
    return f"poke {value.hex()} at {at}", data[:at] + value + data[at + len(value) :]


def _patch_value(data: bytes, name: bytes, value: bytes) -> bytes:
    """The file with the first element of every parameter called ``name`` overwritten."""
    out = bytearray(data)
    for start, field in _records(data):
        if data[start + 2 : field] == name:
            at = field + 4 + data[field + 3]  # past the offset, type, rank and dimension bytes
            out[at : at + len(value)] = value
    return bytes(out)


def _hostile_cases() -> dict[str, bytes]:
    """Named files with values chosen to make a reader allocate, loop or overflow."""
    small = np.random.default_rng(1).uniform(-100, 100, (20, 2, 3))  # 20 frames: a 2.5 KB file
    one = np.zeros((1, 1, 3))
    cases = {
        "LONG_FRAMES 2**31": {"POINT:FRAMES": 65535, "POINT:LONG_FRAMES": np.float32(2**31)},
        "LONG_FRAMES inf": {"POINT:FRAMES": 65535, "POINT:LONG_FRAMES": np.float32(np.inf)},
        "LONG_FRAMES nan": {"POINT:FRAMES": 65535, "POINT:LONG_FRAMES": np.float32(np.nan)},
        "LONG_FRAMES 100": {"POINT:FRAMES": 65535, "POINT:LONG_FRAMES": np.float32(100)},
        "TRIAL end 2**31": {"POINT:FRAMES": 65535, "POINT:LONG_FRAMES": None, "TRIAL:ACTUAL_END_FIELD": [0, 32768]},
        "TRIAL start 2**32-1": {"TRIAL:ACTUAL_START_FIELD": [65535, 65535], "TRIAL:ACTUAL_END_FIELD": [65535, 65535]},
        "FRAMES float 1e30": {"POINT:FRAMES": np.float32(1e30)},
        "FRAMES float inf": {"POINT:FRAMES": np.float32(np.inf)},
        "POINT:USED 65535": {"POINT:USED": 65535},
        "ANALOG:USED 65535": {"ANALOG:USED": 65535},
        "rates inf": {"POINT:RATE": np.float32(np.inf), "ANALOG:RATE": np.float32(np.inf)},
        "ANALOG:RATE 1e30": {"ANALOG:RATE": np.float32(1e30)},
        "POINT:RATE tiny": {"POINT:RATE": np.float32(1e-30), "ANALOG:RATE": np.float32(1e30)},
        "rates nan": {"POINT:RATE": np.float32(np.nan), "ANALOG:RATE": np.float32(np.nan)},
        "POINT:SCALE nan": {"POINT:SCALE": np.float32(np.nan)},
        "POINT:SCALE inf": {"POINT:SCALE": np.float32(-np.inf)},
        "GEN_SCALE inf": {"ANALOG:GEN_SCALE": np.float32(np.inf)},
        "EVENT:USED 65535": {"EVENT:USED": 65535, "EVENT:TIMES": np.zeros((2, 3), np.float32)},
        "EVENT:TIMES inf": {"EVENT:USED": 1, "EVENT:TIMES": np.array([np.inf, np.nan], np.float32)},
        "huge char dims": {"POINT:LABELS": ["A" * 255] * 255},
    }
    out = {name: c3d_bytes(small, extra=extra) for name, extra in cases.items()}
    base = c3d_bytes(small)
    out["header 2**31 frames in 10 KB"] = patch_header(
        c3d_bytes(one, extra={"POINT:FRAMES": 65535, "POINT:LONG_FRAMES": np.float32(2**31)}) + bytes(9 * 1024),
        first_frame=1,
        last_frame=65535,
    )
    out["header word 9 = 65535"] = patch_header(base, data_start=65535)
    out["POINT:DATA_START 65535"] = _patch_value(base, b"DATA_START", b"\xff\xff")
    out["POINT:DATA_START 0"] = _patch_value(base, b"DATA_START", b"\x00\x00")
    out["header and POINT:DATA_START past EOF"] = patch_header(out["POINT:DATA_START 65535"], data_start=65535)
    out["header and POINT:DATA_START in the parameters"] = patch_header(
        _patch_value(base, b"DATA_START", b"\x02\x00"), data_start=2
    )
    out["header word 10 = 65535, no ANALOG:RATE"] = patch_header(
        c3d_bytes(small, analogs=np.zeros((20, 1, 1)), extra={"ANALOG:RATE": None}), analog_per_frame=65535
    )
    out["header counts 65535, no POINT:USED"] = patch_header(
        c3d_bytes(small, extra={"POINT:USED": None, "ANALOG:USED": None}),
        point_count=65535,
        analog_count=65535,
        analog_per_frame=1,
    )
    out["header parameter block 255"] = bytes([255]) + base[1:]
    out["parameter section of 255 blocks"] = base[:514] + bytes([255]) + base[515:]
    out["header event count 32767"] = patch_header(base, event_count=32767)
    out["header event count -5"] = patch_header(base, event_count=-5)
    out["processor byte 0"] = base[:515] + b"\x00" + base[516:]
    _, used = next(r for r in _records(base) if base[r[0] + 2 : r[1]] == b"USED")  # POINT:USED
    out["parameter of 70 dimensions"] = base[: used + 3] + bytes([70]) + base[used + 4 :]
    out["parameter of 255**7 elements"] = base[: used + 3] + bytes([7] + [255] * 7) + base[used + 11 :]
    for k, (_, field) in enumerate(_records(base)):
        if k % 4 == 0:  # every fourth record's offset to 0xFFFF
            out[f"record offset 0xFFFF at byte {field}"] = base[:field] + b"\xff\xff" + base[field + 2 :]
    return out


HOSTILE = _hostile_cases()
MUTATIONS: list[Callable[[bytes, random.Random], tuple[str, bytes]]] = [
    _flip,
    _flip,
    _truncate,
    _insert,
    _delete,
    _poke,
    _poke,
]


# -- the check -------------------------------------------------------------------------------


def _check_dataset(ds: xr.Dataset) -> None:
    n_frames, n_points = ds.sizes["frame"], ds.sizes["point"]
    n_sub, n_channels = ds.sizes["subsample"], ds.sizes["channel"]
    assert ds.points.shape == (n_frames, n_points, 3) and ds.points.dtype == np.float32
    assert ds.residuals.shape == ds.camera_masks.shape == (n_frames, n_points)
    assert ds.analogs.shape == (n_frames, n_sub, n_channels)
    assert ds.camera_masks.dtype == np.uint8
    assert np.all(np.diff(ds.frame.values) == 1)


def _timeout(signum: int, frame: object) -> None:
    raise TimeoutError(f"a case took more than {TIME_LIMIT} s")


def _run(tmp_path: Path, label: str, data: bytes) -> None:
    path = tmp_path / "fuzzed.c3d"
    path.write_bytes(data)
    limit = MEMORY_BASE + MEMORY_PER_BYTE * len(data)
    for errors in POLICIES:
        where = f"{label} ({len(data)} bytes), errors={errors!r}"
        previous = signal.signal(signal.SIGALRM, _timeout)
        signal.alarm(TIME_LIMIT)
        tracemalloc.start()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # numpy overflow/invalid warnings are findings too
                warnings.simplefilter("ignore", c3dxr.C3DWarning)
                ds = c3dxr.open_dataset(path, errors=errors).load()  # decode the (lazy) frames too
            _check_dataset(ds)
        except c3dxr.C3DError:
            pass
        except Exception as exc:  # noqa: BLE001 - the finding is the exception itself
            raise AssertionError(f"{where}: {type(exc).__name__}: {exc}") from exc
        finally:
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)
        assert peak <= limit, f"{where}: allocated {peak} bytes at peak, more than {limit}"


SEEDS = [*SYNTHETIC, *CORPUS_SEEDS]


@pytest.mark.parametrize("seed_name", SEEDS)
def test_random_mutations(tmp_path: Path, seed_name: str) -> None:
    data = _seed(seed_name)
    rng = random.Random(f"c3dxr-fuzz-{seed_name}")  # seeded: every run tries the same cases
    for k in range(CASES_PER_SEED):
        description, mutated = rng.choice(MUTATIONS)(data, rng)
        _run(tmp_path, f"{seed_name} case {k}: {description}", mutated)


@pytest.mark.parametrize("name", list(HOSTILE))
def test_hostile_values(tmp_path: Path, name: str) -> None:
    _run(tmp_path, name, HOSTILE[name])


def test_unmodified_seeds_open(tmp_path: Path) -> None:
    # The synthetic seeds are well formed: they open without a single quirk.
    for name, data in SYNTHETIC.items():
        path = tmp_path / f"{name}.c3d"
        path.write_bytes(data)
        _check_dataset(c3dxr.open_dataset(path, errors="raise"))
