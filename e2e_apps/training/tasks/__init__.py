"""Task-discrepancy integrand families for the ``task`` loss: environment-map lighting and glyph
coverage.

A *family* is a source of integrands ``f_t : [0, 1)² → R`` with known integrals. Its ``draw(count,
rng)`` returns an :class:`Integrands` batch; every integrand value is a bilinear fetch from an
image, so estimates are differentiable in the points.

The loss (the seed's task discrepancy)
--------------------------------------
For points ``x_j``, ``j = 1..N``, each estimate of ``f_t`` uses a fresh random toroidal
(Cranley–Patterson) shift ``δ`` uniform in ``[0, 1)²``::

    I_t ≈ (1/N) Σ_j f_t(wrap(x_j + δ))          error e = estimate − ∫ f_t

Every pattern of a batch estimates every integrand of the step with its own shift. The loss is
the mean squared error over integrands and patterns, divided by white noise's expected mean
squared error on the same integrands, ``mean_t(Var f_t) / N``: white noise scores 1, and the
loss is the squared-RMSE ratio to white noise that ``scripts/bench/bench_task.py`` reports.

Families
--------
* :class:`~.envmap.EnvmapFamily` (``"envmap:PATH|DIR"``): irradiance of
  equirectangular environment maps for random normals (concentric map + Malley's method, 64
  samples per estimate in the shipped filter).
* :class:`~.font.GlyphFamily` (``"font[:NAME|FILE]"``): coverage of pixels on
  glyph edges (16 samples per pixel in the shipped filter).

The sample-program language finds both through :data:`e2e_apps.names.TASK_FAMILIES` (nothing is
registered on import); ``family(spec)`` builds a family from the same spec string, e.g.
``task(s, family="envmap:assets/envmaps")``.
"""
from ..program import task_family as family
from .base import Integrands, TaskFamily, bilinear, pad_image

__all__ = ["Integrands", "TaskFamily", "family", "pad_image", "bilinear"]
