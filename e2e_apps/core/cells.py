"""Cell-list neighbour search on the torus ``[0, 1)^D`` (numba), a drop-in for :mod:`.neighbours`.

Uniform radius (:func:`pairs_within_cells`): points are binned into a grid whose cells are at
least one radius wide (after the per-axis stretch ``scale``) and sorted by cell, so neighbours are
close in memory; each cell copies the points of its ``3^D`` surrounding cells (for pairs listed
once, only its own and the "forward" half) into a buffer and every point of the cell scans that
buffer. Axes with fewer than 3 cells collapse to one cell, so radii of half the box or more wrap
correctly without listing a pair twice; the grid has at most ``2 N + 64`` cells (coarser when the
radius is tiny). Distances are minimum-image, ``d - rint(d)``.

Adaptive radii (:func:`pairs_adaptive_cells`): one grid with cells the size of a small quantile of
the radii; each point scans the cells that meet its box ``x ± r_i`` (contiguous runs along the last
axis) and keeps the pairs it owns (the larger radius, ties to the lower index).

Lists are built in two passes (count, then fill) with threads over cells; they do not depend on
the number of threads. :mod:`.fastpath` reuses the grid helpers.
"""
import numba
import numpy as np

__all__ = ["pairs_within_cells", "pairs_adaptive_cells", "neighbour_lists", "neighbour_lists_adaptive", "grid_shape",
           "cell_keys", "cell_sort", "counting_sort", "stencil_offsets", "near_cells", "max_candidates",
           "gather_candidates"]

ADAPTIVE_QUANTILE = 0.05  # the adaptive grid's cell side: this quantile of the radii


def grid_shape(radius, box, n):
    """Cells per axis ``(D,)`` int64 for a search ``radius`` in a box of side ``box`` ``(D,)``
    (stretched units): cells at least ``radius`` wide, at most ``2 n + 64`` in all, and axes with
    fewer than 3 cells collapsed to 1 (so that the ``±1`` stencil never visits a cell twice)."""
    box = np.asarray(box, dtype=np.float64)
    cap = 2 * int(n) + 64
    per = np.floor(box / radius * (1.0 - 1e-12)) if radius > 0 else np.full(box.shape, float(cap))
    nc = np.clip(per, 1, cap).astype(np.int64)
    while np.prod(nc.astype(np.float64)) > cap:
        k = int(np.argmax(nc))
        nc[k] = max(1, nc[k] // 2)
    nc[nc < 3] = 1
    return nc


def _wrapped(points):
    """``points`` as a float64 ``(N, D)`` copy in ``[0, 1)``."""
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"points must have shape (N, D), got {x.shape}")
    x = x - np.floor(x)
    x[x >= 1.0] = 0.0
    return np.ascontiguousarray(x)


@numba.njit(cache=True, inline="always")
def cell_keys(xt, nc):  # pragma: no cover (compiled)
    """Row-major cell index ``keys`` ``(N,)`` of points ``xt`` ``(D, N)`` on a grid of ``nc`` cells per
    axis, and the cell bounds ``start`` ``(cells + 1,)``: cell ``c`` holds ``start[c]:start[c + 1]``."""
    dim, n = xt.shape
    ncell = 1
    for d in range(dim):
        ncell *= nc[d]
    keys = np.empty(n, np.int64)
    start = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        key = 0
        for d in range(dim):
            key = key * nc[d] + min(max(int(xt[d, i] * nc[d]), 0), nc[d] - 1)
        keys[i] = key
        start[key + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    return keys, start


@numba.njit(cache=True)
def counting_sort(xt, nc):  # pragma: no cover (compiled)
    """:func:`cell_sort` for points given as ``xt`` ``(D, N)``."""
    keys, start = cell_keys(xt, nc)
    fill = start[:-1].copy()
    order = np.empty(xt.shape[1], np.int64)
    for i in range(xt.shape[1]):
        order[fill[keys[i]]] = i
        fill[keys[i]] += 1
    return order, start


def cell_sort(points, nc):
    """Sort ``points`` ``(N, D)`` in ``[0, 1)`` by grid cell (row-major, axis 0 slowest) for cells
    per axis ``nc`` ``(D,)``. Returns ``order`` ``(N,)`` (``points[order]`` is sorted, stable) and
    ``start`` ``(C + 1,)``: cell ``c`` holds sorted points ``start[c]:start[c + 1]``."""
    xt = np.ascontiguousarray(np.asarray(points, dtype=np.float64).T)
    return counting_sort(xt, np.asarray(nc, dtype=np.int64))


def stencil_offsets(nc, half=False):
    """Offsets ``(K, D)`` of the scanned cells, ``-1, 0, 1`` per axis (``0`` on collapsed axes), the
    cell itself first. ``half``: only the cell itself and the offsets whose first non-zero entry is
    positive, so that every pair of distinct cells is met from one side."""
    axes = [np.array([0, -1, 1]) if m >= 3 else np.array([0]) for m in nc]
    offsets = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(nc)).astype(np.int64)
    if half:
        lead = np.array([row[row != 0][0] if row.any() else 1 for row in offsets])
        offsets = offsets[lead > 0]
    return offsets


@numba.njit(cache=True)
def near_cells(c, nc, stencil, near, cc):  # pragma: no cover (compiled)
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


def max_candidates(start, stencil):
    """A bound on the points in any cell's stencil (the candidate buffer size)."""
    return max(1, len(stencil) * int(np.diff(start).max(initial=0)))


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
    ``<= r2``: over the ``half`` stencil, the later points of its own cell and all of the other
    cells (each pair once), else all but ``i`` (both directions). ``fill`` False: ``offs[i]`` =
    count; True: write them to ``out[offs[i]:…]`` (stencil then index order)."""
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
            near_cells(c, nc, stencil, near, cc)
            ncand = gather_candidates(xt, start, near, cand, cj)
            for i in range(start[c], start[c + 1]):
                first = i - start[c] + 1 if half else 0  # the cell's own points come first
                dist[first:ncand] = 0.0
                for d in range(dim):
                    xd, bd = xt[d, i], box[d]
                    for e in range(first, ncand):
                        dd = cand[d, e] - xd
                        dd = (dd - np.rint(dd)) * bd
                        dist[e] += dd * dd
                cnt = 0
                for e in range(first, ncand):
                    j = cj[e]
                    hit[cnt] = j
                    cnt += (dist[e] <= r2) & (j != i)
                if fill:
                    out[offs[i]:offs[i] + cnt] = hit[:cnt]
                else:
                    offs[i] = cnt


def _uniform(points, radius, scale, half):
    """Sorted ``order`` and CSR lists ``offs``, ``nbr`` of the search (:func:`_scan`)."""
    x = _wrapped(points)
    n, dim = x.shape
    box = np.ones(dim) if scale is None else np.broadcast_to(np.asarray(scale, dtype=np.float64), (dim,)).copy()
    nc = grid_shape(float(radius), box, n)
    order, start = counting_sort(np.ascontiguousarray(x.T), nc)
    xt = np.ascontiguousarray(x[order].T)
    stencil = stencil_offsets(nc, half)
    counts = np.zeros(n, np.int64)
    args = (xt, nc, start, stencil, box, float(radius) ** 2, half)
    cap = max_candidates(start, stencil)
    _scan(*args, False, counts, np.zeros(0, np.int32), cap)
    offs = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offs[1:])
    out = np.empty(offs[-1], np.int32)
    _scan(*args, True, offs, out, cap)
    return order, offs, out


@numba.njit(cache=True)
def _to_pairs(order, offs, nbr):  # pragma: no cover (compiled)
    """Sorted-frame owner lists → original indices ``I < J``."""
    I = np.empty(nbr.shape[0], np.int64)
    J = np.empty(nbr.shape[0], np.int64)
    for i in range(order.shape[0]):
        a = order[i]
        for e in range(offs[i], offs[i + 1]):
            b = order[nbr[e]]
            I[e], J[e] = min(a, b), max(a, b)
    return I, J


def pairs_within_cells(points, radius, scale=None):
    """All pairs ``i < j`` closer than ``radius`` (distance ``<= radius``, as cKDTree) on the torus:
    the pairs of :func:`.neighbours.pairs_within`, in another order.

    ``points`` ``(N, D)`` in ``[0, 1)``; ``radius`` measured after stretching axis ``d`` by
    ``scale[d]`` (``(D,)`` or None). Returns ``I, J`` int64 ``(E,)`` with ``I < J``."""
    return _to_pairs(*_uniform(points, radius, scale, True))


def neighbour_lists(points, radius, scale=None):
    """CSR neighbour lists for the same search as :func:`pairs_within_cells`, both directions.

    Returns ``order`` ``(N,)`` int64, ``offs`` ``(N + 1,)`` int64 and ``nbr`` ``(2E,)`` int32, in
    the sorted frame ``points[order]``: the neighbours of sorted point ``i`` are the sorted points
    ``nbr[offs[i]:offs[i + 1]]`` (never ``i`` itself)."""
    return _uniform(points, radius, scale, False)


@numba.njit(inline="always", fastmath=True, error_model="numpy", cache=True)
def _owned(xt, r, i, jlo, jhi, fill, out, pos):  # pragma: no cover (compiled)
    """Points ``j`` in ``jlo..jhi-1`` whose pair sorted point ``i`` owns: ``|x_j - x_i| < r_i`` and
    ``r_j < r_i`` (ties: ``j > i``). Counts them (``fill`` False) or writes them to ``out[pos:]``;
    returns the new ``pos``."""
    ri = r[i]
    for j in range(jlo, jhi):
        s = 0.0
        for d in range(xt.shape[0]):
            dd = xt[d, j] - xt[d, i]
            dd = dd - np.rint(dd)
            s += dd * dd
        ok = (s < ri * ri) & ((r[j] < ri) | ((r[j] == ri) & (j > i)))
        if fill:
            if ok:
                out[pos] = j
                pos += 1
        else:
            pos += ok
    return pos


@numba.njit(parallel=True, fastmath=True, error_model="numpy", cache=True)
def _scan_adaptive(xt, r, nc, start, fill, offs, out):  # pragma: no cover (compiled)
    """Pairs owned by sorted point ``i`` (:func:`_owned`) over the cells that meet the box
    ``x_i ± r_i``; along the last axis these are one or two contiguous runs of points. ``xt``
    ``(D, N)`` sorted by cell; ``fill`` as in :func:`_scan`."""
    dim = xt.shape[0]
    ncell = start.shape[0] - 1
    last = nc[dim - 1]
    for c in numba.prange(ncell):
        if start[c] == start[c + 1]:
            continue
        lo, span, idx = np.empty(dim, np.int64), np.empty(dim, np.int64), np.zeros(dim, np.int64)
        for i in range(start[c], start[c + 1]):
            outer = 1
            for d in range(dim):  # the cells meeting [x - r, x + r] (a hair wider against rounding)
                a = int(np.floor((xt[d, i] - r[i]) * nc[d] - 1e-9))
                b = int(np.floor((xt[d, i] + r[i]) * nc[d] + 1e-9))
                if b - a + 1 >= nc[d]:
                    lo[d], span[d] = 0, nc[d]
                else:
                    lo[d], span[d] = a + nc[d] if a < 0 else a, b - a + 1
                if d < dim - 1:
                    outer *= span[d]
            pos = offs[i] if fill else 0
            for _ in range(outer):  # odometer over the window's other axes
                key = 0
                for d in range(dim - 1):
                    w = lo[d] + idx[d]
                    key = key * nc[d] + (w - nc[d] if w >= nc[d] else w)
                row = key * last
                a, b = lo[dim - 1], lo[dim - 1] + span[dim - 1]  # last-axis run, split at the wrap
                pos = _owned(xt, r, i, start[row + a], start[row + min(b, last)], fill, out, pos)
                if b > last:
                    pos = _owned(xt, r, i, start[row], start[row + b - last], fill, out, pos)
                for d in range(dim - 2, -1, -1):
                    idx[d] += 1
                    if idx[d] < span[d]:
                        break
                    idx[d] = 0
            if not fill:
                offs[i] = pos


def _adaptive(points, radii):
    """Sorted ``order`` and owner CSR lists ``offs``, ``nbr`` of the adaptive search."""
    x = _wrapped(points)
    n, dim = x.shape
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (n,))
    side = float(np.quantile(r, ADAPTIVE_QUANTILE)) if n else 1.0
    nc = grid_shape(max(side, 1e-300), np.ones(dim), n)
    order, start = counting_sort(np.ascontiguousarray(x.T), nc)
    xt, rs = np.ascontiguousarray(x[order].T), np.ascontiguousarray(r[order])
    counts = np.zeros(n, np.int64)
    _scan_adaptive(xt, rs, nc, start, False, counts, np.zeros(0, np.int32))
    offs = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=offs[1:])
    out = np.empty(offs[-1], np.int32)
    _scan_adaptive(xt, rs, nc, start, True, offs, out)
    return order, offs, out


def pairs_adaptive_cells(points, radii):
    """Pairs ``i < j`` with ``|x_i - x_j| < max(radii[i], radii[j])`` on the unit torus: the pairs of
    :func:`.neighbours.pairs_adaptive`, in another order. ``points`` ``(N, D)``, ``radii`` ``(N,)``;
    returns ``I, J`` int64 ``(E,)`` with ``I < J``."""
    return _to_pairs(*_adaptive(points, radii))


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
