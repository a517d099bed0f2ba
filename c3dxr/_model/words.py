"""The stored analog words of a float-storage source file, for a rewrite that keeps them.

Float storage decodes a sample as ``float32(stored x factor)``.  When the factor (ANALOG:SCALE x
GEN_SCALE) is not a power of two, two neighbouring stored floats can decode to the same
float32 value (about a quarter of them, for a factor like 0.1), so no encoding of the decoded
values alone can tell which of the two the file held: dividing back gives one of them, a
different word in some 10-15% of samples, although the values read back are identical.  The
decoder therefore notes the source file's path in the ``analogs`` variable's encoding, and the
writer takes the source's own word for every sample whose value is still exactly what that
word decodes to (compared bit for bit, in the same layout and scales), and the encoded value
everywhere else.  A missing, moved or changed source file only costs the exactness of the
words, never the values: a word is kept only where it decodes to the value being written.

Model layer; imports numpy, xarray and the record layer.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import xarray as xr

from .._records.frames import FrameLayout
from .._records.reader import C3DFile
from ..error import C3DError

SOURCE_ENCODING = "c3d_source_path"  # in ds["analogs"].encoding: the float-storage file it was read from


def copied_as_is(factor: np.ndarray, offset: np.ndarray) -> bool:
    """Whether the samples are stored as they are (every factor 1 and offset 0), so encoding
    gives back every stored float.  Any other factor may not: besides the collisions above, a
    factor of -1 (GEN_SCALE -1) decodes a stored -0.0 to +0.0, which encodes as +0.0."""
    return bool(np.all(np.asarray(factor) == 1) and np.all(np.asarray(offset) == 0))


def source_words(
    ds: xr.Dataset,
    layout: FrameLayout,
    factor: np.ndarray,
    offset: np.ndarray,
) -> Callable[[int, int], np.ndarray | None] | None:
    """A function giving the source's stored analog words of output frames ``start:stop``
    (None where the source does not hold them), or None when there is no usable source.

    Parameters
    ----------
    ds
        The Dataset being written; its ``analogs`` encoding names the source.
    layout
        The layout being written (float storage): the source must have the same.
    factor, offset
        The per-channel float32 factor (SCALE x GEN_SCALE) and the OFFSET being written; the
        source's must be the same.  The Dataset's ``frame`` numbers say which source frames
        each frame written was read from.
    """
    if "analogs" not in ds or not layout.is_float or not layout.channel_count:
        return None
    path = ds["analogs"].encoding.get(SOURCE_ENCODING)
    if path is None or copied_as_is(factor, offset):
        return None
    try:
        source = C3DFile.open(path, errors="ignore")
    except (OSError, C3DError):
        return None
    d = source.data
    with np.errstate(invalid="ignore", over="ignore"):
        source_factor = (d.analog_scale * d.gen_scale).astype(np.float32)
    if (
        d.layout.dtype["analogs"] != layout.dtype["analogs"]
        or not np.array_equal(source_factor, np.asarray(factor, np.float32))
        or not np.array_equal(d.analog_offset, np.asarray(offset, np.float64))
    ):
        source.close()
        return None
    if "frame" not in ds.coords or not ds.sizes["frame"]:
        source.close()
        return None
    numbers = np.asarray(ds.variables["frame"][:2].values)  # the first two: the step is constant (checked)
    step = int(numbers[1] - numbers[0]) if len(numbers) >= 2 else 1
    origin = int(numbers[0]) - d.first_frame  # the source's position of the first frame written

    def words(start: int, stop: int) -> np.ndarray | None:
        low, high = origin + start * step, origin + (stop - 1) * step + 1
        if low < 0 or high > d.frame_count or stop <= start:
            return None
        return source.raw_frames(low, high)["analogs"][::step]

    return words
