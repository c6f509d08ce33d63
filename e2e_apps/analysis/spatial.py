"""Spatial statistics of point patterns: pair correlation, nearest-neighbour spacing, relative
radius and L2-star discrepancy (conventions: :mod:`e2e_apps.analysis`)."""

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError, check_count
from . import measures
from ._validate import _check_points

#: The PCF of patterns with more points is estimated on an independent random thinning to this
#: many points (independent thinning leaves ``g(r)`` unchanged, in absolute distance).
PCF_MAX_POINTS = 16384

CENTRE_DENSITY = measures.CENTRE_DENSITY


def pcf(points, rmax=2.5, bins=128, seed=0):
    """Pair-correlation function (Gaussian-kernel density estimate, white noise: ``g = 1``).

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    rmax : float
        Largest radius, in mean spacings ``h = N^(-1/D)``.
    bins : int
    seed : int
        Only used above :data:`PCF_MAX_POINTS` points, where ``g`` is estimated on an independent
        random thinning (which leaves ``g`` unchanged but makes it noisier).

    Returns
    -------
    r : ndarray ``(bins,)``
        Bin centres in ``(0, rmax)``, in mean spacings.
    g : ndarray ``(bins,)``
        Batch-averaged PCF.
    """
    arr, _ = _check_points(points)
    bins = check_count("bins", bins, example=128)
    if not (np.isfinite(rmax) and rmax > 0):
        raise InputError(f"rmax must be a positive number of mean spacings, got {rmax!r} (e.g. rmax=2.5)")
    r_count, n, dim = arr.shape
    if n > PCF_MAX_POINTS:
        rng = np.random.default_rng(seed)
        arr = np.stack([a[rng.choice(n, PCF_MAX_POINTS, replace=False)] for a in arr])
        rmax_thin = rmax * (PCF_MAX_POINTS / n) ** (1.0 / dim)  # same absolute radius
    else:
        rmax_thin = rmax
    _, g = measures.pair_correlation(arr, rmax_thin, bins)
    r = (np.arange(bins) + 0.5) * rmax / bins
    return r, g


def packing_distance(n, dim):
    """``d_max`` of ``n`` points in ``dim`` dimensions: :func:`.measures.packing_distance`."""
    return measures.packing_distance(check_count("n", n), dim)


def nearest_neighbour_distances(points):
    """Periodic nearest-neighbour distance of every point: ``(N,)`` or ``(R, N)`` float64."""
    arr, single = _check_points(points)
    out = []
    for a in arr:
        tree = cKDTree(a, boxsize=1.0)
        d, _ = tree.query(a, k=2)
        out.append(d[:, 1])
    out = np.stack(out)
    return out[0] if single else out


def relative_radius(points):
    """Relative radii ``(ρ_min, ρ_avg)`` of a pattern on the torus (Lagae & Dutré 2008).

    ``ρ_min = d_min / d_max`` and ``ρ_avg = mean_i d_i / d_max``, with ``d_i`` the periodic
    nearest-neighbour distance of point ``i``, ``d_min = min_i d_i`` and ``d_max`` the spacing of
    the densest packing (:func:`packing_distance`; in 2D ``sqrt(2 / (sqrt(3) N))``). A hexagonal
    lattice scores 1; white noise ``ρ_min ≈ 0``, ``ρ_avg ≈ 0.47``; good blue noise ``0.75 / 0.88``.
    For ``(R, N, D)`` input both are averaged over the realisations.

    Returns
    -------
    (float, float)
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    dmax = packing_distance(n, dim)
    d = nearest_neighbour_distances(arr)
    return float(np.mean(d.min(1)) / dmax), float(np.mean(d.mean(1)) / dmax)


def l2_star_discrepancy(points):
    """L2-star discrepancy on the unit cube (not periodic), ``scipy.stats.qmc.discrepancy(method=
    "L2-star")``; averaged over realisations. O(N² D): slow above ~20 000 points."""
    from scipy.stats import qmc

    arr, _ = _check_points(points, min_n=1)
    return float(np.mean([qmc.discrepancy(a, method="L2-star") for a in arr]))
