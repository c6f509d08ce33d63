"""Exact uniform levels ``(rank + 1/2)/N`` by a compiled bucket sort (:func:`rank_levels`), apart
from :mod:`.levels` so that reading a mask file imports no numba."""
import numba
import numpy as np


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
