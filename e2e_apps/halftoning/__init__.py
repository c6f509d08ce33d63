"""Halftoning: dither masks and ordered / error-diffusion dithering, numpy in, numpy out.

- :mod:`.masks`: mask sources behind one registry (:func:`load_mask`): ``learned``,
  ``void-and-cluster``, ``bayer``, ``white`` or a file; :func:`rank_normalise`.
- :mod:`.dither`: :func:`halftone` (ordered dithering with a tiled mask, K levels, RGB with
  decorrelated channels, alpha kept; or to a fixed palette), :func:`palette_indices` and
  :func:`error_diffusion` (:mod:`.diffusion`'s numba kernels; :func:`floyd_steinberg`).
- :mod:`.palettes` (:func:`load_palette`), :mod:`.mixing` (ordered dithering to a palette),
  :mod:`.colour` (opponent space, OKLab, the blurred CIEDE2000 measure).
- :mod:`.export`: :func:`export_mask` to 16-bit PNG/TIFF, EXR, ``.npy`` or an ImageMagick
  threshold map (``.xml``).
"""
from .dither import error_diffusion, floyd_steinberg, halftone, palette_indices
from .export import export_mask, imagemagick_thresholds
from .palettes import load_palette, palette_names
from .levels import rank_normalise
from .masks import (DEFAULT_MASK, DEFAULT_MASK_SIZE, bayer, bayer_matrix, load_mask, load_mask_file, mask_names,
                    white_noise)

__all__ = ["halftone", "floyd_steinberg", "error_diffusion", "palette_indices", "load_palette", "palette_names",
           "dither_mask", "load_mask", "load_mask_file", "mask_names",
           "rank_normalise", "void_and_cluster", "bayer", "bayer_matrix", "white_noise", "export_mask",
           "imagemagick_thresholds", "DEFAULT_MASK", "DEFAULT_MASK_SIZE"]


def __getattr__(name):  # void_and_cluster (numba): imported when first asked for
    if name == "void_and_cluster":
        from .vac import void_and_cluster

        return void_and_cluster
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


def dither_mask(size, seed=0, method=DEFAULT_MASK, blur=None):
    """A tileable dither mask of ``size`` (int or ``(H, W)``) with values in ``(0, 1)``, exact
    uniform levels. ``method``: ``void-and-cluster`` (default, see :data:`DEFAULT_MASK`; the
    shipped 64²..512² masks load at once, other sizes are made on demand), ``learned``, ``bayer``,
    ``white``. ``blur``: a blur spec (``"gaussian:S"``, ``"binomial:K"``, ``"box:K"``, a kernel
    ``.npy`` or array; :mod:`.blur`) for the void-and-cluster mask matched to that blur
    (:func:`e2e_apps.halftoning.viewer.matched_mask`)."""
    if blur is None:
        return load_mask(method, size=size, seed=seed)
    return load_mask(method, size=size, seed=seed, blur=blur)
