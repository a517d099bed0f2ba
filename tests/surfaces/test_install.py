"""What an install runs on: show_versions() and ``c3dxr doctor`` report the versions and which
frame codec decodes, C3DXR_NO_FRAMECODEC=1 really switches the compiled codec off (and the
numpy code then loads the same data), the optional extras are declared as c3dxr names them
and a missing one is named in the error, and the wheel workflow is a valid GitHub workflow.

Needs only pytest and c3dxr itself (the wheel builds run it against each installed wheel).
"""

from __future__ import annotations

import importlib.metadata
import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import c3dxr
from c3dxr._records import frames
from c3dxr.cli import main
from c3dxr.extras import EXTRAS, require
from tests.support.synthetic import c3d_bytes

ROOT = Path(__file__).resolve().parents[2]
WORKFLOW = ROOT / ".github" / "workflows" / "wheels.yml"


def report() -> dict[str, str]:
    out = io.StringIO()
    c3dxr.show_versions(file=out)
    lines = out.getvalue().splitlines()
    return dict(line.split(": ", 1) for line in lines)


def in_child(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a fresh interpreter (the codec is chosen at import) with ``env`` added,
    importing the c3dxr this process imports (the checkout's, or an installed wheel's)."""
    home = str(Path(c3dxr.__file__).resolve().parents[1])
    path = os.pathsep.join(filter(None, [home, os.environ.get("PYTHONPATH")]))
    return subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "PYTHONPATH": path, **env},
        cwd=home,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_show_versions_reports_versions_and_the_codec():
    shown = {name.strip(): value.strip() for name, value in report().items()}
    assert shown["c3dxr"].startswith(c3dxr.__version__)
    assert shown["python"].startswith(".".join(map(str, sys.version_info[:3])))
    # the libraries' own idea of their version, not the metadata show_versions reads
    assert shown["numpy"] == np.__version__
    assert shown["xarray"] == xr.__version__
    assert shown["pandas"] == pd.__version__
    if frames.framecodec is None:
        assert shown["frame codec"].startswith("numpy code (")
    else:
        assert shown["frame codec"].startswith(f"compiled codec ({frames.framecodec.LOOPS} loops")
        assert frames.framecodec.LOOPS in ("sse2", "scalar")
    for extra, spec in EXTRAS.items():
        for distribution in spec.distributions:
            assert f"{distribution} [{extra}]" in shown


def test_no_framecodec_switches_the_codec_off(tmp_path):
    """In a fresh interpreter with C3DXR_NO_FRAMECODEC=1 the numpy code decodes, says so, and
    loads a file to the same values (bit for bit) as this process does."""
    rng = np.random.default_rng(3)
    points = rng.normal(0, 300, (30, 5, 3))
    points[rng.random((30, 5)) < 0.2] = np.nan
    path = tmp_path / "t.c3d"
    path.write_bytes(c3d_bytes(points, analogs=rng.normal(0, 2, (30, 2, 9)), storage="int"))
    code = f"""
import io, numpy as np, c3dxr
from c3dxr._records import frames
out = io.StringIO()
c3dxr.show_versions(file=out)
print(frames.framecodec is None)
print([line for line in out.getvalue().splitlines() if line.startswith("frame codec")][0])
with c3dxr.open_dataset({str(path)!r}) as ds:
    ds = ds.load()
np.savez({str(tmp_path / "numpy.npz")!r}, **{{name: ds[name].values for name in ds.data_vars}})
"""
    child = in_child(code, C3DXR_NO_FRAMECODEC="1")
    assert child.returncode == 0, child.stderr
    off, line = child.stdout.splitlines()[:2]
    assert off == "True"
    assert "numpy code (C3DXR_NO_FRAMECODEC=1 switched the compiled codec off)" in line
    with c3dxr.open_dataset(path) as ds, np.load(tmp_path / "numpy.npz") as numpy_path:
        ds = ds.load()
        for name in ds.data_vars:
            here = np.ascontiguousarray(ds[name].values)
            assert here.tobytes() == numpy_path[name].tobytes(), name


def test_no_framecodec_0_keeps_the_codec():
    if frames.framecodec is None:
        pytest.skip(f"the compiled codec is not active here: {frames.FRAMECODEC_STATUS}")
    child = in_child("from c3dxr._records import frames; print(frames.framecodec is None)", C3DXR_NO_FRAMECODEC="0")
    assert child.returncode == 0, child.stderr
    assert child.stdout.strip() == "False"


def test_doctor_prints_the_report(capsys):
    assert main(["doctor"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^frame codec: +(compiled codec|numpy code) \(", out, re.MULTILINE), out
    assert re.search(rf"^numpy: +{re.escape(np.__version__)}$", out, re.MULTILINE), out


def test_doctor_require_codec_fails_without_the_codec():
    child = in_child(
        "import sys; from c3dxr.cli import main; sys.exit(main(['doctor', '--require-codec']))", C3DXR_NO_FRAMECODEC="1"
    )
    assert child.returncode == 1
    assert (
        child.stderr.strip() == "c3dxr: error: the compiled frame codec is not active (see the frame codec line above)"
    )
    assert "numpy code (C3DXR_NO_FRAMECODEC=1" in child.stdout


def test_extras_are_declared_as_c3dxr_names_them():
    """The installed metadata (from pyproject.toml) has each extra that c3dxr's messages name,
    bringing the distributions show_versions lists for it."""
    meta = importlib.metadata.metadata("c3dxr")
    declared = set(meta.get_all("Provides-Extra") or [])
    requirements = meta.get_all("Requires-Dist") or []
    for extra, spec in EXTRAS.items():
        assert extra in declared
        brought = set()
        for requirement in requirements:
            if re.search(rf"extra\s*==\s*['\"]{extra}['\"]", requirement):
                name, extras = re.match(r"([A-Za-z0-9_.-]+)(?:\[([^\]]*)\])?", requirement).groups()
                brought |= {name.lower(), *(e.strip().lower() for e in (extras or "").split(",") if e.strip())}
        assert set(spec.distributions) <= brought, (extra, brought)


@pytest.mark.parametrize("extra", sorted(EXTRAS))
def test_a_missing_extra_is_named(extra, monkeypatch):
    module = EXTRAS[extra].module
    for name in [m for m in sys.modules if m == module or m.startswith(module + ".")] + [module]:
        monkeypatch.setitem(sys.modules, name, None)  # the import then fails as if not installed
    with pytest.raises(ModuleNotFoundError, match=re.escape(f'pip install "c3dxr[{extra}]"')) as missing:
        require(extra, "this feature")
    assert str(missing.value).startswith(f"this feature needs the {module} package, which is not installed")


def test_plots_without_matplotlib_name_the_extra(tmp_path, monkeypatch):
    path = tmp_path / "t.c3d"
    path.write_bytes(c3d_bytes(np.zeros((3, 1, 3)), point_labels=["A"]))
    ds = c3dxr.open_dataset(path).load()
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")] + ["matplotlib"]:
        monkeypatch.setitem(sys.modules, name, None)
    with pytest.raises(ModuleNotFoundError, match=re.escape('pip install "c3dxr[plot]"')):
        ds.c3d.plot("A")


def test_chunks_without_dask_names_the_extra(tmp_path, monkeypatch):
    path = tmp_path / "t.c3d"
    path.write_bytes(c3d_bytes(np.zeros((3, 1, 3))))
    monkeypatch.setitem(sys.modules, "dask", None)
    with pytest.raises(ModuleNotFoundError, match=re.escape('pip install "c3dxr[dask]"')):
        c3dxr.open_dataset(path, chunks={})


def test_convert_without_pyarrow_names_the_extra(tmp_path, monkeypatch, capsys):
    path = tmp_path / "t.c3d"
    path.write_bytes(c3d_bytes(np.zeros((3, 1, 3))))
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    assert main(["convert", str(path), "-o", str(tmp_path / "t.parquet")]) == 1
    err = capsys.readouterr().err
    assert err.strip() == (
        'c3dxr: error: writing parquet needs the pyarrow package, which is not installed: pip install "c3dxr[parquet]"'
    )
    assert not (tmp_path / "t.parquet").exists()


def _workflow_checkers() -> list[list[str]]:
    checkers = []
    try:
        import check_jsonschema  # noqa: F401
    except ImportError:
        pass
    else:
        checkers.append([sys.executable, "-m", "check_jsonschema", "--builtin-schema", "vendor.github-workflows"])
    if shutil.which("actionlint"):
        checkers.append(["actionlint"])
    return checkers


@pytest.mark.skipif(not WORKFLOW.is_file(), reason="the wheel workflow is not in this checkout")
def test_the_wheel_workflow_is_valid():
    """The workflow passes GitHub's workflow schema (check-jsonschema's copy, offline) and,
    where it is installed, actionlint."""
    checkers = _workflow_checkers()
    if not checkers:
        pytest.skip("neither check-jsonschema nor actionlint is installed")
    for checker in checkers:
        done = subprocess.run([*checker, str(WORKFLOW)], capture_output=True, text=True, timeout=120, check=False)
        assert done.returncode == 0, f"{checker[-1]}: {done.stdout}{done.stderr}"


def test_the_cibuildwheel_configuration_is_valid():
    """pyproject.toml's [tool.cibuildwheel] passes cibuildwheel's own schema, and cibuildwheel
    reads from it the builds the workflow promises: CPython 3.10-3.14 on each platform."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    pytest.importorskip("cibuildwheel")
    jsonschema = pytest.importorskip("jsonschema")
    from importlib.resources import files

    schema = json.loads((files("cibuildwheel") / "resources" / "cibuildwheel.schema.json").read_text("utf-8"))
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["cibuildwheel"]
    jsonschema.validate(config, schema)
    cibuildwheel = [sys.executable, "-m", "cibuildwheel", "--print-build-identifiers", str(ROOT)]
    pythons = {f"cp3{minor}" for minor in range(10, 15)}
    for platform, tags in {
        "linux": {"manylinux_x86_64", "manylinux_aarch64"},
        "macos": {"macosx_arm64", "macosx_x86_64"},
        "windows": {"win_amd64"},
    }.items():
        done = subprocess.run(
            [*cibuildwheel, "--platform", platform], capture_output=True, text=True, timeout=120, check=False
        )
        assert done.returncode == 0, done.stderr
        assert set(done.stdout.split()) == {f"{python}-{tag}" for python in pythons for tag in tags}, platform


@pytest.mark.skipif(not WORKFLOW.is_file(), reason="the wheel workflow is not in this checkout")
def test_the_workflow_builds_what_pyproject_configures():
    """The workflow's matrix covers the platforms and architectures pyproject.toml gives
    cibuildwheel, and it builds the sdist too."""
    text = WORKFLOW.read_text(encoding="utf-8")
    for runner in ("ubuntu-", "macos-", "windows-"):
        assert runner in text
    assert "pypa/cibuildwheel@" in text and "python -m build --sdist" in text
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    for arch in ("x86_64", "aarch64", "arm64", "AMD64"):
        assert f'"{arch}"' in pyproject


def _editable_root() -> Path | None:
    """The folder of an editable install of c3dxr, or None for a regular one.  (A build's
    ``c3dxr.egg-info`` in the checkout is metadata too, without ``direct_url.json``.)"""
    for distribution in importlib.metadata.distributions(name="c3dxr"):
        direct_url = json.loads(distribution.read_text("direct_url.json") or "{}")
        if direct_url.get("dir_info", {}).get("editable"):
            return Path(c3dxr.__file__).resolve().parents[1]
    return None


def test_an_editable_install_wins_over_a_folder_named_c3dxr(tmp_path):
    """A script run beside a clone whose folder is named c3dxr imports the installed package,
    not that folder as an empty namespace package (the editable install's sys.path entry is
    searched like any other, and a regular package beats a namespace portion)."""
    root = _editable_root()
    if root is None:
        pytest.skip("c3dxr is not installed in editable mode here")
    (tmp_path / "c3dxr" / "c3dxr").mkdir(parents=True)  # a clone's folder, as the script sees it
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    child = subprocess.run(
        [sys.executable, "-c", "import c3dxr; print(c3dxr.__file__); c3dxr.open_dataset"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert child.returncode == 0, child.stderr
    assert Path(child.stdout.strip()) == root / "c3dxr" / "__init__.py"
