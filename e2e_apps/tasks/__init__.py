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
loss is the squared-RMSE ratio to white noise that ``scripts/bench_task.py`` reports.

Families
--------
* :class:`~e2e_apps.tasks.envmap.EnvmapFamily` (``"envmap:PATH|DIR"``): irradiance of
  equirectangular environment maps for random normals (concentric map + Malley's method, 64
  samples per estimate in the shipped filter).
* :class:`~e2e_apps.tasks.font.GlyphFamily` (``"font[:NAME|FILE]"``): coverage of pixels on
  glyph edges (16 samples per pixel in the shipped filter).

Importing this package registers both with the sample-program language, so that
``task(s, family="envmap:assets/envmaps")`` parses (:func:`e2e_apps.core.program.register_task`);
``family(spec)`` builds a family from the same spec string.
"""
from ..core.program import register_task, task_family as family
from ..errors import InputError
from .base import Integrands, TaskFamily, bilinear, pad_image

__all__ = ["Integrands", "TaskFamily", "family", "pad_image", "bilinear"]


def _envmap(arg):
    from .envmap import EnvmapFamily

    if not arg:
        raise InputError("task 'envmap' needs a file or folder, e.g. 'envmap:assets/envmaps'")
    return EnvmapFamily.from_path(arg)


def _font(arg):
    from .font import DEFAULT_FONT, GlyphFamily

    return GlyphFamily(arg or DEFAULT_FONT)


register_task("envmap", _envmap)
register_task("font", _font)
