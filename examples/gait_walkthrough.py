"""Gait walk-through: a gait trial from file to plots and netCDF, one notebook cell at a time.

    python examples/gait_walkthrough.py [FILE.c3d]

Open a trial, find its heel markers and gait events whatever the system called them, look at
the gaps, get the ground reaction forces of its force plates, cut gait cycles at the foot
strikes, time-normalise them to 0-100 %, plot a heel trajectory and a vertical force, and
export to netCDF.

Real files name things differently: heel markers are ``LHEE``, ``LHeel``, ``LHEEL``,
``L_FCC``, ``LCA``, ``Subject:LHEE``...; foot strikes are ``Foot Strike`` in context ``Left`` (Vicon), ``LHS`` or
``LFS`` with no or a ``General`` context (Qualisys, others), ``Left Foot Strike``,
``Foot Strike1``...  The script recognises the common spellings (:func:`heel_markers`,
:func:`gait_events`), and where a file lacks something a step needs (heel markers, two
strikes of one foot, force plates) it says what is missing and goes on with the rest.

Without FILE it builds a small synthetic walk and writes it with ``c3dxr.to_c3d`` first, so it
runs anywhere.  Everything it writes goes to a temporary folder.  Plots need matplotlib (the
test extras install it); without it the script says so and skips them.
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

import c3dxr

OUT = Path(tempfile.mkdtemp(prefix="c3dxr-gait-"))
SIDES = ("Left", "Right")

# Gait event names, once a side prefix and a trailing number are taken off: strike, then off.
STRIKE_NAMES = {"foot strike", "heel strike", "foot contact", "initial contact", "fs", "hs", "ic", "fc"}
OFF_NAMES = {"foot off", "toe off", "fo", "to"}
HEEL = re.compile(r"^(?:.*:)?(?P<side>l|r|left|right)[ _.-]?(?:hee|heel|cal|calc|calcaneus|fcc|ca)$", re.IGNORECASE)


def heel_markers(ds: xr.Dataset) -> dict[str, str]:
    """The heel marker of each side found among the point labels: {"Left": "LHEE", ...}.

    A label is a heel marker when, past an optional ``Subject:`` prefix, it is a side (L, R,
    Left, Right) followed by HEE, HEEL, CAL, CALC, CA or FCC (the ISB name of the calcaneus, as
    Qualisys and AnyBody label it), in any case and with an optional separator.  Model outputs (POINT:ANGLES and the like) are not markers and are skipped."""
    found: dict[str, str] = {}
    types = ds.point_type.values if "point_type" in ds.coords else ["marker"] * ds.sizes["point"]
    for label, kind in zip(ds.point.values, types, strict=True):
        match = HEEL.match(str(label).strip())
        if match and str(kind) == "marker":
            side = "Left" if match["side"].lower().startswith("l") else "Right"
            found.setdefault(side, str(label))
    return found


def _event_side_and_kind(label: str, context: str) -> tuple[str, str] | None:
    """("Left" / "Right", "Foot Strike" / "Foot Off") for a gait event, None for another."""
    name = re.sub(r"\s*\d+$", "", label.strip())  # "Foot Strike1" -> "Foot Strike"
    side = context.strip().title() if context.strip().title() in SIDES else None
    words = re.match(r"^(left|right)\s+(.*)$", name, re.IGNORECASE)  # "Left Foot Strike"
    if words:
        side, name = words[1].title(), words[2]
    elif side is None and re.match(r"^[LR][A-Z]{2}$", name):  # "LHS", "RTO", "LFS"
        side, name = ("Left" if name[0] == "L" else "Right"), name[1:]
    kind = "Foot Strike" if name.lower() in STRIKE_NAMES else "Foot Off" if name.lower() in OFF_NAMES else None
    return (side, kind) if side is not None and kind is not None else None


def gait_events(ds: xr.Dataset) -> xr.Dataset:
    """The Dataset with its gait events relabelled the way ``ds.c3d.gait_cycles`` reads them:
    label "Foot Strike" or "Foot Off", context "Left" or "Right".  Other events keep their
    label and context."""
    if ds.sizes.get("event", 0) == 0:
        return ds
    labels = [str(v) for v in ds.event_label.values]
    contexts = [str(v) for v in ds.event_context.values] if "event_context" in ds.coords else [""] * len(labels)
    for i, (label, context) in enumerate(zip(labels, contexts, strict=True)):
        known = _event_side_and_kind(label, context)
        if known is not None:
            contexts[i], labels[i] = known
    return ds.assign_coords(event_label=("event", labels), event_context=("event", contexts))


def synthetic_walk(path: Path) -> None:
    """Three strides of a walk at 1.2 m/s: heel, toe and pelvis markers at 100 Hz, two force
    plates (FORCE_PLATFORM TYPE 2, Fx Fy Fz Mx My Mz at 1000 Hz, z down as real plates have
    it), and Vicon-style Foot Strike / Foot Off events for each side."""
    rate, sub, period, stance = 100.0, 10, 1.1, 0.62  # Hz, samples per frame, s, fraction of the cycle
    t = np.arange(300) / rate  # frames 1..300
    strikes = {"Left": np.array([0.30, 1.40, 2.50]), "Right": np.array([0.85, 1.95])}
    markers, names = [], []
    for side, first in (("Left", 0.30), ("Right", 0.85)):
        phase = np.mod(t - first, period) / period
        swing = np.clip((phase - stance) / (1 - stance), 0, 1)
        lift = np.where(phase > stance, np.sin(np.pi * swing), 0.0)
        y = 100.0 if side == "Left" else -100.0
        # the foot rests during stance and catches up with the body (1.2 m/s) during swing
        steps = np.floor((t - first) / period) + swing
        x = 1320.0 * (steps + 1)
        markers += [
            np.stack([x, np.full_like(t, y), 40 + 90 * lift], -1),
            np.stack([x + 180, np.full_like(t, y), 30 + 60 * lift], -1),
        ]
        names += [side[0] + "HEE", side[0] + "TOE"]
    for name, y in (("LASI", 120.0), ("RASI", -120.0)):
        markers.append(np.stack([1200 * t + 300, np.full_like(t, y), 950 + 15 * np.cos(4 * np.pi * t / period)], -1))
        names.append(name)
    points = np.stack(markers, axis=1)
    points[120:127, names.index("RTOE")] = np.nan  # a short occlusion
    # each plate is under one stance: plate 1 the first left, plate 2 the first right
    ts = (np.arange(300)[:, None] + np.arange(sub)[None, :] / sub) / rate
    channels = np.zeros((300, sub, 12))
    for plate, (side, k) in enumerate((("Left", 0), ("Right", 0))):
        on = (ts - strikes[side][k]) / (stance * period)
        load = np.where((on >= 0) & (on <= 1), np.sin(np.pi * np.clip(on, 0, 1)), 0.0)
        channels[..., 6 * plate + 0] = 60 * load * np.cos(np.pi * np.clip(on, 0, 1))  # Fx
        channels[..., 6 * plate + 2] = -720 * load * (1 + 0.15 * np.sin(2 * np.pi * np.clip(on, 0, 1)))  # Fz
    events = [(side, "Foot Strike", s) for side, times in strikes.items() for s in times]
    events += [
        (side, "Foot Off", s + stance * period)
        for side, times in strikes.items()
        for s in times
        if s + stance * period < t[-1]
    ]
    trial = xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points.astype(np.float32), {"units": "mm"}),
            "analogs": (("frame", "subsample", "channel"), channels.astype(np.float32)),
        },
        coords={
            "frame": np.arange(1, 301),
            "point": names,
            "axis": ["x", "y", "z"],
            "channel": [f"{q}{p}" for p in (1, 2) for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")],
            "units": ("channel", ["N", "N", "N", "Nmm", "Nmm", "Nmm"] * 2),
            "event_context": ("event", [e[0] for e in events]),
            "event_label": ("event", [e[1] for e in events]),
            "event_time": ("event", [e[2] for e in events]),
        },
        attrs={
            "POINT:RATE": np.float32(rate),
            "FORCE_PLATFORM:USED": np.int16(2),
            "FORCE_PLATFORM:TYPE": np.array([2, 2], np.int16),
            "FORCE_PLATFORM:CHANNEL": np.arange(1, 13, dtype=np.int16),  # (6, 2) in Fortran order
            # (3, 4, 2) in Fortran order: plate z down, so corner 1 (+x, +y of the plate) is at the
            # lab's largest x and smallest y; plate 1 under the left foot's first stance, 2 the right's
            "FORCE_PLATFORM:CORNERS": np.array(
                [
                    [[x, y, 0.0] for x, y in ((1700, y0), (1100, y0), (1100, y0 + 300), (1700, y0 + 300))]
                    for y0 in (0, -300)
                ],
                np.float32,
            ).reshape(-1),
            "FORCE_PLATFORM:ORIGIN": np.array([0, 0, -40] * 2, np.float32),
        },
    )
    c3dxr.to_c3d(trial, path)


# %% 1. Open the trial ------------------------------------------------------------------------
if len(sys.argv) > 1:
    path = Path(sys.argv[1])
else:
    path = OUT / "synthetic_walk.c3d"
    synthetic_walk(path)
    print("no file given: wrote a synthetic walk")
ds = c3dxr.open_dataset(path)
print(
    f"{path.name}: {ds.sizes['frame']} frames at {float(ds.attrs.get('POINT:RATE', 0)):g} Hz, "
    f"{ds.sizes['point']} points, {ds.sizes['channel']} analog channels"
)
missing: list[str] = []  # what the file lacks for a step, said at the end

# %% 2. Heel markers by name ------------------------------------------------------------------
heels = heel_markers(ds)
if heels:
    heel_z = ds.points.sel(point=list(heels.values()), axis="z")
    print(f"\nheel markers {heels}; height ({ds.points.attrs.get('units', '')}), first frames:")
    print(heel_z.isel(frame=slice(0, 3)).values.round(1))
    print(
        f"\n{next(iter(heels.values()))} as a table:\n",
        ds.c3d.to_dataframe("points")[next(iter(heels.values()))].head(3),
    )
else:
    missing.append("heel markers (a label such as LHEE, RHeel, L_FCC)")

# %% 3. Gaps ----------------------------------------------------------------------------------
if ds.sizes["point"]:
    gaps = ds.c3d.gaps()
    fraction = ds.c3d.valid_fraction()
    print(f"\n{len(gaps)} gaps; least complete points:")
    print(fraction.sortby(fraction).isel(point=slice(0, 3)).to_series().round(3))

# %% 4. Ground reaction forces ----------------------------------------------------------------
plates = None
if ds.sizes["channel"]:
    try:
        plates = ds.c3d.platforms()  # lab frame, at the analog rate: (frame, subsample, platform, axis)
    except c3dxr.C3DError as exc:
        missing.append(f"usable force plates ({exc})")
if plates is not None and plates.sizes["platform"]:
    vertical = plates.force.sel(axis="z").mean("subsample")  # at the point rate
    print("\nplates", plates.platform.values.tolist(), "types", plates.type.values.tolist())
    print("peak vertical force per plate (N):", vertical.max("frame").values.round(1))
elif plates is not None or not ds.sizes["channel"]:
    plates = None
    missing.append("force plates (FORCE_PLATFORM:USED > 0, types 1-4)")

# %% 5. Events and gait cycles ----------------------------------------------------------------
ds = gait_events(ds)
print("\nevents:\n", ds.c3d.events().to_string() if ds.sizes.get("event", 0) else "(none)")
cycles = ds.c3d.gait_cycles()
normalised = None
if len(cycles):
    print("\ngait cycles:\n", cycles.round(3).to_string())
    first = cycles.iloc[0]
    one = ds.c3d.between("Foot Strike", "Foot Strike", context=first.context)  # the first cycle, frames cut
    print(f"\nfirst {first.context} cycle: frames {int(one.frame[0])}-{int(one.frame[-1])}")
    normalised = ds.c3d.cycles(samples=101)  # every cycle on 0-100 %, stacked along "cycle"
    if set(heels) >= set(normalised.cycle_context.values):
        z = normalised.points.sel(axis="z")
        own_heel = xr.DataArray([heels[str(side)] for side in normalised.cycle_context.values], dims="cycle")
        heel_height = z.sel(point=own_heel)  # (cycle, percent): each cycle's own side
        print("mean heel height over the cycle, every 20 %:", heel_height.mean("cycle").values[::20].round(1))
else:
    missing.append("two foot strikes of one foot (events such as Foot Strike / Left, LHS, LFS, Left Foot Strike)")

# %% 6. Plots ---------------------------------------------------------------------------------
try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    print("\nmatplotlib is not installed: no plots (pip install matplotlib)")
else:
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for side, name in heels.items():
        top.plot(ds.time, ds.points.sel(point=name, axis="z"), label=f"{side} heel ({name})")
    for row in ds.c3d.events().itertuples():
        if row.label in ("Foot Strike", "Foot Off"):
            top.axvline(row.time, color="k" if row.label == "Foot Strike" else "0.6", lw=0.8, ls="--")
    top.set(ylabel="height", title="heel trajectories; dashed: foot strikes (dark) and foot offs")
    if heels:
        top.legend()
    if plates is not None:
        flat = plates.force.sel(axis="z").stack(sample=("frame", "subsample"))  # the analog samples in order
        sample_time = flat.time + flat.subsample / c3dxr.resample.analog_rate(ds)
        for k, number in enumerate(plates.platform.values):
            bottom.plot(sample_time, flat.isel(platform=k), lw=0.6, label=f"plate {number}")
        bottom.legend(fontsize="small")
    bottom.set(xlabel="time (s)", ylabel="vertical force (N)")
    fig.tight_layout()
    fig.savefig(OUT / "trajectory_and_force.png", dpi=80)
    plt.close("all")
    print("\nplots:", ", ".join(sorted(p.name for p in OUT.glob("*.png"))))

# %% 7. Export to netCDF ----------------------------------------------------------------------
ds.to_netcdf(OUT / "gait.nc", engine="h5netcdf")
written = [OUT / "gait.nc"]
if normalised is not None:
    normalised.drop_vars([v for v in normalised.coords if v.startswith("header_event")]).to_netcdf(
        OUT / "cycles.nc", engine="h5netcdf"
    )
    with xr.open_dataset(OUT / "cycles.nc", engine="h5netcdf") as back:
        assert back.points.dims == ("cycle", "percent", "point", "axis")
    written.append(OUT / "cycles.nc")
print("\nwrote", ", ".join(str(p) for p in written))
if missing:
    print(f"\n{path.name} lacks, for some steps: " + "; ".join(missing))
