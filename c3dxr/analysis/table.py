"""pandas DataFrames of a Dataset's variables, and back.

:func:`to_dataframe` gives one variable as a table indexed by time:

- ``form="wide"``: a row per frame (per analog sample for a variable with a ``subsample``
  dimension, indexed by its ``sample_time``), a column per remaining label: a
  (``point``, ``axis``) MultiIndex for ``points``, ``point`` for ``residuals`` and
  ``camera_masks``, ``channel`` for ``analogs``;
- ``form="long"``: tidy, a row per value, with columns ``frame`` (and ``subsample``), one
  per remaining dimension, and ``value``.

:func:`from_dataframe` turns either form back into a Dataset holding that variable.  The round
trip is exact: values and dtype, labels, frame numbers, ``time``, and the coordinates along the
column dimensions (units, descriptions, …), which ride in ``DataFrame.attrs`` together with
POINT:RATE, ANALOG:RATE and the variable's attributes.  A table that lost those attrs (written
to CSV, say) still comes back: frames from ``round(time × POINT:RATE) + 1`` (docs/format.md §7.5),
the rate from the time step when not given.

Analysis layer; imports numpy, pandas, xarray and :mod:`.resample`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import xarray as xr

from .resample import analog_rate, frame_origin, point_rate

ROW_DIMS = ("frame", "subsample")
ROW_LEVELS = ("frame", "subsample", "time")  # the index levels of a wide table (subsample for analog data)
TIME_DECIMALS = 12
# the column dimensions of each variable, for a table whose column names were lost (CSV)
VARIABLE_COLUMNS = {
    "points": ["point", "axis"],
    "residuals": ["point"],
    "camera_masks": ["point"],
    "analogs": ["channel"],
}
AXIS_SEPARATOR = ":"  # flat column names of points: "LASI:x" (the CLI's CSV and parquet)
TIME_COORD = {"units": "s", "long_name": "time of the frame on the EVENT:TIMES clock"}


def to_dataframe(ds: xr.Dataset, variable: str = "points", *, form: str = "wide") -> pd.DataFrame:
    """One variable of ``ds`` as a DataFrame indexed by time (the forms: see the module docstring).

    Parameters
    ----------
    ds
        The Dataset.
    variable
        A variable along ``frame``: ``"points"``, ``"residuals"``, ``"camera_masks"``,
        ``"analogs"``, or any other.
    form
        ``"wide"`` (a row per frame or analog sample, a column per label) or ``"long"`` (a row per
        value).

    Returns
    -------
    pandas.DataFrame
        Indexed by ``time`` (s); ``DataFrame.attrs`` carries what :func:`from_dataframe` needs to
        rebuild the variable exactly.

    Raises
    ------
    ValueError
        When ``form`` is neither, the variable has no ``frame`` dimension, or the point rate is
        unknown.
    KeyError
        When ``ds`` has no ``variable``.
    """
    if form not in ("wide", "long"):
        raise ValueError(f"form must be 'wide' or 'long', not {form!r}")
    da = ds[variable]
    if "frame" not in da.dims:
        raise ValueError(f"{variable} has no frame dimension; it has {da.dims}")
    rows = [d for d in ROW_DIMS if d in da.dims]
    cols = [d for d in da.dims if d not in ROW_DIMS]
    ordered = da.transpose(*rows, *cols)
    n_frames = da.sizes["frame"]
    n_sub = da.sizes.get("subsample", 1)
    frames = np.asarray(ds["frame"].values, dtype=np.int64)
    rate = point_rate(ds)
    time = np.asarray(ds["time"].values, dtype=np.float64) if "time" in ds.coords else (frames - 1) / rate
    subsample = np.arange(n_sub, dtype=np.int64)
    attrs: dict[str, Any] = {
        "variable": variable,
        "dims": list(da.dims),
        "POINT:RATE": rate,
        "frame_origin": frame_origin(ds),
        "attrs": dict(da.attrs),
        "dtype": str(da.dtype),
        "subsamples": n_sub,
        "frame_range": [int(frames[0]) if n_frames else 1, n_frames],  # for a table without rows
        "coords": {
            name: (c.dims[0], np.asarray(c.values), dict(c.attrs))
            for name, c in da.coords.items()
            if c.ndim == 1 and c.dims[0] in cols and name != c.dims[0]
        },
    }
    if "subsample" in rows:
        attrs["ANALOG:RATE"] = analog_rate(ds)
        # a frame's first sample at its own time; the others rounded to 1e-12 s, so that they
        # print as the decimals they are (0.01625, not 0.016250000000000001)
        later = np.round(time[:, None] + subsample[None, 1:] / attrs["ANALOG:RATE"], TIME_DECIMALS)
        row_time = np.concatenate([time[:, None], later], axis=1).reshape(-1)
    else:
        row_time = time
    row_levels = {"frame": np.repeat(frames, n_sub)}
    if "subsample" in rows:
        row_levels["subsample"] = np.tile(subsample, n_frames)
    labels = [np.asarray(ds[d].values) if d in ds.coords else np.arange(da.sizes[d]) for d in cols]
    attrs["labels"] = dict(zip(cols, labels, strict=True))
    n_rows, n_cols = n_frames * n_sub, int(np.prod([len(v) for v in labels], dtype=np.int64))
    values = ordered.values.reshape(n_rows, n_cols)
    if form == "wide":
        if len(cols) > 1:
            columns: pd.Index = pd.MultiIndex.from_product(labels, names=cols)
        elif cols:
            columns = pd.Index(labels[0], name=cols[0])
        else:
            columns = pd.Index([variable])
        index = pd.MultiIndex.from_arrays([*row_levels.values(), row_time], names=[*row_levels, "time"])
        df = pd.DataFrame(values, index=index, columns=columns, copy=False)
    else:
        grids = np.meshgrid(*[np.arange(len(v)) for v in labels], indexing="ij") if cols else []
        repeat = n_cols if cols else 1
        data: dict[str, Any] = {"frame": np.repeat(np.repeat(frames, n_sub), repeat)}
        if "subsample" in rows:
            data["subsample"] = np.repeat(np.tile(subsample, n_frames), repeat)
        for dim, v, grid in zip(cols, labels, grids, strict=True):
            data[str(dim)] = np.tile(v[grid.reshape(-1)], n_rows)
        data["value"] = values.reshape(-1)
        df = pd.DataFrame(data, index=pd.Index(np.repeat(row_time, repeat), name="time"))
    df.attrs.update(attrs)
    return df


def _unique(values: Any) -> np.ndarray:
    """Labels in order of first appearance."""
    return np.asarray(pd.unique(pd.Series(np.asarray(values))))


def from_dataframe(
    df: pd.DataFrame,
    *,
    variable: str | None = None,
    rate: float | None = None,
    analog_rate: float | None = None,
) -> xr.Dataset:
    """A Dataset holding the variable of a :func:`to_dataframe` table (either form).

    Without the table's attrs the variable is told by the column names (``point`` × ``axis``:
    points, ``channel``: analogs), POINT:RATE by the time step, ANALOG:RATE as POINT:RATE ×
    subsamples.  Frames missing between the first and the last row are NaN (0 for an integer
    variable).

    Parameters
    ----------
    df
        A table of :func:`to_dataframe`, possibly read back from a file.
    variable
        The variable's name; by default the table's ``attrs["variable"]`` or the one its columns
        tell.
    rate
        POINT:RATE in Hz; by default the table's attrs or its time step.
    analog_rate
        ANALOG:RATE in Hz, for a table of analog samples; by default the table's attrs or
        POINT:RATE × subsamples.

    Returns
    -------
    xarray.Dataset
        The variable with its ``frame`` (and ``subsample``) index, ``time`` and the coordinates the
        table carried.

    Raises
    ------
    ValueError
        When a rate is needed and cannot be told (pass ``rate=`` or ``analog_rate=``).
    """
    attrs = df.attrs
    long = "value" in df.columns and not isinstance(df.columns, pd.MultiIndex)
    if not long:
        df = _wide_rows_indexed(df)
    levels = {name: df.index.get_level_values(name).to_numpy() for name in df.index.names if name in ROW_LEVELS}
    if long:
        cols = [c for c in df.columns if c not in ("frame", "subsample", "value")]
    else:
        df = _named_columns(df, variable or attrs.get("variable"), "subsample" in levels)
        cols = [n for n in df.columns.names if n is not None]
    stored_dims = list(attrs.get("dims", []))
    if variable is None:
        variable = attrs.get("variable") or (
            "analogs" if cols == ["channel"] else "points" if cols == ["point", "axis"] else "value"
        )
    has_sub = (
        "subsample" in stored_dims
        or (long and "subsample" in df.columns)
        or "subsample" in levels
        or (not stored_dims and cols == ["channel"])
    )
    times = np.asarray(levels["time"] if "time" in levels else df.index.values, dtype=np.float64)
    rate = float(rate or attrs.get("POINT:RATE") or _rate_from_rows(df, long, has_sub, levels, times))
    origin = int(attrs.get("frame_origin", 1))

    if long:
        values = df["value"].to_numpy()
        labels = [_unique(df[c]) for c in cols]
        positions = [pd.Index(lab).get_indexer(df[c]) for c, lab in zip(cols, labels, strict=True)]
    else:
        values = df.to_numpy()
        if isinstance(df.columns, pd.MultiIndex):
            labels = [_unique(df.columns.get_level_values(i)) for i in range(df.columns.nlevels)]
            positions = [pd.Index(lab).get_indexer(df.columns.get_level_values(i)) for i, lab in enumerate(labels)]
        elif cols:
            labels = [np.asarray(df.columns)]
            positions = [np.arange(len(df.columns))]
        else:
            labels, positions = [], []
    labels, positions = _stored_order(cols, labels, positions, attrs.get("labels", {}))
    if values.size == 0 and "dtype" in attrs:
        values = values.astype(attrs["dtype"])
    if has_sub:
        a_rate = float(analog_rate or attrs.get("ANALOG:RATE") or 0.0)
        if long and "frame" in df.columns and "subsample" in df.columns or {"frame", "subsample"} <= set(levels):
            source = df if long else levels
            frames, subs = np.asarray(source["frame"], np.int64), np.asarray(source["subsample"], np.int64)
            n_sub = int(subs.max()) + 1 if subs.size else int(attrs.get("subsamples", 1))
            a_rate = a_rate or rate * n_sub
        else:
            if not a_rate:
                raise ValueError("ANALOG:RATE is unknown: pass analog_rate=")
            n_sub = int(round(a_rate / rate))
            # sample_time · ANALOG:RATE = (frame − origin) · subsamples + subsample
            k = np.floor(times * a_rate + 0.5).astype(np.int64)
            frames, subs = k // n_sub + origin, k % n_sub
    else:
        n_sub = 1
        if long and "frame" in df.columns:
            frames = df["frame"].to_numpy(np.int64)
        elif "frame" in levels:
            frames = np.asarray(levels["frame"], np.int64)
        else:
            frames = np.floor(times * rate + 0.5).astype(np.int64) + origin
        subs = np.zeros(len(frames), dtype=np.int64)

    empty_range = attrs.get("frame_range", [1, 0])  # a table without rows: the frames it had
    first = int(frames.min()) if frames.size else int(empty_range[0])
    n_frames = int(frames.max()) - first + 1 if frames.size else int(empty_range[1])
    shape = [n_frames, *([n_sub] if has_sub else []), *(len(v) for v in labels)]
    if values.dtype == object:
        values = values.astype(np.float64)
    fill = np.nan if np.issubdtype(values.dtype, np.floating) else 0
    out = np.full(shape, fill, dtype=values.dtype)
    frame_pos = frames - first
    if long:
        index = (frame_pos, *((subs,) if has_sub else ()), *positions)
        out[index] = values
    else:
        row = (frame_pos, *((subs,) if has_sub else ()))
        out[row] = (
            values.reshape(len(df), *(len(v) for v in labels)) if not positions else _place(values, labels, positions)
        )

    frame_numbers = np.arange(first, first + n_frames, dtype=np.int64)
    time = (frame_numbers - origin) / rate
    at_row = subs == 0
    time[frame_pos[at_row]] = times[at_row]  # the table's own times where it has them
    dims = ["frame", *(["subsample"] if has_sub else []), *cols]
    coords: dict[str, Any] = {"frame": ("frame", frame_numbers), "time": ("frame", time, dict(TIME_COORD))}
    if has_sub:
        coords["subsample"] = ("subsample", np.arange(n_sub, dtype=np.int64))
    for dim, lab in zip(cols, labels, strict=True):
        coords[dim] = (dim, lab)
    stored_labels = attrs.get("labels", {})
    for name, (dim, value, *coord_attrs) in attrs.get("coords", {}).items():  # onto the labels they were recorded for
        if dim in cols and dim in stored_labels and np.array_equal(coords[dim][1], stored_labels[dim]):
            coords[name] = (dim, np.asarray(value), *coord_attrs)
    order = stored_dims if set(stored_dims) == set(dims) else dims
    da = xr.DataArray(out, dims=dims, coords=coords, attrs=dict(attrs.get("attrs", {}))).transpose(*order)
    ds_attrs: dict[str, Any] = {"POINT:RATE": rate}
    if has_sub:
        ds_attrs["ANALOG:RATE"] = attrs.get("ANALOG:RATE", a_rate)
    return xr.Dataset({variable: da}, attrs=ds_attrs)


def _stored_order(
    cols: list[str], labels: list[np.ndarray], positions: list[np.ndarray], stored: dict[str, np.ndarray]
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The labels of each column dimension in the order ``to_dataframe`` recorded (so reordered
    or dropped columns land where they were, and an empty table keeps its labels), when the
    table's labels are among the recorded ones; else the table's own order."""
    out_labels, out_positions = [], []
    for dim, lab, pos in zip(cols, labels, positions, strict=True):
        known = np.asarray(stored[dim]) if dim in stored else None
        if known is not None and len(pd.Index(known).unique()) == len(known):
            where = pd.Index(known).get_indexer(lab)
            if (where >= 0).all():
                out_labels.append(known)
                out_positions.append(where[pos])
                continue
        out_labels.append(lab)
        out_positions.append(pos)
    return out_labels, out_positions


def _place(values: np.ndarray, labels: list[np.ndarray], positions: list[np.ndarray]) -> np.ndarray:
    """Wide values (rows, columns) as (rows, *label sizes), columns put where their labels say
    (a product of labels in any order; missing combinations NaN / 0)."""
    fill = np.nan if np.issubdtype(values.dtype, np.floating) else 0
    out = np.full((values.shape[0], *(len(v) for v in labels)), fill, dtype=values.dtype)
    index: tuple[Any, ...] = (slice(None), *positions)
    out[index] = values
    return out


def _rate_from_rows(
    df: pd.DataFrame, long: bool, has_sub: bool, levels: dict[str, np.ndarray], times: np.ndarray
) -> float:
    """POINT:RATE of a table without attrs: frames per second between its frames' rows (the
    frame numbers from the index or a column), else from its time step."""
    frames = levels.get("frame", df["frame"].to_numpy() if long and "frame" in df.columns else None)
    if frames is not None:
        frames = np.asarray(frames, np.float64)
        first = np.asarray(levels.get("subsample", df["subsample"] if long and "subsample" in df.columns else 0)) == 0
        f, t = frames[first] if first.ndim else frames, times[first] if first.ndim else times
        order = np.unique(f, return_index=True)[1]
        f, t = f[order], t[order]
        if f.size >= 2:
            return float(np.median(np.diff(f) / np.diff(t)))
    unique = np.unique(times)
    if unique.size < 2:
        raise ValueError("the point rate is unknown: pass rate=")
    step = float(np.median(np.diff(unique)))
    if not has_sub:
        return 1.0 / step
    if long and "subsample" in df.columns:
        return 1.0 / step / (int(df["subsample"].max()) + 1)
    raise ValueError("the point rate of an analog table is unknown: pass rate=")


def _two_header_rows(df: pd.DataFrame) -> pd.DataFrame:
    """A points table written by ``to_csv`` (two header rows, ``point`` and ``axis``, then a row
    naming the index columns) and read back by a plain ``pd.read_csv``, which took the first
    header row for the columns (repeats renamed ``LASI.1``, ``LASI.2``) and the other two for
    data: the table with ``LASI:x`` columns and the index columns named.  Any other table as it is."""
    if isinstance(df.columns, pd.MultiIndex) or len(df) < 2 or not len(df.columns) or str(df.columns[0]) != "point":
        return df
    first, second = df.iloc[0].tolist(), df.iloc[1].tolist()
    if first[0] != "axis" or "time" not in second:
        return df
    n_index = second.index("time") + 1  # frame, (subsample,) time
    names = [str(c) for c in df.columns[n_index:]]
    axes = [str(a) for a in first[n_index:]]
    labels, cells = [], []
    for j, (name, axis) in enumerate(zip(names, axes, strict=True)):
        start = j - "xyz".index(axis) if axis in ("x", "y", "z") else -1
        label = names[start] if 0 <= start and axes[start] == "x" else None
        if label is None or (name != label and not name.startswith(f"{label}.")):
            raise ValueError(
                "the points table's two header rows (point, axis) were read as one: read it with "
                "pd.read_csv(path, header=[0, 1], index_col=[0, 1]) or write it with LASI:x columns"
            )
        labels.append(label)
        cells.append(f"{label}{AXIS_SEPARATOR}{axis}")
    table = df.iloc[2:].set_axis([str(c) for c in second[:n_index]] + cells, axis=1)
    return table.apply(pd.to_numeric).reset_index(drop=True)


def _wide_rows_indexed(df: pd.DataFrame) -> pd.DataFrame:
    """A wide table read back from CSV without ``index_col`` (``frame``, ``subsample`` and
    ``time`` as its first columns) with those as its index levels, as ``to_dataframe`` made it."""
    df = _two_header_rows(df)
    if isinstance(df.columns, pd.MultiIndex) or "time" not in df.columns:
        return df
    rows = [c for c in ROW_LEVELS if c in df.columns]
    return df.set_index(rows)


def _named_columns(df: pd.DataFrame, variable: str | None, has_sub: bool) -> pd.DataFrame:
    """Columns named by their dimensions when CSV lost the names: ``point`` × ``axis`` from
    flat ``LASI:x`` names (or ``variable="points"``), else the variable's one dimension
    (``channel`` for analog data, told by a ``subsample`` level too; ``point`` for residuals
    and camera masks)."""
    if isinstance(df.columns, pd.MultiIndex) or df.columns.name is not None or not len(df.columns):
        return df
    names = [str(c) for c in df.columns]
    flat_points = all(AXIS_SEPARATOR in n and n.rsplit(AXIS_SEPARATOR, 1)[1] in ("x", "y", "z") for n in names)
    if variable == "points" or variable is None and flat_points and not has_sub:
        if not flat_points:
            raise ValueError(f"points columns are named POINT{AXIS_SEPARATOR}AXIS (LASI:x), not {names[:3]}")
        pairs = [tuple(n.rsplit(AXIS_SEPARATOR, 1)) for n in names]
        return df.set_axis(pd.MultiIndex.from_tuples(pairs, names=["point", "axis"]), axis=1)
    if variable is None:
        if not has_sub:
            raise ValueError(
                "the table's columns lost their names (CSV): pass variable= (residuals, camera_masks, ...)"
            )
        variable = "analogs"
    dims = VARIABLE_COLUMNS.get(variable, ["channel" if has_sub else "point"])
    return df.rename_axis(columns=dims[0])
