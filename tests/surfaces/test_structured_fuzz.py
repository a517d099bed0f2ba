"""Structure-aware fuzzing: files whose parameter section is built to be hostile, end to end.

Where ``tests/records/test_fuzz.py`` flips bytes, the cases here are well-formed files whose
records carry chosen values: hostile dimensions (empty strings by the billion, counts stored
as 255 x 255 arrays), counts (int 65535, float 3e8, inf, NaN), rates (0, inf, NaN, 1e-30,
text), block pointers (0, into the parameters, past the end), labels (thousands of repeats,
blanks, invalid UTF-8) and repeated parameter names, and processor mismatches (the processor
byte of another processor than the data).  A seeded generator draws one to three of them per
case, on one of a few small seed files.

Each case runs in a forked child under ``resource.setrlimit`` caps (address space, CPU
seconds; the parent kills a child past its wall-clock limit) and goes through
``open_dataset`` under each ``errors=`` policy, the lazy path (a strided selection before
the whole load), ``to_c3d`` of what was read and a re-read (its data must equal what was
read), and the command line (``info``, ``validate``, ``convert``).  A case passes when every
step ends in a Dataset, a ``C3DError`` (reading only: a Dataset c3dxr read must write back),
or one ``c3dxr: error:`` line with a non-zero exit; a child killed by a signal or a cap, any
other exception, a data mismatch, or a peak of resident memory (above what the child had when
it started) over ``MEMORY_BASE + MEMORY_PER_BYTE * file size`` fail it.  The test prints its report: cases,
outcomes, the largest peak of resident memory and the size of its file.
"""

from __future__ import annotations

import contextlib
import io
import json
import multiprocessing
import os
import random
import resource
import traceback
import warnings
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from c3dxr._records.header import BLOCK, decode_header, encode_header
from c3dxr._records.parameter import CHAR, INT, Group, Parameter, decode_parameters, encode_parameters
from c3dxr._records.processor import PROCESSORS
from tests.support.synthetic import c3d_bytes, char_parameter, parameter, patch_header

# seeded cases (plus the named ones); 1 to 3 s each (3 opens, 2 writes, 3 CLI runs).  More for a
# longer search: C3DXR_FUZZ_CASES=600 pytest tests/surfaces/test_structured_fuzz.py -s
CASES = int(os.environ.get("C3DXR_FUZZ_CASES", "60"))
SEED = "c3dxr-structured-fuzz"
MEMORY_BASE = 96 * 2**20  # bytes: labels and per-channel arrays of up to 65535 items, a write's buffers
MEMORY_PER_BYTE = 40  # decoded frames are a small multiple of the stored bytes
ADDRESS_SPACE = 3 * 2**30  # bytes of address space a child may add to what it inherits
CPU_SECONDS = 20  # per case, all threads together
WALL_SECONDS = 60

pytestmark = pytest.mark.skipif(
    "fork" not in multiprocessing.get_all_start_methods() or not Path("/proc/self/status").is_file(),
    reason="the cases run in forked children, measured in /proc",
)


# -- seed files and their records --------------------------------------------------------------


def _seeds() -> dict[str, bytes]:
    rng = np.random.default_rng(12)
    xyz = rng.uniform(-500, 500, (12, 3, 3))
    analogs = rng.uniform(-1, 1, (12, 2, 2))
    rotations = {"ROTATION:USED": 1, "ROTATION:DATA_START": 0, "ROTATION:RATIO": 1}
    return {
        "intel-float": c3d_bytes(xyz, analogs=analogs, analog_scale=[0.01, 0.02]),
        "dec-int": c3d_bytes(xyz, analogs=analogs, processor="dec", storage="int", analog_scale=[0.001] * 2),
        "mips-int": c3d_bytes(xyz, processor="mips", storage="int"),
        "with-rotation-group": c3d_bytes(xyz, extra=rotations),
    }


SEEDS = _seeds()


def _processor(data: bytes) -> str:
    return {84: "intel", 85: "dec", 86: "mips"}[data[(data[0] - 1) * BLOCK + 3]]


def _split(data: bytes) -> tuple[str, list[Group | Parameter], bytes]:
    """(processor, records, data section bytes) of a seed."""
    proc = _processor(data)
    header = decode_header(data[:BLOCK], PROCESSORS[proc])
    params = data[BLOCK : (header.data_start - 1) * BLOCK]
    section = decode_parameters(params, PROCESSORS[proc], errors="ignore")
    return proc, section.records, data[(header.data_start - 1) * BLOCK :]


def _build(data: bytes, records: list[Group | Parameter], body: bytes, *, processor: str | None = None) -> bytes:
    """The seed's header and data with these records as its parameter section, POINT:DATA_START
    and header word 9 following the section's new size (unless a case set DATA_START itself)."""
    proc = _processor(data)
    section = decode_parameters(data[BLOCK:], PROCESSORS[proc], errors="ignore")
    section.records = records
    encoded = encode_parameters(section, PROCESSORS[proc])
    start = 2 + len(encoded) // BLOCK
    header = replace(decode_header(data[:BLOCK], PROCESSORS[proc]), data_start=start)
    point_group = next((r.id for r in records if isinstance(r, Group) and r.name == "POINT"), None)
    for r in records:
        if isinstance(r, Parameter) and r.group_id == point_group and r.name == "DATA_START" and r.type == INT:
            if int(np.ravel(r.value)[0]) == 0:
                r.value = np.full(r.dims, start, np.int16)
    encoded = encode_parameters(section, PROCESSORS[proc])
    if processor is not None:  # a processor byte that is not the data's
        encoded = encoded[:3] + bytes([{"intel": 84, "dec": 85, "mips": 86}[processor]]) + encoded[4:]
    return encode_header(header, PROCESSORS[proc]) + encoded + body


def _set(records: list[Group | Parameter], key: str, new: Parameter | None) -> None:
    group_name, name = key.split(":")
    group = next((r for r in records if isinstance(r, Group) and r.name == group_name), None)
    if group is None:
        group = Group(max(r.id for r in records if isinstance(r, Group)) + 1, group_name)
        records.append(group)
    at = next(
        (i for i, r in enumerate(records) if isinstance(r, Parameter) and r.group_id == group.id and r.name == name),
        None,
    )
    if new is not None:
        new = replace(new, group_id=group.id, name=name)
    if at is None and new is not None:
        records.append(new)
    elif at is not None:
        if new is None:
            del records[at]
        else:
            records[at] = new


# -- generators: each changes the records (or the bytes) of one case -----------------------------

COUNT_KEYS = ["POINT:USED", "ANALOG:USED", "ROTATION:USED", "EVENT:USED", "FORCE_PLATFORM:USED", "POINT:FRAMES"]
RATE_KEYS = ["POINT:RATE", "ANALOG:RATE", "ROTATION:RATE", "ROTATION:RATIO", "ANALOG:GEN_SCALE", "POINT:SCALE"]
POINTER_KEYS = ["POINT:DATA_START", "ROTATION:DATA_START"]
FLOATS = [0.0, -1.0, np.inf, -np.inf, np.nan, 1e-30, 1e30, 3e38, 3e8, 1e6, 65536.0]
INTS = [0, 1, 255, 32767, 65535, 40000]


def hostile_dims(records: list, rng: random.Random) -> str:
    """A char array of empty strings with large other dims, or a count stored as an array."""
    key = rng.choice(["POINT:LABELS", "ANALOG:UNITS", "EVENT:LABELS", "X:EMPTY", *COUNT_KEYS])
    if rng.random() < 0.5:
        dims = (0, *[rng.choice([255, 128, 7]) for _ in range(rng.randint(1, 6))])
        _set(records, key, Parameter(0, "", CHAR, dims, np.empty(0, object)))
    else:
        dims = tuple(rng.choice([0, 1, 255]) for _ in range(rng.randint(1, 3)))
        value = np.full(dims, rng.choice(INTS), np.int64).astype(np.uint16).view(np.int16)
        _set(records, key, Parameter(0, "", INT, dims, value))
    return f"dims {key}"


def hostile_count(records: list, rng: random.Random) -> str:
    key = rng.choice(COUNT_KEYS)
    if rng.random() < 0.5:
        value: Any = np.float32(rng.choice(FLOATS))
    else:
        value = rng.choice(INTS)
    _set(records, key, parameter(0, "", value))
    if key == "ROTATION:USED":
        _set(records, "ROTATION:DATA_START", parameter(0, "", rng.choice([3, 4, 200, 65535])))
    return f"count {key}={value}"


def hostile_rate(records: list, rng: random.Random) -> str:
    key = rng.choice(RATE_KEYS)
    choice = rng.random()
    if choice < 0.2:
        new = char_parameter(0, "", rng.choice(["100", "abc", ""]))
    elif choice < 0.3:
        new = parameter(0, "", np.array([100.0, np.inf], np.float32))
    else:
        new = parameter(0, "", np.float32(rng.choice(FLOATS)))
    _set(records, key, new)
    if key.startswith("ROTATION"):
        _set(records, "ROTATION:USED", parameter(0, "", rng.choice([1, 3])))
        _set(records, "ROTATION:DATA_START", parameter(0, "", rng.choice([5, 60000])))
    return f"rate {key}"


def hostile_pointer(records: list, rng: random.Random) -> str:
    key = rng.choice(POINTER_KEYS)
    value = rng.choice([1, 2, 3, 4, 200, 65535])
    _set(records, key, parameter(0, "", value))
    if key == "ROTATION:DATA_START":
        _set(records, "ROTATION:USED", parameter(0, "", rng.choice([1, 21, 255])))
    return f"pointer {key}={value}"


def hostile_labels(records: list, rng: random.Random) -> str:
    n = rng.choice([300, 3000, 9000])
    kind = rng.choice(["repeat", "blank", "bytes", "long"])
    strings = {"repeat": ["A"] * n, "blank": [""] * n, "bytes": ["\udcff\udcfe"] * 10, "long": ["L" * 255] * 3}[kind]
    key = rng.choice(["POINT:LABELS", "ANALOG:LABELS", "ROTATION:LABELS"])
    if kind == "bytes":  # invalid UTF-8: stored bytes 0xFF 0xFE
        value = np.empty(10, object)
        value[:] = [b"\xff\xfe"] * 10
        _set(records, key, Parameter(0, "", CHAR, (2, 10), value))
    else:
        for k in range(0, len(strings), 255):  # LABELS, LABELS2, …
            name = key if k == 0 else f"{key}{k // 255 + 1}"
            _set(records, name, char_parameter(0, "", strings[k : k + 255] or [" "]))
    if key.startswith("POINT") and rng.random() < 0.5:
        _set(records, "POINT:USED", parameter(0, "", min(len(strings), 65535)))
    return f"labels {key} {kind} x{len(strings)}"


def repeated_names(records: list, rng: random.Random) -> str:
    n = rng.choice([100, 2000])
    group = Group(max(r.id for r in records if isinstance(r, Group)) + 1, "REPEATS")
    records.append(group)
    records += [parameter(group.id, "SAME", rng.choice([1, 2.5])) for _ in range(n)]
    return f"{n} repeated parameter names"


GENERATORS = [hostile_dims, hostile_count, hostile_rate, hostile_pointer, hostile_labels, repeated_names]


def _case(rng: random.Random) -> tuple[str, bytes]:
    seed = rng.choice(sorted(SEEDS))
    data = SEEDS[seed]
    proc, records, body = _split(data)
    done = [gen(records, rng) for gen in rng.sample(GENERATORS, rng.randint(1, 3))]
    mismatch = rng.choice([None] * 5 + ["intel", "dec", "mips"])
    if mismatch and mismatch != proc:
        done.append(f"processor byte {mismatch}")
    try:
        built = _build(data, records, body, processor=mismatch)
    except Exception as exc:  # noqa: BLE001 - a record set the format cannot hold: not a case
        return f"{seed}: {'; '.join(done)} (unbuildable: {type(exc).__name__})", b""
    return f"{seed}: {'; '.join(done)}", built


def _named_cases() -> dict[str, bytes]:
    """The cases of the issue that found these classes, by name."""
    data = SEEDS["intel-float"]
    out = {}
    proc, records, body = _split(data)
    _set(records, "POINT:LABELS", Parameter(0, "", CHAR, (0, 255, 255, 255, 255), np.empty(0, object)))
    out["char dims (0, 255, 255, 255, 255)"] = _build(data, records, body)
    for value in (3e8, 1e6):
        proc, records, body = _split(data)
        _set(records, "ANALOG:USED", parameter(0, "", np.float32(value)))
        out[f"ANALOG:USED float {value:g}"] = _build(data, records, body)
    for extra in (
        {"ROTATION:USED": 255, "ROTATION:RATIO": 255},
        {"ROTATION:USED": 2, "ROTATION:RATE": np.float32(np.inf)},
        {"ROTATION:USED": 2, "ROTATION:DATA_START": 65535},
    ):
        proc, records, body = _split(data)
        for key, value in extra.items():
            _set(records, key, parameter(0, "", value))
        if "ROTATION:DATA_START" not in extra:
            _set(records, "ROTATION:DATA_START", parameter(0, "", 40))
        out[f"rotation {extra}"] = _build(data, records, body)
    proc, records, body = _split(data)
    records = [r for r in records if not (isinstance(r, Parameter) and r.name == "DESCRIPTIONS")]
    _set(records, "POINT:USED", parameter(0, "", 65535))
    for k in range(0, 65535, 255):  # a 67 KB section: LABELS, LABELS2, … LABELS257, all "A"
        _set(records, "POINT:LABELS" + (str(k // 255 + 1) if k else ""), char_parameter(0, "", ["A"] * 255))
    # header word 2 says 65535 points too, so they are read (with no frame: the data cannot hold one)
    out["65535 repeated point labels"] = patch_header(_build(data, records, body), point_count=65535)
    proc, records, body = _split(data)
    group = Group(9, "REPEATS")
    out["4000 repeated parameter names"] = _build(
        data, [*records, group, *[parameter(9, "SAME", 1) for _ in range(4000)]], body
    )
    return out


# -- one case, in a child ------------------------------------------------------------------------


def _cli(argv: list[str]) -> tuple[int, str]:
    from c3dxr.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = main(argv)
    return status, err.getvalue()


def _same_data(a: Any, b: Any) -> bool:
    for name in ("points", "residuals", "camera_masks", "analogs"):
        if not np.array_equal(a[name].values, b[name].values, equal_nan=True):
            return False
    return True


def _memory(field: str) -> int:
    """Bytes of resident memory now (VmRSS) or at the peak (VmHWM) of this process."""
    with open("/proc/self/status") as f:
        line = next(line for line in f if line.startswith(f"{field}:"))
    return int(line.split()[1]) * 1024


def _child(path: str, folder: str, report: Any) -> None:
    """Run one case; send (outcome, detail, peak bytes) back."""
    import c3dxr

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as f:  # pages of address space inherited from the parent
        inherited = int(f.read().split()[0]) * resource.getpagesize()
    limit = inherited + ADDRESS_SPACE
    resource.setrlimit(resource.RLIMIT_AS, (limit if hard == resource.RLIM_INFINITY else min(limit, hard), hard))
    resource.setrlimit(resource.RLIMIT_CPU, (CPU_SECONDS, CPU_SECONDS + 5))
    warnings.simplefilter("ignore")
    outcomes = []
    start = _memory("VmRSS")
    try:
        for errors in ("raise", "ignore", "warn"):
            try:
                ds = c3dxr.open_dataset(path, errors=errors)
            except c3dxr.C3DError:
                outcomes.append(f"{errors}: C3DError")
                continue
            if ds.sizes["frame"] > 2:
                _ = ds.points[::2, :1].values  # the lazy path: a strided selection
                _ = ds.analogs[1:2].values
            ds = ds.load()
            outcomes.append(f"{errors}: Dataset")
            if errors == "warn":
                out = os.path.join(folder, "back.c3d")
                c3dxr.to_c3d(ds, out, overwrite=True)
                back = c3dxr.open_dataset(out, errors="ignore").load()
                if not _same_data(ds, back):
                    raise AssertionError("the file written from the Dataset reads back other data")
                outcomes.append("written back")
        for argv in (["info", path], ["validate", path], ["convert", path, "-o", os.path.join(folder, "x.c3d")]):
            status, err = _cli([*argv, "--overwrite"] if argv[0] == "convert" else argv)
            errors_said = [line for line in err.splitlines() if line.startswith("c3dxr: error:")]
            if "Traceback" in err or (status != 0) != bool(errors_said) and argv[0] != "validate":
                raise AssertionError(f"c3dxr {argv[0]}: status {status}, stderr {err[-300:]!r}")
            if any("unexpected" in line for line in errors_said):
                raise AssertionError(f"c3dxr {argv[0]}: {errors_said[0]}")
        report.send(("ok", ", ".join(outcomes), _memory("VmHWM") - start))
    except BaseException as exc:  # noqa: BLE001 - the finding
        peak = _memory("VmHWM") - start
        detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        report.send(("fail", f"{', '.join(outcomes)} -> {detail[-500:]}", peak))


def _run(label: str, data: bytes, folder: Path) -> tuple[str, str, int]:
    path = folder / "case.c3d"
    path.write_bytes(data)
    context = multiprocessing.get_context("fork")
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_child, args=(str(path), str(folder), send))
    child.start()
    send.close()
    result = None
    with contextlib.suppress(EOFError):  # EOF: the child died without a word (a signal, a cap)
        result = receive.recv() if receive.poll(WALL_SECONDS) else None
    child.join(5)
    if child.is_alive():
        child.kill()
        child.join()
    if result is None:
        return "fail", f"killed or past {WALL_SECONDS} s (exit code {child.exitcode})", 0
    return result


def test_structured_fuzz(tmp_path: Path) -> None:
    rng = random.Random(SEED)
    cases = dict(_named_cases())
    while len(cases) < CASES + len(_named_cases()):
        label, data = _case(rng)
        if data and label not in cases:
            cases[label] = data
    outcomes: Counter[str] = Counter()
    failures, largest = [], (0, 1, "")
    for label, data in cases.items():
        status, detail, peak = _run(label, data, tmp_path)
        outcomes[detail if status == "ok" else "FAILED"] += 1
        limit = MEMORY_BASE + MEMORY_PER_BYTE * len(data)
        if status != "ok":
            failures.append(f"{label} ({len(data)} bytes): {detail}")
        elif peak > limit:
            failures.append(f"{label} ({len(data)} bytes): allocated {peak} bytes at peak, more than {limit}")
        if peak > largest[0]:
            largest = (peak, len(data), label)
    report = {
        "cases": len(cases),
        "outcomes": dict(outcomes.most_common()),
        "largest peak of resident memory": f"{largest[0] / 2**20:.1f} MiB for a {largest[1]} byte file ({largest[2]})",
        "failures": len(failures),
    }
    print(json.dumps(report, indent=1))
    assert not failures, "\n".join(failures[:20])
