"""The measures themselves, in numpy (float64, no gradients): the periodogram on the torus, its
radial mean, the pair-correlation function, the densest-packing spacing, and the power of a
low band (:func:`band_power`, from one non-uniform FFT: any N).

They are the definitions the training losses use (:mod:`e2e_apps.training.losses` imports
:func:`default_fmax`, :func:`frequencies`, :func:`shell_matrix`, :data:`CENTRE_DENSITY` and
:func:`packing_distance` from here); its differentiable torch ``power`` and ``pair_correlation``
agree with :func:`power` and :func:`pair_correlation` to rounding (``tests/test_analysis_measures.py``).

Point sets ``x`` are ``(B, N, D)`` arrays in ``[0, 1)^D``. ``P(k) = |Σ_j exp(-2πi k·x_j)|² / N``
at integer ``k`` (DC excluded; white noise: ``P = 1``); shell ``f`` holds the ``k`` with ``|k|``
in ``[f - 1/2, f + 1/2)``. In 1D and 2D every such ``k`` with ``|k| <= fmax`` is used; from 3D on,
each shell is sampled along :data:`DIRECTIONS` fixed directions.
"""
import math
from functools import lru_cache

import numpy as np

from ..errors import InputError

DIRECTIONS = 48
TWO_PI = 2.0 * math.pi


def default_fmax(n, dim):
    """Highest radial frequency the losses look at: ``2 N^(1/D)`` (twice the Nyquist-like scale)."""
    return max(4, int(round(2 * n ** (1.0 / dim))))


@lru_cache(maxsize=64)
def frequencies(dim, fmax):
    """Integer frequency vectors and their shells.

    Returns ``(K, shell)``: ``K`` int64 ``(M, D)`` (half-space: one of each ``±k`` pair), ``shell``
    int64 ``(M,)`` in ``1..fmax``.
    """
    if dim <= 2:
        axes = [np.arange(-fmax, fmax + 1)] * (dim - 1) + [np.arange(0, fmax + 1)]
        K = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
        first = K[np.arange(len(K)), (K != 0).argmax(1)]
        K = K[(first > 0) & ((K != 0).any(1))] if dim == 1 else K[((K[:, -1] > 0) | ((K[:, -1] == 0) & (K[:, 0] > 0)))]
        shell = np.floor(np.linalg.norm(K, axis=1) + 0.5).astype(np.int64)
        keep = shell <= fmax
        return K[keep], shell[keep]
    rng = np.random.default_rng(12345)
    dirs = rng.normal(size=(DIRECTIONS, dim))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs[:, 0] = np.abs(dirs[:, 0])
    ks, shells = [], []
    for f in range(1, fmax + 1):
        k = np.unique(np.round(f * dirs).astype(np.int64), axis=0)
        k = k[np.floor(np.linalg.norm(k, axis=1) + 0.5) == f]
        ks.append(k)
        shells.append(np.full(len(k), f))
    return np.concatenate(ks), np.concatenate(shells)


@lru_cache(maxsize=64)
def shell_matrix(dim, fmax):
    """Radial averaging matrix: ``(W, counts)``, ``W`` float64 ``(M, fmax)`` with ``W[m, f - 1] =
    1 / counts[f - 1]`` when frequency ``m`` lies in shell ``f``; ``counts`` ``(fmax,)`` the number
    of frequencies per shell (0 for an empty shell, whose column is 0)."""
    _, shell = frequencies(dim, fmax)
    W = np.zeros((len(shell), fmax))
    W[np.arange(len(shell)), shell - 1] = 1.0
    counts = W.sum(0)
    return W / np.maximum(counts, 1.0), counts


def _phasors(t, m):
    """``e^{2πi k t}`` for ``k = 0..m-1``: ``t`` ``(N,)`` → ``(m, N)`` complex128.

    Angles are reduced (``k t mod 1``) before the sines, and ``k = q s + r`` is split so that
    ``e^{2πi k t} = e^{2πi q s t} e^{2πi r t}``: about ``4 sqrt(m)`` sines and cosines per point."""
    s = math.isqrt(m - 1) + 1

    def cis(k):
        u = np.multiply.outer(k.astype(np.float64), t)
        u -= np.floor(u)
        u *= TWO_PI
        return np.cos(u) + 1j * np.sin(u)

    return (cis(s * np.arange(-(-m // s)))[:, None] * cis(np.arange(s))[None]).reshape(-1, len(t))[:m]


def _cos_sin(t, m):
    """Cosines stacked on sines of ``2π k t``, ``k = 0..m-1``: ``(N,)`` → ``(2m, N)`` float64."""
    z = _phasors(t, m)
    return np.concatenate([z.real, z.imag])


#: Above 2D, frequencies are summed in blocks whose ``(rows, N)`` complex temporaries take this.
BLOCK_BYTES = 512 << 10


def power(x, fmax):
    """Periodogram of each pattern at the vectors of :func:`frequencies` ``(D, fmax)``.

    ``x`` ``(B, N, D)`` float64 → ``(B, M)`` float64. In 1D the phasors ``e^{2πi k x_j}`` are
    summed over ``j``. In 2D one real matrix product per pattern, ``[Cx; Sx] [Cy; Sy]^T`` (cosines
    and sines of ``2π k x`` and ``2π k y`` for ``k = 0..fmax``), gives every ``(±kx, ky)`` at
    once. Above, each ``e^{2πi k·x_j}`` is the product over axes of per-axis phasor tables
    ``(2 fmax + 1, N)``, summed over ``j`` a block of frequencies at a time. (The phasors use
    ``e^{+2πi …}``: the conjugate sum, the same ``|·|²``.)"""
    x = np.asarray(x, dtype=np.float64)
    bsz, n, dim = x.shape
    K, _ = frequencies(dim, fmax)
    out = np.empty((bsz, len(K)))
    m = fmax + 1
    if dim == 1:  # K = 1..fmax
        for b, p in enumerate(x):
            F = _phasors(p[:, 0], m)[1:].sum(1)
            out[b] = F.real**2 + F.imag**2
    elif dim == 2:
        flat = (K[:, 0] + fmax) * m + K[:, 1]  # into the (2 fmax + 1, fmax + 1) grid of (kx, ky)
        for b, p in enumerate(x):
            G = _cos_sin(p[:, 0], m) @ _cos_sin(p[:, 1], m).T
            cc, cs, sc, ss = G[:m, :m], G[:m, m:], G[m:, :m], G[m:, m:]
            plus = (cc - ss) ** 2 + (sc + cs) ** 2  # |F(kx, ky)|²
            minus = (cc + ss) ** 2 + (sc - cs) ** 2  # |F(-kx, ky)|²
            out[b] = np.concatenate([minus[:0:-1], plus]).reshape(-1)[flat]
    else:
        rows = max(1, BLOCK_BYTES // (16 * n))
        for b, p in enumerate(x):
            tables = np.empty((dim, 2 * fmax + 1, n), complex)  # k = -fmax..fmax on each axis
            for d in range(dim):
                tables[d, fmax:] = _phasors(p[:, d], m)
                np.conjugate(tables[d, :fmax:-1], out=tables[d, :fmax])
            for lo in range(0, len(K), rows):
                idx = K[lo:lo + rows] + fmax
                z = tables[0][idx[:, 0]]
                for d in range(1, dim):
                    z *= tables[d][idx[:, d]]
                F = z.sum(1)
                out[b, lo:lo + rows] = F.real**2 + F.imag**2
    return out / n


def radial_mean(P, dim, fmax):
    """Radial average ``(B, M)`` → ``(B, fmax)``: column ``f - 1`` is shell ``f`` (empty shells: 0).

    ``P @ shell_matrix(dim, fmax)[0]``, summed per shell without that dense ``(M, fmax)`` matrix
    (1.7 GB at ``fmax = 512`` in 2D)."""
    _, shell = frequencies(dim, fmax)
    counts = np.maximum(np.bincount(shell - 1, minlength=fmax), 1)
    return np.stack([np.bincount(shell - 1, weights=p, minlength=fmax) for p in np.asarray(P, np.float64)]) / counts


def pcf_estimator(n, dim, rmax=2.5, bins=128, sigma=None):
    """The fixed parts of :func:`pair_correlation`'s estimator for ``n`` points in ``dim`` dimensions:
    ``(h, step, r, centres, smooth, area, reach)`` — the mean spacing, the bin width and centres
    ``r`` ``(bins,)`` (mean spacings), the binning nodes ``centres`` (one guard node below 0 and
    those beyond ``rmax`` that still smooth into it), the reflected Gaussian smoothing matrix
    ``(len(centres), bins)``, the unit-sphere area and the pair search radius in mean spacings."""
    h = n ** (-1.0 / dim)
    step = rmax / bins
    sigma = sigma or 2.0 * step
    r = (np.arange(bins) + 0.5) * step
    guard = int(math.ceil(4 * sigma / step)) + 2
    centres = (np.arange(-1, bins + guard) + 0.5) * step
    gauss = lambda d: np.exp(-0.5 * (d / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))
    smooth = step * (gauss(r[None] - centres[:, None]) + gauss(r[None] + centres[:, None]))
    area = dim * math.pi ** (dim / 2) / math.gamma(dim / 2 + 1)
    return h, step, r, centres, smooth, area, rmax + 4 * sigma


def pair_correlation(x, rmax=2.5, bins=128, sigma=None):
    """Pair-correlation function by a Gaussian kernel density estimate of pair distances.

    Radii are in units of the mean spacing ``h = N^(-1/D)``. Each pair (periodic distance) is
    weighted by the inverse sphere area at its own distance, binned linearly onto the bin centres
    (with one guard bin below 0) and smoothed with a Gaussian of width ``sigma`` (default two
    bins) reflected at ``r = 0``, so white noise gives ``g = 1`` at every radius.

    ``x`` ``(B, N, D)``. Returns ``(r, g)``: ``r`` ``(bins,)`` the bin centres in ``(0, rmax)``,
    ``g`` ``(bins,)`` float64, batch-averaged."""
    from ..core.neighbours import pairs_within

    x = np.asarray(x, dtype=np.float64)
    bsz, n, dim = x.shape
    h, step, r, centres, smooth, area, reach = pcf_estimator(n, dim, rmax, bins, sigma)
    g = np.zeros(bins)
    for p in x:
        I, J = pairs_within(p, reach * h)
        d = p[J] - p[I]
        d -= np.round(d)
        dist = np.sqrt((d * d).sum(-1) + 1e-20) / h
        weight = 1.0 / (area * dist ** (dim - 1) * step)
        pos = dist / step + 0.5  # position on the centres, counted from the guard bin below 0
        lo = np.floor(pos)
        t, lo = pos - lo, lo.astype(np.int64)
        size = len(centres) + 1
        hist = np.bincount(lo, weight * (1 - t), size) + np.bincount(lo + 1, weight * t, size)
        g += hist[:len(centres)] @ smooth / (0.5 * n * (n - 1) * h**dim)  # each unordered pair once
    return r, g / bsz


# Centre densities δ of the densest known lattice packings (Conway & Sloane, SPLAG, Table 1.2):
# Z, A2 (hexagonal), A3 = D3 (fcc), D4, D5, E6, E7, E8, Λ9, Λ10.
CENTRE_DENSITY = {1: 1 / 2, 2: 1 / (2 * math.sqrt(3)), 3: 1 / (4 * math.sqrt(2)), 4: 1 / 8,
                  5: 1 / (8 * math.sqrt(2)), 6: 1 / (8 * math.sqrt(3)), 7: 1 / 16, 8: 1 / 16,
                  9: 1 / (16 * math.sqrt(2)), 10: 1 / (16 * math.sqrt(3))}


def packing_distance(n, dim):
    """``d_max``: nearest-neighbour distance of ``n`` points in the densest lattice packing of the
    unit torus, ``2 (δ_D / n)^(1/D)`` with ``δ_D`` the centre density of the densest known lattice
    (hexagonal in 2D, giving ``sqrt(2 / (sqrt(3) n))``; fcc in 3D; D4, D5, E6–E8, Λ9, Λ10).
    Defined for ``D <= 10``."""
    if dim not in CENTRE_DENSITY:
        raise InputError(f"relative radius is defined for 1 <= D <= 10 (known densest lattices), got D={dim}")
    return 2.0 * (CENTRE_DENSITY[dim] / n) ** (1.0 / dim)


def mode_sums(x, K):
    """``S`` ``(2K+1, 2K+1)`` complex128 of points ``x`` ``(N, 2)`` in ``[0, 1)``: ``S[a, b]`` is
    ``S_k = Σ_j exp(-2πi k·x_j)`` at ``k = (a - K, b - K)``, from one type-1 non-uniform FFT
    (finufft, tolerance 1e-12, one thread)."""
    import finufft

    t = 2.0 * math.pi * np.ascontiguousarray(np.asarray(x, np.float64).T)
    return finufft.nufft2d1(t[0], t[1], np.ones(len(t[0]), np.complex128), (2 * K + 1,) * 2, isign=-1,
                            eps=1e-12, nthreads=1)


def grid_radii(K):
    """``|k|`` ``(2K+1, 2K+1)`` on the grid of :func:`mode_sums`."""
    k = np.arange(-K, K + 1)
    return np.hypot(k[:, None], k[None, :])


def band_power(x, lo, hi):
    """Mean of ``P(k) = |S_k|² / N`` over the integer ``k`` with ``lo < |k| <= hi`` for a 2D set
    ``x`` ``(N, 2)`` (white noise: 1)."""
    K = int(math.floor(hi))
    P = np.abs(mode_sums(x, K)) ** 2 / len(x)
    r = grid_radii(K)
    return float(P[(r > lo) & (r <= hi)].mean())
