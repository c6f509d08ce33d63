"""Compiled (numba) no-gradient application of a free point :class:`~.filter.Filter`.

:func:`apply_fast` computes what ``Filter.forward`` computes — same iterations, kernels (tabulated
``rbf`` read like ``grid_sample(align_corners=True, padding_mode="zeros")``, ``radial`` hat
functions moving along unit directions), unit channel, guarded denominator ``1 + Σ|k|`` and wrap —
in float64, without building pair lists in torch. Each iteration sorts the points into a cell grid
(:mod:`.cells`) whose cells are at least one kernel support wide, and every point gathers its own
sums over the points of the ``3^D`` surrounding cells, so threads (``numba.prange``) never write
the same point and the result does not depend on their number. With a ``density`` the pairs of
:func:`.neighbours.pairs_adaptive` are searched each iteration (as forward does) and gathered
from CSR lists.

Differences from forward are float rounding, except one: forward reads its ``rbf`` table
through a Verlet list, which can miss a pair in the thin shell ``1 <= |u| < 1 + δ√D`` (``δ`` the
table step) where the interpolated table is still non-zero; here every such pair counts. ``rbf``
filters with ``D > 3`` (no table) run the torch forward in float64.
"""
import numba
import numpy as np
import torch

from ..errors import InputError
from .cells import CHUNK, cell_sort, gather_candidates, grid_shape, max_candidates, neighbour_lists_adaptive, \
    stencil_offsets
from .filter import TABLE_SIZE

__all__ = ["apply_fast", "numpy_density"]

RADIAL, RBF = 0, 1


def numpy_density(torch_density):
    """Adapt a forward-style density (torch ``(B, N, D)`` → ``(B, N)``) to the numpy callable
    ``(N, D)`` → ``(N,)`` that :func:`apply_fast` takes."""
    def density(points):
        with torch.no_grad():
            return torch_density(torch.from_numpy(points)[None])[0].double().cpu().numpy()
    return density


@numba.njit(fastmath=True, error_model="numpy", cache=True)
def _lerp(tab, size, u, dim, i0, fr):  # pragma: no cover (compiled)
    """Multilinear read of the flattened table ``tab`` (``size^dim``, axis 0 slowest) at kernel
    coordinates ``u`` ``(dim,)``: grid_sample with align_corners=True and zero padding."""
    for a in range(dim):
        p = (u[a] + 1.0) * 0.5 * (size - 1)
        f = np.floor(p)
        i0[a] = int(f)
        fr[a] = p - f
    val = 0.0
    for corner in range(1 << dim):
        w, idx = 1.0, 0
        for a in range(dim):
            bit = (corner >> (dim - 1 - a)) & 1
            ia = i0[a] + bit
            if ia < 0 or ia >= size:
                w = 0.0
                break
            w *= fr[a] if bit else 1.0 - fr[a]
            idx = idx * size + ia
        if w != 0.0:
            val += w * tab[idx]
    return val


@numba.njit(fastmath=True, error_model="numpy", cache=True)
def _point(i, xt, cand, cj, pinv, ncand, ax, cut2, kind, wts, tabs, size, unit, free, scr, hit, out):  # pragma: no cover
    """One point's update from its ``ncand`` candidates (``cand`` ``(D, cap)`` positions, ``cj``
    sorted indices, ``pinv`` per-pair inverse radius, ``ax`` per-axis inverse radius): kernel
    coordinates ``u = d * ax * pinv``, pairs with ``|u|² < cut2`` (and ``j != i``) count; writes
    ``out[:, i]`` (wrapped). ``scr`` ``(3 + 2D, cap)`` scratch rows."""
    dim = xt.shape[0]
    rho2 = scr[0]
    rho2[:ncand] = 0.0
    for a in range(dim):
        xa, sa = xt[a, i], ax[a]
        for e in range(ncand):
            d = cand[a, e] - xa
            u = (d - np.rint(d)) * sa * pinv[e]
            rho2[e] += u * u
    nh = 0
    for e in range(ncand):
        hit[nh] = e
        nh += (rho2[e] < cut2) & (cj[e] != i)
    step, den = scr[1], 1.0
    if kind == RADIAL:
        m = wts.shape[0]
        for h in range(nh):
            r2 = rho2[hit[h]]
            pos = min(np.sqrt(r2 + 1e-18), 1.0) * (m - 1)
            lo = min(int(pos), m - 2)
            win = 1.0 - r2
            k = win * win * (wts[lo] + (wts[lo + 1] - wts[lo]) * (pos - lo))
            den += abs(k)
            step[h] = k / np.sqrt(r2 + 1e-12)  # moves r d/|d| = d / |u|
    else:
        u, i0, fr = scr[2, :dim], np.empty(dim, np.int64), scr[3, :dim]
        for h in range(nh):
            e = hit[h]
            free2 = 0.0
            for a in range(dim):
                d = cand[a, e] - xt[a, i]
                u[a] = (d - np.rint(d)) * ax[a] * pinv[e]
                free2 += u[a] * u[a] * free[a]
            k = _lerp(tabs[0], size, u, dim, i0, fr)
            den += abs(k)
            if unit:  # unit channel: moves r d̂ = d / |u_free|
                q = _lerp(tabs[1], size, u, dim, i0, fr)
                den += abs(q)
                k += q / np.sqrt(free2 + 1e-30)
            step[h] = k
    for a in range(dim):
        xa = xt[a, i]
        if not free[a]:
            out[a, i] = xa
            continue
        acc = 0.0
        for h in range(nh):
            d = cand[a, hit[h]] - xa
            acc += step[h] * (d - np.rint(d))
        v = xa + acc / den
        out[a, i] = v - np.floor(v)


@numba.njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def _step_cells(xt, nc, start, stencil, ax, cut2, kind, wts, tabs, size, unit, free, cap, out):  # pragma: no cover
    """One iteration over a cell grid: each point gathers from the cells of ``stencil`` around its
    own (``xt`` ``(D, N)`` sorted by cell, ``start`` the cells' ranges); writes ``out`` ``(D, N)``."""
    dim = xt.shape[0]
    ncell = start.shape[0] - 1
    for b in numba.prange((ncell + CHUNK - 1) // CHUNK):
        cc = np.empty(dim, np.int64)
        near = np.empty(stencil.shape[0], np.int64)
        cand = np.empty((dim, cap))
        cj = np.empty(cap, np.int64)
        pinv = np.ones(cap)
        scr = np.empty((4, max(cap, dim)))
        hit = np.empty(cap, np.int64)
        for c in range(b * CHUNK, min(ncell, (b + 1) * CHUNK)):
            if start[c] == start[c + 1]:
                continue
            _near(c, nc, stencil, near, cc)
            ncand = gather_candidates(xt, start, near, cand, cj)
            for i in range(start[c], start[c + 1]):
                _point(i, xt, cand, cj, pinv, ncand, ax, cut2, kind, wts, tabs, size, unit, free, scr, hit, out)


@numba.njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def _step_lists(xt, offs, nbr, h, reach, cut2, kind, wts, tabs, size, unit, free, cap, out):  # pragma: no cover
    """One adaptive iteration: point ``i`` gathers its CSR neighbours ``nbr[offs[i]:offs[i+1]]``
    with the pair radius ``reach (h_i + h_j) / 2``; writes ``out`` ``(D, N)``."""
    dim, n = xt.shape
    ax = np.ones(dim)
    for b in numba.prange((n + 255) // 256):
        cand = np.empty((dim, cap))
        cj = np.empty(cap, np.int64)
        pinv = np.empty(cap)
        scr = np.empty((4, max(cap, dim)))
        hit = np.empty(cap, np.int64)
        for i in range(b * 256, min(n, (b + 1) * 256)):
            ncand = offs[i + 1] - offs[i]
            for e in range(ncand):
                j = nbr[offs[i] + e]
                for a in range(dim):
                    cand[a, e] = xt[a, j]
                cj[e] = j
                pinv[e] = 1.0 / (0.5 * reach * (h[i] + h[j]))
            _point(i, xt, cand, cj, pinv, ncand, ax, cut2, kind, wts, tabs, size, unit, free, scr, hit, out)


from .cells import _near  # noqa: E402  (compiled helper shared with the pair search)


def _kernels(filt):
    """Per-iteration kernel data: ``kind``, radial weights ``(L, m)``, flattened tables
    ``(L, C, S^D)``, table size ``S`` and the squared support ``cut2`` in kernel coordinates."""
    with torch.no_grad():
        if filt.kernel == "radial":
            return RADIAL, filt.weights.detach().double().cpu().numpy().copy(), np.zeros((filt.iterations, 1, 1)), 0, 1.0
        size = TABLE_SIZE[filt.dim]
        tabs = filt.kernel_tables(torch.float64).cpu().numpy().reshape(filt.iterations, -1, size ** filt.dim)
    # non-zero only where some table node inside the unit ball is a corner: |u| < 1 + δ√D
    cut = 1.0 + 2.0 / (size - 1) * np.sqrt(filt.dim) + 1e-9
    return RBF, np.zeros((filt.iterations, 2)), np.ascontiguousarray(tabs), size, cut * cut


def _check(filt, points):
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim not in (2, 3) or arr.shape[-1] != filt.dim:
        raise InputError(f"points must have shape (N, {filt.dim}), got {np.shape(points)}")
    if not np.all(np.isfinite(arr)):
        raise InputError("points contain NaN or Inf; pass finite coordinates in [0, 1)")
    return arr


def _wrap(x):
    y = x - np.floor(x)
    return np.where(y >= 1.0, 0.0, y)


def apply_fast(filt, points, spacing=None, density=None):
    """``Filter.forward`` without gradients, compiled: numpy in, numpy out.

    Parameters
    ----------
    filt : Filter
    points : ndarray ``(N, D)`` (or ``(B, N, D)``, filtered set by set).
    spacing : None, float or sequence of ``D`` floats
        Mean spacing per axis (default ``N^(-1/D)``), as in forward.
    density : callable or None
        **numpy** ``density(points (N, D) float64) -> (N,)`` importance (mean 1 over the torus);
        spacing ``h_i = (N max(ρ_i, 1e-6))^(-1/D)`` per point, pair radius ``reach (h_i + h_j) / 2``.
        Wrap a forward-style torch density with :func:`numpy_density`.

    Returns
    -------
    ndarray float64 of the input's shape in ``[0, 1)``; fixed axes are the wrapped input, exactly.
    """
    arr = _check(filt, points)
    if arr.ndim == 3:
        return np.stack([apply_fast(filt, p, spacing, density) for p in arr])
    n, dim = arr.shape
    x0 = _wrap(arr)
    if n < 2:
        return x0
    if filt.kernel == "rbf" and dim not in TABLE_SIZE:
        return _torch_forward(filt, x0, spacing, density)
    kind, wts, tabs, size, cut2 = _kernels(filt)
    free = np.ones(dim, np.bool_)
    free[list(filt.fixed)] = False
    spacing = np.broadcast_to(np.asarray(n ** (-1.0 / dim) if spacing is None else spacing, dtype=np.float64), (dim,))
    scale = 1.0 / spacing
    xt = np.ascontiguousarray(x0.T)  # (D, N), reordered with `perm` (current → input index)
    perm = np.arange(n)
    for level in range(filt.iterations):
        reach = float(filt.reach[level])
        args = (cut2, kind, wts[level], tabs[level], size, filt.unit, free)
        if density is None:
            nc = grid_shape(reach * np.sqrt(cut2), scale, n)
            order, start = cell_sort(xt.T, nc)
            xt, perm = np.ascontiguousarray(xt[:, order]), perm[order]
            stencil = stencil_offsets(nc)
            out = np.empty_like(xt)
            _step_cells(xt, nc, start, stencil, scale / reach, *args, max_candidates(nc, start, stencil), out)
        else:
            rho = np.asarray(density(np.ascontiguousarray(xt.T)), dtype=np.float64).reshape(n)
            h = (n * np.maximum(rho, 1e-6)) ** (-1.0 / dim)
            order, offs, nbr = neighbour_lists_adaptive(xt.T, reach * h)
            xt, perm, h = np.ascontiguousarray(xt[:, order]), perm[order], h[order]
            out = np.empty_like(xt)
            cap = int(np.diff(offs).max()) if n else 0
            _step_lists(xt, offs, nbr, h, reach, *args, max(cap, 1), out)
        xt = out
    res = np.empty((n, dim))
    res[perm] = _wrap(xt.T)
    res[:, ~free] = x0[:, ~free]
    return res


def _torch_forward(filt, x, spacing, density):
    """Fallback: the torch forward in float64 (``rbf`` with ``D > 3``)."""
    dens = None
    if density is not None:
        def dens(t):
            return torch.as_tensor(np.asarray(density(t[0].numpy()), dtype=np.float64))[None]
    with torch.no_grad():
        out = filt.exact_copy()(torch.as_tensor(x)[None], spacing=spacing, density=dens)[0].numpy()
    res = _wrap(out)
    res[:, list(filt.fixed)] = x[:, list(filt.fixed)]
    return res
