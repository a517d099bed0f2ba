"""Virtual-store layer: C3D files published as virtual zarr stores, without converting them.

A trial, or a whole study, is described as zarr arrays whose chunks are byte ranges of the
original C3D files, decoded by the ``c3dxr`` codec that this package registers with zarr (v3)
and numcodecs (docs/virtual.md).  Anyone with c3dxr installed then opens the store with
``xr.open_zarr`` and gets the values of :func:`c3dxr.open_dataset`.

* :func:`kerchunk_references` / :func:`study_references`: kerchunk references (zarr format 2,
  fsspec's ``reference://``) of a file / of a folder or list of files, one group per trial;
* :func:`study_to_icechunk`: the same study written into an Icechunk repository (zarr format 3);
* :class:`C3DParser`: VirtualiZarr's parser (``virtualizarr.open_virtual_dataset``);
* :func:`describe_trial`: the description they are all written from.

The layer sits beside the surfaces: it imports the record and model layers and the optional
zarr, numcodecs, virtualizarr and icechunk (the ``virtual`` extra).  Its names load on first
use (PEP 562), so that zarr and numcodecs, which import the codec modules from their
registries, load neither the reference builders nor VirtualiZarr or Icechunk.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .icechunk import study_to_icechunk
    from .kerchunk import kerchunk_references, study_references
    from .parser import C3DParser
    from .reference import VirtualArray, VirtualTrial, describe_trial

_LAZY = {
    "kerchunk_references": "kerchunk",
    "study_references": "kerchunk",
    "study_to_icechunk": "icechunk",
    "C3DParser": "parser",
    "describe_trial": "reference",
    "VirtualArray": "reference",
    "VirtualTrial": "reference",
}


def __getattr__(name: str) -> Any:
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'c3dxr.virtual' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


__all__ = [
    "C3DParser",
    "VirtualArray",
    "VirtualTrial",
    "describe_trial",
    "kerchunk_references",
    "study_references",
    "study_to_icechunk",
]
