"""The learned dither mask: a gridded point-pattern filter of :mod:`e2e_apps.core`, trained on the
viewer's error in closed form.

A mask is a gridded 3-D pattern — pixel centres fixed, one free value per pixel. The shipped filter
``bluemask-d3`` (the newest version; trained by ``python scripts/train.py bluemask-d3`` on the closed-form loss
of :mod:`e2e_apps.halftoning.viewer`, no void-and-cluster anywhere) makes a mask of any ``(H, W)``:

1. the start: a randomised Bayer array for ``seed`` (:func:`e2e_apps.halftoning.gridded.randomised_bayer`);
2. ``passes`` times the filter on the torus (:func:`e2e_apps.core.grid.refine`: the compiled gridded
   stencil, with the slabs of the value-adaptive reach, :func:`e2e_apps.halftoning.gridded.band_of`,
   and re-ranking between iterations and passes);
3. rank normalisation to the exact uniform levels ``(rank + 1/2)/N``.

The settings (slabs, passes, re-ranking, start) live in the filter's file (``filt.settings``).
Every step is toroidal (the mask tiles seamlessly), linear in the pixel count and deterministic
per seed. Without a shipped filter, :func:`learned_mask` raises ``NotImplementedError``.
"""
import numpy as np

from ..errors import InputError

FILTER_ID = "bluemask-d3"

_SHIPPED = {}


def shipped_filter():
    """The newest shipped mask filter (loaded once, hash-checked)."""
    if "filter" not in _SHIPPED:
        from ..core.files import read_filter
        from ..names import find_filter

        entry = find_filter(FILTER_ID)
        if entry is None:
            raise NotImplementedError(f"learned mask: the filter {FILTER_ID!r} is not shipped in this build "
                                      f"(run python scripts/train.py bluemask-d3)")
        _SHIPPED["filter"] = read_filter(entry["path"], entry["sha256"])
    return _SHIPPED["filter"]


def mask_settings(filt):
    """``(bands, passes, rerank)`` from a mask filter's file settings (raises InputError if absent)."""
    cfg = getattr(filt, "settings", None) or {}
    if not cfg.get("bands"):
        raise InputError("a mask filter's file must hold its settings (bands, passes, rerank)")
    return tuple(float(b) for b in cfg["bands"]), int(cfg.get("passes", 1)), bool(cfg.get("rerank", True))


def make_learned(filt, shape, seed):
    """The mask of mask filter ``filt`` for ``shape`` ``(H, W)`` and ``seed``: a randomised Bayer
    start, the filter's passes, rank normalisation. float64 ``(H, W)``, exact uniform levels."""
    from ..core.grid import refine
    from .gridded import band_of, randomised_bayer, rank_levels

    bands, passes, rerank = mask_settings(filt)
    start = randomised_bayer(shape, seed)
    return rank_levels(refine(filt, start, bands, passes, rerank, band_of=band_of(bands)))


def learned_mask(shape, seed=0):
    """The learned dither mask of ``shape`` ``(H, W)`` (or an int) for ``seed``: float64, exact
    uniform levels ``(rank + 1/2)/(H W)``, tileable, deterministic per seed."""
    from .levels import _check_seed, parse_size

    hw = parse_size(tuple(shape) if not isinstance(shape, (int, np.integer)) else shape, name="shape")
    return make_learned(shipped_filter(), hw, _check_seed(seed))
