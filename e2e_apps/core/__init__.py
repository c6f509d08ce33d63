"""The compact filter core: learned point-pattern filters trained from sample programs.

Conventions (used by the whole package)
---------------------------------------
* Points are float arrays ``(N, D)`` in ``[0, 1)^D`` — batches ``(B, N, D)`` inside torch — and live
  on the torus (periodic) unless a function says otherwise.
* Mean spacing ``h = N^(-1/D)``; the filter's receptive field is ``reach * h``, so one filter serves
  any ``N``.
* Randomness is explicit: every stochastic function takes ``seed``; the same seed gives the same
  output on the same device, and no global RNG state is touched.

Modules: :mod:`.points` (torus, initialisations), :mod:`.neighbours` (periodic kNN),
:mod:`.filter` (the RBF / radial filter), :mod:`.losses` (spectrum, PCF, anisotropy, discrepancy and
their targets), :mod:`.program` (operators and the sample-program parser), :mod:`.train`
(optimisation) and :mod:`.files` (filter files and the shipped registry).

This package imports torch, numpy and scipy only — never the applications, images or meshes.
"""
