"""A small generated walking trial whose every value is known, for the viewing tests (test helper).

Two seconds at 100 Hz.  Four markers walk along +x at WALK mm/s (pelvis at 950 mm, a knee
marker swinging in y), except the left heel LHEE, which stands still at the centre of force
plate 1 from the left foot strike at STANCE[0] s to the foot off at STANCE[1] s (and walks
before and after).  Plate 1 (type 2, lab-aligned, its surface centre at PLATE_CENTRE, z up)
carries Fz = PEAK · sin(π (t − strike) / stance) during that stance, nothing else (the centre of
pressure at the plate centre: zero moments about it, and about the transducer origin straight
below).  An ANGLE point LKneeAngles carries degrees (POINT:ANGLES).  Events: left strikes at
0.3 and 1.3 s, left off at 0.9 s, right strikes at 0.8 and 1.8 s, right off at 1.4 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

import c3dxr

RATE, SUB, FRAMES = 100.0, 10, 200
WALK = 1000.0  # mm/s along +x
STANCE = (0.3, 0.9)  # s: left foot strike .. left foot off, LHEE on plate 1
PLATE_CENTRE = np.array([700.0, 0.0, 0.0])  # mm
PLATE_HALF = np.array([300.0, 200.0])  # mm, along x and y
PEAK = 700.0  # N
LABELS = ["LASI", "RASI", "LKNE", "LHEE", "LKneeAngles"]


def trial_dataset() -> xr.Dataset:
    """The trial as a Dataset built from arrays (``to_c3d`` writes it; see the module docstring)."""
    t = np.arange(FRAMES) / RATE
    x = WALK * t
    # LHEE: walks to the plate centre at the strike, stays, walks on from the foot off
    heel_x = np.where(t < STANCE[0], x - WALK * STANCE[0], np.where(t <= STANCE[1], 0.0, x - WALK * STANCE[1]))
    heel_x = heel_x + PLATE_CENTRE[0]
    points = np.stack(
        [
            np.stack([x, np.full(FRAMES, 120.0), np.full(FRAMES, 950.0)], -1),
            np.stack([x, np.full(FRAMES, -120.0), np.full(FRAMES, 950.0)], -1),
            np.stack([x + 50, 100 + 30 * np.sin(2 * np.pi * t), np.full(FRAMES, 500.0)], -1),
            np.stack([heel_x, np.zeros(FRAMES), np.full(FRAMES, 60.0)], -1),
            np.stack([60 * np.sin(2 * np.pi * t) + 20, np.zeros(FRAMES), np.zeros(FRAMES)], -1),
        ],
        axis=1,
    ).astype(np.float32)
    ta = (np.arange(FRAMES)[:, None] + np.arange(SUB) / SUB) / RATE
    phase = (ta - STANCE[0]) / (STANCE[1] - STANCE[0])
    fz = np.where((phase >= 0) & (phase <= 1), PEAK * np.sin(np.pi * np.clip(phase, 0, 1)), 0.0)
    zero = np.zeros_like(fz)
    analogs = np.stack([zero, zero, fz, zero, zero, zero], -1).astype(np.float32)
    cx, cy, cz = PLATE_CENTRE
    hx, hy = PLATE_HALF
    corners = np.array(  # c1 +x+y, c2 -x+y, c3 -x-y, c4 +x-y (Fortran order: 3 per corner)
        [cx + hx, cy + hy, cz, cx - hx, cy + hy, cz, cx - hx, cy - hy, cz, cx + hx, cy - hy, cz], np.float32
    )
    return xr.Dataset(
        {
            "points": (("frame", "point", "axis"), points, {"units": "mm"}),
            "analogs": (("frame", "subsample", "channel"), analogs),
        },
        coords={
            "point": LABELS,
            "point_type": ("point", ["marker"] * 4 + ["angle"]),
            "axis": ["x", "y", "z"],
            "channel": ["Fx1", "Fy1", "Fz1", "Mx1", "My1", "Mz1"],
            "units": ("channel", ["N", "N", "N", "Nmm", "Nmm", "Nmm"]),
            "event_time": ("event", [0.3, 0.8, 0.9, 1.3, 1.4, 1.8]),
            "event_label": (
                "event",
                ["Foot Strike", "Foot Strike", "Foot Off", "Foot Strike", "Foot Off", "Foot Strike"],
            ),
            "event_context": ("event", ["Left", "Right", "Left", "Left", "Right", "Right"]),
        },
        attrs={
            "POINT:RATE": RATE,
            "FORCE_PLATFORM:USED": np.int16(1),
            "FORCE_PLATFORM:TYPE": np.array([2], np.int16),
            "FORCE_PLATFORM:CORNERS": corners,
            "FORCE_PLATFORM:ORIGIN": np.array([0, 0, -40], np.float32),
            "FORCE_PLATFORM:CHANNEL": np.arange(1, 7, dtype=np.int16),
        },
    )


def walking_trial(folder: Path) -> xr.Dataset:
    """The trial written as ``folder/walking.c3d`` and opened (loaded) from there."""
    path = Path(folder) / "walking.c3d"
    if not path.exists():
        c3dxr.to_c3d(trial_dataset(), path)
    return c3dxr.open_dataset(path).load()
