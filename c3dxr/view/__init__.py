"""Looking at a trial: quick matplotlib plots (:mod:`c3dxr.view.plot`) and the 3D viewer
(:mod:`c3dxr.view.viewer`).

A surface layer above :mod:`c3dxr.analysis`: it may import the analysis modules, xarray, numpy
and pandas, and its optional dependencies (matplotlib for the plots, plotly for the viewer) only
inside the functions that need them, through :func:`c3dxr.extras.require`, so that
``import c3dxr`` never needs them.
"""
