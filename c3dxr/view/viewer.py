"""The 3D viewer: one standalone HTML page that plays a trial, drawn by plotly.js.

Surface layer (see :mod:`c3dxr.view`): imports numpy, xarray, :mod:`c3dxr.analysis` and, inside
:func:`view`, plotly (the ``viewer`` extra), for the plotly.js bundle its wheel ships; the page
needs no network.

What the page holds (docs/viewing.md §3): the markers' coordinates as 16-bit steps of a grid
(per axis: ``low + step × (q + 32767)``, ``q = -32768`` for a missing marker; the step is the
largest range over 16 000 unless ``resolution`` is given), as second differences along the
frames, the two bytes of each value split into two planes, deflated (zlib) and base64-encoded;
the ground reaction vectors at the point rate (float32, deflated); plates' outlines, links,
events and labels as JSON.  The browser inflates the data with its own ``DecompressionStream``
and draws one frame at a time: no frame is ever encoded as JSON, and the data of 100 markers x
20 000 frames takes 6.4 MiB of the page besides plotly.js (docs/viewing.md §4).
"""

from __future__ import annotations

import base64
import html
import json
import os
import re
import zlib
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..analysis.event import events as event_table
from ..analysis.forceplate import forces as plate_forces
from ..analysis.forceplate import read_plates
from ..analysis.resample import point_rate
from ..error import C3DError
from ..extras import require

MISSING = -32768  # the 16-bit code of a missing marker
STEPS = 65534  # grid steps per axis at most: codes -32767 .. 32767
DEFAULT_STEPS = 16000  # the default grid: the largest axis range in 16 000 steps (0.375 mm for 6 m)
FORCE_LENGTH = 0.4  # the largest ground reaction is drawn this fraction of the scene's largest side
UP_AXES = ("x", "y", "z")
TEMPLATE = "viewer.html"
SCRIPT = "viewer.js"


class Viewer:
    """A trial's 3D viewer page: shown inline in Jupyter (JupyterLab, Notebook, VS Code) and saved
    as one HTML file.

    Parameters
    ----------
    page
        The standalone HTML page.
    height
        The height in pixels of the frame it is shown in inline.
    """

    def __init__(self, page: str, *, height: int = 600) -> None:
        self.html = page
        self.height = height

    def save(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
        """Write the page as one HTML file, which works offline.

        Parameters
        ----------
        path
            Where to write it.
        overwrite
            Replace an existing file (written beside it first, then renamed over it).

        Returns
        -------
        pathlib.Path
            The path written.

        Raises
        ------
        FileExistsError
            The file exists and ``overwrite`` is false.
        """
        target = Path(path)
        if target.exists() and not overwrite:
            raise FileExistsError(f"{target} exists; pass overwrite=True to replace it")
        partial = target.with_name(f".{target.name}.partial")
        partial.write_text(self.html, encoding="utf-8")
        os.replace(partial, target)
        return target

    @property
    def size(self) -> int:
        """The page's size in bytes (UTF-8)."""
        return len(self.html.encode("utf-8"))

    def _repr_html_(self) -> str:
        """The page in an iframe (its own document: its script runs in every notebook front end)."""
        return (
            f'<iframe srcdoc="{html.escape(self.html, quote=True)}" style="width: 100%; '
            f'height: {self.height}px; border: 0" sandbox="allow-scripts"></iframe>'
        )


def _deflated(data: bytes) -> str:
    return base64.b64encode(zlib.compress(data, 6)).decode("ascii")


def quantize(points: np.ndarray, resolution: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coordinates (frame, point, 3) as int16 grid codes (MISSING where any coordinate is NaN),
    with the grid's per-axis ``low`` and ``step``.

    Parameters
    ----------
    points
        Coordinates, NaN for a missing marker.
    resolution
        The grid step wanted, in the coordinates' units; by default the largest axis range over
        DEFAULT_STEPS.  An axis whose range needs more than 65534 such steps gets a coarser one.

    Returns
    -------
    codes, low, step
        ``codes`` (frame, point, 3) int16; a coordinate is ``low + step * (code + 32767)``,
        within ``step / 2`` of the original.
    """
    values = np.asarray(points, np.float64)
    missing: np.ndarray = np.asarray(np.isnan(values).any(axis=-1))
    finite = values[~missing]
    low = finite.min(axis=0) if finite.size else np.zeros(3)
    high = finite.max(axis=0) if finite.size else np.ones(3)
    wanted = float((high - low).max()) / DEFAULT_STEPS if resolution is None else float(resolution)
    if not wanted > 0 and resolution is not None:
        raise ValueError(f"resolution must be positive, not {resolution}")
    step = np.maximum(np.maximum((high - low) / STEPS, wanted), 1e-9)
    codes = np.rint((np.where(missing[..., None], low, values) - low) / step) - 32767
    codes = codes.astype(np.int16)
    codes[missing] = MISSING
    return codes, low, step


def second_differences(codes: np.ndarray) -> bytes:
    """Codes as second differences along the frames: what deflate packs best for smooth motion.

    Parameters
    ----------
    codes
        int16 codes (frame, ...); the two frames before the first are taken as 0.

    Returns
    -------
    bytes
        The differences modulo 2**16 per column of the flattened trailing dimensions, all low
        bytes then all high bytes.  The page undoes them per column:
        ``q = r + 2 q[f-1] - q[f-2]`` (modulo 2**16).
    """
    flat = codes.reshape(codes.shape[0], -1).astype(np.uint16).astype(np.int64)
    padded = np.concatenate([np.zeros((2, flat.shape[1]), np.int64), flat])
    residual = (padded[2:] - 2 * padded[1:-1] + padded[:-2]) % 65536
    pairs = residual.astype("<u2").reshape(-1).view(np.uint8).reshape(-1, 2)
    return pairs[:, 0].tobytes() + pairs[:, 1].tobytes()


def _reactions(ds: xr.Dataset, up: int) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """(frame, plate, 6) float32 centre of pressure and ground reaction at the point rate (NaN
    where unloaded), and the plates' outlines."""
    if not read_plates(ds, "ignore"):
        return np.zeros((ds.sizes["frame"], 0, 6), np.float32), []
    plates = plate_forces(ds)
    force = plates["force"].mean("subsample").transpose("frame", "platform", "axis").values
    cop = plates["centre_of_pressure"].mean("subsample").transpose("frame", "platform", "axis").values
    # the ground reaction points up out of the floor: flip a plate whose loads point down
    loaded = ~np.isnan(cop).any(axis=-1)
    for p in range(force.shape[1]):
        if np.nansum(force[loaded[:, p], p, up]) < 0:
            force[:, p] *= -1
    force = np.where(loaded[..., None], force, np.nan)
    outlines = [
        {"number": int(n), "corners": np.asarray(c, np.float64).tolist()}
        for n, c in zip(plates["platform"].values, plates["corners"].values, strict=True)
    ]
    return np.concatenate([cop, force], axis=-1).astype(np.float32), outlines


def _links(labels: list[str], links: Sequence[tuple[str, str]] | None, ds: xr.Dataset) -> list[list[int]]:
    """Marker links as index pairs: the given ones, else the Dataset's ``viewer_links`` attribute
    ("A-B" strings: what a saved viewer setup or a file's vendor group may provide)."""
    if links is None:
        stored = ds.attrs.get("viewer_links")
        items = [stored] if isinstance(stored, str) else list(stored or [])
        links = [tuple(s.split("-", 1)) for s in items if "-" in s]  # type: ignore[misc]
    index = {label: i for i, label in enumerate(labels)}
    pairs = []
    for a, b in links:
        missing = [m for m in (a, b) if m not in index]
        if missing:
            raise KeyError(f"link {a}-{b}: no point {missing[0]!r} in the Dataset")
        pairs.append([index[a], index[b]])
    return pairs


def payload(
    ds: xr.Dataset,
    *,
    links: Sequence[tuple[str, str]] | None = None,
    up: str = "z",
    title: str | None = None,
    resolution: float | None = None,
) -> dict[str, Any]:
    """What the page needs, as JSON-ready values (the data base64-encoded, see the module docstring).

    Parameters
    ----------
    ds
        The trial (``points`` (frame, point, axis); analogs and FORCE_PLATFORM for the forces).
    links
        Pairs of point labels joined by a line; the ``viewer_links`` attribute when None.
    up
        The vertical lab axis.
    title
        The page's title; the Dataset's ``source`` encoding or "C3D trial" when None.
    resolution
        The grid step of the coordinates, in their units (see :func:`quantize`).

    Returns
    -------
    dict
        The page's data.  Only markers are shown: points whose ``point_type`` is not "marker"
        (angles, forces, moments, powers) are left out.

    Raises
    ------
    C3DError
        No ``points`` variable of the design's shape, or no frame; unusable FORCE_PLATFORM
        parameters (see :func:`c3dxr.analysis.forceplate.forces`).
    KeyError
        A link naming a point the Dataset lacks.
    """
    if "points" not in ds or ds["points"].dims != ("frame", "point", "axis"):
        raise C3DError("the viewer needs a `points` variable (frame, point, axis)")
    if ds.sizes["frame"] == 0:
        raise C3DError("the viewer needs at least one frame; this Dataset has none")
    if up not in UP_AXES:
        raise ValueError(f"up must be one of {UP_AXES}, not {up!r}")
    markers = ds["points"]
    if "point_type" in ds.coords:  # angles, forces, moments... are no positions
        markers = markers.isel(point=np.flatnonzero(ds["point_type"].values == "marker"))
    points = markers.transpose("frame", "point", "axis").sel(axis=list(UP_AXES)).values
    codes, low, step = quantize(points, resolution)
    labels = [str(p) for p in markers["point"].values]
    reactions, plates = _reactions(ds, UP_AXES.index(up))
    table = event_table(ds)
    units = str(ds["points"].attrs.get("units", ds.attrs.get("POINT:UNITS", "")) or "")
    return {
        "title": title or str(ds.encoding.get("source", "")) or "C3D trial",
        "rate": point_rate(ds),
        "frames": np.asarray(ds["frame"].values, np.int64).tolist(),
        "time0": float(ds["time"].values[0]) if "time" in ds.coords else 0.0,
        "labels": labels,
        "units": units,
        "up": up,
        "low": low.tolist(),
        "high": (low + step * (_highest(codes) + 32767.0)).tolist(),
        "step": step.tolist(),
        "points": _deflated(second_differences(codes)),
        "links": _links(labels, links, ds),
        "plates": plates,
        "reactions": _deflated(reactions.astype("<f4").tobytes()),
        "force_scale": _force_scale(points, plates, reactions),
        "events": [
            {"time": float(r.time), "frame": int(r.frame), "label": r.label, "context": r.context}
            for r in table.itertuples()
        ],
    }


def _highest(codes: np.ndarray) -> np.ndarray:
    """The largest code per axis of the markers present (the grid's low end when none is)."""
    present = codes[codes[..., 0] != MISSING]
    return present.max(axis=0).astype(np.float64) if present.size else np.full(3, -32767.0)


def _force_scale(points: np.ndarray, plates: list[dict[str, Any]], reactions: np.ndarray) -> float:
    """Length units per newton: the largest reaction is drawn FORCE_LENGTH of the scene's largest side."""
    corners = np.array([c for p in plates for c in p["corners"]]).reshape(-1, 3)
    everything = np.concatenate([points.reshape(-1, 3), corners])
    span = float(np.nanmax(np.nanmax(everything, 0) - np.nanmin(everything, 0))) if np.isfinite(everything).any() else 1
    largest = float(np.nanmax(np.linalg.norm(reactions[..., 3:], axis=-1), initial=0.0)) if reactions.size else 0.0
    return FORCE_LENGTH * span / largest if largest > 0 else 0.0


def page(data: dict[str, Any], plotly_js: str) -> str:
    """The standalone page of a :func:`payload`, with the given plotly.js bundle inlined."""
    folder = resources.files(__package__)
    template = folder.joinpath(TEMPLATE).read_text(encoding="utf-8")
    script = folder.joinpath(SCRIPT).read_text(encoding="utf-8")
    data_json = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    parts = {
        "title": html.escape(data["title"]),
        "plotly": plotly_js.replace("</script", "<\\/script"),
        "data": data_json,
        "viewer": script,
    }
    return re.sub(r"\{\{(\w+)\}\}", lambda m: parts[m[1]], template)  # one pass: no part is searched


def view(
    ds: xr.Dataset,
    *,
    links: Sequence[tuple[str, str]] | None = None,
    up: str = "z",
    title: str | None = None,
    resolution: float | None = None,
    height: int = 600,
) -> Viewer:
    """The trial in an interactive 3D viewer: markers (labels on hover, or all with "labels"),
    links, the plates' outlines, the ground reaction from each centre of pressure, a time slider
    with play/pause and speed, the last event passed.

    Parameters
    ----------
    ds
        The trial.
    links
        Pairs of point labels joined by a line (``[("LASI", "RASI"), ...]``); the Dataset's
        ``viewer_links`` attribute (``"LASI-RASI"`` strings) when None.
    up
        The vertical lab axis: ``"z"`` (most labs) or ``"y"``.
    title
        The page's title.
    resolution
        The grid step of the coordinates in the page, in their units: by default the largest
        axis range over 16 000 (0.375 mm for a 6 m volume; finer costs size).
    height
        Pixels of the inline view in a notebook.

    Returns
    -------
    Viewer
        Shown inline by Jupyter; ``.save("trial.html")`` writes the standalone page.

    Raises
    ------
    ImportError
        plotly is not installed (the ``viewer`` extra).
    C3DError
        No ``points`` variable of the design's shape.
    KeyError
        A link naming a point the Dataset lacks.
    """
    offline = require("viewer", "ds.c3d.view", "plotly.offline")
    return Viewer(
        page(payload(ds, links=links, up=up, title=title, resolution=resolution), offline.get_plotlyjs()), height=height
    )
