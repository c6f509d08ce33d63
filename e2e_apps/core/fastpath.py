"""Compiled (numba) no-gradient application of a point filter (the update of
``e2e_apps.training.filter.Filter``).

:func:`apply_fast` computes what ``Filter.forward`` computes — same iterations, kernels (tabulated
``rbf`` read like ``grid_sample(align_corners=True, padding_mode="zeros")``, ``radial`` hat
functions moving along unit directions), unit channel, fixed axes, guarded denominator
``1 + Σ|k|`` and wrap — in float64, with no pair lists in torch.

Uniform spacing: each iteration sorts the points into a cell grid (:mod:`.cells`) whose cells are
at least one kernel support wide; every cell meets the later points of its own cell and its
"forward" neighbour cells, so each pair is evaluated once and adds to both points. A row of cells
(along axis 0) writes only to itself and the next row, so rows of one parity run in parallel
(``numba.prange``) without races; the summation order, hence the result, does not depend on the
number of threads. With a ``density`` the pairs of :func:`.neighbours.pairs_adaptive` are
searched each iteration (as forward does) and every point gathers its own sums over CSR lists.

Only the local iterations run: a filter's global stage (``global_steps``) is not applied here
(:mod:`.apply` composes the two). Differences from forward are float rounding, except one: forward
reads its ``rbf`` table through a Verlet list, which can miss a pair in the thin shell
``1 <= |u| < 1 + δ√D`` (``δ`` the table step) where the interpolated table is still non-zero; here
every such pair counts. ``rbf`` filters with ``D > 3`` (no table) run the torch forward in float64.

2-D radial filters with both axes free (every shipped free 2-D filter) take a faster path on a
*strip grid* (:func:`_strip_shape`): rows one support radius wide, cut into cells a quarter radius
long, sorted row-major. A point meets the later points of its own row up to one radius ahead and
the points of the next row within the support's chord there: at most three contiguous runs of the
sorted array, read in place (no copies) in one branch-free pass (about 1.9 candidates per pair
found, against 3 for the cell grid); the kernel then runs on the hits only. Rows of one colour (two
or more apart) run in parallel, as above. Verlet lists reused across iterations were measured
slower (their lists hold more candidates than the chords, and are read through an index).

The kernels are compiled on first use (about a minute for all of them) and cached on disk
(``cache=True``, next to the module in ``__pycache__``); loading the cache takes about a second.
"""
import math

import numba
import numpy as np

from ..errors import InputError
from ..names import TORCH_PATHS, resolve
from ..jit import skip_blas_probe
from .cells import (cell_keys, gather_candidates, grid_shape, max_candidates, near_cells,
                    neighbour_lists_adaptive, stencil_offsets)
from .record import TABLE_SIZE

skip_blas_probe()

__all__ = ["apply_fast"]

RADIAL, RBF = 0, 1
STRIP_AHEAD, STRIP_SPLIT = 1, 4  # strip grid: rows one support radius wide, cells 1/4 of it long
JIT = {"fastmath": True, "error_model": "numpy", "cache": True}  # numpy errors: lets sqrt/div vectorise


# ----------------------------------------------------------------------------- per-pair kernels

@numba.njit(**JIT)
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


@numba.njit(inline="always", **JIT)
def _compact(rho2, first, ncand, cut2, hit, rh):  # pragma: no cover (compiled)
    """Candidates ``e`` in ``first..ncand-1`` with ``rho2[e] < cut2`` into ``hit`` (their ``rho2``
    into ``rh``), branch-free; returns how many."""
    nh = 0
    for e in range(first, ncand):
        hit[nh] = e
        rh[nh] = rho2[e]
        nh += rho2[e] < cut2
    return nh


@numba.njit(inline="always", **JIT)
def _radial(rh, nh, wts, kf, fwd, pb, wb):  # pragma: no cover (compiled)
    """Radial family for ``nh`` squared distances ``rh`` (``< 1``): ``kf = |k|`` and the move
    factor ``fwd = k / |u|`` (moves ``r d/|d|``), as ``Filter._radial_values``."""
    m = wts.shape[0]
    for h in range(nh):  # vectorises (sqrt, div)
        r2 = rh[h]
        pb[h] = min(np.sqrt(r2 + 1e-18), 1.0) * (m - 1)
        win = 1.0 - r2
        wb[h] = win * win
        fwd[h] = 1.0 / np.sqrt(r2 + 1e-12)
    for h in range(nh):
        pos = pb[h]
        lo = min(int(pos), m - 2)
        k = wb[h] * (wts[lo] + (wts[lo + 1] - wts[lo]) * (pos - lo))
        kf[h] = abs(k)
        fwd[h] *= k


@numba.njit(**JIT)
def _rbf(xi, cand, hit, nh, ax, pinv, tabs, size, unit, free, both, kf, kb, fwd, back, u, i0,
         fr):  # pragma: no cover (compiled)
    """Tabulated RBF family (and unit channel) for the hits of point ``xi`` ``(D,)``: ``kf = |k(u)|
    (+ |k'(u)|)``, ``fwd = k(u) (+ k'(u) / |u_free|)``; with ``both`` also ``kb``, ``back`` at
    ``-u`` (the partner's view). ``u = d * ax * pinv``."""
    dim = xi.shape[0]
    for h in range(nh):
        e = hit[h]
        free2 = 0.0
        for a in range(dim):
            d = cand[a, e] - xi[a]
            u[a] = (d - np.rint(d)) * ax[a] * pinv[e]
            free2 += u[a] * u[a] * free[a]
        inv = 1.0 / np.sqrt(free2 + 1e-30)  # unit channel: moves r d̂ = d / |u_free|
        k = _lerp(tabs[0], size, u, dim, i0, fr)
        q = _lerp(tabs[1], size, u, dim, i0, fr) if unit else 0.0
        kf[h], fwd[h] = abs(k) + abs(q), k + q * inv
        if both:
            for a in range(dim):
                u[a] = -u[a]
            k = _lerp(tabs[0], size, u, dim, i0, fr)
            q = _lerp(tabs[1], size, u, dim, i0, fr) if unit else 0.0
            kb[h], back[h] = abs(k) + abs(q), k + q * inv


@numba.njit(**JIT)
def _sq_dist(xi, cand, first, ncand, ax, pinv, rho2):  # pragma: no cover (compiled)
    """``rho2[e] = |u|²`` with ``u = wrap(cand[:, e] - xi) * ax * pinv[e]`` for ``e`` in ``first..``."""
    rho2[first:ncand] = 0.0
    for a in range(xi.shape[0]):
        xa, sa = xi[a], ax[a]
        for e in range(first, ncand):
            d = cand[a, e] - xa
            v = (d - np.rint(d)) * sa * pinv[e]
            rho2[e] += v * v


# ----------------------------------------------------------------------------- uniform spacing

@numba.njit(**JIT)
def _cell_row(row, xt, nc, start, stencil, ax, cut2, kind, wts, tabs, size, unit, free, cap, den,
              num):  # pragma: no cover (compiled)
    """The pairs of :func:`_step_cells` met from the cells of one row (axis-0 index ``row``)."""
    dim = xt.shape[0]
    per_row = (start.shape[0] - 1) // nc[0]
    cc, near = np.empty(dim, np.int64), np.empty(stencil.shape[0], np.int64)
    cand, cj, pinv = np.empty((dim, cap)), np.empty(cap, np.int64), np.ones(cap)  # pinv: for _rbf
    rho2, rh, hit = np.empty(cap), np.empty(cap), np.empty(cap, np.int64)
    kf, kb, fwd, pb, wb = np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap)
    back = fwd if kind == RADIAL else np.empty(cap)  # move factors of the partner
    if kind == RADIAL:
        kb = kf
    xi, u, fr, i0 = np.empty(dim), np.empty(dim), np.empty(dim), np.empty(dim, np.int64)
    for c in range(row * per_row, (row + 1) * per_row):
        if start[c] == start[c + 1]:
            continue
        near_cells(c, nc, stencil, near, cc)
        ncand = gather_candidates(xt, start, near, cand, cj)  # own cell first
        for i in range(start[c], start[c + 1]):
            first = i - start[c] + 1  # the own cell's later points, then the other cells
            rho2[first:ncand] = 0.0
            for a in range(dim):
                xi[a] = xt[a, i]
                for e in range(first, ncand):
                    d = cand[a, e] - xi[a]
                    v = (d - np.rint(d)) * ax[a]
                    rho2[e] += v * v
            nh = _compact(rho2, first, ncand, cut2, hit, rh)
            if kind == RADIAL:
                _radial(rh, nh, wts, kf, fwd, pb, wb)
            else:
                _rbf(xi, cand, hit, nh, ax, pinv, tabs, size, unit, free, True, kf, kb, fwd, back, u, i0, fr)
            den_i = 0.0
            for h in range(nh):
                den_i += kf[h]
                den[cj[hit[h]]] += kb[h]
            den[i] += den_i
            for a in range(dim):
                if free[a] == 0.0:
                    continue
                acc = 0.0
                for h in range(nh):
                    e = hit[h]
                    d = cand[a, e] - xi[a]
                    d = d - np.rint(d)
                    acc += fwd[h] * d
                    num[a, cj[e]] -= back[h] * d
                num[a, i] += acc


@numba.njit(inline="always", **JIT)
def _scan(xt, lo, hi, s0, s1, x0, x1, ax0, ax1, nh, hj, hx, hy, rh):  # pragma: no cover (compiled)
    """Append the sorted points ``lo..hi-1`` within the support of ``(x0, x1)`` to the hits (index
    ``hj``, offset ``hx, hy`` = ``x_j + (s0, s1) - x_i``, ``rh = |u|²``), branch-free; returns ``nh``."""
    for j in range(lo, hi):
        d0 = xt[0, j] + s0 - x0
        d1 = xt[1, j] + s1 - x1
        u0 = d0 * ax0
        u1 = d1 * ax1
        r2 = u0 * u0 + u1 * u1
        hj[nh], hx[nh], hy[nh], rh[nh] = j, d0, d1, r2
        nh += r2 < 1.0
    return nh


@numba.njit(inline="always", **JIT)
def _scan_row(xt, start, b, nc1, x1, hw, s0, x0, ax0, ax1, nh, hj, hx, hy, rh):  # pragma: no cover (compiled)
    """:func:`_scan` over the cells of the row starting at cell ``b`` that meet ``[x1 - hw, x1 + hw]``
    (one run, or two where it crosses the border: shifted by ``∓1``)."""
    lo = int(math.floor((x1 - hw) * nc1 - 1e-9))
    hi = int(math.floor((x1 + hw) * nc1 + 1e-9)) + 1
    if lo < 0:
        nh = _scan(xt, start[b + lo + nc1], start[b + nc1], s0, -1.0, x0, x1, ax0, ax1, nh, hj, hx, hy, rh)
        lo = 0
    if hi > nc1:
        nh = _scan(xt, start[b], start[b + hi - nc1], s0, 1.0, x0, x1, ax0, ax1, nh, hj, hx, hy, rh)
        hi = nc1
    return _scan(xt, start[b + lo], start[b + hi], s0, 0.0, x0, x1, ax0, ax1, nh, hj, hx, hy, rh)


@numba.njit(inline="always", **JIT)
def _strip_candidates(i, row, xt, nr, nc1, start, ahead, ax0, ax1, hj, hx, hy, rh):  # pragma: no cover (compiled)
    """The partners of sorted point ``i`` (in row ``row`` of a strip grid, :func:`_strip_shape`)
    within the support ``|u| < 1``, ``u = d · ax``: the later points of its own row up to ``x_1 + r``
    (its own cell's later points first) and the points of the next ``ahead`` rows within the
    support's chord there, so that each pair is met once. Candidates are read in place, shifted
    across the border, in one branch-free pass (:func:`_scan`). Returns the number of hits."""
    base = row * nc1
    x0, x1 = xt[0, i], xt[1, i]
    hi = int(math.floor((x1 + 1.0 / ax1) * nc1 + 1e-9)) + 1
    if hi > nc1:
        nh = _scan(xt, i + 1, start[base + nc1], 0.0, 0.0, x0, x1, ax0, ax1, 0, hj, hx, hy, rh)
        nh = _scan(xt, start[base], start[base + hi - nc1], 0.0, 1.0, x0, x1, ax0, ax1, nh, hj, hx, hy, rh)
    else:
        nh = _scan(xt, i + 1, start[base + hi], 0.0, 0.0, x0, x1, ax0, ax1, 0, hj, hx, hy, rh)
    for k in range(1, ahead + 1):
        g = max(((row + k) / nr - x0) * ax0 - 1e-9, 0.0)  # gap to that row, kernel units
        if g >= 1.0:
            break
        r, s0 = row + k, 0.0
        if r >= nr:
            r, s0 = r - nr, 1.0
        nh = _scan_row(xt, start, r * nc1, nc1, x1, np.sqrt(1.0 - g * g) / ax1 + 1e-12, s0, x0, ax0, ax1, nh,
                       hj, hx, hy, rh)
    return nh


@numba.njit(**JIT)
def _strip_row(row, xt, nr, nc1, start, ahead, ax, wts, cap, den, num):  # pragma: no cover (compiled)
    """The hot case, 2-D radial with both axes free: the sums of the points of row ``row`` of a
    strip grid over their partners (:func:`_strip_candidates`), each pair once (adds to both)."""
    m = wts.shape[0]
    ax0, ax1 = ax[0], ax[1]
    hj = np.empty(cap, np.int64)
    hx, hy, rh, pb, fw = np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap)
    for i in range(start[row * nc1], start[(row + 1) * nc1]):
        nh = _strip_candidates(i, row, xt, nr, nc1, start, ahead, ax0, ax1, hj, hx, hy, rh)
        for h in range(nh):  # vectorises
            r2 = rh[h]
            pb[h] = min(np.sqrt(r2 + 1e-18), 1.0) * (m - 1)
            fw[h] = 1.0 / np.sqrt(r2 + 1e-12)
        den_i, a0, a1 = 0.0, 0.0, 0.0
        for h in range(nh):
            pos = pb[h]
            lo = min(int(pos), m - 2)
            win = 1.0 - rh[h]
            k = win * win * (wts[lo] + (wts[lo + 1] - wts[lo]) * (pos - lo))
            f = k * fw[h]
            j, t0, t1, ka = hj[h], f * hx[h], f * hy[h], abs(k)
            den_i += ka
            a0 += t0
            a1 += t1
            den[j] += ka
            num[0, j] -= t0
            num[1, j] -= t1
        den[i] += den_i
        num[0, i] += a0
        num[1, i] += a1


@numba.njit(parallel=True, cache=True)
def _step_strips(xt, nr, nc1, start, rows, colours, ahead, ax, wts, cap, den, num):  # pragma: no cover (compiled)
    """:func:`_step_cells` for the strip grid: the rows of one colour (``ahead + 1`` or more apart:
    row ``t`` writes rows ``t..t + ahead``) in parallel."""
    for col in range(colours.shape[0] - 1):
        for t in numba.prange(colours[col], colours[col + 1]):
            _strip_row(rows[t], xt, nr, nc1, start, ahead, ax, wts, cap, den, num)


@numba.njit(parallel=True, cache=True)
def _step_cells(xt, nc, start, stencil, rows, colours, ax, cut2, kind, wts, tabs, size, unit, free, cap, den,
                num):  # pragma: no cover (compiled)
    """One iteration's sums over a cell grid (``xt`` ``(D, N)`` sorted by cell), each pair once: adds
    ``|k|`` to ``den`` ``(N,)`` and the moves to ``num`` ``(D, N)`` of both points. The rows of one
    colour (``rows[colours[k]:colours[k + 1]]``, two or more apart) run in parallel."""
    for col in range(colours.shape[0] - 1):
        for t in numba.prange(colours[col], colours[col + 1]):
            _cell_row(rows[t], xt, nc, start, stencil, ax, cut2, kind, wts, tabs, size, unit, free, cap, den, num)


def _colours(rows, apart=2):
    """Rows ``0..rows-1`` grouped so that rows of one group are ``apart`` or more apart on the ring
    (``t mod apart``; the last ``rows mod apart`` rows alone): ``order``, group ``bounds``."""
    colour = np.arange(rows) % apart
    rest = rows % apart if rows > apart else 0
    colour[rows - rest:] = apart + np.arange(rest)
    order = np.argsort(colour, kind="stable")
    return order.astype(np.int64), np.searchsorted(colour[order], np.arange(colour.max() + 2)).astype(np.int64)


# ----------------------------------------------------------------------------- adaptive spacing

@numba.njit(**JIT)
def _gather_block(lo, hi, xt, offs, nbr, h, reach, cut2, kind, wts, tabs, size, unit, free, cap, den,
                  num):  # pragma: no cover (compiled)
    """Points ``lo..hi-1`` of :func:`_step_lists`, each summing over its own CSR list."""
    dim = xt.shape[0]
    ax = np.ones(dim)
    cand, cj, pinv = np.empty((dim, cap)), np.empty(cap, np.int64), np.empty(cap)
    rho2, rh, hit = np.empty(cap), np.empty(cap), np.empty(cap, np.int64)
    kf, fwd, pb, wb = np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap)
    xi, u, fr, i0 = np.empty(dim), np.empty(dim), np.empty(dim), np.empty(dim, np.int64)
    for i in range(lo, hi):
        ncand = offs[i + 1] - offs[i]
        for e in range(ncand):
            j = nbr[offs[i] + e]
            for a in range(dim):
                cand[a, e] = xt[a, j]
            cj[e] = j
            pinv[e] = 1.0 / (0.5 * reach * (h[i] + h[j]))
        xi[:] = xt[:, i]
        _sq_dist(xi, cand, 0, ncand, ax, pinv, rho2)
        nh = _compact(rho2, 0, ncand, cut2, hit, rh)
        if kind == RADIAL:
            _radial(rh, nh, wts, kf, fwd, pb, wb)
        else:
            _rbf(xi, cand, hit, nh, ax, pinv, tabs, size, unit, free, False, kf, kf, fwd, fwd, u, i0, fr)
        d_sum = 0.0
        for k in range(nh):
            d_sum += kf[k]
        den[i] += d_sum
        for a in range(dim):
            acc = 0.0
            for k in range(nh):
                d = cand[a, hit[k]] - xi[a]
                acc += fwd[k] * (d - np.rint(d))
            num[a, i] += acc * free[a]


@numba.njit(parallel=True, cache=True)
def _step_lists(xt, offs, nbr, h, reach, cut2, kind, wts, tabs, size, unit, free, cap, den,
                num):  # pragma: no cover (compiled)
    """One adaptive iteration's sums: point ``i`` gathers over ``nbr[offs[i]:offs[i + 1]]`` with the
    pair radius ``reach (h_i + h_j) / 2`` into its own ``den[i]``, ``num[:, i]``."""
    n = xt.shape[1]
    for b in numba.prange((n + 255) // 256):
        _gather_block(b * 256, min(n, (b + 1) * 256), xt, offs, nbr, h, reach, cut2, kind, wts, tabs, size, unit, free,
                      cap, den, num)


@numba.njit(cache=True)
def _sort_cells(xt, perm, nc):  # pragma: no cover (compiled)
    """:func:`.cells.counting_sort` and :func:`_permute` in one: ``xt`` ``(D, N)`` and ``perm`` sorted
    by cell (stable) and the cell bounds ``start``."""
    dim, n = xt.shape
    keys, start = cell_keys(xt, nc)
    fill = start[:-1].copy()
    out, p = np.empty_like(xt), np.empty_like(perm)
    for i in range(n):
        k = fill[keys[i]]
        fill[keys[i]] += 1
        p[k] = perm[i]
        for d in range(dim):
            out[d, k] = xt[d, i]
    return out, p, start


@numba.njit(cache=True)
def _permute(xt, perm, order):  # pragma: no cover (compiled)
    """``xt[:, order]``, ``perm[order]`` (numpy's fancy indexing is several times slower)."""
    out, p = np.empty_like(xt), np.empty_like(perm)
    for k in range(order.shape[0]):
        p[k] = perm[order[k]]
        for a in range(xt.shape[0]):
            out[a, k] = xt[a, order[k]]
    return out, p


@numba.njit(cache=True)
def _finish(xt, den, num, free):  # pragma: no cover (compiled)
    """``x + num / den`` on the free axes, wrapped (``x - floor(x)``), in place."""
    for i in range(xt.shape[1]):
        for a in range(xt.shape[0]):
            if free[a] != 0.0:
                v = xt[a, i] + num[a, i] / den[i]
                xt[a, i] = v - np.floor(v)


# ----------------------------------------------------------------------------- driver

def _strip_shape(ax, n):
    """Rows and cells per row ``(nr, nc1)`` of the strip grid for the kernel metric ``ax`` ``(2,)``
    (support ``|u| < 1`` with ``u = d · ax``): rows at least ``1 / (STRIP_AHEAD ax_0)`` wide, cells at
    least ``1 / (STRIP_SPLIT ax_1)`` long; None where the grid is too coarse for the row's spans to
    stay apart (then the cell grid serves) or too fine (over ``4 n + 64`` cells)."""
    nr = int(math.floor(STRIP_AHEAD * ax[0] * (1.0 - 1e-12)))
    nc1 = int(math.floor(STRIP_SPLIT * ax[1] * (1.0 - 1e-12)))
    if nr < 2 * STRIP_AHEAD + 1 or nc1 < 2 * STRIP_SPLIT + 4 or nr * nc1 > 4 * n + 64:
        return None
    return np.array([nr, nc1], np.int64)


def _kernels(filt):
    """Per-iteration kernel data: ``kind``, radial weights ``(L, m)``, flattened tables
    ``(L, C, S^D)``, table size ``S`` and the squared support ``cut2`` in kernel coordinates."""
    if filt.kernel == "radial":
        return RADIAL, filt.numpy_weights(), np.zeros((filt.iterations, 1, 1)), 0, 1.0
    size = TABLE_SIZE[filt.dim]
    tabs = filt.numpy_tables()
    # non-zero only where a table node inside the unit ball is a corner: |u| < 1 + δ√D
    cut = 1.0 + 2.0 / (size - 1) * np.sqrt(filt.dim) + 1e-9
    return RBF, np.zeros((filt.iterations, 2)), np.ascontiguousarray(tabs), size, cut * cut


def _wrap(x):
    y = x - np.floor(x)
    return np.where(y >= 1.0, 0.0, y)


def apply_fast(filt, points, spacing=None, density=None):
    """``Filter.forward``'s local iterations without gradients, compiled: numpy in, numpy out.

    Parameters
    ----------
    filt : Filter
    points : ndarray ``(N, D)`` (or ``(B, N, D)``, filtered set by set).
    spacing : None, float or sequence of ``D`` floats
        Mean spacing per axis (default ``N^(-1/D)``), as in forward.
    density : callable or None
        **numpy** ``density(points (N, D) float64) -> (N,)`` importance (mean 1 over the torus),
        pointwise (it sees the points in another order);
        spacing ``h_i = (N max(ρ_i, 1e-6))^(-1/D)`` per point, pair radius ``reach (h_i + h_j) / 2``
        (``spacing`` is then unused, as in forward). Wrap a forward-style torch density with
        :func:`e2e_apps.training.filter.numpy_density`.

    Returns
    -------
    ndarray float64 of the input's shape in ``[0, 1)``; fixed axes are the wrapped input, exactly.
    Memory is O(N): about 100 bytes per 2-D point beyond the input, and with a density also the
    pair lists, 12 bytes per pair (about 15 pairs per point).
    """
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim not in (2, 3) or arr.shape[-1] != filt.dim:
        raise InputError(f"points must have shape (N, {filt.dim}), got {np.shape(points)}")
    if not np.all(np.isfinite(arr)):
        raise InputError("points contain NaN or Inf; pass finite coordinates in [0, 1)")
    if arr.ndim == 3:
        return np.stack([apply_fast(filt, p, spacing, density) for p in arr])
    n, dim = arr.shape
    x0 = _wrap(arr)
    if n < 2:
        return x0
    if filt.kernel == "rbf" and dim not in TABLE_SIZE:
        return resolve(TORCH_PATHS["apply"])(filt, x0, spacing, density, local_only=True)  # no compiled path
    kind, wts, tabs, size, cut2 = _kernels(filt)
    free = np.ones(dim)
    free[list(filt.fixed)] = 0.0
    spacing = np.broadcast_to(np.asarray(n ** (-1.0 / dim) if spacing is None else spacing, dtype=np.float64), (dim,))
    scale = 1.0 / spacing  # kernel-space metric: distances in mean spacings
    xt = np.ascontiguousarray(x0.T)  # (D, N), kept sorted by cell; perm: its rows' input indices
    perm = np.arange(n)
    for level in range(filt.iterations):
        reach = float(filt.reach[level])
        args = (cut2, kind, wts[level], tabs[level], size, filt.unit, free)
        den, num = np.ones(n), np.zeros((dim, n))
        strips = _strip_shape(scale / reach, n) if dim == 2 and kind == RADIAL and free.min() > 0 else None
        if density is None and strips is not None:
            xt, perm, start = _sort_cells(xt, perm, strips)
            cap = (STRIP_AHEAD + 1) * (2 * STRIP_SPLIT + 4) * max(int(np.diff(start).max()), 1)
            _step_strips(xt, strips[0], strips[1], start, *_colours(strips[0], STRIP_AHEAD + 1), STRIP_AHEAD,
                         scale / reach, wts[level], cap, den, num)
        elif density is None:
            nc = grid_shape(reach * np.sqrt(cut2), scale, n)
            xt, perm, start = _sort_cells(xt, perm, nc)
            stencil = stencil_offsets(nc, half=True)
            _step_cells(xt, nc, start, stencil, *_colours(nc[0]), scale / reach, *args,
                        max_candidates(start, stencil), den, num)
        else:
            rho = np.asarray(density(np.ascontiguousarray(xt.T)), dtype=np.float64).reshape(n)
            h = (n * np.maximum(rho, 1e-6)) ** (-1.0 / dim)
            order, offs, nbr = neighbour_lists_adaptive(xt.T, reach * h)
            (xt, perm), h = _permute(xt, perm, order), h[order]
            _step_lists(xt, offs, nbr, h, reach, *args, max(int(np.diff(offs).max()), 1), den, num)
        _finish(xt, den, num, free)
    out = np.empty((n, dim))
    out[perm] = _wrap(xt.T)
    out[:, list(filt.fixed)] = x0[:, list(filt.fixed)]
    return out
