"""Record layer: C3D's own structures as numpy records, with no xarray import.

:mod:`.processor` (byte order and float codec per processor type), :mod:`.header`,
:mod:`.parameter`, :mod:`.frames` (the frame layout and the point / analog codecs, with the
compiled ``_framecodec``), :mod:`.rotation` (the ROTATION section), :mod:`.source` (where a
file's bytes come from: the only code that reads them), :mod:`.reader`
(:class:`~.reader.C3DFile`), :mod:`.writer` (records back to bytes, written atomically),
:mod:`.sink` (those bytes to file objects and URLs) and :mod:`.threads` (the worker pool both
directions use).  Modules here import numpy, the standard library, :mod:`c3dxr.error` and each
other only (fsspec, an optional dependency, inside functions of :mod:`.source`).
"""
