"""Gridded patterns on a full pixel grid: the filter as a stencil with a value-adaptive reach,
randomised Bayer, threshold slices.

A dither mask is a *gridded* 3-D pattern: pixel centres ``x = (c + 1/2)/W``, ``y = (r + 1/2)/H``
are fixed (``Filter(3, fixed=(0, 1))``, ``grid(s, xy)`` in a sample program) and one value per
pixel is free. Because the fixed axes form a full regular grid, the neighbours of a pixel are a
fixed *stencil* of pixel offsets, so no neighbour search is needed. :func:`filter_grid` applies
the :class:`~.filter.Filter` — same kernels (``Filter.kernel_values``), same guarded update
``v += Σ k(u) d_v / (1 + Σ |k|)`` (and the unit channel's steps ``±reach/b``, if the filter has
one) — to value images ``(B, H, W)`` by gathering each pixel's stencil (differentiable, for
training); :func:`apply_grid` is the same computation compiled with numba, the fast path for
making masks.

Value-adaptive reach. A pixel of value ``v`` matters most to the threshold levels near ``v``, whose
minority dots (fraction ``m = min(v, 1 - v)``) are ``1/sqrt(m)`` px apart. So each pixel filters in
the frame of a *slab* ``b ≈ 1/m`` (:func:`band_index`): spacing ``sqrt(b)`` px in x and y and
``1/b`` in value, i.e. a kernel reach of ``reach·sqrt(b)`` px and ``±reach/b`` in value. Shadow and
highlight pixels see far but only their few peers; mid-tone pixels see near and a wide value
range; every pixel has about ``2π reach³`` neighbours in its window, so the cost stays linear in
the pixel count. Slabs are quantised to bands ``b_min·factor^k`` (:func:`slab_bands`): within a
band the stencil and the kernel coordinates of every offset are fixed, and trilinear
interpolation of the tabulated RBF kernel is linear interpolation in ``u_v`` of its bilinear values
at the table's ``u_v`` nodes, so each offset gets a 1-D table (``kernel_values`` at
``(u_x, u_y, node)``, differentiable in the weights) and a neighbour costs one 1-D lookup. The
value axis is an interval (black and white never meet). With a single band the update is exactly
``Filter.forward`` on :func:`grid_points` with the per-axis spacing of the slab (tests).

Ordering, not only spacing. What a mask needs is a local *rank*: a pixel of value ``v`` should have
about a fraction ``v`` of its neighbours below it. The offset move ``k d`` vanishes as ``d → 0`` and
cannot part nearly equal values; the filter's unit channel (``Filter(unit=True)``) moves by steps
``±reach/b`` whatever ``|d|``, so a constant ``k'`` is exactly a local-rank update. With ``rerank``
the values are re-ranked to exact uniform levels before every iteration (straight-through in
training), so a pixel's band and value window follow its threshold level rather than its drifting
value (without it, ~15 % instead of 4 % of the pixels end in the widest band after 6 iterations).

Initialisation (:func:`randomised_bayer`): the Bayer recursion with a random symmetry of the 2×2
cell in every block at every level — every threshold level is stratified (jittered), no level is a
lattice — for any ``H×W``, tileable at its own size. (A white-noise start cannot be fixed by a
local filter: its low frequencies are wrong at every scale.)

Losses: soft threshold slices ``w = sigmoid((t - v)/τ)`` (:func:`slice_spectra`) at quantile
levels (:func:`threshold_loss`), the benchmark's low-frequency band and a flat spectrum above
(:func:`leakage_loss`), and :func:`uniformity_loss`. The sample-program operator
``threshold(grid(s, xy))`` uses them. The whole mask pipeline (start, :func:`refine`, rank
normalisation) is :func:`e2e_apps.halftoning.learned.make_learned`.
"""
import math
import numba
import numpy as np
import torch

from ..errors import InputError
from .filter import TABLE_SIZE

__all__ = ["slab_bands", "band_index", "refine", "rank_levels", "grid_points", "stencil", "filter_grid", "grid_tables", "apply_grid", "randomised_bayer", "slice_spectra",
           "slice_levels", "leakage_loss", "lowpass_loss", "quantile_levels", "uniformity_loss", "threshold_loss", "radial_index"]


# ----------------------------------------------------------------------------- geometry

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
    clamped to the first and last. ``values`` numpy or torch (not differentiated)."""
    b0 = bands[0]
    step = math.log(bands[1] / b0) if len(bands) > 1 else 1.0
    if isinstance(values, torch.Tensor):
        m = torch.minimum(values, 1 - values).clamp(min=1e-9)
        return torch.round(torch.log(1.0 / (m * b0)) / step).clamp(0, len(bands) - 1).long()
    m = np.maximum(np.minimum(values, 1 - values), 1e-9)
    return np.clip(np.rint(np.log(1.0 / (m * b0)) / step), 0, len(bands) - 1).astype(np.int64)


def grid_points(values):
    """The point set ``(B, H·W, 3)`` of value images ``(B, H, W)``: columns ``x = (c + 1/2)/W``,
    ``y = (r + 1/2)/H``, ``v`` (raster order) — what the generic ``Filter.forward`` takes."""
    bsz, h, w = values.shape
    r, c = torch.meshgrid(torch.arange(h, dtype=values.dtype), torch.arange(w, dtype=values.dtype), indexing="ij")
    xy = torch.stack([(c + 0.5) / w, (r + 0.5) / h], -1).reshape(1, h * w, 2).to(values.device)
    return torch.cat([xy.expand(bsz, -1, -1), values.reshape(bsz, h * w, 1)], -1)


def stencil(shape, radius_x, radius_y):
    """Pixel offsets ``(oy, ox)`` with ``(ox/Rx)² + (oy/Ry)² < 1`` (radii in pixels), the centre
    excluded, each neighbour once on the ``(H, W)`` torus (``|ox| < W/2``, ``|oy| < H/2``; for an even
    side the offset of exactly half the tile is dropped — its sign is ambiguous on the torus).

    Returns ``(oy, ox)`` int arrays and ``(u_y, u_x)`` float arrays (the 2-D kernel coordinates)."""
    h, w = shape
    my = min(int(math.ceil(radius_y)), (h - 1) // 2)
    mx = min(int(math.ceil(radius_x)), (w - 1) // 2)
    oy, ox = np.meshgrid(np.arange(-my, my + 1), np.arange(-mx, mx + 1), indexing="ij")
    uy, ux = oy / radius_y, ox / radius_x
    keep = (ux * ux + uy * uy < 1.0) & ((oy != 0) | (ox != 0))
    return oy[keep], ox[keep], uy[keep], ux[keep]


# ----------------------------------------------------------------------------- the filter on a grid

def _tabulated(filt):
    """Whether ``filt`` has a tabulated RBF kernel (what the 1-D offset tables and the compiled path
    need; other families run through the torch path)."""
    return filt.kernel == "rbf" and hasattr(filt, "table_basis")


def _support(filt):
    """Radius (in kernel coordinates) beyond which the kernel is exactly zero. The tabulated RBF
    kernel is read by multilinear interpolation of a table whose nodes are windowed, so it reaches
    one cell diagonal beyond the unit ball (values ~1e-3 of the peak there); the generic path
    includes those pairs too, so the stencil does."""
    if _tabulated(filt):
        return 1.0 + 2.0 * math.sqrt(2.0) / (TABLE_SIZE[3] - 1)
    return 1.0


def _offset_tables(table, ux, uy):
    """1-D kernel tables ``(O, S, …)`` over the ``u_v`` nodes for offsets with kernel coordinates
    ``(ux, uy)``: the bilinear interpolation in ``(u_x, u_y)`` of the columns of a tabulated kernel
    ``table`` ``(S, S, S, …)`` (``Filter.kernel_table``, trailing axes e.g. channels; zero outside
    ``[-1, 1]``, as its trilinear reading at the ``u_v`` nodes). Differentiable in ``table``."""
    size = table.shape[0]
    out = 0.0
    pos = [(torch.as_tensor(u, dtype=torch.float64, device=table.device) + 1.0) * (0.5 * (size - 1)) for u in (ux, uy)]
    base = [p.floor().long() for p in pos]
    frac = [(p - b).to(table.dtype) for p, b in zip(pos, base)]
    for dx in (0, 1):
        for dy in (0, 1):
            ix, iy = base[0] + dx, base[1] + dy
            weight = (frac[0] if dx else 1 - frac[0]) * (frac[1] if dy else 1 - frac[1])
            weight = weight * ((ix >= 0) & (ix < size) & (iy >= 0) & (iy < size)).to(table.dtype)
            out = out + weight.reshape((-1,) + (1,) * (table.dim() - 2)) * table[ix.clamp(0, size - 1), iy.clamp(0, size - 1)]
    return out


def _band_stencil(filt, level, shape, slab):
    """Stencil of slab ``b`` at iteration ``level``: offsets ``(oy, ox)`` within the kernel's support
    of radius ``reach·sqrt(b)`` px and their kernel coordinates ``(u_x, u_y)``."""
    radius = _support(filt) * float(filt.reach[level]) * math.sqrt(slab)
    oy, ox, uy, ux = stencil(shape, radius, radius)
    return oy, ox, ux * _support(filt), uy * _support(filt)


def _check_grid(filt, values, ndim):
    if filt.dim != 3 or tuple(filt.fixed) != (0, 1):
        raise InputError(f"a gridded mask filter must be 3-D with fixed=(0, 1) (x, y gridded), got dim={filt.dim}, "
                         f"fixed={tuple(filt.fixed)}")
    if values.ndim != ndim:
        raise InputError(f"values must have shape {'(B, H, W)' if ndim == 3 else '(H, W)'}, got {tuple(values.shape)}")


def _lookup(tables, idx, frac):
    """Linear interpolation in 1-D offset tables ``(O, S)`` at node ``idx`` (flat, ``(P, O)``) plus
    ``frac``; the tables' end nodes are 0."""
    slopes = torch.cat([tables[:, 1:] - tables[:, :-1], torch.zeros_like(tables[:, :1])], 1)
    return torch.take(tables, idx) + frac * torch.take(slopes, idx)


def _ranked(v, bsz):
    """Straight-through re-ranking of flat values ``(B·H·W,)``: forward, each image's exact uniform
    levels ``(rank + 1/2)/N``; backward, the identity (re-ranking is monotone and, for the nearly
    uniform values between iterations, close to it)."""
    flat = v.detach().reshape(bsz, -1)
    n = flat.shape[1]
    ranks = torch.empty_like(flat)
    ranks.scatter_(1, torch.argsort(flat, dim=1, stable=True), (torch.arange(n, dtype=v.dtype, device=v.device) + 0.5).expand(bsz, -1) / n)
    return v + (ranks.reshape(-1) - v).detach()


def filter_grid(filt, values, bands, iterations=None, return_all=False, rerank=False):
    """Apply a gridded 3-D filter (``fixed=(0, 1)``) to value images with the value-adaptive reach.

    Parameters
    ----------
    filt : Filter
        ``dim=3``, ``fixed=(0, 1)`` (axes x, y gridded; v free).
    values : Tensor ``(B, H, W)``
        One value per pixel in ``[0, 1)``; ``x`` = column, ``y`` = row.
    bands : sequence of slabs ``b`` (:func:`slab_bands`)
        A pixel of value ``v`` uses the slab of :func:`band_index`: spacing ``sqrt(b)`` px in x and
        y and ``1/b`` in value, so its kernel reaches ``reach·sqrt(b)`` px and ``±reach/b`` in value.
    iterations : int or None
        Apply only the first ``iterations`` levels (default all).
    return_all : bool
        Return the list of the outputs of every iteration instead (for losses on intermediates).
    rerank : bool
        Re-rank the values to exact uniform levels before every iteration after the first
        (straight-through: gradients pass as through the identity), so that bands and value
        windows always refer to threshold levels; the values drift otherwise (a pixel's band follows
        its value, not its level).

    Returns
    -------
    Tensor ``(B, H, W)``, differentiable in the filter weights and in ``values``. The value axis is
    an interval (no wrap; values may leave ``[0, 1)`` slightly — rank-normalise). With one band this
    is ``Filter.forward`` on ``grid_points(a·v)`` with spacing ``(sqrt(b)/W, sqrt(b)/H, a/b)``,
    divided by ``a`` (any ``a`` with no wrap), up to float rounding.
    """
    _check_grid(filt, values, 3)
    bsz, h, w = values.shape
    hw = h * w
    size = TABLE_SIZE[3]
    half = 0.5 * (size - 1)
    tabulated = _tabulated(filt)
    v = values.reshape(-1)
    pixels = torch.arange(bsz * hw, device=v.device)
    outputs = []
    for level in range(filt.iterations if iterations is None else int(iterations)):
        reach = float(filt.reach[level])
        if rerank and level:
            v = _ranked(v, bsz)
        band = band_index(v.detach(), bands)
        delta = torch.zeros_like(v)
        table = filt.kernel_table(level, v.dtype) if tabulated else None
        unit_table = filt.kernel_table(level, v.dtype, channel=1) if filt.unit else None
        for k, slab in enumerate(bands):
            p = pixels[band == k]
            oy, ox, ux, uy = _band_stencil(filt, level, (h, w), slab)
            if len(p) == 0 or len(oy) == 0:
                continue
            img, rc = p // hw, p % hw
            r, c = rc // w, rc % w
            oy_t, ox_t = torch.as_tensor(oy, device=v.device), torch.as_tensor(ox, device=v.device)
            nb = img[:, None] * hw + ((r[:, None] + oy_t) % h) * w + (c[:, None] + ox_t) % w  # (P, O)
            d = v[nb] - v[p][:, None]
            u = d * (slab / reach)
            if tabulated:  # linear interpolation of the offset's 1-D table; its end nodes are 0
                pos = ((u + 1.0) * half).clamp(0.0, size - 1.0)
                lo = pos.detach().floor().clamp(max=size - 2)
                idx = lo.long() + torch.arange(len(oy), device=v.device)[None, :] * size
                kv = _lookup(_offset_tables(table, ux, uy), idx, pos - lo)
            else:  # windowed exactly: zero for |u| >= 1
                uu = torch.stack([torch.as_tensor(ux, dtype=v.dtype, device=v.device).expand_as(u),
                                  torch.as_tensor(uy, dtype=v.dtype, device=v.device).expand_as(u), u], -1)
                kv = filt.kernel_values(uu.reshape(-1, 3), level).reshape(u.shape)
                if filt.kernel == "radial":  # moves along unit directions
                    d = d / torch.sqrt((uu * uu).sum(-1) + 1e-12)
            num, den = (kv * d).sum(1), 1.0 + kv.abs().sum(1)
            if filt.unit:  # the unit channel: moves ±reach/b (the value window), a step at d = 0
                kq = _lookup(_offset_tables(unit_table, ux, uy), idx, pos - lo)
                num = num + (kq * torch.sign(d)).sum(1) * (reach / slab)
                den = den + kq.abs().sum(1)
            delta = delta.index_put((p,), num / den)
        v = v + delta
        outputs.append(v.reshape(bsz, h, w))
    return outputs if return_all else (outputs[-1] if outputs else values)


@numba.njit(parallel=True, fastmath=True, cache=True)
def _grid_iteration(v, shape, band, starts, oy, ox, windows, tables, out):  # pragma: no cover (compiled)
    """One iteration of :func:`apply_grid`: for every pixel, ``out = v + (Σ k d + Σ k' w sign(d)) /
    (1 + Σ |k| + Σ |k'|)`` over the stencil of its band (``band[p]``: offsets
    ``starts[k]:starts[k+1]`` of ``oy, ox``, the value window ``w = windows[k]``; ``tables[o, :, 0]``
    the offset's 1-D kernel table and, for a filter with a unit channel, ``tables[o, :, 1]`` that of
    ``k'``: interleaved, one cache line per lookup). Neighbours outside the value window are skipped
    (their kernels are 0). float32 throughout; rows are shared among threads."""
    h, w = shape
    size = tables.shape[1]
    half = np.float32(0.5 * (size - 1))
    unit = tables.shape[2] > 1
    for r in numba.prange(h):
        for c in range(w):
            p = r * w + c
            k = band[p]
            win = windows[k]
            scale = half / win
            vi = v[p]
            num, den = np.float32(0.0), np.float32(1.0)
            for o in range(starts[k], starts[k + 1]):
                rr, cc = r + oy[o], c + ox[o]
                rr = rr + h if rr < 0 else (rr - h if rr >= h else rr)
                cc = cc + w if cc < 0 else (cc - w if cc >= w else cc)
                d = v[rr * w + cc] - vi
                if -win < d < win:
                    pos = (d + win) * scale
                    lo = min(np.int32(pos), size - 2)
                    frac = pos - np.float32(lo)
                    t0 = tables[o, lo, 0]
                    kv = t0 + frac * (tables[o, lo + 1, 0] - t0)
                    num += kv * d
                    den += abs(kv)
                    if unit:
                        q0 = tables[o, lo, 1]
                        kq = q0 + frac * (tables[o, lo + 1, 1] - q0)
                        num += kq * (win if d > 0 else (-win if d < 0 else np.float32(0.0)))
                        den += abs(kq)
            out[p] = vi + num / den


def grid_tables(filt, shape, bands):
    """What :func:`apply_grid` needs per iteration, for an ``(H, W)`` grid: the bands' stencils
    concatenated (``starts``, ``oy``, ``ox``), their value windows ``reach/b`` and the offsets' 1-D
    kernel tables ``(O, S, C)`` float32 (channel 1: the unit kernel, if the filter has one).
    Computed once per mask, shared by its passes."""
    out = []
    with torch.no_grad():
        kernels = filt.kernel_tables().movedim(1, -1).contiguous()  # (L, S, S, S, C)
        for level in range(filt.iterations):
            parts = [_band_stencil(filt, level, shape, slab) for slab in bands]
            tables = torch.cat([_offset_tables(kernels[level], ux, uy) for _, _, ux, uy in parts])  # (O, S, C)
            out.append((np.cumsum([0] + [len(p[0]) for p in parts]).astype(np.int64),
                        np.concatenate([p[0] for p in parts]).astype(np.int64),
                        np.concatenate([p[1] for p in parts]).astype(np.int64),
                        np.array([float(filt.reach[level]) / slab for slab in bands], np.float32),
                        np.ascontiguousarray(tables.numpy(), dtype=np.float32)))
    return out


def apply_grid(filt, values, bands, iterations=None, tables=None, rerank=False):
    """:func:`filter_grid` without gradients, numpy in, numpy out: the fast path for making masks.

    ``values`` ``(H, W)``; returns float64 ``(H, W)``, equal to :func:`filter_grid` to float32
    rounding (float32 throughout). One compiled pass over the pixels per iteration
    (numba, threads over rows; the result does not depend on their number): each pixel scans its
    band's stencil and evaluates only the neighbours inside its value window ``|d| < reach/b``.
    ``tables``: :func:`grid_tables` of this filter, shape and bands, if already made."""
    arr = np.asarray(values)
    _check_grid(filt, arr, 2)
    if not _tabulated(filt):  # other families: the torch path
        with torch.no_grad():
            out = filter_grid(filt, torch.as_tensor(arr, dtype=torch.float32)[None], bands, iterations, rerank=rerank)
        return out[0].double().numpy()
    tables = grid_tables(filt, arr.shape, bands) if tables is None else tables
    v = np.ascontiguousarray(arr, dtype=np.float32).ravel()
    for level in range(filt.iterations if iterations is None else int(iterations)):
        if rerank and level:
            v = rank_levels(v).astype(np.float32)
        out = np.empty_like(v)
        _grid_iteration(v, arr.shape, band_index(v, bands), *tables[level], out)
        v = out
    return v.reshape(arr.shape).astype(np.float64)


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


# ----------------------------------------------------------------------------- losses

def radial_index(shape):
    """``(|f|, fy, fx)`` in cycles per pixel for an ``(H, W)`` FFT grid (numpy)."""
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.fftfreq(w)[None, :]
    return np.sqrt(fy * fy + fx * fx)


def slice_spectra(values, levels, tau):
    """Soft threshold slices of ``values`` ``(B, H, W)`` at ``levels`` ``(L,)`` (or ``(B, L)``):
    ``w = sigmoid((t - v)/τ)``. Returns ``(S, g)``: the normalised periodograms ``(B, L, H, W)``
    and the dot fractions ``g`` ``(B, L)``. ``S = |FFT2(w - g)|² / Σ (w - g)²``: for a hard slice the
    denominator is ``N g (1 - g)`` (the benchmark's normalisation, white noise = 1); for a soft one it
    is the slice's own power, so ``Σ_f S = N`` always and the loss cannot be lowered by blurring the
    values towards a threshold (a grey slice has no spectrum at all), only by moving power out of the
    low frequencies."""
    bsz, h, w = values.shape
    t = torch.as_tensor(levels, dtype=values.dtype, device=values.device)
    if t.dim() == 1:
        t = t[None].expand(bsz, -1)
    wts = torch.sigmoid((t[:, :, None, None] - values[:, None]) / tau)
    g = wts.mean((-1, -2))
    centred = wts - g[..., None, None]
    spec = torch.fft.fft2(centred)
    power = (centred * centred).sum((-1, -2)).clamp(min=1e-12)  # = N g (1 - g) for a hard slice
    S = (spec.real ** 2 + spec.imag ** 2) / power[..., None, None]
    return S, g


def slice_levels(count, rng, extremes=0.5):
    """``count`` threshold levels in (0, 1), stratified, a fraction ``extremes`` of them in the
    shadows and highlights (t ≤ 1/8 or ≥ 7/8; half each), the rest in between."""
    ne = int(round(count * extremes))
    nl = ne // 2
    nh = ne - nl
    nm = count - ne
    lo = (np.arange(nl) + rng.random(nl)) / max(nl, 1) * (1 / 8 - 1 / 128) + 1 / 128
    hi = 1.0 - ((np.arange(nh) + rng.random(nh)) / max(nh, 1) * (1 / 8 - 1 / 128) + 1 / 128)
    mid = 1 / 8 + (np.arange(nm) + rng.random(nm)) / max(nm, 1) * 0.75
    return np.concatenate([lo, mid, hi])


def leakage_loss(values, levels, tau, band=0.5, target="step", cut=0.6, shape_weight=0.1):
    """Blue-noise loss of the soft threshold slices of ``values`` ``(B, H, W)`` at ``levels``.

    Per slice (dot fraction ``g``, minority density ``m = min(g, 1 - g)``, normalised frequency
    ``ν = |f| / sqrt(m)`` with ``f`` in cycles per pixel):

    * *leakage*: mean of ``S`` over ``0 < ν ≤ band`` — at ``band = 0.5`` this is the benchmark's
      low-frequency band ``0 < |f| ≤ sqrt(m)/2``;
    * *shape* (weight ``shape_weight``): mean of ``|S_radial - T(ν)|`` over all rings, ``T`` the
      ``target`` curve (``"step"``: 0 below ``cut``, 1 above; other names from
      :func:`.losses.resolve_target`, read at ``ν``), which keeps the rest of the spectrum flat
      (no peaks, no lattice).

    Returns the mean over slices and batch."""
    S, g = slice_spectra(values, levels, tau)
    bsz, nl, h, w = S.shape
    fr = torch.as_tensor(radial_index((h, w)), dtype=values.dtype, device=values.device)
    m = torch.minimum(g, 1 - g).clamp(min=1.0 / (h * w))  # (B, L)
    nu = fr[None, None] / torch.sqrt(m)[..., None, None]  # (B, L, H, W)
    inband = ((nu <= band) & (fr[None, None] > 0)).to(S.dtype)
    leak = (S * inband).sum((-1, -2)) / inband.sum((-1, -2)).clamp(min=1)
    if not shape_weight:
        return leak.mean()
    ring = torch.as_tensor(np.floor(radial_index((h, w)) * min(h, w) + 0.5).astype(np.int64), device=values.device)
    nring = int(ring.max()) + 1
    onehot = torch.nn.functional.one_hot(ring.reshape(-1), nring).to(S.dtype)  # (HW, R)
    counts = onehot.sum(0).clamp(min=1)
    radial = (S.reshape(bsz, nl, -1) @ onehot) / counts  # (B, L, R)
    fring = torch.arange(nring, dtype=values.dtype, device=values.device) / min(h, w)
    nur = fring[None, None] / torch.sqrt(m)[..., None]
    if target == "step":
        T = (nur >= cut).to(S.dtype)
    else:
        from .losses import resolve_target

        tgt = resolve_target(target, 2, 1024)
        T = torch.as_tensor(tgt.curve(nur.detach().cpu().numpy()), dtype=S.dtype, device=S.device)
    use = (fring > 0) & (fring <= 0.5)
    shape = (radial - T)[..., use].abs().mean(-1)
    return leak.mean() + shape_weight * shape.mean()


def lowpass_loss(values, levels, tau, sigmas=(1.0, 3.0), count=4):
    """Smooth-discrepancy analogue for threshold slices: the mean over slices of
    ``Σ_f ω(f) S(f) / Σ_f ω(f)`` with ``ω(f) = mean_σ exp(-4π² σ² |f|²)`` over ``count`` widths
    log-spaced in ``sigmas`` (pixels): the power of a slice that survives a Gaussian blur (what a
    viewer — and the benchmark's blurred PSNR — sees), relative to white noise (= 1). It weights the
    lowest frequencies, which the band mean of :func:`leakage_loss` barely sees."""
    S, g = slice_spectra(values, levels, tau)
    h, w = S.shape[-2:]
    f2 = radial_index((h, w)) ** 2
    wts = np.mean([np.exp(-4 * math.pi ** 2 * s * s * f2) for s in np.geomspace(sigmas[0], sigmas[1], count)], 0)
    wts[0, 0] = 0.0
    wt = torch.as_tensor(wts / wts.sum(), dtype=S.dtype, device=S.device)
    return (S * wt).sum((-1, -2)).mean()


def uniformity_loss(values):
    """``12 ×`` the mean squared difference between the sorted values of each image and the uniform
    quantiles ``(i + 1/2)/N``: 0 for an exactly uniform histogram, 1 for a constant image of 1/2."""
    bsz = values.shape[0]
    flat = values.reshape(bsz, -1)
    n = flat.shape[1]
    q = (torch.arange(n, dtype=values.dtype, device=values.device) + 0.5) / n
    return 12.0 * ((torch.sort(flat, dim=1).values - q) ** 2).mean()


def quantile_levels(values, levels):
    """The ``levels``-quantiles ``(B, L)`` of each image's values (differentiable)."""
    bsz = values.shape[0]
    flat = torch.sort(values.reshape(bsz, -1), dim=1).values
    n = flat.shape[1]
    pos = torch.as_tensor(levels, dtype=values.dtype, device=values.device) * n - 0.5
    lo = pos.floor().clamp(0, n - 2).long()
    frac = (pos - lo).clamp(0, 1)
    return flat[:, lo] * (1 - frac) + flat[:, lo + 1] * frac


def threshold_loss(values, levels, tau, **kw):
    """:func:`leakage_loss` at quantile thresholds: level ``t`` becomes the ``t``-quantile of each
    image's values, so every slice has dot fraction ``t`` whatever the value histogram (as in the
    rank-normalised mask); ``τ`` stays in value units (the softness of a slice)."""
    return leakage_loss(values, quantile_levels(values, levels), tau, **kw)


# ----------------------------------------------------------------------------- masks

@numba.njit(cache=True)
def _bucket_order(flat, most=64):  # pragma: no cover (compiled)
    """Stable sorting permutation of finite values: a counting sort into ``N`` equal buckets over
    ``[min, max]``, then an insertion sort within each (linear time for the nearly uniform values
    of a mask). Returns an empty array when a bucket holds more than ``most`` values (skewed
    input: sort it another way)."""
    n = flat.size
    lo, hi = flat.min(), flat.max()
    scale = n / (hi - lo) if hi > lo else 0.0
    key = np.empty(n, np.int64)
    ends = np.zeros(n + 1, np.int64)
    for i in range(n):
        key[i] = min(int((flat[i] - lo) * scale), n - 1)
        ends[key[i] + 1] += 1
    for k in range(n):
        if ends[k + 1] > most:
            return np.empty(0, np.int64)
        ends[k + 1] += ends[k]
    order = np.empty(n, np.int64)
    for i in range(n):  # raster order within a bucket
        order[ends[key[i]]] = i
        ends[key[i]] += 1
    start = 0
    for k in range(n):  # ends[k] is now the end of bucket k
        for a in range(start + 1, ends[k]):
            x = order[a]
            b = a - 1
            while b >= start and flat[order[b]] > flat[x]:
                order[b + 1] = order[b]
                b -= 1
            order[b + 1] = x
        start = ends[k]
    return order


def rank_levels(values):
    """Exact uniform levels ``(rank + 1/2)/N`` of a finite array (ties in raster order)."""
    flat = np.ascontiguousarray(np.asarray(values).ravel())
    order = _bucket_order(flat) if flat.size > 1 else np.zeros(flat.size, np.int64)
    if order.size != flat.size:
        order = np.argsort(flat, kind="stable")
    ranks = np.empty(flat.size, np.int64)
    ranks[order] = np.arange(flat.size)
    return ((ranks + 0.5) / flat.size).reshape(np.shape(values))


def refine(filt, values, bands, passes=1, rerank=False):
    """``passes`` times :func:`apply_grid` with ``bands``, re-ranked to exact uniform levels
    (:func:`rank_levels`) between passes; the kernel tables are made once. Returns the last pass's
    values before rank normalisation."""
    v = np.asarray(values, dtype=np.float64)
    tables = grid_tables(filt, v.shape, bands) if _tabulated(filt) else None
    for p in range(passes):
        v = apply_grid(filt, rank_levels(v) if p else v, bands, tables=tables, rerank=rerank)
    return v
