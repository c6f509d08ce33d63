"""Gridded patterns on a full pixel grid: the filter as a stencil of pixel offsets.

A gridded 3-D pattern has pixel centres ``x = (c + 1/2)/W``, ``y = (r + 1/2)/H`` fixed
(``Filter(3, fixed=(0, 1))``, ``grid(s, xy)`` in a sample program) and one free value per pixel (a
dither mask is one). Because the fixed axes form a full regular grid, the neighbours of a pixel are
a fixed *stencil* of pixel offsets, so no neighbour search is needed. :func:`filter_grid` applies
a filter — same kernels (``Filter.kernel_values``), same guarded update
``v += Σ k(u) d_v / (1 + Σ |k|)`` (and the unit channel's steps ``±reach/b``, if the filter has
one) — to value images. :func:`apply_grid` runs it compiled with numba on a filter record, numpy
in, numpy out; ``e2e_apps.training.grid.filter_grid`` is the same computation in torch, by gathering
each pixel's stencil (differentiable, for training).

Slabs. Each pixel filters in the frame of a *slab* ``b``: spacing ``sqrt(b)`` px in x and y and
``1/b`` in value, i.e. a kernel reach of ``reach·sqrt(b)`` px and ``±reach/b`` in value. A filter
may use several slabs (``bands``) and a ``band_of(values) -> band ids`` function choosing a slab
per pixel (the dither mask's value-adaptive reach is :func:`e2e_apps.halftoning.gridded.band_of`);
with a single slab every pixel uses it. Within a band the stencil and the kernel coordinates of
every offset are fixed, and trilinear interpolation of the tabulated RBF kernel is linear
interpolation in ``u_v`` of its bilinear values at the table's ``u_v`` nodes, so each offset gets
a 1-D table and a neighbour costs one 1-D lookup. The value axis is an interval. With a single
band the update is exactly ``Filter.forward`` on :func:`grid_points` with the per-axis spacing of
the slab (tests). With ``rerank`` the values are re-ranked to exact uniform levels before every
iteration (straight-through in training).
"""
import math

import numba
import numpy as np

from ..errors import InputError
from ..names import TORCH_PATHS, resolve
from .record import TABLE_SIZE

__all__ = ["refine", "uniform_levels", "stencil", "grid_tables", "apply_grid"]


def uniform_levels(values):
    """Exact uniform levels ``(rank + 1/2)/N`` of a finite numpy array (ties in raster order)."""
    flat = np.asarray(values).ravel()
    ranks = np.empty(flat.size, np.int64)
    ranks[np.argsort(flat, kind="stable")] = np.arange(flat.size)
    return ((ranks + 0.5) / flat.size).reshape(np.shape(values))


def _bands_of(values, bands, band_of):
    """Band ids ``(…)`` int64 of numpy ``values``: ``band_of(values)``, or all 0 for a single slab."""
    if len(bands) == 1 or band_of is None:
        if len(bands) != 1:
            raise InputError(f"{len(bands)} slabs need a band_of function choosing one per pixel")
        return np.zeros(np.shape(values), np.int64)
    return band_of(values)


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
    return filt.kernel == "rbf" and filt.dim in TABLE_SIZE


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
    ``table`` ``(S, S, S, …)`` (trailing axes e.g. channels; zero outside ``[-1, 1]``, as its
    trilinear reading at the ``u_v`` nodes)."""
    size = table.shape[0]
    out = 0.0
    pos = [(np.asarray(u, dtype=np.float64) + 1.0) * (0.5 * (size - 1)) for u in (ux, uy)]
    base = [np.floor(p).astype(np.int64) for p in pos]
    frac = [p - b for p, b in zip(pos, base)]
    for dx in (0, 1):
        for dy in (0, 1):
            ix, iy = base[0] + dx, base[1] + dy
            weight = (frac[0] if dx else 1 - frac[0]) * (frac[1] if dy else 1 - frac[1])
            weight = weight * ((ix >= 0) & (ix < size) & (iy >= 0) & (iy < size))
            out = out + (weight.reshape((-1,) + (1,) * (table.ndim - 2))
                         * table[np.clip(ix, 0, size - 1), np.clip(iy, 0, size - 1)])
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
    size = TABLE_SIZE[3]
    kernels = filt.numpy_tables().reshape((filt.iterations, -1) + (size,) * 3)
    kernels = np.moveaxis(kernels, 1, -1)  # (L, S, S, S, C)
    out = []
    for level in range(filt.iterations):
        parts = [_band_stencil(filt, level, shape, slab) for slab in bands]
        tables = np.concatenate([_offset_tables(kernels[level], ux, uy) for _, _, ux, uy in parts])  # (O, S, C)
        out.append((np.cumsum([0] + [len(p[0]) for p in parts]).astype(np.int64),
                    np.concatenate([p[0] for p in parts]).astype(np.int64),
                    np.concatenate([p[1] for p in parts]).astype(np.int64),
                    np.array([float(filt.reach[level]) / slab for slab in bands], np.float32),
                    np.ascontiguousarray(tables, dtype=np.float32)))
    return out


def apply_grid(filt, values, bands, iterations=None, tables=None, rerank=False, band_of=None):
    """``filter_grid`` (:mod:`e2e_apps.training.grid`) without gradients, numpy in, numpy out: the
    fast path for making masks.

    ``values`` ``(H, W)``; returns float64 ``(H, W)``, equal to ``filter_grid`` to float32
    rounding (float32 throughout). One compiled pass over the pixels per iteration
    (numba, threads over rows; the result does not depend on their number): each pixel scans its
    band's stencil and evaluates only the neighbours inside its value window ``|d| < reach/b``.
    ``tables``: :func:`grid_tables` of this filter, shape and bands, if already made."""
    arr = np.asarray(values)
    _check_grid(filt, arr, 2)
    if not _tabulated(filt):  # other families: the torch path
        return resolve(TORCH_PATHS["apply_grid"])(filt, arr, bands, iterations, rerank, band_of)
    tables = grid_tables(filt, arr.shape, bands) if tables is None else tables
    v = np.ascontiguousarray(arr, dtype=np.float32).ravel()
    for level in range(filt.iterations if iterations is None else int(iterations)):
        if rerank and level:
            v = uniform_levels(v).astype(np.float32)
        out = np.empty_like(v)
        _grid_iteration(v, arr.shape, _bands_of(v, bands, band_of), *tables[level], out)
        v = out
    return v.reshape(arr.shape).astype(np.float64)


def refine(filt, values, bands, passes=1, rerank=False, band_of=None):
    """``passes`` times :func:`apply_grid` with ``bands``, re-ranked to exact uniform levels
    (:func:`uniform_levels`) between passes; the kernel tables are made once. Returns the last pass's
    values before rank normalisation."""
    v = np.asarray(values, dtype=np.float64)
    tables = grid_tables(filt, v.shape, bands) if _tabulated(filt) else None
    for p in range(passes):
        v = apply_grid(filt, uniform_levels(v) if p else v, bands, tables=tables, rerank=rerank, band_of=band_of)
    return v
