"""Ordered dithering with a tiled mask and error diffusion, to K levels per channel or to a fixed
palette. Numpy in, numpy out.

Conventions shared by :func:`halftone`, :func:`error_diffusion` and :func:`palette_indices`:

- ``image`` is ``(H, W)`` or ``(H, W, C)`` with C = 1 (grey), 2 (grey + alpha), 3 (RGB) or 4 (RGBA);
  floats in ``[0, 1]`` (values outside are clipped; NaN/Inf are errors), or uint8/uint16 (scaled by
  the dtype's maximum).
- The output has the same shape, float32. Colour channels hold the K output *codes*
  ``j / (K-1)``, ``j = 0..K-1``, uniformly spaced in the image's encoding, i.e. exactly what a
  K-level (e.g. 1-bit) file or device stores. Alpha is copied unchanged. With a ``palette`` the
  output is RGB (plus alpha) holding palette colours; :func:`palette_indices` returns indices.
- ``linear=True`` (default): the values are sRGB-encoded, like every 8-bit image; the choice
  between the two codes around a value is made in *linear light*, so the blurred output emits the
  same light as the input (dithering in gamma space makes mid-tones too dark/light). With K = 2
  this is the same as comparing the encoded value with the sRGB-encoded mask.
- ``linear=False``: the values are linear intensities already; codes are linear too.

Ordered dithering picks, between the codes ``c_j <= v < c_{j+1}`` around a value, the upper one
where ``frac > mask`` (``frac`` = the value's position between the two, in linear light when
``linear``), so with a mask of exact uniform levels every tile reproduces each tone to within
``1/(2N)``. For K = 2 this is ``v > mask``: the set of pixels that are on at grey ``g`` is
``{mask < g}``, the threshold slice that the mask metrics measure.

Colour (RGB/RGBA): one mask, and channel ``c`` uses it shifted toroidally by
``c * (round(H/3), round(2W/3))`` (``H, W``: the mask tile). Why offsets rather than independent
seeds: each channel then has exactly the mask's spectral quality (no seed lottery), it costs one
mask instead of three (void-and-cluster at 256² takes seconds), and it works for every mask source,
including Bayer and user files, which have no seed. The three channels sit √2/3 of a tile apart
from each other on the torus, pairwise, which is as far apart as three translates can be; a
blue-noise mask's autocorrelation has died out within a few pixels, so the channels' dot patterns
are as uncorrelated as those of independent masks (|corr| at the sampling-noise level 1/√N, which
the tests check) and their sum stays blue.
"""
import numpy as np

from ..errors import InputError
from ..io.colour import linear_to_srgb, srgb_to_linear
from .levels import check_mask
from .masks import DEFAULT_MASK, load_mask

__all__ = ["halftone", "error_diffusion", "floyd_steinberg", "palette_indices", "channel_offsets", "tile_mask"]


def _check_levels(levels):
    if isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or not 2 <= levels <= 65536:
        raise InputError(f"levels must be an integer in 2..65536, got {levels!r} (e.g. levels=2 for black/white)")
    return int(levels)


def _as_image(image):
    a = np.asarray(image)
    if a.dtype == np.bool_:
        a = a.astype(np.float32)
    elif np.issubdtype(a.dtype, np.integer):
        a = a.astype(np.float32) / np.float32(np.iinfo(a.dtype).max)
    elif np.issubdtype(a.dtype, np.floating):
        a = a.astype(np.float32, copy=False)
    else:
        raise InputError(f"image must be a numeric array, got dtype {a.dtype}")
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[-1] not in (1, 2, 3, 4)):
        raise InputError(f"image must have shape (H, W) or (H, W, C) with C in 1..4, got {np.shape(image)}")
    if a.shape[0] == 0 or a.shape[1] == 0:
        raise InputError(f"image is empty: shape {np.shape(image)}")
    lo, hi = float(a.min()), float(a.max())
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InputError("image has NaN/Inf values; replace them first (e.g. np.nan_to_num)")
    if lo < 0 or hi > 1:
        a = np.clip(a, 0, 1)
    return a


def _split_alpha(a, alpha):
    """-> (colour (H, W, Cc), alpha (H, W) or None)."""
    if a.ndim == 2:
        a = a[..., None]
    c = a.shape[-1]
    if isinstance(alpha, str):
        if alpha != "auto":
            raise InputError(f"alpha must be 'auto', None or a channel index, got {alpha!r}")
        idx = c - 1 if c in (2, 4) else None
    elif alpha is None:
        idx = None
    elif isinstance(alpha, (int, np.integer)) and not isinstance(alpha, bool) and -c <= alpha < c:
        idx = int(alpha) % c
    else:
        raise InputError(f"alpha must be 'auto', None or a channel index in 0..{c - 1}, got {alpha!r}")
    if idx is None:
        return a, None, None
    colour = np.delete(a, idx, axis=-1) if idx != c - 1 else a[..., :idx]
    return colour, a[..., idx], idx


def _merge(out_colour, alpha, idx, ndim_in):
    if alpha is not None:
        out = np.insert(out_colour, idx, alpha, axis=-1) if idx != out_colour.shape[-1] else \
            np.concatenate([out_colour, alpha[..., None]], axis=-1)
    else:
        out = out_colour
    if ndim_in == 2:
        out = out[..., 0]
    return np.ascontiguousarray(out, dtype=np.float32)


def channel_offsets(mask_shape, channels):
    """Toroidal offsets ``(dy, dx)`` of the mask for each colour channel (see the module docstring)."""
    h, w = mask_shape
    step = (int(round(h / 3)), int(round(2 * w / 3)))
    return [((c * step[0]) % h, (c * step[1]) % w) for c in range(channels)]


def tile_mask(mask, shape, offset=(0, 0)):
    """Tile ``mask`` (shifted toroidally by ``offset``) over ``shape`` ``(H, W)``."""
    m = np.asarray(mask)
    if offset != (0, 0):
        m = np.roll(m, offset, axis=(0, 1))
    h, w = shape
    reps = (-(-h // m.shape[0]), -(-w // m.shape[1]))
    return np.tile(m, reps)[:h, :w]


def _resolve_mask(mask, size, seed):
    if mask is None:
        mask = DEFAULT_MASK
    if isinstance(mask, np.ndarray):
        if size is not None:
            raise InputError("size applies to named masks only, not to a mask array")
        return check_mask(mask)
    return load_mask(mask, size=size, seed=seed)


def _ordered_channel(v, tile, levels, linear):
    """Dither one channel ``v`` (H, W) float32 with the mask ``tile`` (float64), tiled."""
    h, w = v.shape
    s = levels - 1
    if levels == 2:  # on where v > mask (linear light: compare with the sRGB-encoded mask)
        thr = linear_to_srgb(tile) if linear else tile
        return (v > tile_mask(thr.astype(np.float32), (h, w))).astype(np.float32)
    if not linear:  # upper code where frac = v*s - j exceeds the mask
        j = np.minimum(np.floor(v * np.float32(s)), np.float32(s - 1))
        frac = v * np.float32(s) - j
        q = j + (frac > tile_mask(tile.astype(np.float32), (h, w)))
        q *= np.float32(1.0 / s)
        return q
    # linear light: between codes c_j < c_{j+1} (linear values l_j < l_{j+1}) the upper one wins
    # where lin(v) > l_j + mask * (l_{j+1} - l_j), i.e. where v > T_j(mask) = enc(l_j + mask (...)):
    # per-tile thresholds for every interval, gathered per pixel (no transfer curve on the image)
    lev = srgb_to_linear(np.arange(levels, dtype=np.float64) / s)
    thr = linear_to_srgb(lev[:-1, None, None] + tile[None] * np.diff(lev)[:, None, None]).astype(np.float32)
    n = tile.size
    itype = np.int32 if s * n < 2 ** 31 else np.int64
    j = (v * np.float32(s)).astype(itype)
    np.minimum(j, s - 1, out=j)
    pos = tile_mask(np.arange(n, dtype=itype).reshape(tile.shape), (h, w))
    idx = j * itype(n)
    idx += pos
    q = (j + (v > np.take(thr.ravel(), idx))).astype(np.float32)
    q *= np.float32(1.0 / s)
    return q


def halftone(image, mask=None, levels=None, linear=True, seed=0, *, size=None, alpha="auto", decorrelate=True,
             palette=None, method="ordered", serpentine=True):
    """Ordered dithering of ``image`` with a tiled dither mask, to ``levels`` per channel or to a
    fixed ``palette`` (or, with ``method``, nearest-colour mapping or error diffusion).

    Parameters
    ----------
    image : ndarray ``(H, W)`` or ``(H, W, C)``
        See the module docstring (C = 1..4; alpha is copied).
    mask : None, str, path or ndarray
        None: the default mask (void-and-cluster, σ 1.5; shipped sizes load at once). A name
        (``learned``, ``void-and-cluster``, ``bayer``, ``bayerN``, ``white``), a mask file, or a
        2-D array with values in ``[0, 1]`` (ideally exact uniform levels, see
        :func:`~e2e_apps.halftoning.levels.rank_normalise`), tiled over the image.
    levels : int
        Number of output levels K per channel (default 2 = black and white); not with ``palette``.
    linear : bool
        True: the input is sRGB-encoded and dithering preserves linear light. False: the input is
        taken as linear intensities.
    seed : int
        Seed of a generated mask.
    size : int or (H, W), optional
        Tile size of a generated mask (default 128).
    alpha : "auto", None or int
        Which channel is alpha: "auto" = the last one of a 2- or 4-channel image.
    decorrelate : bool
        Offset the mask per colour channel (default True); False uses the same mask for all.
    palette : str, sequence, ndarray or Palette, optional
        Dither to these colours (a built-in name such as ``pico8``, ``"#000000,#ffffff,#ff0000"``, a
        ``.gpl``/``.hex``/``.act`` file; see :func:`palette_indices`). The output is RGB.
    method : str
        ``ordered`` (default), ``nearest`` (palette only) or an error-diffusion kernel
        (:func:`error_diffusion`); ``mask``, ``size``, ``seed`` and ``decorrelate`` are for ``ordered``.
    serpentine : bool
        Error diffusion only: alternate the scan direction per row.

    Returns
    -------
    float32 ndarray, the shape of ``image``: codes ``j/(K-1)`` (and alpha); with a palette
    ``(H, W, 3)`` (or 4 with alpha) holding the palette colours' sRGB codes ``/255``.

    Examples
    --------
    >>> import numpy as np
    >>> from e2e_apps import halftone
    >>> grey = np.full((64, 64), 0.5, np.float32)
    >>> out = halftone(grey, mask="bayer", linear=False)
    >>> float(out.mean())
    0.5
    """
    if palette is not None:
        if levels is not None:
            raise InputError("levels and palette exclude each other: a palette fixes the output colours")
        a = _as_image(image)
        colour, alpha_ch, idx = _split_alpha(a, alpha)
        ind, pal = palette_indices(colour, palette, method, mask=mask, linear=linear, seed=seed, size=size,
                                   serpentine=serpentine)
        out = (pal.colours.astype(np.float32) / np.float32(255))[ind]
        return _merge(out, alpha_ch, None if idx is None else 3, 3)
    if method != "ordered":
        if method == "nearest":
            raise InputError("method='nearest' needs a palette (e.g. palette='pico8')")
        for name, value in (("mask", mask), ("size", size)):
            if value is not None:
                raise InputError(f"{name} applies to method='ordered', not {method!r}")
        return error_diffusion(image, method, levels, linear, serpentine=serpentine, alpha=alpha)
    levels = _check_levels(2 if levels is None else levels)
    a = _as_image(image)
    colour, alpha_ch, idx = _split_alpha(a, alpha)
    m = _resolve_mask(mask, size, seed)
    h, w = colour.shape[:2]
    nc = colour.shape[-1]
    offsets = channel_offsets(m.shape, nc) if decorrelate else [(0, 0)] * nc
    out = np.empty(colour.shape, np.float32)
    for c in range(nc):
        tile = np.roll(m, offsets[c], axis=(0, 1)) if offsets[c] != (0, 0) else m
        out[..., c] = _ordered_channel(colour[..., c], tile, levels, linear)
    return _merge(out, alpha_ch, idx, 2 if np.ndim(image) == 2 else 3)


def _decode_table(linear):
    """Values ``i / 4096`` -> the dithering space (linear light, or the values themselves)."""
    t = np.linspace(0.0, 1.0, 4097)
    return srgb_to_linear(t) if linear else t


def error_diffusion(image, method="floyd-steinberg", levels=None, linear=True, *, palette=None, serpentine=True,
                    alpha="auto"):
    """Error diffusion with one of :data:`~e2e_apps.halftoning.diffusion.KERNELS` (numba), to
    ``levels`` per channel or to a ``palette``.

    Same conventions as :func:`halftone` (codes out, alpha kept, ``linear`` = the input is sRGB and
    the error is diffused in linear light). ``serpentine`` (default) alternates the scan direction
    per row, which breaks up the directional worms of a one-way scan.

    >>> import numpy as np
    >>> out = error_diffusion(np.full((128, 128), 0.25, np.float32), "stucki", linear=False)
    >>> abs(float(out.mean()) - 0.25) < 0.01
    True
    """
    from .diffusion import KERNELS, diffuse_levels

    if method not in KERNELS:
        raise InputError(f"unknown error-diffusion method {method!r}; known: {', '.join(KERNELS)}")
    if palette is not None:
        return halftone(image, linear=linear, palette=palette, method=method, serpentine=serpentine, alpha=alpha,
                        levels=levels)
    levels = _check_levels(2 if levels is None else levels)
    a = _as_image(image)
    colour, alpha_ch, idx = _split_alpha(a, alpha)
    codes = np.arange(levels, dtype=np.float64) / (levels - 1)
    lev = srgb_to_linear(codes) if linear else codes
    q = diffuse_levels(colour, _decode_table(linear), lev, method, serpentine)
    out = codes.astype(np.float32)[q]
    return _merge(out, alpha_ch, idx, 2 if np.ndim(image) == 2 else 3)


def floyd_steinberg(image, levels=2, linear=True, *, serpentine=True, alpha="auto"):
    """Floyd–Steinberg error diffusion (7/16, 3/16, 5/16, 1/16): :func:`error_diffusion` with
    ``method="floyd-steinberg"``.

    >>> import numpy as np
    >>> out = floyd_steinberg(np.full((32, 32), 0.25, np.float32), linear=False)
    >>> abs(float(out.mean()) - 0.25) < 0.01
    True
    """
    return error_diffusion(image, "floyd-steinberg", levels, linear, serpentine=serpentine, alpha=alpha)


_MIXERS = {}


def _mixer(pal, linear):
    """The (cached) :class:`~e2e_apps.halftoning.mixing.Mixer` of a palette."""
    from .mixing import Mixer

    key = (pal.colours.tobytes(), bool(linear))
    if key not in _MIXERS:
        first = np.unique(pal.first_index())  # each distinct colour once, at its first index
        rgb = pal.colours[first].astype(np.float64) / 255
        lin = srgb_to_linear(rgb) if linear else rgb
        if len(_MIXERS) > 16:
            _MIXERS.clear()
        _MIXERS[key] = (Mixer(lin, first), lin, first)
    return _MIXERS[key]


def save_builtin_tables():
    """Build and save the Mixer tables of every built-in palette, in linear light and in sRGB (the
    two ways ``palette_indices`` mixes). Returns their number."""
    from ..names import PALETTES
    from .palettes import load_palette

    count = 0
    for name in PALETTES:
        for linear in (True, False):
            _mixer(load_palette(name), linear)[0].save_tables()
            count += 1
    return count


def palette_indices(image, palette, method="ordered", *, mask=None, linear=True, seed=0, size=None,
                    serpentine=True):
    """Dither a colour (or grey) ``image`` to a fixed ``palette``; the primitive behind
    :func:`halftone` with ``palette=``.

    Parameters
    ----------
    image : ndarray ``(H, W)`` or ``(H, W, C)``, C in 1..3 (no alpha; see :func:`halftone`)
    palette : str, sequence, ndarray or :class:`~e2e_apps.halftoning.palettes.Palette`
        See :func:`~e2e_apps.halftoning.palettes.load_palette`.
    method : str
        ``ordered`` (the mask, barycentric mixing: :mod:`~e2e_apps.halftoning.mixing`), ``nearest``
        (nearest colour in OKLab, no dithering) or an error-diffusion kernel name
        (:data:`~e2e_apps.halftoning.diffusion.KERNELS`).
    mask, seed, size : the dither mask, as in :func:`halftone` (``ordered`` only).
    linear : bool
        True: the image and the palette are sRGB-encoded; mixing happens in linear light.
    serpentine : bool
        Error diffusion only: alternate the scan direction per row.

    Returns
    -------
    (indices, palette): indices ``(H, W)`` (uint8 for up to 256 colours) into the palette.
    """
    from .palettes import load_palette

    pal = load_palette(palette)
    a = _as_image(image)
    if a.ndim == 2 or a.shape[-1] == 1:
        a = np.repeat(a.reshape(a.shape[0], a.shape[1], 1), 3, axis=-1)
    elif a.shape[-1] != 3:
        raise InputError(f"palette dithering needs a grey or RGB image without alpha, got shape {np.shape(image)}")
    mixer, lin, index = _mixer(pal, linear)
    if method == "ordered":
        m = _resolve_mask(mask, size, seed)
        return mixer.dither(a, m, _decode_table(linear)), pal
    for name, value in (("mask", mask), ("size", size)):
        if value is not None:
            raise InputError(f"{name} applies to method='ordered', not {method!r}")
    if method == "nearest":
        from .colour import oklab

        lab, plab = oklab(srgb_to_linear(a) if linear else a), oklab(lin)
        flat = lab.reshape(-1, 3)
        out = np.empty(len(flat), np.int64)
        for i in range(0, len(flat), 1 << 18):
            out[i:i + (1 << 18)] = np.argmin(((flat[i:i + (1 << 18), None, :] - plab[None]) ** 2).sum(-1), axis=1)
        return index[out].reshape(a.shape[:2]).astype(np.uint8 if len(pal) <= 256 else np.int32), pal
    from .diffusion import KERNELS, diffuse_palette

    if method not in KERNELS:
        raise InputError(f"unknown method {method!r}; use ordered, nearest or one of {', '.join(KERNELS)}")
    hull = mixer.project(a, _decode_table(linear))  # the gamut mapping of ordered dithering, in linear light
    return diffuse_palette(hull, _decode_table(False), lin, index, method, serpentine), pal
