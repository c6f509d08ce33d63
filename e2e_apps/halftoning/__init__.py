"""Halftoning: dither masks and ordered / error-diffusion dithering, numpy in, numpy out.

- :mod:`.masks`: mask sources behind one registry (:func:`load_mask`): ``learned``,
  ``void-and-cluster``, ``bayer``, ``white`` or a file; :func:`rank_normalise`.
- :mod:`.dither`: :func:`halftone` (ordered dithering with a tiled mask, K levels, RGB with
  decorrelated channels, alpha kept; or to a fixed palette), :func:`palette_indices` and
  :func:`error_diffusion` (:mod:`.diffusion`'s numba kernels; :func:`floyd_steinberg`).
- :mod:`.palettes` (:func:`load_palette`), :mod:`.mixing` (ordered dithering to a palette),
  :mod:`.colour` (opponent space, OKLab, the blurred CIEDE2000 measure).
- :mod:`.export`: :func:`export_mask` to 16-bit PNG/TIFF, EXR, ``.npy`` or an ImageMagick
  threshold map (``.xml``); ``export_stack`` for space-time stacks.
- :mod:`.spacetime` (spatiotemporal masks, ``dither_mask(..., frames=T)``), :mod:`.vectors`
  (vector-valued masks) and :mod:`.stmetrics` (FAST's error measures).
"""
from ..errors import InputError
from ..names import MASK_VALUES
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


def dither_mask(size, seed=0, method=DEFAULT_MASK, blur=None, frames=None, temporal=None, values=None):
    """A tileable dither mask of ``size`` (int or ``(H, W)``) with values in ``(0, 1)``, exact
    uniform levels. ``method``: ``void-and-cluster`` (default, see :data:`DEFAULT_MASK`; the
    shipped 64²..512² masks load at once, other sizes are made on demand), ``learned``, ``bayer``,
    ``white``. ``blur``: a blur spec (``"gaussian:S"``, ``"binomial:K"``, ``"box:K"``, a kernel
    ``.npy`` or array; :mod:`.blur`) for the void-and-cluster mask matched to that blur
    (:func:`e2e_apps.halftoning.viewer.matched_mask`).

    ``frames=T`` makes a spatiotemporal mask ``(T, H, W)`` instead, tileable in x, y and t, each
    slice exact uniform levels (:func:`e2e_apps.halftoning.spacetime.spacetime_mask`): made for
    ``blur`` (default ``gaussian:1.3435``) times ``temporal`` (``ema:ALPHA``, ``box:K``,
    ``gaussian:S`` or ``none``; default ``ema:0.1``); ``values``: ``scalar`` (default) or a vector
    kind (``vec2``, ``circle``, ``sphere``, ``hemisphere-cosine``; frame by frame, ``(T, H, W, C)``,
    :mod:`.vectors`)."""
    if frames is None:
        if temporal is not None or values is not None:
            raise InputError("temporal and values apply to spatiotemporal masks only; give frames=T as well "
                             "(e.g. dither_mask(128, frames=64, temporal='ema:0.1'))")
        if blur is None:
            return load_mask(method, size=size, seed=seed)
        return load_mask(method, size=size, seed=seed, blur=blur)
    from ..names import mask_name
    from .spacetime import spacetime_mask

    if mask_name(method)[0] != "void-and-cluster":
        raise InputError(f"spatiotemporal masks (frames=T) are made by their own method; leave method at "
                         f"its default, got method={method!r}")
    values = "scalar" if values is None else values
    blur = "gaussian:1.3435" if blur is None else blur
    temporal = "ema:0.1" if temporal is None else temporal
    if values != "scalar" and values in MASK_VALUES:
        from .vectors import vector_stack

        return vector_stack(size, frames, values, blur=blur, temporal=temporal, seed=seed)
    return spacetime_mask(size, frames, blur=blur, temporal=temporal, values=values, seed=seed)
