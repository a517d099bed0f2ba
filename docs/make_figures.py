"""Regenerate the figures of docs/analysis.md (docs/figures/*.png), committed with the page.

Run from the repository: ``python docs/make_figures.py`` (needs the ``analysis`` extra and
matplotlib).  The trial is the one the page builds: the python block of docs/_gait.md, run in
a temporary folder, so that the figures show what the page's samples compute.
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

DOCS = Path(__file__).resolve().parent
BLOCK = re.compile(r"^```python\n(?P<body>.*?)^```", re.M | re.S)


def gait_trial(folder: Path) -> Any:
    """The page's trial: docs/_gait.md's block run in ``folder``; its Dataset read back."""
    import c3dxr

    code = BLOCK.search((DOCS / "_gait.md").read_text())
    if code is None:
        raise RuntimeError("docs/_gait.md has no python block")
    here = os.getcwd()
    os.chdir(folder)
    try:
        exec(compile(code["body"], "docs/_gait.md", "exec"), {"__name__": "gait"})
        return c3dxr.open_dataset(folder / "gait.c3d").load()
    finally:
        os.chdir(here)


def figures(out: Path) -> list[Path]:
    """Write fill.png, filter.png and emg.png into ``out``; their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        gait = gait_trial(Path(tmp))
    t = gait.time.values
    written = []

    # gap filling: RHEE (cubic spline) and RASI (rigid body from the other pelvis markers)
    cubic = gait.c3d.fill_gaps(method="cubic", max_gap=15)
    rigid = gait.c3d.fill_gaps(method="rigid", cluster=["LPSI", "RPSI", "LASI", "RASI"])
    fig, axes = plt.subplots(1, 2, figsize=(9, 3), layout="constrained")
    for ax, ds, point, axis, label in [
        (axes[0], cubic, "RHEE", "z", "cubic spline"),
        (axes[1], rigid, "RASI", "y", "rigid body"),
    ]:
        window = slice(*(np.flatnonzero(ds.points_filled.sel(point=point).values)[[0, -1]] + [-25, 26]))
        mask = ds.points_filled.sel(point=point).values[window]
        filled = ds.points.sel(point=point, axis=axis).values[window]
        ax.plot(t[window], gait.points.sel(point=point, axis=axis).values[window], "k.", ms=3, label="recorded")
        ax.plot(t[window][mask], filled[mask], "o", color="tab:red", ms=3, label=f"filled ({label})")
        ax.set(title=f"{point} {axis}", xlabel="time (s)", ylabel="mm")
        ax.legend(fontsize=8)
    written.append(_save(fig, out / "fill.png"))

    # filtering: the heel's height at 6 Hz, the vertical force at 20 Hz
    smooth = cubic.c3d.lowpass(6.0)
    force = gait.c3d.lowpass(20.0, variable="analogs", channels="Fz1")
    fig, axes = plt.subplots(1, 2, figsize=(9, 3), layout="constrained")
    axes[0].plot(t, cubic.points.sel(point="RHEE", axis="z"), "k.", ms=2, label="filled")
    axes[0].plot(t, smooth.points.sel(point="RHEE", axis="z"), color="tab:blue", label="low-pass 6 Hz")
    axes[0].set(title="RHEE z", xlabel="time (s)", ylabel="mm", xlim=(1.0, 2.5))
    ta = gait.c3d.flat_analogs().sample_time.values
    axes[1].plot(ta, gait.c3d.flat_analogs().sel(channel="Fz1"), color="0.6", lw=0.5, label="recorded")
    axes[1].plot(ta, force.c3d.flat_analogs().sel(channel="Fz1"), color="tab:blue", label="low-pass 20 Hz")
    axes[1].set(title="Fz1", xlabel="time (s)", ylabel="N", xlim=(0.0, 2.0))
    for ax in axes:
        ax.legend(fontsize=8)
    written.append(_save(fig, out / "filter.png"))

    # EMG: raw, band-passed and rectified, envelope and moving RMS
    band = gait.c3d.bandpass((20.0, 450.0), channels="RTA")
    steps = {
        "raw": gait,
        "band-passed, rectified": band.c3d.emg_rectify("RTA"),
        "envelope (6 Hz)": gait.c3d.emg_envelope("RTA"),
        "RMS (0.1 s)": band.c3d.emg_rms("RTA", window=0.1),
    }
    fig, axes = plt.subplots(1, 2, figsize=(9, 3), layout="constrained")
    for name, ds in steps.items():
        series = ds.c3d.flat_analogs().sel(channel="RTA").values * 1e3
        ax = axes[0] if name == "raw" else axes[1]
        thin = name in ("raw", "band-passed, rectified")
        ax.plot(ta, series, lw=0.4 if thin else 1.5, color="0.6" if thin else None, label=name)
    axes[0].set(title="RTA recorded", xlabel="time (s)", ylabel="mV")
    axes[1].set(title="RTA processed", xlabel="time (s)", ylabel="mV")
    for ax in axes:
        ax.legend(fontsize=8)
    written.append(_save(fig, out / "emg.png"))
    return written


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=80)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DOCS / "figures", help="folder for the PNGs")
    for path in figures(parser.parse_args().out):
        print(path, path.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
