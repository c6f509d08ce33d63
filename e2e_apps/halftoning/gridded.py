"""Gridded dither masks: the parts of the mask filter that are about halftoning.

- :func:`randomised_bayer`: the Bayer recursion with a random symmetry of the 2×2 cell in every block
  at every level — every threshold level is stratified (jittered), no level is a lattice — for any
  ``H×W``, tileable at its own size; the cheap start of the learned mask.
- :func:`rank_levels`: exact uniform levels ``(rank + 1/2)/N`` (a compiled bucket sort, linear for
  the nearly uniform values of a mask).
- The value-adaptive reach (:func:`slab_bands`, :func:`band_index`): a pixel of value ``v`` matters
  most to the threshold levels near ``v``, whose minority dots (fraction ``m = min(v, 1 - v)``) are
  ``1/sqrt(m)`` px apart, so it filters in the frame of a slab ``b ≈ 1/m``; slabs are quantised to
  bands ``b_min·factor^k``. :func:`e2e_apps.core.grid.apply_grid` takes the bands and a
  ``band_of`` function (:func:`band_of`).

The soft threshold-slice losses that train a mask filter are in :mod:`e2e_apps.training.slices`.
"""
import math

import numpy as np

from ..errors import InputError
from .ranks import rank_levels

__all__ = ["slab_bands", "band_index", "band_of", "randomised_bayer", "rank_levels"]


# ----------------------------------------------------------------------------- the value-adaptive reach

def slab_bands(b_min=2.0, b_max=128.0, factor=2.0):
    """The slabs ``(b_min, b_min·factor, …)`` up to ``b_max`` of the value-adaptive reach (a single
    slab ``(b,)`` when ``b_min == b_max``)."""
    if not (0 < b_min <= b_max) or not factor > 1:
        raise InputError(f"slab bands need 0 < b_min <= b_max and factor > 1, got {b_min!r}, {b_max!r}, {factor!r} "
                         f"(e.g. 2, 128, 2)")
    count = int(math.floor(math.log(b_max / b_min) / math.log(factor) + 1e-9)) + 1
    return tuple(float(b_min * factor ** k) for k in range(count))


def band_index(values, bands):
    """Band of each pixel: the slab of ``bands`` nearest (in ``log b``) to ``b(v) = 1/min(v, 1 - v)``,
    clamped to the first and last. ``values`` a numpy array; returns int64 ids of its shape."""
    b0 = bands[0]
    step = math.log(bands[1] / b0) if len(bands) > 1 else 1.0
    m = np.maximum(np.minimum(values, 1 - values), 1e-9)
    return np.clip(np.rint(np.log(1.0 / (m * b0)) / step), 0, len(bands) - 1).astype(np.int64)


def band_of(bands):
    """The ``band_of`` function of :func:`e2e_apps.core.grid.apply_grid` for ``bands``."""
    return lambda values: band_index(values, bands)


# ----------------------------------------------------------------------------- initialisation

_CELLS = np.array([[[0, 2], [3, 1]], [[2, 0], [1, 3]], [[3, 1], [0, 2]], [[1, 3], [2, 0]],
                   [[0, 3], [2, 1]], [[3, 0], [1, 2]], [[2, 1], [0, 3]], [[1, 2], [3, 0]]])
"""The 8 symmetries (rotations, reflections) of the Bayer 2×2 cell ``[[0, 2], [3, 1]]``: 0 and 1
always on one diagonal, 2 and 3 on the other."""


def _axis_splits(n):
    """Recursive halving of ``n`` pixels (a block of length ``L`` splits into ``ceil(L/2)`` then
    ``floor(L/2)``; a single pixel stays). Per split ``j``: each pixel's block index before the split
    ``(n,)``, its half bit and the length of its half."""
    start = np.zeros(n, np.int64)
    length = np.full(n, n, np.int64)
    block = np.zeros(n, np.int64)
    pos = np.arange(n)
    out = []
    while length.max() > 1:
        first = (length + 1) // 2
        bit = (pos - start >= first).astype(np.int64)
        new_len = np.where(bit == 1, length - first, first)
        out.append((block.copy(), bit, new_len))
        start = start + bit * first
        length = new_len
        block = 2 * block + bit
    return out


def _is_power_of_two(n):
    return n & (n - 1) == 0


def randomised_bayer(shape, seed=0):
    """A randomised Bayer threshold array of any ``(H, W)``, values ``(rank + 1/2)/N``.

    The Bayer recursion ``M(2n) = [[4M, 4M+2], [4M+3, 4M+1]]`` with, in every block at every level,
    an independent random symmetry of the 2×2 cell (:data:`_CELLS`; 0 and 1 stay diagonal, so two
    dots in a cell are never adjacent): each threshold level ``k/4^j`` puts exactly ``k`` dots in
    every block of ``4^j`` pixels (stratified, like jittered sampling), but the cell choices differ
    from block to block, so no level is a lattice.

    A block's order interleaves its sub-blocks' orders *proportionally*: element ``r`` of sub-block
    ``s`` (``n_s`` pixels, digit ``d_s`` of ``k`` sub-blocks) gets the key ``(r + (d_s + 1/2)/k) / n_s``
    and the block ranks its pixels by key — for equal sub-blocks this is exactly ``k·r + d_s``, the
    Bayer rank. Other sizes are generalised, not cropped: each side is halved recursively (odd blocks
    split ``ceil/floor``), a level splits only the longer side while the nominal block aspect exceeds
    √2 (blocks stay near-square; 64×1024 first splits x four times, with ``k = 2``), and every prefix
    of every block's order still holds each sub-block's proportional share (to one pixel). The blocks
    tile the ``H×W`` torus, so the array is tileable at its own size (a cropped power-of-two array
    would have a seam). A random toroidal shift removes the fixed block origin. Deterministic per
    ``seed``. Power-of-two sides use the closed form ``rank = Σ_l d_l · k^(...)`` (fast); other sides
    sort once per level (O(N log N) per level); both give the same ranks where both apply.
    """
    h, w = int(shape[0]), int(shape[1])
    if h < 1 or w < 1:
        raise InputError(f"shape must be positive (H, W), got {shape!r}")
    rng = np.random.default_rng(seed)
    ys, xs = _axis_splits(h), _axis_splits(w)
    plan = []  # coarse -> fine: (k, digit (H, W), parent block id (H, W), sub-block size (H, W))
    iy = ix = 0
    cy, cx = h, w  # nominal block sides
    len_y, len_x = np.full(h, h, np.int64), np.full(w, w, np.int64)
    blk_y, blk_x = np.zeros(h, np.int64), np.zeros(w, np.int64)
    while iy < len(ys) or ix < len(xs):
        split_y = iy < len(ys) and (ix >= len(xs) or cy * math.sqrt(2) >= cx)
        split_x = ix < len(xs) and (iy >= len(ys) or cx * math.sqrt(2) >= cy)
        yb, xb = np.zeros(h, np.int64), np.zeros(w, np.int64)
        if split_y:
            blk_y, yb, len_y = ys[iy]
        if split_x:
            blk_x, xb, len_x = xs[ix]
        nby, nbx = int(blk_y.max()) + 1, int(blk_x.max()) + 1
        if split_y and split_x:
            k = 4
            choice = rng.integers(0, 8, size=(nby, nbx))[blk_y[:, None], blk_x[None, :]]
            d = _CELLS[choice, yb[:, None], xb[None, :]]
        else:
            k = 2
            flip = rng.integers(0, 2, size=(nby, nbx))[blk_y[:, None], blk_x[None, :]]
            d = (yb[:, None] + xb[None, :]) ^ flip
        plan.append((k, d, blk_y[:, None] * nbx + blk_x[None, :], len_y[:, None] * len_x[None, :]))
        if split_y:
            blk_y = 2 * blk_y + yb
            cy, iy = (cy + 1) // 2, iy + 1
        if split_x:
            blk_x = 2 * blk_x + xb
            cx, ix = (cx + 1) // 2, ix + 1
    if _is_power_of_two(h) and _is_power_of_two(w):  # equal sub-blocks everywhere: closed form
        rank = np.zeros((h, w), np.int64)
        scale = 1
        for k, d, _, _ in plan:  # rank = d_0 + k_0 (d_1 + k_1 (d_2 + ...)): the coarsest digit is least significant
            rank += d * scale
            scale *= k
        rank = rank.reshape(-1)
    else:
        rank = np.zeros(h * w, np.float64)
        for k, d, parent, size in reversed(plan):  # fine -> coarse: merge sub-blocks
            key = (rank + (d.reshape(-1) + 0.5) / k) / size.reshape(-1)
            pid = parent.reshape(-1)
            order = np.lexsort((key, pid))
            first = np.searchsorted(pid[order], pid[order], side="left")
            rank = np.empty(h * w, np.float64)
            rank[order] = np.arange(h * w) - first
        rank = rank.astype(np.int64)
    rank = np.roll(rank.reshape(h, w), (int(rng.integers(h)), int(rng.integers(w))), axis=(0, 1))
    return (rank + 0.5) / (h * w)
