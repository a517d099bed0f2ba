"""Analysis on the Dataset: the modules behind the ``ds.c3d`` accessor.

:mod:`.resample` (analog and point rates), :mod:`.table` (pandas tables), :mod:`.event`
(events and cycles), :mod:`.gap` (missing marker segments), :mod:`.forceplate` (force, moment
and centre of pressure per plate), :mod:`.filter` (Butterworth filters), :mod:`.fill` (gap
filling), :mod:`.emg` (EMG envelopes, RMS, normalisation) and :mod:`.optional` (scipy, the
``analysis`` extra, imported on use).  Layer: analysis; imports numpy, pandas, xarray, scipy
(through :mod:`.optional` only) and the errors module, never the record or model layers.
"""
