"""Periodic fixed-radius neighbour search on the torus (scipy's cKDTree, O(N log N)).

The filter works on pair lists ``(I, J)``: every unordered pair ``i < j`` of points closer than a
radius, listed once.
"""
import numpy as np
from scipy.spatial import cKDTree


def _tree(points, scale):
    box = np.ones(points.shape[1]) if scale is None else np.asarray(scale, dtype=np.float64)
    pts = np.mod(np.asarray(points, dtype=np.float64) * box, box)
    pts[pts >= box] = 0.0  # float rounding can land exactly on the box edge
    return cKDTree(pts, boxsize=box), pts


def pairs_within(points, radius, scale=None):
    """All pairs ``i < j`` closer than ``radius`` on the torus.

    Parameters
    ----------
    points : ndarray ``(N, D)`` in ``[0, 1)``.
    radius : float
        Distance bound, measured after stretching axis ``d`` by ``scale[d]``.
    scale : ndarray ``(D,)`` or None
        Per-axis stretch (gridded patterns whose axes have different spacings).

    Returns
    -------
    I, J : ndarray int64 ``(E,)`` with ``I < J``.
    """
    tree, _ = _tree(points, scale)
    p = tree.query_pairs(float(radius), output_type="ndarray").astype(np.int64, copy=False)
    return np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1])


def pairs_adaptive(points, radii):
    """Pairs ``i < j`` with ``|x_i - x_j| < max(radii[i], radii[j])`` (a superset of the symmetric
    test ``< (r_i + r_j) / 2``; the filter's window removes the rest).

    ``points`` ``(N, D)``, ``radii`` ``(N,)``. Returns ``I, J`` as in :func:`pairs_within`."""
    tree, pts = _tree(points, None)
    hits = tree.query_ball_point(pts, np.asarray(radii, dtype=np.float64), return_sorted=False)
    counts = np.fromiter(map(len, hits), dtype=np.int64, count=len(hits))
    i = np.repeat(np.arange(len(hits), dtype=np.int64), counts)
    j = np.concatenate(hits).astype(np.int64) if counts.sum() else np.zeros(0, np.int64)
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    code = np.unique((lo * len(hits) + hi)[lo != hi])
    return code // len(hits), code % len(hits)
