"""Model layer: the only code that knows both C3D records and xarray.

:mod:`.decode` turns an open file into a Dataset, :mod:`.encode` turns a Dataset back into
records, :mod:`.lazy` holds the lazily decoded data variables (xarray ``BackendArray``), and
:mod:`.attributes` the attribute forms both directions share.  Modules here import the record
layer, numpy, pandas and xarray; never the surfaces or the analysis modules.
"""
