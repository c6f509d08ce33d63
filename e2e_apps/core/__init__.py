"""The compact filter core: applying learned point-pattern filters, numpy in, numpy out.

Conventions (used by the whole package)
---------------------------------------
* Points are float arrays ``(N, D)`` in ``[0, 1)^D`` (batches ``(B, N, D)``) and live on the torus
  (periodic) unless a function says otherwise.
* Mean spacing ``h = N^(-1/D)``; the filter's receptive field is ``reach * h``, so one filter serves
  any ``N``.
* Randomness is explicit: every stochastic function takes ``seed``; the same seed gives the same
  output on the same device, and no global RNG state is touched.

Modules: :mod:`.record` (a filter as plain data), :mod:`.files` (filter files and the shipped
registry), :mod:`.apply` (the one way to apply a filter), :mod:`.fastpath` and :mod:`.cells` (the
compiled update and its cell-list neighbour search), :mod:`.spectral` (the global stage),
:mod:`.grid` (gridded patterns: dither masks), :mod:`.adaptive` (importance-driven density),
:mod:`.sampling` (``sample``), :mod:`.points` (torus, initialisations), :mod:`.neighbours`
(periodic pair lists) and :mod:`.memory`.

This package imports numpy, scipy and numba only — never torch (training is
:mod:`e2e_apps.training`), the applications, images or meshes.
"""
