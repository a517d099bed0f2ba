#!/usr/bin/env python
"""What the other C3D libraries do, checked by running them: the evidence for docs/comparison.md §1.

    python benchmarks/features.py [CORPUS]

For ezc3d, py-c3d, pyomeca and kineticstoolkit (each skipped with a note when not installed)
it tries, on real files of the corpus (``$C3DXR_CORPUS``, or a ``shared/c3d`` folder next to the checkout's folder):
reading an Intel, a DEC and a MIPS file and one with more labels than points; what a read returns; force platforms; events; more
than 255 point labels; writing a C3D file (read back with c3dxr to say what was written);
netCDF through xarray.  It prints one line per check, ``library  check  result``.  Each check
runs in its own child process, because ezc3d can abort the interpreter on files it rejects.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FILES = {
    "intel": "cgm2-uploader/ClinicalGaitExample/with_events/Gait - CGM2 1.c3d",  # events, 2 force plates
    "dec": "btk/others/Gait.c3d",
    "mips": "c3d.org/sample01/Eb015sr.c3d",
    "more labels than points": "c3d.org/sample01/Eb015pr.c3d",  # Intel: 48 POINT:LABELS, 26 points
    "many labels": "opensim/jogging.c3d",  # more than 255 points
}

# Each check: library -> {check name: code}.  The code sees PATH (dict kind -> path), OUT (a
# temporary folder) and sets RESULT (a short string).
CHECKS = {
    "ezc3d": {
        "a read returns": """
            import ezc3d
            c = ezc3d.c3d(PATH["intel"])
            RESULT = f"{type(c).__name__} with keys {sorted(c)}; points {c['data']['points'].shape} (4, point, frame)"
        """,
        "force platforms": """
            import ezc3d
            c = ezc3d.c3d(PATH["intel"], extract_forceplat_data=True)
            p = c["data"]["platform"]
            RESULT = f"{len(p)} plates, keys {sorted(p[0])}"
        """,
        "more than 255 labels": """
            import ezc3d
            c = ezc3d.c3d(PATH["many labels"])
            RESULT = f"{len(c['parameters']['POINT']['LABELS']['value'])} labels, {c['data']['points'].shape[1]} points"
        """,
        "writes C3D": """
            import ezc3d
            got = []
            for kind in ("intel", "more labels than points"):
                try:
                    ezc3d.c3d(PATH[kind]).write(OUT + f"/{kind}.c3d")
                    got.append(f"{kind} rewritten: " + describe(OUT + f"/{kind}.c3d", PATH[kind]))
                except Exception as e:
                    got.append(f"{kind} not rewritten ({type(e).__name__}: {str(e)[:90]})")
            RESULT = "; ".join(got)
        """,
    },
    "py-c3d": {
        "a read returns": """
            import c3d
            with open(PATH["intel"], "rb") as f:
                frame = next(iter(c3d.Reader(f).read_frames()))
            RESULT = f"a generator of tuples of {len(frame)}: frame number, points {frame[1].shape}, analog {frame[2].shape}"
        """,
        "more than 255 labels": """
            import c3d
            with open(PATH["many labels"], "rb") as f:
                r = c3d.Reader(f)
                RESULT = f"{len(r.point_labels)} labels for {r.point_used} points"
        """,
        "writes C3D": """
            import c3d, numpy as np
            w = c3d.Writer(point_rate=100.0)
            w.add_frames([(np.zeros((3, 5), np.float32), np.zeros((0, 0), np.float32))] * 10)
            w.set_point_labels(["A", "B", "C"])
            with open(OUT + "/w.c3d", "wb") as f:
                w.write(f)
            RESULT = describe(OUT + "/w.c3d")
        """,
    },
    "pyomeca": {
        "a read returns": """
            from pyomeca import Analogs, Markers
            m, a = Markers.from_c3d(PATH["intel"]), Analogs.from_c3d(PATH["intel"])
            RESULT = (f"Markers {dict(m.sizes)} attrs {sorted(m.attrs)}; Analogs {dict(a.sizes)}; "
                      f"residuals, camera masks, events, parameters: not returned")
        """,
        "netCDF": """
            from pyomeca import Markers
            m = Markers.from_c3d(PATH["intel"])
            try:
                m.to_netcdf(OUT + "/m.nc"); RESULT = "to_netcdf works"
            except Exception as e:
                RESULT = f"to_netcdf fails: {type(e).__name__}: {str(e)[:80]}"
        """,
        "writes C3D": """
            import pyomeca, xarray as xr
            names = [n for n in dir(xr.DataArray([0.0]).meca) if "c3d" in n.lower()]
            names += [n for m in (pyomeca.Markers, pyomeca.Analogs) for n in dir(m) if "c3d" in n.lower() and not n.startswith("from")]
            RESULT = f"C3D writers: {names or 'none'}"
        """,
        "force platforms": """
            import pyomeca, pkgutil
            mods = [m.name for m in pkgutil.walk_packages(pyomeca.__path__, "pyomeca.")]
            RESULT = f"modules {mods}: none for force platforms" if not any("force" in m or "platform" in m for m in mods) else str(mods)
        """,
    },
    "kineticstoolkit": {
        "a read returns": """
            import warnings, kineticstoolkit as ktk
            warnings.simplefilter("ignore")
            d = ktk.read_c3d(PATH["intel"])
            p = d["Points"]
            RESULT = (f"dict {sorted(d)}; Points: TimeSeries of {len(p.data)} (frame, 4) arrays in "
                      f"{p.data_info[next(iter(p.data))].get('Unit')}, {len(p.events)} events")
        """,
        "force platforms": """
            import warnings, kineticstoolkit as ktk
            warnings.simplefilter("ignore")
            d = ktk.read_c3d(PATH["intel"])
            fp = d["ForcePlatforms"]
            RESULT = f"{sorted(fp.data)[:9]}..., {len(fp.time)} samples (analog rate)"
        """,
        "writes C3D": """
            import warnings, numpy as np, kineticstoolkit as ktk
            warnings.simplefilter("ignore")
            d = ktk.read_c3d(PATH["intel"])
            ktk.write_c3d(OUT + "/w.c3d", points=d["Points"], analogs=d["Analogs"])
            RESULT = describe(OUT + "/w.c3d", PATH["intel"])
        """,
    },
}

# The read check, the same for every library: its import, and the frame count of a file it read.
READ = """
{imports}
got = []
for kind in ("intel", "dec", "mips", "more labels than points"):
    try:
        n = {frames}
        got.append(f"{{kind}} ok ({{n}} frames)")
    except Exception as e:
        got.append(f"{{kind}} refused ({{type(e).__name__}}: {{str(e)[:60]}})")
RESULT = "; ".join(got)
"""
READS = {
    "ezc3d": ("import ezc3d", 'ezc3d.c3d(PATH[kind])["data"]["points"].shape[2]'),
    "py-c3d": ("import c3d", 'sum(1 for _ in c3d.Reader(open(PATH[kind], "rb")).read_frames())'),
    "pyomeca": ("from pyomeca import Markers", 'Markers.from_c3d(PATH[kind]).sizes["time"]'),
    "kineticstoolkit": (
        'import warnings, kineticstoolkit as ktk; warnings.simplefilter("ignore")',
        'len(ktk.read_c3d(PATH[kind])["Points"].time)',
    ),
}


PRELUDE = '''
import json, sys, warnings
def describe(path, source=None):
    """What a written file holds, as c3dxr reads it (and which of the source's groups it lost)."""
    import c3dxr
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = c3dxr.open_dataset(path)
    groups = [r["group"] for r in json.loads(ds.attrs["c3d_parameters"])["records"] if "group" in r]
    text = (f"{ds.attrs['c3d_processor']} {ds.attrs['c3d_storage']}, {ds.sizes['frame']} frames, "
            f"{ds.sizes['point']} points, {ds.sizes['channel']} channels, {ds.sizes.get('event', 0)} events, groups {groups}")
    if source is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            src = c3dxr.open_dataset(source)
        kept = set(groups)
        lost = [r["group"] for r in json.loads(src.attrs["c3d_parameters"])["records"] if "group" in r and r["group"] not in kept]
        text += f"; of the source's groups lost: {lost}"
    return text
'''


def run(code: str, paths: dict[str, str], out: str) -> str:
    script = PRELUDE + f"PATH = {paths!r}\nOUT = {out!r}\n" + textwrap.dedent(code) + "\nprint(json.dumps(RESULT))\n"
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, cwd=REPO)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
        return f"failed: {last[:160]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> int:
    corpus = Path(argv[0]) if argv else Path(os.environ.get("C3DXR_CORPUS", REPO.parent / "shared" / "c3d"))
    paths = {kind: str(corpus / name) for kind, name in FILES.items()}
    missing = [p for p in paths.values() if not Path(p).is_file()]
    if missing:
        print(f"corpus files not found: {missing}", file=sys.stderr)
        return 1
    module_of = {"ezc3d": "ezc3d", "py-c3d": "c3d", "pyomeca": "pyomeca", "kineticstoolkit": "kineticstoolkit"}
    for library, checks in CHECKS.items():
        probe = subprocess.run([sys.executable, "-c", f"import {module_of[library]}"], capture_output=True)
        if probe.returncode != 0:
            print(f"{library:<16} (not installed)")
            continue
        imports, frames = READS[library]
        for check, code in {"read": READ.format(imports=imports, frames=frames), **checks}.items():
            with tempfile.TemporaryDirectory() as out:
                print(f"{library:<16} {check:<24} {run(code, paths, out)}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
