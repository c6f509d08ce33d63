"""The learned blue-noise dither mask: a gridded point-pattern filter from :mod:`e2e_apps.core`.

A mask is a gridded 3-D pattern — pixel centres fixed, one free value per pixel — and the shipped
filter ``bluemask-d3`` (trained by ``scripts/train_mask.py`` with the sample program
``bn(threshold(grid(s, xy)))``) moves the values so that every threshold slice is blue noise:

1. the start the filter was trained on (manifest ``grid.init``, :func:`start_values`), of the
   requested ``(H, W)`` for ``seed``: for ``bluemask-d3.v5`` and ``.v6``, void-and-cluster tiles of about
   128 px, interleaved in a randomised Bayer block order
   (:func:`e2e_apps.halftoning.masks.void_and_cluster_tiles`); for the earlier filters, a
   randomised Bayer array (:func:`e2e_apps.core.grid.randomised_bayer`). Any size, tileable at its
   own size;
2. the filter (for v5 and v6: the repair of the seams between the tiles), applied on the torus as a
   stencil of pixel offsets with the value-adaptive reach
   (:func:`e2e_apps.core.grid.apply_grid`: shadow and highlight pixels see far, mid-tones near; its
   unit channel orders nearly equal values by local rank; the slab bands, the number of passes
   and the re-ranking between iterations come from the filter's manifest entry; between passes
   the values are re-ranked too);
3. for an entry with a repair region (``grid.repair``, v6: 3 px), the filter's order is kept only
   that close to the start's block seams and the start's everywhere else
   (:func:`repair_region`): the filter mends the seams but, in a void-and-cluster tile's
   interior, lowers the blurred-halftone PSNR;
4. rank normalisation to the exact uniform levels ``(rank + 1/2)/N``.

Every step is toroidal, so the mask tiles seamlessly; the same seed gives the same mask. The cost
is linear in the pixel count once the start's tiles are made (about 0.17 s per 128² tile: two at
256², eight at 1024²); a 256² mask takes about 0.5 s, 1024² about 4 s, on 2 cores.

Contract used by :func:`e2e_apps.halftoning.masks.load_mask` (``"learned"``): ``learned_mask(shape,
seed)`` returns floats of exactly ``shape`` in ``(0, 1)``. Without the shipped filter (a checkout
where ``scripts/train_mask.py`` has not been run) it raises ``NotImplementedError``, which the
benchmark reports as "skipped".
"""
import numpy as np

from ..errors import InputError

FILTER_ID = "bluemask-d3"

_SHIPPED = {}


def shipped_filter():
    """``(Filter, manifest entry)`` of the shipped mask filter (loaded once, hash-checked)."""
    if "filter" not in _SHIPPED:
        from ..core.files import load_filter, manifest

        entries = [e for e in manifest()["filters"] if e["id"].rsplit(".v", 1)[0] == FILTER_ID]
        if not entries:
            raise NotImplementedError(f"learned mask: the filter {FILTER_ID!r} is not shipped in this build "
                                      f"(run scripts/train_mask.py)")
        entry = max(entries, key=lambda e: int(e["id"].rsplit(".v", 1)[1]))
        _SHIPPED["filter"] = (load_filter(entry["id"]), entry)
    return _SHIPPED["filter"]


def learned_mask(shape, seed=0):
    """The learned dither mask of ``shape`` ``(H, W)`` for ``seed``.

    Returns float64 ``(H, W)`` with the exact uniform levels ``(rank + 1/2)/(H W)``; toroidal
    (tileable) and deterministic per seed.

    >>> m = learned_mask((32, 48), seed=1)       # doctest: +SKIP
    >>> m.shape, sorted(m.ravel())[0] == 0.5 / (32 * 48)  # doctest: +SKIP
    ((32, 48), True)
    """
    from .masks import _check_seed, parse_size

    h, w = parse_size(tuple(shape) if not isinstance(shape, (int, np.integer)) else shape, name="shape")
    return make_learned(*shipped_filter(), (h, w), _check_seed(seed))


def make_learned(filt, entry, shape, seed):
    """The mask of a mask filter with the settings of its manifest ``entry`` (:func:`mask_settings`,
    :func:`start_values`, :func:`repair_region`): its start, the filter's passes, rank
    normalisation. With a repair region, the filter's ranks are kept there only and the start's
    elsewhere (the ranks of the two merged, then normalised again); a mask of one block (at most
    about 1.5 tiles per side) has no seams and is its start."""
    from ..core.grid import refine
    from .masks import rank_normalise

    start = start_values(entry, shape, seed)
    region = repair_region(entry, shape)
    if region is not None and not region.any():  # a single block: no seam to repair
        return rank_normalise(start)
    out = rank_normalise(refine(filt, start, *mask_settings(entry)))
    return out if region is None else rank_normalise(np.where(region, out, start))


def repair_region(entry, shape):
    """Where a mask filter's output is kept (manifest ``grid.repair``, px): within ``repair`` px of
    the seams of its void-and-cluster-tiles start (:func:`e2e_apps.halftoning.masks.tile_seams`),
    bool ``(H, W)``; ``None`` (everywhere) for entries without it."""
    from .masks import tile_seams

    cfg = entry.get("grid") or {}
    if not cfg.get("repair"):
        return None
    return tile_seams(shape, int(cfg.get("init_tile", 64)), int(cfg["repair"]))


def start_values(entry, shape, seed):
    """The start a mask filter was trained on (manifest ``grid.init``): ``void-and-cluster-tiles``
    (:func:`e2e_apps.halftoning.masks.void_and_cluster_tiles` with blocks of ``grid.init_tile`` px
    and ``grid.init_pool`` distinct tiles, ``"auto"``: growing with the block count) or
    ``randomised-bayer`` (the default)."""
    from ..core.grid import randomised_bayer
    from .masks import void_and_cluster_tiles

    cfg = entry.get("grid") or {}
    if cfg.get("init", "randomised-bayer") == "void-and-cluster-tiles":
        pool = cfg.get("init_pool", 4)
        return void_and_cluster_tiles(shape, seed, int(cfg.get("init_tile", 64)), None if pool == "auto" else int(pool))
    return randomised_bayer(shape, seed)


def mask_settings(entry):
    """``(bands, passes, rerank)`` of a mask filter's manifest entry: its slab bands (a fixed-slab
    filter, ``bluemask-d3.v1``, has one), the number of passes and whether it re-ranks between
    iterations (filters before ``bluemask-d3.v4`` do not)."""
    cfg = entry.get("grid") or {}
    bands = cfg.get("bands") or ([cfg["slab"]] if "slab" in cfg else None)
    if not bands:
        raise InputError(f"filter {entry['id']!r}: its manifest entry lacks the grid slabs (grid.bands)")
    return tuple(float(b) for b in bands), int(cfg.get("passes", 1)), bool(cfg.get("rerank", False))
