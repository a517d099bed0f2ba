"""The ``c3dxr`` command line: info, params, convert, validate and view C3D files; doctor.

Data goes to stdout, messages to stderr.  A user's mistake (a missing file, a malformed C3D
file, an existing output without ``--overwrite``, an unknown format) ends with a one-line
``c3dxr: error: …`` on stderr and exit status 1 (2 for a wrong command line), no traceback;
so does any other failure (named as unexpected).

Surface layer; imports any layer below it.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
import xarray as xr

from . import __version__
from ._model.layout import attribute_strings
from ._records.parameter import CHAR, TYPE_NAMES, Group, Parameter
from ._records.reader import C3DFile
from ._records.source import is_url
from .analysis.resample import analog_rate, point_rate
from .analysis.table import to_dataframe
from .api import open_dataset, to_c3d, to_netcdf
from .error import C3DError, C3DWarning
from .extras import installed, require
from .opensim.transform import METRES, ROTATIONS

OPENSIM_FORMATS = ("trc", "mot", "sto")  # written by c3dxr.opensim (see the OpenSim block below)
FORMATS = ("nc", "zarr", "csv", "parquet", "c3d", *OPENSIM_FORMATS)
LARGE_FILE = 64 << 20  # bytes from which a single conversion reports its progress
REQUIRES = {"zarr": "zarr", "parquet": "parquet"}  # the extra (c3dxr/extras.py) a format needs
SHOWN_LABELS = 8  # labels listed by `info` before "…"
VALUE_WIDTH = 40  # characters of a parameter value shown by `params`


Input = Path | str  # a FILE argument: a local path, or a URL (fsspec reads it; c3dxr[remote])


def _input(text: str) -> Input:
    """A FILE argument: a URL kept as text, anything else a local path."""
    return text if is_url(text) else Path(text)


def _stem(source: Input) -> str:
    """The file name without its extension (of a chained URL's first part)."""
    return source.stem if isinstance(source, Path) else PurePosixPath(source.split("::", 1)[0]).stem


class CLIError(Exception):
    """A user's mistake: reported on one line, with an exit status."""

    def __init__(self, message: str, status: int = 1) -> None:
        super().__init__(message)
        self.status = status


def _say(message: str) -> None:
    print(message, file=sys.stderr)


def _report_repairs(repairs: list[str]) -> None:
    for message in repairs:
        _say(f"c3dxr: repaired: {message}")


def _named(path: Path, message: str) -> str:
    """The message, starting with the file's name (c3dxr's messages usually do already)."""
    return message if message.startswith(str(path)) else f"{path}: {message}"


def _unnamed(path: Path, message: str) -> str:
    """The message without the leading file name, for lines listed under that file."""
    prefix = f"{path}: "
    return message[len(prefix) :] if message.startswith(prefix) else message


@contextmanager
def _repairs() -> Iterator[list[str]]:
    """Collect the C3DWarning messages raised inside the block (other warnings pass through)."""
    found: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", C3DWarning)
        yield found
    for w in caught:
        if issubclass(w.category, C3DWarning):
            found.append(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _open(path: Input, *, load: bool = False) -> tuple[xr.Dataset, list[str]]:
    """The Dataset of a C3D file (errors="warn") and the repairs made while reading it."""
    if isinstance(path, Path) and not path.is_file():
        raise CLIError(f"{path}: no such file" if not path.exists() else f"{path}: not a file")
    with _repairs() as repairs:
        ds = open_dataset(path, errors="warn")
        if load:
            ds.load()
    return ds, repairs


# -- info -------------------------------------------------------------------------------------


def _rate(ds: xr.Dataset, rate: Callable[[xr.Dataset], float]) -> float | None:
    try:
        return rate(ds)
    except (ValueError, TypeError):  # no rate, or one that is not a number (a CHAR POINT:RATE)
        return None


def _vendor(ds: xr.Dataset) -> dict[str, str]:
    vendor = {
        key.lower(): " ".join(s.strip() for s in attribute_strings(ds.attrs.get(f"MANUFACTURER:{key}")))
        for key in ("COMPANY", "SOFTWARE")
    }
    return {k: v for k, v in vendor.items() if v}


def _labels(ds: xr.Dataset, dim: str) -> list[str]:
    return [str(v) for v in ds[dim].values] if dim in ds.coords else []


def summary(path: Path) -> dict[str, Any]:
    """What `info` says about one file, as JSON-ready values."""
    ds, repairs = _open(path)
    frames = ds["frame"].values
    events = [
        f"{context} {label}".strip()
        for context, label in zip(ds["event_context"].values, ds["event_label"].values, strict=True)
    ]
    return {
        "file": str(path),
        "processor": ds.attrs.get("c3d_processor"),
        "storage": ds.attrs.get("c3d_storage"),
        "frames": {
            "count": int(frames.size),
            "first": int(frames[0]) if frames.size else None,
            "last": int(frames[-1]) if frames.size else None,
        },
        "point_rate": _rate(ds, point_rate),
        "analog_rate": _rate(ds, analog_rate) if ds.sizes["channel"] else None,
        "subsamples": int(ds.sizes["subsample"]),
        "points": _labels(ds, "point"),
        "channels": _labels(ds, "channel"),
        "events": dict(Counter(events)),
        "header_events": [str(label) for label in ds["header_event_label"].values],
        "force_platforms": [int(t) for t in np.atleast_1d(ds.attrs.get("FORCE_PLATFORM:TYPE", []))],
        "rotation_segments": _labels(ds, "segment"),
        "vendor": _vendor(ds),
        "repairs": [_unnamed(path, m) for m in repairs],
    }


def _shown(labels: list[str]) -> str:
    if not labels:
        return "0"
    more = ", …" if len(labels) > SHOWN_LABELS else ""
    return f"{len(labels)} ({', '.join(labels[:SHOWN_LABELS])}{more})"


def _info_lines(s: dict[str, Any]) -> list[str]:
    frames = s["frames"]
    span = f"{frames['count']} ({frames['first']}..{frames['last']})" if frames["count"] else "0"
    analog = f"{s['analog_rate']:g} Hz, {s['subsamples']} subsamples per frame" if s["analog_rate"] else "none"
    events = ", ".join(f"{label or '(unlabelled)'} ×{n}" for label, n in s["events"].items())
    plates = s["force_platforms"]
    lines = [
        f"{s['file']}:",
        f"  processor:        {s['processor']}",
        f"  storage:          {s['storage']}",
        f"  frames:           {span}",
        f"  point rate:       {s['point_rate']:g} Hz" if s["point_rate"] else "  point rate:       unknown",
        f"  analog rate:      {analog}",
        f"  points:           {_shown(s['points'])}",
        f"  channels:         {_shown(s['channels'])}",
        f"  events:           {sum(s['events'].values())}" + (f" ({events})" if events else ""),
        f"  header events:    {_shown(s['header_events'])}",
        f"  force platforms:  {len(plates)}" + (f" (types {', '.join(map(str, plates))})" if plates else ""),
        f"  rotations:        {_shown(s['rotation_segments'])}",
        f"  vendor:           {' / '.join(s['vendor'].values()) or 'unknown'}",
        f"  repairs:          {len(s['repairs'])}",
    ]
    return lines + [f"    - {m}" for m in s["repairs"]]


def _guarded(path: Path, action: Callable[[], None]) -> int:
    """Run the action on one file; a failure is reported on stderr (so the others go on).  Exit status."""
    try:
        action()
    except CLIError as error:  # names what it is about
        _say(f"c3dxr: error: {error}")
        return error.status
    except (C3DError, OSError) as error:
        _say(f"c3dxr: error: {_named(path, str(error))}")
        return 1
    except Exception as error:  # noqa: BLE001 - any failure is one line, never a traceback
        _say(f"c3dxr: error: {_named(path, _unexpected(error))}")
        return 1
    return 0


def _unexpected(error: BaseException) -> str:
    """A failure c3dxr did not foresee (a bug, or memory running out), on one line."""
    text = " ".join(str(error).split())
    return f"{type(error).__name__}{': ' + text if text else ''} (unexpected: please report it)"


def _each(paths: Sequence[Path], action: Callable[[Path], None]) -> int:
    """Run the action on every file, going on past failures.  Exit status."""
    return max((_guarded(path, partial(action, path)) for path in paths), default=0)


def cmd_info(args: argparse.Namespace) -> int:
    summaries: list[dict[str, Any]] = []
    if args.json:
        status = _each(args.files, lambda p: summaries.append(summary(p)))
        print(json.dumps(summaries, indent=2, ensure_ascii=False))
        return status
    return _each(args.files, lambda p: print("\n".join(_info_lines(summary(p)))))


# -- params -----------------------------------------------------------------------------------


def _short(text: str, width: int = VALUE_WIDTH) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 1] + "…"


def _value(p: Parameter) -> str:
    if p.type == CHAR:
        return ", ".join(p.strings())
    return " ".join(f"{x:g}" for x in p.numbers()[:VALUE_WIDTH])


def parameter_rows(c3d: C3DFile, group: str | None = None) -> list[list[str]]:
    """One row per record in file order: group, name, type, dims, value, lock, description."""
    names = {g.id: g.name for g in c3d.parameters.groups()}
    rows = []
    for r in c3d.parameters.records:
        if isinstance(r, Group):
            row = [r.name, "", "group", "", ""]
        else:
            dims = "x".join(map(str, r.dims)) or "scalar"
            row = [names.get(r.group_id, f"#{r.group_id}"), r.name, TYPE_NAMES.get(r.type, str(r.type)), dims]
            row.append(_short(_value(r)))
        if group is None or row[0] == group.upper():
            rows.append([*row, "locked" if r.locked else "", " ".join(r.description.split())])
    return rows


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(cell) for cell in column) for column in zip(header, *rows, strict=True)]
    return ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip() for row in [header, *rows]]


def cmd_params(args: argparse.Namespace) -> int:
    path: Input = args.file
    if isinstance(path, Path) and not path.is_file():
        raise CLIError(f"{path}: no such file")
    with _repairs() as repairs, C3DFile.open(path, errors="warn") as c3d:
        rows = parameter_rows(c3d, args.group)
    _report_repairs(repairs)
    if args.group and not rows:
        raise CLIError(f"{path}: no group {args.group.upper()}")
    print("\n".join(_table(["GROUP", "NAME", "TYPE", "DIMS", "VALUE", "LOCK", "DESCRIPTION"], rows)))
    return 0


# -- convert ----------------------------------------------------------------------------------


def _format_of(out: Path, given: str | None) -> str:
    fmt = given or out.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise CLIError(f"unknown output format {fmt or out.name!r}; use one of {', '.join(FORMATS)}", status=2)
    return fmt


def _outputs(files: Sequence[Path], out: Path, fmt: str | None) -> list[tuple[Path, Path, str]]:
    """(input, output, format) per input: OUT is the output of one input (a zarr store is a
    folder too), else a folder of outputs."""
    if len(files) == 1 and (not out.is_dir() or out.suffix.lower().lstrip(".") in FORMATS):
        return [(files[0], out, _format_of(out, fmt))]
    if fmt is None:
        raise CLIError(f"{out}: a folder of outputs needs --format", status=2)
    if out.exists() and not out.is_dir():
        raise CLIError(f"{out}: exists and is not a folder")
    targets = [(f, out / f"{_stem(f)}.{fmt}", fmt) for f in files]
    twice = [t.name for t, n in Counter(t for _, t, _ in targets).items() if n > 1]
    if twice:
        raise CLIError(f"several inputs would be written to {twice[0]}")
    return targets


def _analog_table(target: Path) -> Path:
    return target.with_name(f"{target.stem}_analogs{target.suffix}")


def _written(target: Path, fmt: str, ds: xr.Dataset) -> list[Path]:
    """The paths a conversion writes: CSV and parquet put the analogs into a second file."""
    if fmt in ("csv", "parquet") and ds.sizes["channel"]:
        return [target, _analog_table(target)]
    return [target]


def _require(extra: str, fmt: str) -> None:
    try:
        require(extra, f"writing {fmt}")
    except ModuleNotFoundError as missing:
        raise CLIError(str(missing)) from None


def _netcdf(ds: xr.Dataset, target: Path) -> None:
    if importlib.util.find_spec("h5netcdf") is None:
        raise CLIError(
            'writing nc needs the h5netcdf package, a dependency of c3dxr that is not installed (pip install "c3dxr" or pip install h5netcdf)'
        )
    to_netcdf(ds, target)


def _tables(ds: xr.Dataset, target: Path, fmt: str) -> None:
    for variable, path in zip(("points", "analogs"), _written(target, fmt, ds), strict=False):
        df = to_dataframe(ds, variable)
        df.columns = [":".join(map(str, c)) if isinstance(c, tuple) else str(c) for c in df.columns]  # LASI:x
        if fmt == "csv":  # the same columns as parquet; from_dataframe reads both back
            df.to_csv(path)
        else:
            df.attrs = {}  # the round-trip attrs hold arrays, which parquet's JSON metadata cannot
            df.to_parquet(path)


def convert(source: Path, target: Path, fmt: str, args: argparse.Namespace) -> None:
    """Convert one file; the repairs made while reading it go to stderr."""
    ds, repairs = _open_trc(source, args) if _is_trc(source) else _open(source, load=fmt != "c3d")
    existing = [p for p in _written(target, fmt, ds) if p.exists()]
    if existing and not args.overwrite:
        raise CLIError(f"{existing[0]}: exists; use --overwrite to replace it")
    if fmt == "c3d":
        to_c3d(ds, target, processor=args.processor, storage=args.storage, overwrite=args.overwrite)
    elif fmt == "nc":
        _netcdf(ds, target)
    elif fmt == "zarr":
        ds.to_zarr(target, mode="w", zarr_format=2)  # v3 has no fixed-length strings yet
    elif fmt in OPENSIM_FORMATS:
        _write_opensim(ds, target, fmt, args)
    else:
        _tables(ds, target, fmt)
    _report_repairs(repairs)


def cmd_convert(args: argparse.Namespace) -> int:
    jobs = _outputs(args.files, args.output, args.format)
    if (args.processor or args.storage) and jobs[0][2] != "c3d":
        raise CLIError("--processor and --storage apply to C3D output only", status=2)
    _check_opensim_options(args, jobs[0][2])
    if jobs[0][2] in REQUIRES:
        _require(REQUIRES[jobs[0][2]], jobs[0][2])
    if len(jobs) > 1:
        args.output.mkdir(parents=True, exist_ok=True)
    status = 0
    for i, (source, target, fmt) in enumerate(jobs, 1):
        size = source.stat().st_size if isinstance(source, Path) and source.is_file() else 0
        if len(jobs) > 1 or size >= LARGE_FILE:  # progress for many files, and for a large one
            _say(f"[{i}/{len(jobs)}] {source} ({size / 2**20:.0f} MiB) -> {target}")
        started = time.perf_counter()
        status = max(status, _guarded(source, partial(convert, source, target, fmt, args)))
        if size >= LARGE_FILE:
            _say(f"[{i}/{len(jobs)}] done in {time.perf_counter() - started:.1f} s")
    return status


# -- convert: OpenSim (TRC in; TRC, MOT/STO out) ----------------------------------------------


def _is_trc(path: Input) -> bool:
    return isinstance(path, Path) and path.suffix.lower() == ".trc"  # a URL is read as C3D


def _open_trc(path: Path, args: argparse.Namespace) -> tuple[xr.Dataset, list[str]]:
    """A TRC file's Dataset: --rotation undone, --units applied (else the file's axes and units)."""
    from .opensim.trc import open_trc

    if not path.is_file():
        raise CLIError(f"{path}: no such file" if not path.exists() else f"{path}: not a file")
    with _repairs() as repairs:
        ds = open_trc(path, rotation=args.rotation, units=args.units, errors="warn")
    return ds, repairs


def _feet(text: str | None) -> dict[int, str] | None:
    """--feet "1=r,2=l" as {1: "r", 2: "l"}."""
    if text is None:
        return None
    feet = {}
    for item in text.split(","):
        plate, _, side = item.partition("=")
        if not plate.strip().isdigit() or not side.strip():
            raise CLIError(f"--feet takes PLATE=PREFIX pairs such as 1=r,2=l, not {text!r}", status=2)
        feet[int(plate)] = side.strip()
    return feet


def _check_opensim_options(args: argparse.Namespace, fmt: str) -> None:
    if fmt in OPENSIM_FORMATS and args.rotation is None:
        raise CLIError(
            f"writing {fmt} needs --rotation ({', '.join(ROTATIONS)}): the lab's axes are not guessed", status=2
        )
    if (args.rate is not None or args.feet is not None) and fmt not in ("mot", "sto"):
        raise CLIError("--rate and --feet apply to MOT/STO output only", status=2)


def _write_opensim(ds: xr.Dataset, target: Path, fmt: str, args: argparse.Namespace) -> None:
    from .opensim.sto import to_mot
    from .opensim.trc import to_trc

    units = args.units or "m"
    if fmt == "trc":
        to_trc(ds, target, rotation=args.rotation, units=units, overwrite=args.overwrite)
    else:
        feet = _feet(args.feet)
        to_mot(ds, target, rotation=args.rotation, units=units, rate=args.rate, feet=feet, overwrite=args.overwrite)


def _opensim_options(conv: argparse.ArgumentParser) -> None:
    conv.add_argument(
        "--rotation",
        choices=tuple(ROTATIONS),
        help="TRC/MOT output: the lab -> OpenSim rotation (required); TRC input: the one to undo",
    )
    conv.add_argument(
        "--units", choices=tuple(METRES), help="TRC/MOT output: length unit (default m); TRC input: convert to it"
    )
    conv.add_argument(
        "--rate", type=float, metavar="HZ", help="MOT output: resample the forces to HZ (default: the analog rate)"
    )
    conv.add_argument(
        "--feet", metavar="P=S,…", help="MOT output: columns per foot, e.g. 1=r,2=l (default: per plate 1_, 2_ …)"
    )


# -- validate ---------------------------------------------------------------------------------


@dataclass
class Verdict:
    """What `validate` found in one file."""

    path: Path
    repairs: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    error: str | None = None

    @property
    def status(self) -> str:
        return "MALFORMED" if self.error else f"REPAIRED ({len(self.repairs)})" if self.repairs else "OK"


def _label_notes(ds: xr.Dataset) -> list[str]:
    """Labels c3dxr had to clean or make unique (the stored ones stay in *_label coordinates)."""
    notes = []
    for dim in ("point", "channel"):
        stored = f"{dim}_label"
        if stored in ds.coords:
            changed = int((ds[stored].values != ds[dim].values).sum())
            notes.append(f"{changed} {dim} label(s) blank, duplicated or untidy; renamed (the stored ones: {stored})")
    return notes


def validate(path: Path) -> Verdict:
    verdict = Verdict(path)
    try:
        ds, repairs = _open(path, load=True)
    except (C3DError, OSError, CLIError) as error:
        verdict.error = _unnamed(path, str(error))
        return verdict
    except Exception as error:  # noqa: BLE001 - reported as the file's verdict, never a traceback
        verdict.error = _unexpected(error)
        return verdict
    verdict.repairs = [_unnamed(path, m) for m in repairs]
    verdict.notes = _label_notes(ds)
    return verdict


def cmd_validate(args: argparse.Namespace) -> int:
    status = 0
    for path in args.files:
        v = validate(path)
        lines = [f"{path}: {v.status}" + (f": {v.error}" if v.error else "")]
        lines += [f"  - {m}" for m in v.repairs] + [f"  note: {m}" for m in v.notes]
        print("\n".join(lines))
        if v.error or (args.strict and v.repairs):
            status = 1
    return status


# -- view -------------------------------------------------------------------------------------


def _link_pair(text: str) -> tuple[str, str]:
    a, sep, b = text.partition("-")
    if not (sep and a and b):
        raise argparse.ArgumentTypeError(f"{text!r} is not two point labels joined by '-' (LASI-RASI)")
    return a, b


def cmd_view(args: argparse.Namespace) -> int:
    """Write the 3D viewer page of one file (c3dxr.view.viewer)."""
    out: Path = args.output
    if out.exists() and not args.overwrite:
        raise CLIError(f"{out}: exists; use --overwrite to replace it")
    if not installed("viewer"):
        raise CLIError('the viewer needs the plotly package, which is not installed: pip install "c3dxr[viewer]"')
    from .view.viewer import view

    ds, repairs = _open(args.file, load=True)
    try:
        viewer = view(ds, links=args.link or None, up=args.up, title=args.file.name)
    except KeyError as error:
        raise CLIError(f"{args.file}: {error.args[0]}") from None
    viewer.save(out, overwrite=args.overwrite)
    _report_repairs(repairs)
    _say(f"{out}: {viewer.size / 2**20:.1f} MiB")
    return 0


# -- doctor: what this install runs -------------------------------------------------------------


def cmd_doctor(args: argparse.Namespace) -> int:
    """Print :func:`c3dxr.show_versions`; with ``--require-codec``, exit 1 unless the compiled
    frame codec decodes (for checking a wheel or a build)."""
    from ._records.frames import framecodec
    from .versions import show_versions

    show_versions()
    if args.require_codec and framecodec is None:
        raise CLIError("the compiled frame codec is not active (see the frame codec line above)")
    return 0


# -- command line -----------------------------------------------------------------------------


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="c3dxr", description="Look into and convert C3D motion-capture files.")
    p.add_argument("--version", action="version", version=f"c3dxr {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    info = sub.add_parser("info", help="summarise each file, like ncdump -h", description="Summarise C3D files.")
    info.add_argument("files", nargs="+", type=_input, metavar="FILE")
    info.add_argument("--json", action="store_true", help="print a JSON list, one object per file")
    info.set_defaults(run=cmd_info)

    params = sub.add_parser("params", help="the parameter section as a table", description="List the parameters.")
    params.add_argument("file", type=_input, metavar="FILE")
    params.add_argument("--group", "-g", metavar="G", help="only the group G (and its parameters)")
    params.set_defaults(run=cmd_params)

    conv = sub.add_parser(
        "convert",
        help="convert to netCDF, zarr, CSV, parquet, C3D, OpenSim TRC or MOT",
        description="Convert C3D (or TRC) files.  OUT is the output file for one input, a folder for several "
        "(each input's stem + the extension of --format).  CSV writes the points to OUT and the "
        "analogs to OUT_analogs.csv.",
    )
    conv.add_argument("files", nargs="+", type=_input, metavar="FILE")
    conv.add_argument("-o", "--output", type=Path, required=True, metavar="OUT")
    conv.add_argument("-f", "--format", choices=FORMATS, help="output format (default: from OUT's extension)")
    conv.add_argument("--processor", choices=("intel", "dec", "mips"), help="C3D output: processor type")
    conv.add_argument("--storage", choices=("float", "integer"), help="C3D output: storage of the data")
    conv.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    _opensim_options(conv)
    conv.set_defaults(run=cmd_convert)

    val = sub.add_parser("validate", help="list quirks and problems", description="Check C3D files.")
    val.add_argument("files", nargs="+", type=_input, metavar="FILE")
    val.add_argument("--strict", action="store_true", help="exit non-zero also when a file needed repairs")
    val.set_defaults(run=cmd_validate)
    viewer = sub.add_parser(
        "view",
        help="write an interactive 3D viewer as one HTML file",
        description="Write the markers, force vectors, plates and events of a C3D file as one standalone "
        "HTML page that plays the trial (it needs no network).",
    )
    viewer.add_argument("file", type=Path, metavar="FILE")
    viewer.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="the HTML file to write")
    viewer.add_argument("--link", action="append", type=_link_pair, metavar="A-B", help="join points A and B (repeat)")
    viewer.add_argument("--up", choices=("x", "y", "z"), default="z", help="the vertical lab axis (default z)")
    viewer.add_argument("--overwrite", action="store_true", help="replace OUT if it exists")
    viewer.set_defaults(run=cmd_view)

    doctor = sub.add_parser(
        "doctor",
        help="versions, and which frame codec decodes",
        description="Print the versions of c3dxr and its libraries, and whether the compiled frame codec is active.",
    )
    doctor.add_argument("--require-codec", action="store_true", help="exit 1 unless the compiled codec is active")
    doctor.set_defaults(run=cmd_doctor)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    try:
        args = parser().parse_args(argv)
    except SystemExit as done:  # --help, --version, or a usage error (already printed)
        return int(done.code or 0)
    try:
        return int(args.run(args))
    except CLIError as error:
        _say(f"c3dxr: error: {error}")
        return error.status
    except (C3DError, OSError) as error:
        _say(f"c3dxr: error: {error}")
        return 1
    except KeyboardInterrupt:
        return 130
    except Exception as error:  # noqa: BLE001 - any failure is one line, never a traceback
        _say(f"c3dxr: error: {_unexpected(error)}")
        return 1
