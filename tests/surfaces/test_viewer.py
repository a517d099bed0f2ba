"""The 3D viewer (c3dxr.view.viewer): its binary encoding, its page, and the page in a real browser.

The encoding is checked by decoding it here in numpy (the inverse written out: running sums
modulo 2**16 of the two byte planes) against the trial's coordinates, within half a grid step.

The browser test opens the exported page of the generated walking trial
(tests/support/walking.py) in Debian's headless Chromium (tests/support/browser.py), and
- reads the coordinates the page decoded for several frames (same half-step bound);
- moves the slider with mouse clicks and takes screenshots: in swing (frame 11, 0.1 s) no red
  pixel of the ground-reaction vector, in stance (0.6 s, the 700 N peak) a red vector whose
  lowest pixel is at the plate outline's centre (the centre of pressure: the plate centre) and
  which rises above it (up the screen); the blue marker pixels move between the two frames;
- checks the event shown, play / pause and the labels switch;
- and that the page logged no error.
It skips, with the reason, where Chromium is absent or cannot start.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
import time
import zlib
from base64 import b64decode
from pathlib import Path

import numpy as np
import pytest

from c3dxr import C3DError
from c3dxr.cli import main
from c3dxr.view.viewer import MISSING, payload, quantize, second_differences
from tests.support.browser import start_browser
from tests.support.walking import PEAK, STANCE

pytest.importorskip("plotly")

MARKER_RGB = (31, 119, 180)  # the markers' colour in viewer.js
FORCE_RGB = (214, 39, 40)  # the ground reaction's
PLATE_RGB = (85, 85, 153)  # the plates' outlines
COLOUR_TOLERANCE = 30  # per channel: anti-aliased edges are left out, line cores kept


def undo_differences(planes: np.ndarray, frames: int) -> np.ndarray:
    """int16 codes (frame, column) from the two byte planes of second differences: twice a running
    sum, modulo 2**16 (the inverse of taking second differences with two zero frames before)."""
    n = planes.size // 2
    residual = (planes[:n].astype(np.uint64) | (planes[n:].astype(np.uint64) << 8)).reshape(frames, -1)
    codes = np.cumsum(np.cumsum(residual, axis=0), axis=0) % 65536  # uint64 wraps at a multiple of 2**16
    return codes.astype(np.uint16).view(np.int16)


def decode_points(data: dict) -> np.ndarray:
    """The page's marker coordinates (frame, point, 3), NaN where missing."""
    planes = np.frombuffer(zlib.decompress(b64decode(data["points"])), np.uint8)
    codes = undo_differences(planes, len(data["frames"])).reshape(len(data["frames"]), -1, 3)
    coords = np.asarray(data["low"]) + np.asarray(data["step"]) * (codes + 32767.0)
    coords[codes[..., 0] == MISSING] = np.nan
    return coords


def test_quantize_within_half_a_step() -> None:
    rng = np.random.default_rng(1)
    points = rng.uniform(-3000, 3000, (50, 7, 3))
    points[:, :, 2] /= 10  # a small vertical range: its own, finer, step
    points[3, 2] = np.nan
    points[10:20, 5, 1] = np.nan  # one coordinate missing makes the marker missing
    for resolution in (None, 0.01, 2.0):
        codes, low, step = quantize(points, resolution)
        assert codes.dtype == np.int16 and (codes[3, 2] == MISSING).all() and (codes[10:20, 5] == MISSING).all()
        back = low + step * (codes + 32767.0)
        valid = codes[..., 0] != MISSING
        assert (np.abs(back[valid] - points[valid]) <= step / 2 * (1 + 1e-9)).all()
        spans = points[valid].max(axis=0) - points[valid].min(axis=0)
        wanted = spans.max() / 16000 if resolution is None else resolution
        # the step wanted, unless 65534 steps do not cover an axis (0.01 over 6000 does not)
        assert step == pytest.approx(np.maximum(wanted, spans / 65534))


def test_second_differences_undone() -> None:
    codes = np.array([[[-32768, 32767, 0]], [[32767, -32768, 1]], [[0, 0, -1]], [[5, -7, 300]]], np.int16)
    planes = np.frombuffer(second_differences(codes), np.uint8)  # wraps both ways
    assert undo_differences(planes, 4).tolist() == codes.reshape(4, 3).tolist()


def test_payload_of_the_trial(walking) -> None:
    data = payload(walking, links=[("LASI", "RASI")])
    assert data["labels"] == ["LASI", "RASI", "LKNE", "LHEE"]  # the angle point is no position
    assert data["links"] == [[0, 1]]
    # the markers' extent: x 0 (LASI at 0 s) .. 2040 (LKNE at 1.99 s), y -120 .. 130 (LKNE's
    # 100 + 30 sin), z 60 (LHEE) .. 950 (pelvis)
    extent = np.array([data["low"], data["high"]])
    assert extent == pytest.approx(np.array([[0, -120, 60], [2040, 130, 950]]), abs=max(data["step"]))
    assert data["frames"] == list(range(1, 201)) and data["rate"] == 100.0
    points = walking["points"].sel(point=data["labels"]).values
    assert np.nanmax(np.abs(decode_points(data) - points)) <= max(data["step"]) / 2 + 1e-3  # float32 input
    reactions = np.frombuffer(zlib.decompress(b64decode(data["reactions"])), "<f4").reshape(200, 1, 6)
    stance = int(round(np.mean(STANCE) * 100))  # frame index of the peak
    assert reactions[stance, 0, :3] == pytest.approx([700, 0, 0], abs=1e-3)  # centre of pressure
    assert reactions[stance, 0, 5] == pytest.approx(PEAK, rel=2e-3)  # the ground reaction points up
    assert np.isnan(reactions[10, 0]).all()  # swing: unloaded
    # the largest reaction is drawn 0.4 of the largest side: x from 0 (LASI at t = 0) to 2040
    # (LKNE at 1.99 s)
    peak = float(np.nanmax(reactions[..., 5]))
    assert data["force_scale"] * peak == pytest.approx(0.4 * 2040, rel=1e-3)
    assert [(e["label"], e["context"]) for e in data["events"]][:2] == [
        ("Foot Strike", "Left"),
        ("Foot Strike", "Right"),
    ]
    assert data["plates"][0]["corners"][0] == [1000.0, 200.0, 0.0]


def test_bad_links_and_axes(walking) -> None:
    with pytest.raises(KeyError, match="no point 'XYZ'"):
        payload(walking, links=[("LASI", "XYZ")])
    with pytest.raises(ValueError, match="up must be"):
        payload(walking, up="w")


def test_no_frames_or_no_points(walking) -> None:
    with pytest.raises(C3DError, match="at least one frame"):
        payload(walking.isel(frame=slice(0, 0)))
    with pytest.raises(C3DError, match="needs a `points` variable"):
        payload(walking.drop_vars("points"))


def test_links_from_the_dataset(walking) -> None:
    assert payload(walking.assign_attrs(viewer_links=["LASI-RASI", "LKNE-LHEE"]))["links"] == [[0, 1], [2, 3]]


def test_without_plotly(walking, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "plotly.offline", None)
    with pytest.raises(ImportError, match=r'pip install "c3dxr\[viewer\]"'):
        walking.c3d.view()


def test_page_and_notebook_view(walking, tmp_path: Path) -> None:
    viewer = walking.c3d.view(links=[("LASI", "RASI")])
    path = viewer.save(tmp_path / "trial.html")
    text = path.read_text()
    assert text.startswith("<!DOCTYPE html>")
    assert not [k for k in ("title", "plotly", "data", "viewer") if "{{" + k + "}}" in text]  # every part filled in
    assert viewer.size == path.stat().st_size
    assert '<iframe srcdoc="&lt;!DOCTYPE html&gt;' in viewer._repr_html_()
    with pytest.raises(FileExistsError, match="overwrite=True"):
        viewer.save(path)
    path.write_text("old")
    assert viewer.save(path, overwrite=True).read_text() == text and sorted(p.name for p in tmp_path.iterdir()) == [
        "trial.html"
    ]


def test_cli_view(walking, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    source = Path(walking.encoding["source"])
    out = tmp_path / "trial.html"
    assert main(["view", str(source), "-o", str(out), "--link", "LASI-RASI"]) == 0
    assert out.stat().st_size > 1000 and f"{out}:" in capsys.readouterr().err
    assert main(["view", str(source), "-o", str(out)]) == 1
    assert "exists" in capsys.readouterr().err
    assert main(["view", str(source), "-o", str(tmp_path / "b.html"), "--link", "LASI-NOPE"]) == 1
    assert "no point 'NOPE'" in capsys.readouterr().err


# -- in the browser -------------------------------------------------------------------------


def pixels(png: bytes, rgb: tuple[int, int, int]) -> np.ndarray:
    """(row, column) of the pixels within COLOUR_TOLERANCE of a colour."""
    from PIL import Image

    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), np.int16)
    close = (np.abs(image - np.array(rgb)) <= COLOUR_TOLERANCE).all(axis=-1)
    return np.argwhere(close)


@pytest.fixture(scope="module")
def page(walking, tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("page") / "trial.html"
    walking.c3d.view(links=[("LASI", "RASI"), ("LKNE", "LHEE")]).save(path)
    browser, reason = start_browser(width=900, height=650)
    if browser is None:
        pytest.skip(reason)
    with browser:
        browser.open(path)
        browser.wait_for("window.c3dxrViewer && (window.c3dxrViewer.ready || window.c3dxrViewer.error)")
        yield browser


def slide_to(browser, fraction: float) -> int:
    """Click the slider at a fraction of its width; the frame index it then shows."""
    left, width, middle = browser.box("#c3dxr-slider")
    browser.click(left + 8 + fraction * (width - 16), middle)  # the thumb's centre travels width - its size
    browser.wait_for("window.c3dxrViewer.frame === Number(document.querySelector('#c3dxr-slider').value)")
    browser.settled()
    return int(browser.evaluate("window.c3dxrViewer.frame"))


def test_page_starts_without_errors(page) -> None:
    assert page.evaluate("window.c3dxrViewer.error") is None
    assert page.evaluate("window.c3dxrViewer.ready") is True
    assert page.errors == []


def test_page_decodes_the_coordinates(page, walking) -> None:
    step = max(page.evaluate("JSON.parse(document.getElementById('c3dxr-data').textContent).step"))
    labels = ["LASI", "RASI", "LKNE", "LHEE"]
    for frame in (0, 57, 199):
        shown = np.array(page.evaluate(f"window.c3dxrViewer.coordinates({frame})"), np.float64).T
        assert np.abs(shown - walking["points"].sel(point=labels).values[frame]).max() <= step / 2 + 1e-3


def test_slider_markers_and_force_vector(page) -> None:
    swing = slide_to(page, 10 / 199)
    assert abs(swing - 10) <= 2 and swing / 100 < STANCE[0]
    swing_png = page.screenshot()
    stance = slide_to(page, 60 / 199)
    assert STANCE[0] + 0.1 < stance / 100 < STANCE[1] - 0.1  # well inside the stance
    stance_png = page.screenshot()

    assert len(pixels(swing_png, FORCE_RGB)) == 0  # no load: no vector
    red = pixels(stance_png, FORCE_RGB)
    assert len(red) > 40, "no ground reaction vector in stance"
    plate = pixels(stance_png, PLATE_RGB)
    assert len(plate) > 40, "no plate outline"
    # the vector starts at the centre of pressure, the plate centre, and rises above it
    bottom = red[red[:, 0].argmax()]
    assert np.hypot(*(bottom - plate.mean(axis=0))) < 25
    assert red[:, 0].min() < plate[:, 0].min() - 40

    blue_swing, blue_stance = pixels(swing_png, MARKER_RGB), pixels(stance_png, MARKER_RGB)
    assert len(blue_swing) > 20 and len(blue_stance) > 20
    # the walker moved 0.5 m between the two frames
    assert np.hypot(*(blue_stance.mean(axis=0) - blue_swing.mean(axis=0))) > 15
    assert "Left Foot Strike" in page.evaluate("document.getElementById('c3dxr-event').textContent")
    assert page.errors == []


def test_play_pause_and_labels(page) -> None:
    start = slide_to(page, 0.0)
    left, width, middle = page.box("#c3dxr-play")
    page.click(left + width / 2, middle)
    page.wait_for(f"window.c3dxrViewer.frame > {start + 5}", timeout=20)
    assert page.evaluate("window.c3dxrViewer.playing()") is True
    page.click(left + width / 2, middle)
    assert page.evaluate("window.c3dxrViewer.playing()") is False
    left, width, middle = page.box("#c3dxr-labels")
    page.click(left + width / 2, middle)
    page.wait_for("document.getElementById('c3dxr-scene').data[0].mode === 'markers+text'")
    assert page.errors == []


def test_benchmark_smoke_run(tmp_path: Path) -> None:
    """benchmarks/viewer.py still runs (500 frames, one page load, half a second of playback); its figures are not checked."""
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "viewer.py"
    command = [sys.executable, str(script), "--smoke", "--play", "0.5", "--loads", "1", "--out", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-4000:]
    figures = json.loads((tmp_path / "viewer.json").read_text())
    assert figures["frames"] == 500 and figures["parts_bytes"]["plotly.js"] > 1_000_000
    assert "page:" in result.stdout and ("time to first frame" in result.stdout or "skipped" in result.stdout)


def test_notebook_iframe_runs(walking, tmp_path: Path) -> None:
    """What a notebook shows (``_repr_html_``: the page in a sandboxed srcdoc iframe) draws the
    markers and the plate: its pixels appear in the host page's screenshot."""
    host = tmp_path / "notebook.html"
    host.write_text(
        f"<!DOCTYPE html><html><body style='margin:0'>{walking.c3d.view(height=600)._repr_html_()}</body></html>"
    )
    browser, reason = start_browser(width=900, height=650)
    if browser is None:
        pytest.skip(reason)
    with browser:
        browser.open(host)
        for _ in range(120):  # up to a minute: the frame's script is not reachable from the host page
            png = browser.screenshot()
            if len(pixels(png, MARKER_RGB)) > 20 and len(pixels(png, PLATE_RGB)) > 40:
                break
            time.sleep(0.5)
        else:
            pytest.fail("the notebook view drew no markers or no plate in a minute")
        assert browser.errors == []
