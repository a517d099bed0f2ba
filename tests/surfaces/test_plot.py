"""Quick plots (c3dxr.view.plot) on the generated walking trial (tests/support/walking.py).

Each figure is compared with a reference PNG stored in ``tests/surfaces/plot_reference`` (made by this
project from these same calls), by matplotlib's image comparison (RMS of the pixel differences,
``TOLERANCE`` on the 0-255 scale: it absorbs anti-aliasing differences between matplotlib and
FreeType versions, not a moved line).  The references are small (4 x 3 inches at 50 dpi).
Regenerate them after a deliberate change of the plots with

    C3DXR_REGENERATE_REFERENCES=1 python -m pytest -q tests/surfaces/test_plot.py

(the tests then write the references and skip), and look at them before committing.

Besides the pictures, what the plots hold is checked against the trial's construction: axis
labels with the units the file gives, one vertical line per event, the normalised heel
position of the left cycle, the plate's peak force.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.testing.compare import compare_images  # noqa: E402

from tests.support.walking import PEAK, PLATE_CENTRE, STANCE, WALK  # noqa: E402

REFERENCES = Path(__file__).parent / "plot_reference"
REGENERATE = os.environ.get("C3DXR_REGENERATE_REFERENCES") == "1"
TOLERANCE = 6.0  # RMS, 0-255 scale
DPI = 50
STYLE = {"figure.figsize": (4.0, 3.0), "font.family": "DejaVu Sans", "text.hinting": "none", "axes.titlesize": 10}


@pytest.fixture(autouse=True)
def style():
    with matplotlib.style.context("default"), matplotlib.rc_context(STYLE):
        yield
    plt.close("all")


def check_image(fig, name: str, tmp_path: Path) -> None:
    """Save the figure and compare it with its reference (or write the reference)."""
    actual = tmp_path / f"{name}.png"
    fig.savefig(actual, dpi=DPI)
    expected = REFERENCES / f"{name}.png"
    if REGENERATE:
        REFERENCES.mkdir(exist_ok=True)
        shutil.copyfile(actual, expected)
        pytest.skip(f"reference {expected.name} regenerated")
    assert expected.exists(), f"no reference {expected}: regenerate with C3DXR_REGENERATE_REFERENCES=1"
    difference = compare_images(str(expected), str(actual), tol=TOLERANCE)
    assert difference is None, difference


def test_marker_curves(walking, tmp_path: Path) -> None:
    ax = walking.c3d.plot(["LASI", "LHEE"], axes=["x", "z"])
    assert ax.get_xlabel() == "time (s)"
    assert ax.get_ylabel() == "LASI, LHEE (mm)"  # POINT:UNITS of the file
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels[:4] == ["LASI x", "LASI z", "LHEE x", "LHEE z"]
    # the six events, all inside the 2 s: one vertical line each, one legend entry per side and label
    event_lines = ax.get_lines()[4:]
    assert sorted(round(line.get_xdata()[0], 3) for line in event_lines) == [0.3, 0.8, 0.9, 1.3, 1.4, 1.8]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert set(legend[4:]) == {"Left Foot Strike", "Right Foot Strike", "Left Foot Off", "Right Foot Off"}
    check_image(ax.figure, "curves_markers", tmp_path)


def test_channel_curve(walking, tmp_path: Path) -> None:
    ax = walking.c3d.plot("Fz1", events=False)
    assert ax.get_ylabel() == "Fz1 (N)"
    (line,) = ax.get_lines()
    time, values = line.get_data()
    assert time.size == 200 * 10  # every analog sample, at the analog rate
    assert np.isclose(values.max(), PEAK, rtol=1e-3) and np.isclose(time[values.argmax()], np.mean(STANCE), atol=1e-3)
    check_image(ax.figure, "curves_channel", tmp_path)


def test_angle_units(walking) -> None:
    ax = walking.c3d.plot("LKneeAngles", axes="x")
    assert ax.get_ylabel() == "LKneeAngles (deg)"  # a POINT:ANGLES point without ANGLE_UNITS


def test_mixed_units_refused(walking) -> None:
    with pytest.raises(ValueError, match="different units"):
        walking.c3d.plot(["LASI", "Fz1"])
    with pytest.raises(KeyError, match="neither a point nor a channel"):
        walking.c3d.plot("NOPE")


def test_cycles(walking, tmp_path: Path) -> None:
    ax = walking.c3d.plot_cycles("LHEE", axis="x")
    assert ax.get_xlabel() == "gait cycle (%)" and ax.get_ylabel() == "LHEE x (mm)"
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert set(lines) == {"Left (n = 1)", "Right (n = 1)"}
    percent, left = lines["Left (n = 1)"].get_data()
    # left cycle 0.3 -> 1.3 s: the heel stands on the plate centre until the foot off at 0.9 s
    # (60 %), then walks at WALK mm/s for 0.4 s
    assert left[0] == pytest.approx(PLATE_CENTRE[0], abs=0.05)
    assert left[50] == pytest.approx(PLATE_CENTRE[0], abs=0.05)
    assert left[100] == pytest.approx(PLATE_CENTRE[0] + WALK * 0.4, abs=0.05)
    assert percent[0] == 0 and percent[-1] == 100
    check_image(ax.figure, "cycles", tmp_path)


def test_forces(walking, tmp_path: Path) -> None:
    (ax,) = walking.c3d.plot_forces()
    assert ax.get_ylabel() == "plate 1 force (N)"
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert np.nanmax(lines["Fz"].get_ydata()) == pytest.approx(PEAK, rel=1e-3)
    assert np.nanmax(np.abs(lines["Fx"].get_ydata())) < 1e-3
    check_image(ax.figure, "forces", tmp_path)


def test_without_matplotlib(walking, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)  # import fails
    with pytest.raises(ImportError, match=r'pip install "c3dxr\[plot\]"'):
        walking.c3d.plot("LASI")


def test_tolerance_sees_a_moved_curve(walking, tmp_path: Path) -> None:
    """The comparison is not so loose that another curve passes: the pelvis's cycle is not the heel's."""
    if REGENERATE:
        pytest.skip("references being regenerated")
    ax = walking.c3d.plot_cycles("LASI", axis="x")
    actual = tmp_path / "moved.png"
    ax.figure.savefig(actual, dpi=DPI)
    assert compare_images(str(REFERENCES / "cycles.png"), str(actual), tol=TOLERANCE) is not None


def test_curves_of_a_trial_without_frames(tmp_path: Path) -> None:
    """0 frames: the curves are drawn empty (it failed on the x range of no sample)."""
    import c3dxr
    from tests.support.synthetic import c3d_bytes

    (tmp_path / "e.c3d").write_bytes(c3d_bytes(np.zeros((0, 2, 3)), analogs=np.zeros((0, 4, 2))))
    ax = c3dxr.open_dataset(tmp_path / "e.c3d").c3d.plot("P1")
    assert [len(line.get_xdata()) for line in ax.get_lines()] == [0, 0, 0]  # x, y and z of P1
    plt.close("all")
