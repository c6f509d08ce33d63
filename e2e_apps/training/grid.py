"""Gridded patterns in torch, for training: :func:`filter_grid` is :func:`e2e_apps.core.grid.apply_grid`
made differentiable — each pixel gathers its stencil's values (see :mod:`e2e_apps.core.grid` for
the stencils, slabs and bands) — and :func:`uniformity_loss` keeps a mask's histogram flat."""

import torch

from ..core.grid import _band_stencil, _bands_of, _check_grid, _tabulated
from ..core.record import TABLE_SIZE

__all__ = ["grid_points", "filter_grid", "apply_grid_torch", "uniformity_loss"]


def grid_points(values):
    """The point set ``(B, H·W, 3)`` of value images ``(B, H, W)``: columns ``x = (c + 1/2)/W``,
    ``y = (r + 1/2)/H``, ``v`` (raster order) — what the generic ``Filter.forward`` takes."""
    bsz, h, w = values.shape
    r, c = torch.meshgrid(torch.arange(h, dtype=values.dtype), torch.arange(w, dtype=values.dtype), indexing="ij")
    xy = torch.stack([(c + 0.5) / w, (r + 0.5) / h], -1).reshape(1, h * w, 2).to(values.device)
    return torch.cat([xy.expand(bsz, -1, -1), values.reshape(bsz, h * w, 1)], -1)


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
            out = out + (weight.reshape((-1,) + (1,) * (table.dim() - 2))
                         * table[ix.clamp(0, size - 1), iy.clamp(0, size - 1)])
    return out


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
    ranks.scatter_(1, torch.argsort(flat, dim=1, stable=True),
                   (torch.arange(n, dtype=v.dtype, device=v.device) + 0.5).expand(bsz, -1) / n)
    return v + (ranks.reshape(-1) - v).detach()


def _bands(values, bands, band_of):
    """Band ids of a tensor of values (computed in numpy, not differentiated)."""
    return torch.as_tensor(_bands_of(values.detach().cpu().numpy(), bands, band_of), device=values.device)


def filter_grid(filt, values, bands, iterations=None, return_all=False, rerank=False, band_of=None):
    """Apply a gridded 3-D filter (``fixed=(0, 1)``) to value images with the value-adaptive reach.

    Parameters
    ----------
    filt : Filter
        ``dim=3``, ``fixed=(0, 1)`` (axes x, y gridded; v free).
    values : Tensor ``(B, H, W)``
        One value per pixel in ``[0, 1)``; ``x`` = column, ``y`` = row.
    bands : sequence of slabs ``b``
        A pixel in band ``k`` uses slab ``bands[k]``: spacing ``sqrt(b)`` px in x and y and ``1/b``
        in value, so its kernel reaches ``reach·sqrt(b)`` px and ``±reach/b`` in value.
    band_of : callable, optional
        ``values -> band ids`` (numpy or torch, not differentiated), needed for several bands.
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
        band = _bands(v, bands, band_of)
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


def apply_grid_torch(filt, values, bands, iterations=None, rerank=False, band_of=None):
    """:func:`filter_grid` of one numpy image ``(H, W)`` without gradients, float32: the path of
    filters that :func:`e2e_apps.core.grid.apply_grid` cannot compile. Returns float64 ``(H, W)``."""
    with torch.no_grad():
        out = filter_grid(filt, torch.as_tensor(values, dtype=torch.float32)[None], bands, iterations,
                          rerank=rerank, band_of=band_of)
    return out[0].double().numpy()


def uniformity_loss(values):
    """``12 ×`` the mean squared difference between the sorted values of each image and the uniform
    quantiles ``(i + 1/2)/N``: 0 for an exactly uniform histogram, 1 for a constant image of 1/2."""
    bsz = values.shape[0]
    flat = values.reshape(bsz, -1)
    n = flat.shape[1]
    q = (torch.arange(n, dtype=values.dtype, device=values.device) + 0.5) / n
    return 12.0 * ((torch.sort(flat, dim=1).values - q) ** 2).mean()
