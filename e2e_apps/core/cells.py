"""Cell-list neighbour search on the torus ``[0, 1)^D`` (numba), a drop-in for :mod:`.neighbours`.

Points are binned into a uniform grid whose cells are at least one search radius wide (after the
per-axis stretch ``scale``), sorted by cell (so that neighbours are close in memory), and each
point scans its ``3^D`` surrounding cells. Axes with fewer than 3 cells collapse to one cell, so a
radius of half the box or more wraps correctly and lists every pair once. The grid has at most
``~2 N`` cells (coarser cells when the radius is tiny). The adaptive search uses one finer grid and
scans ``ceil(r_i / side)`` cells around each point.

Outputs are computed in two passes (count, then fill) with threads over cells; they do not depend
on the number of threads. The ``neighbour_lists*`` functions return the sorted order and CSR
lists (both directions) that :mod:`.fastpath` iterates over.
"""
import numba
import numpy as np

__all__ = ["grid_shape", "cell_sort", "pairs_within_cells", "pairs_adaptive_cells", "neighbour_lists",
           "neighbour_lists_adaptive"]

ADAPTIVE_QUANTILE = 0.05  # the adaptive grid's cell side: this quantile of the radii


def grid_shape(radius, box, n):
    """Cells per axis ``(D,)`` int64 for a search ``radius`` in a box of side ``box`` ``(D,)``
    (stretched units): cells at least ``radius`` wide, at most ``2 n + 64`` in all, and axes with
    fewer than 3 cells collapsed to 1 (so that the ``±1`` stencil never visits a cell twice)."""
    box = np.asarray(box, dtype=np.float64)
    cap = 2 * int(n) + 64
    with np.errstate(divide="ignore"):
        per = np.floor(box / radius * (1.0 - 1e-12)) if radius > 0 else np.full(box.shape, np.inf)
    nc = np.clip(np.nan_to_num(per, posinf=cap), 1, cap).astype(np.int64)
    while np.prod(nc.astype(np.float64)) > cap:
        k = int(np.argmax(nc))
        nc[k] = max(1, nc[k] // 2)
    nc[nc < 3] = 1
    return nc


def _wrapped(points):
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"points must have shape (N, D), got {x.shape}")
    x = x - np.floor(x)
    x[x >= 1.0] = 0.0
    return np.ascontiguousarray(x)


@numba.njit(cache=True)
def _counting_sort(x, nc):  # pragma: no cover (compiled)
    n, dim = x.shape
    ncell = 1
    for d in range(dim):
        ncell *= nc[d]
    keys = np.empty(n, np.int64)
    start = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        key = 0
        for d in range(dim):
            c = min(max(int(x[i, d] * nc[d]), 0), nc[d] - 1)
            key = key * nc[d] + c
        keys[i] = key
        start[key + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        order[fill[keys[i]]] = i
        fill[keys[i]] += 1
    return order, start


def cell_sort(points, nc):
    """Sort ``points`` ``(N, D)`` in ``[0, 1)`` by grid cell (row-major, axis 0 slowest) for cells
    per axis ``nc`` ``(D,)``. Returns ``order`` ``(N,)`` (``points[order]`` is sorted, stable) and
    ``start`` ``(C + 1,)``: cell ``c`` holds sorted points ``start[c]:start[c + 1]``."""
    return _counting_sort(np.ascontiguousarray(points, dtype=np.float64), np.asarray(nc, dtype=np.int64))


def stencil_offsets(nc):
    """Offsets ``(K, D)`` of the scanned cells: ``-1, 0, 1`` per axis, ``0`` on collapsed axes."""
    axes = [np.array([-1, 0, 1]) if m >= 3 else np.array([0]) for m in nc]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(nc)).astype(np.int64)


@numba.njit(cache=True)
def _near(c, nc, stencil, near, cc):  # pragma: no cover (compiled)
    """Keys of the cells around cell ``c`` (``stencil`` offsets, wrapped) into ``near``."""
    dim = nc.shape[0]
    t = c
    for d in range(dim - 1, -1, -1):
        cc[d] = t % nc[d]
        t //= nc[d]
    for k in range(stencil.shape[0]):
        key = 0
        for d in range(dim):
            key = key * nc[d] + (cc[d] + stencil[k, d]) % nc[d]
        near[k] = key


@numba.njit(cache=True)
def max_candidates(nc, start, stencil):  # pragma: no cover (compiled)
    """Most points in the stencil of any non-empty cell (the candidate buffer size)."""
    cc = np.empty(nc.shape[0], np.int64)
    near = np.empty(stencil.shape[0], np.int64)
    best = 0
    for c in range(start.shape[0] - 1):
        if start[c] < start[c + 1]:
            _near(c, nc, stencil, near, cc)
            total = 0
            for k in range(near.shape[0]):
                total += start[near[k] + 1] - start[near[k]]
            best = max(best, total)
    return best


@numba.njit(cache=True)
def gather_candidates(xt, start, near, cand, cj):  # pragma: no cover (compiled)
    """Copy the points of the cells ``near`` (``xt`` ``(D, N)``, sorted) into ``cand`` ``(D, cap)``
    and their indices into ``cj``; returns their number."""
    cnt = 0
    for k in range(near.shape[0]):
        for j in range(start[near[k]], start[near[k] + 1]):
            for d in range(xt.shape[0]):
                cand[d, cnt] = xt[d, j]
            cj[cnt] = j
            cnt += 1
    return cnt


CHUNK = 64  # cells per thread task


@numba.njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def _scan(xt, nc, start, stencil, box, r2, half, fill, offs, out, cap):  # pragma: no cover (compiled)
    """Neighbours ``j`` of each sorted point ``i`` (``xt`` ``(D, N)``) with stretched distance²
    ``<= r2`` (``half``: only ``j > i``, else ``j != i``). ``fill`` False: ``offs[i]`` = count;
    True: write them to ``out[offs[i]:…]`` (stencil then index order)."""
    dim = xt.shape[0]
    ncell = start.shape[0] - 1
    for b in numba.prange((ncell + CHUNK - 1) // CHUNK):
        cc = np.empty(dim, np.int64)
        near = np.empty(stencil.shape[0], np.int64)
        cand = np.empty((dim, cap))
        cj = np.empty(cap, np.int64)
        dist = np.empty(cap)
        hit = np.empty(cap, np.int32)
        for c in range(b * CHUNK, min(ncell, (b + 1) * CHUNK)):
            if start[c] == start[c + 1]:
                continue
            _near(c, nc, stencil, near, cc)
            ncand = gather_candidates(xt, start, near, cand, cj)
            for i in range(start[c], start[c + 1]):
                dist[:ncand] = 0.0
                for d in range(dim):
                    xd, bd = xt[d, i], box[d]
                    for e in range(ncand):
                        dd = cand[d, e] - xd
                        dd = (dd - np.rint(dd)) * bd
                        dist[e] += dd * dd
                cnt = 0
                for e in range(ncand):
                    j = cj[e]
                    hit[cnt] = j
                    cnt += (dist[e] <= r2) & ((j > i) if half else (j != i))
                if fill:
                    out[offs[i]:offs[i] + cnt] = hit[:cnt]
                else:
                    offs[i] = cnt


def _uniform(points, radius, scale, half):
    x = _wrapped(points)
    n, dim = x.shape
    box = np.ones(dim) if scale is None else np.broadcast_to(np.asarray(scale, dtype=np.float64), (dim,)).copy()
    nc = grid_shape(float(radius), box, n)
    order, start = cell_sort(x, nc)
    xt = np.ascontiguousarray(x[order].T)
    stencil = stencil_offsets(nc)
    counts = np.zeros(n, np.int64)
    args = (xt, nc, start, stencil, box, float(radius) ** 2, half)
    cap = max_candidates(nc, start, stencil)
    _scan(*args, False, counts, np.zeros(0, np.int32), cap)
    offs = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offs[1:])
    out = np.empty(offs[-1], np.int32)
    _scan(*args, True, offs, out, cap)
    return order, offs, out


def pairs_within_cells(points, radius, scale=None):
    """All pairs ``i < j`` closer than ``radius`` (distance ``<= radius``, as cKDTree) on the torus:
    the pairs of :func:`.neighbours.pairs_within`, in another order.

    ``points`` ``(N, D)`` in ``[0, 1)``; ``radius`` measured after stretching axis ``d`` by
    ``scale[d]`` (``(D,)`` or None). Returns ``I, J`` int64 ``(E,)`` with ``I < J``."""
    order, offs, nbr = _uniform(points, radius, scale, True)
    a = np.repeat(order, np.diff(offs))
    b = order[nbr]
    return np.minimum(a, b), np.maximum(a, b)


def neighbour_lists(points, radius, scale=None):
    """CSR neighbour lists for the same search as :func:`pairs_within_cells`, both directions.

    Returns ``order`` ``(N,)`` int64, ``offs`` ``(N + 1,)`` int64 and ``nbr`` ``(2E,)`` int32, in
    the sorted frame ``points[order]``: the neighbours of sorted point ``i`` are the sorted points
    ``nbr[offs[i]:offs[i + 1]]`` (never ``i`` itself)."""
    return _uniform(points, radius, scale, False)


@numba.njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def _scan_adaptive(xs, r, nc, start, fill, offs, out):  # pragma: no cover (compiled)
    """Pairs owned by sorted point ``i``: ``|x_j - x_i| < r_i`` with ``r_j < r_i`` (ties: ``j > i``),
    over the cells within ``ceil(r_i / side)`` of ``i``'s. ``fill`` as in :func:`_scan`."""
    n, dim = xs.shape
    ncell = start.shape[0] - 1
    for c in numba.prange(ncell):
        if start[c] == start[c + 1]:
            continue
        cc = np.empty(dim, np.int64)
        lo = np.empty(dim, np.int64)
        span = np.empty(dim, np.int64)
        idx = np.empty(dim, np.int64)
        t = c
        for d in range(dim - 1, -1, -1):
            cc[d] = t % nc[d]
            t //= nc[d]
        for i in range(start[c], start[c + 1]):
            ri = r[i]
            r2 = ri * ri
            total = 1
            for d in range(dim):
                m = int(ri * nc[d]) + 1
                if 2 * m + 1 >= nc[d]:
                    lo[d], span[d] = 0, nc[d]
                else:
                    lo[d], span[d] = cc[d] - m, 2 * m + 1
                idx[d] = 0
                total *= span[d]
            pos = offs[i] if fill else 0
            for _ in range(total):
                key = 0
                for d in range(dim):
                    key = key * nc[d] + (lo[d] + idx[d]) % nc[d]
                for j in range(start[key], start[key + 1]):
                    rj = r[j]
                    if rj > ri or (rj == ri and j <= i):
                        continue
                    s = 0.0
                    for d in range(dim):
                        dd = xs[j, d] - xs[i, d]
                        dd = dd - np.rint(dd)
                        s += dd * dd
                    if s < r2:
                        if fill:
                            out[pos] = j
                        pos += 1
                for d in range(dim - 1, -1, -1):  # odometer over the window
                    idx[d] += 1
                    if idx[d] < span[d]:
                        break
                    idx[d] = 0
            if not fill:
                offs[i] = pos


def _adaptive(points, radii):
    x = _wrapped(points)
    n, dim = x.shape
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (n,))
    side = float(np.quantile(r, ADAPTIVE_QUANTILE)) if n else 1.0
    nc = grid_shape(max(side, 1e-300), np.ones(dim), n)
    order, start = cell_sort(x, nc)
    xs, rs = np.ascontiguousarray(x[order]), np.ascontiguousarray(r[order])
    counts = np.zeros(n, np.int64)
    _scan_adaptive(xs, rs, nc, start, False, counts, np.zeros(0, np.int32))
    offs = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offs[1:])
    out = np.empty(offs[-1], np.int32)
    _scan_adaptive(xs, rs, nc, start, True, offs, out)
    return order, offs, out


def pairs_adaptive_cells(points, radii):
    """Pairs ``i < j`` with ``|x_i - x_j| < max(radii[i], radii[j])`` on the unit torus: the pairs of
    :func:`.neighbours.pairs_adaptive`, in another order. ``points`` ``(N, D)``, ``radii`` ``(N,)``;
    returns ``I, J`` int64 ``(E,)`` with ``I < J``."""
    order, offs, nbr = _adaptive(points, radii)
    a = np.repeat(order, np.diff(offs))
    b = order[nbr]
    return np.minimum(a, b), np.maximum(a, b)


@numba.njit(cache=True)
def _both_ways(n, offs, nbr):  # pragma: no cover (compiled)
    """Owner lists (each pair once) → CSR lists holding each pair in both points' lists."""
    deg = np.zeros(n + 1, np.int64)
    for i in range(n):
        deg[i + 1] += offs[i + 1] - offs[i]
        for e in range(offs[i], offs[i + 1]):
            deg[nbr[e] + 1] += 1
    for i in range(n):
        deg[i + 1] += deg[i]
    fill = deg[:-1].copy()
    out = np.empty(deg[-1], np.int32)
    for i in range(n):
        for e in range(offs[i], offs[i + 1]):
            j = nbr[e]
            out[fill[i]] = j
            fill[i] += 1
            out[fill[j]] = i
            fill[j] += 1
    return deg, out


def neighbour_lists_adaptive(points, radii):
    """CSR lists (both directions) of the pairs of :func:`pairs_adaptive_cells`, in the sorted frame:
    ``order`` ``(N,)``, ``offs`` ``(N + 1,)``, ``nbr`` int32 as in :func:`neighbour_lists`."""
    order, offs, nbr = _adaptive(points, radii)
    offs, nbr = _both_ways(len(order), offs, nbr)
    return order, offs, nbr
