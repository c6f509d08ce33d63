"""Global stage: Gauss–Newton steps on the lowest Fourier modes of a point set (design notes §4,
"Locality has a price").

A local filter cannot change density fluctuations at wavelengths beyond its reach. This stage sees
the whole set: for the modes ``S_k = Σ_j exp(-2πi k·x_j)``, ``0 < |k| <= K`` (integer ``k``, one of
each ``±k`` pair), it moves every point along the smooth periodic field::

    δ(x) = Σ_k a_k k e^{2πi k·x} + c.c. = 2 Re Σ_k a_k k e^{2πi k·x},   a_k = s (S_k - T_k) / (2πi N |k|²)

To first order a move ``δ`` changes ``S_q`` by ``-2πi Σ_j (q·δ(x_j)) e^{-2πi q·x_j}``; with the
field above this is ``-2πi Σ_k (q·k) [a_k S_{q-k} + conj(a_k) S_{q+k}]``. For a well-spread set
``S_0 = N`` dominates (``S_{q±k} = O(√N)``), so the change is ``-2πi N |q|² a_q = -s (S_q - T_q)``:
a step with ``s = 1`` zeroes the residual to first order (the Gauss–Newton step with the Gram
matrix replaced by its diagonal). The remainder, the off-diagonal coupling of order ``|S|/N``, is
removed by iterating (:func:`descend`, the stage as a filter runs it). The design study
``scripts/studies/global_stage.py`` also has importance-density targets ``T_k = N ρ̂(k)``,
backtracking and the exact (Gram) Gauss–Newton step. Projections: modes supported only on
chosen axes (``low_modes(dim, K, axes)``) drive the spectrum of that projection, and the field
then has zero components on the other axes, so only the chosen axes move.

Cost per step O(N M) with ``M ≈ π K²/2`` modes in 2D (no neighbour search). The numba path builds
``e^{-2πi k·x}`` from products of the 1-D powers ``e^{-2πi k_d x_d}``, ``|k_d| <= K`` (repeated
complex products of ``e^{-2πi x_d}``, itself from a branch-free Taylor form, :func:`_cis`); modes with
at most two nonzero components (every 2-D mode and every mode of a 2-D projection) run in blocks of
points with the loop over points innermost, so that it vectorises. It threads over fixed chunks of
points whose partial sums are added in a fixed order, so the result does not depend on the number
of threads. :func:`descend` skips the last step's re-measurement (no one reads it).

From ``NUFFT_MODES`` 2-D modes on (measured crossover, one thread) :func:`descend` runs on a
non-uniform FFT instead (finufft, imported only then): O(N log N + K² log K) per step, agreeing with
the direct sums to ~1e-12. With it the stage covers the whole low band, ``K`` growing like √N
(``blue-d2.v3``: :func:`default_K` with ``K_low = 14``), and :func:`separate` repairs the ρ_min it costs.

Measured on ``blue-d2`` output (``scripts/studies/proto_global_stage.py``): the defaults (``K = min(7,
0.25 √N)``, 2 diagonal steps, ``s = 1``) take the mean power over 1.5 < |k| < 6.5 from ~5e-3 to
<= 1e-9 for N = 1024…65536 and the smooth-Gaussian (σ = 0.08) integration MSE to <= 1e-4 of jittered
sampling's; moves stay below 0.1 mean spacings. ``descend`` with 2 steps (74 modes) at 10^6 points:
about 0.25 CPU s on one thread (``scripts/bench/bench_speed.py``).
"""
import math
from functools import lru_cache

import numba
import numpy as np

from ..errors import InputError
from .cells import cell_sort, pairs_within_cells
from .points import torus_offset, wrap

__all__ = ["low_modes", "default_K", "stage_modes", "descend", "separate", "measure", "global_step"]

K_MAX = 7  # highest |k| constrained by default (modes above it barely weigh in smooth integrands)
LOW_CAP = 0.45  # K_low never raises K above 0.45 N^(1/a): at 0.45 √N, ρ_min falls to 0.72 (blue-d2, N >= 4096)
K_FRACTION = 0.25  # K <= 0.25 N^(1/a) for a-dimensional modes: far fewer constraints than points, and
# small sets keep their spacing (blue-d2, N = 256: ρ_min 0.83 → 0.81 at K = 4, → 0.77 at K = 7)
CHUNK = 1024  # points per partial sum (fixed: threads never change the summation order)
BELOW_ONE = float(np.nextafter(1.0, 0.0))  # clamp bound of non-periodic moves
NUFFT_MODES = 400  # 2D stages with at least this many modes (|k| <= 16 is 398) run on the NUFFT: measured crossover
NUFFT_EPS = 1e-10  # finufft's tolerance: the stage's points agree with the direct sums to ~2e-12


def default_K(n, naxes, K_max=K_MAX, fraction=K_FRACTION, K_low=0):
    """Default mode radius for ``n`` points and ``naxes``-dimensional modes:
    ``min(K_max, max(floor(fraction a), min(K_low, floor(LOW_CAP a))))``, ``a = n^(1/naxes)``
    (2D, fraction 0.25, ``K_low`` 0: 0 below 16 points, 4 at 256, 7 from 784 on; ``K_low = 14``
    with ``K_max`` large: 14 at 1024, 16 at 4096, 0.25 √N above)."""
    a = n ** (1.0 / naxes)
    low = min(K_low, math.floor(LOW_CAP * a + 1e-9))
    return int(max(0, min(K_max, max(math.floor(fraction * a + 1e-9), low))))


@lru_cache(maxsize=64)
def _low_modes(dim, K, axes):
    a = len(axes)
    if K < 1:
        return np.zeros((0, dim), np.int64)
    if (2 * K + 1) ** a > 4_000_000:
        raise InputError(f"low_modes: K={K} on {a} axes gives too many modes; use a smaller K or fewer axes "
                         "(e.g. axes=(0, 1))")
    grid = np.indices((2 * K + 1,) * a).reshape(a, -1).T - K  # (G, a)
    r2 = (grid * grid).sum(1)
    nz = grid != 0
    keep = (r2 > 0) & (r2 <= K * K) & (grid[np.arange(len(grid)), nz.argmax(1)] > 0)  # half-space
    grid, r2 = grid[keep], r2[keep]
    order = np.lexsort(tuple(grid[:, c] for c in reversed(range(a))) + (r2,))  # by |k|², then lexicographic
    out = np.zeros((len(grid), dim), np.int64)
    out[:, list(axes)] = grid[order]
    out.setflags(write=False)
    return out


def low_modes(dim, K, axes=None):
    """Integer wavevectors ``(M, dim)`` int64 with ``0 < |k| <= K``, one of each ``±k`` pair (the first
    nonzero component, in axis order, is positive), sorted by ``|k|``. ``axes``: only vectors
    supported on these axes (e.g. ``(0, 2)``: a 2-D projection); default all axes."""
    axes = tuple(range(dim)) if axes is None else tuple(sorted({int(a) for a in axes}))
    if not axes or axes[0] < 0 or axes[-1] >= dim:
        raise InputError(f"axes must be distinct axes in 0..{dim - 1}, got {axes} (e.g. axes=(0, 1))")
    return _low_modes(int(dim), int(K), axes).copy()


def stage_modes(n, dim, K=None, axes_list=None, K_max=K_MAX, fraction=K_FRACTION, K_low=0):
    """The stage's modes ``(M, dim)`` for ``n`` points: the union of :func:`low_modes` over every
    axis tuple of ``axes_list`` (default: all axes), each with ``K`` or :func:`default_K`
    (duplicates, e.g. single-axis modes shared by two projections, once)."""
    axes_list = [tuple(range(dim))] if axes_list is None else [tuple(a) for a in axes_list]
    parts = [low_modes(dim, default_K(n, len(set(a)), K_max, fraction, K_low) if K is None else K, a)
             for a in axes_list]
    if len(parts) == 1:  # already unique and in this order (94 ms saved at 10^6 points, K = 250)
        return parts[0]
    modes = np.unique(np.concatenate(parts), axis=0) if parts else np.zeros((0, dim), np.int64)
    return modes[np.lexsort(tuple(modes.T[::-1]) + ((modes * modes).sum(1),))] if len(modes) else modes


# ----------------------------------------------------------------------------- numba fast path

def _factors(modes, K):
    """Each mode as a product of ``F >= 2`` 1-D powers: flat indices ``(M, F)`` int64 into the power
    table (``D (2K+1)`` entries, then a constant 1 that pads modes with fewer nonzero components)."""
    m, dim = modes.shape
    nz = modes != 0
    idx = np.full((m, max(2, int(nz.sum(1).max()))), dim * (2 * K + 1), np.int64)
    for q in range(m):
        axes = np.flatnonzero(nz[q])
        idx[q, :len(axes)] = axes * (2 * K + 1) + K + modes[q, axes]
    return idx


@numba.njit(cache=True, inline="always")
def _powers(x, K, pr, pi):  # pragma: no cover (compiled)
    """``pr + i pi`` at ``d (2K+1) + K + m`` is ``exp(-2πi m x_d)``, ``|m| <= K`` (repeated products)."""
    L = 2 * K + 1
    for d in range(x.shape[0]):
        wr, wi = math.cos(2.0 * math.pi * x[d]), -math.sin(2.0 * math.pi * x[d])
        o = d * L + K
        qr, qi = 1.0, 0.0
        pr[o], pi[o] = 1.0, 0.0
        for m in range(1, K + 1):
            qr, qi = qr * wr - qi * wi, qr * wi + qi * wr
            pr[o + m], pi[o + m] = qr, qi
            pr[o - m], pi[o - m] = qr, -qi


@numba.njit(cache=True, inline="always")
def _mode(pr, pi, idx, q):  # pragma: no cover (compiled)
    """``exp(-2πi k_q·x)`` as ``(re, im)`` from the power table."""
    a, b = idx[q, 0], idx[q, 1]
    er, ei = pr[a] * pr[b] - pi[a] * pi[b], pr[a] * pi[b] + pi[a] * pr[b]
    for f in range(2, idx.shape[1]):
        c = idx[q, f]
        er, ei = er * pr[c] - ei * pi[c], er * pi[c] + ei * pr[c]
    return er, ei


@numba.njit(parallel=True, fastmath=True, cache=True)
def _move_measure(x, idx, kT, K, cr, ci, move, periodic, out, sr, si):  # pragma: no cover (compiled)
    """If ``move``: ``out_j = wrap(x_j + 2 Re Σ_q (cr + i ci)_q conj(e_q(x_j)) k_q)`` over the first
    ``len(cr)`` modes (not ``periodic``: clamped to ``[0, 1)`` instead), else ``out = x``; then
    ``(sr + i si)[c, q] = Σ_{j in chunk c} e_q(out_j)`` over
    all modes, ``e_q(x) = exp(-2πi k_q·x)``."""
    n, dim = x.shape
    m, mc = idx.shape[0], cr.shape[0]
    for c in numba.prange(sr.shape[0]):
        pr, pi = np.empty(dim * (2 * K + 1) + 1), np.empty(dim * (2 * K + 1) + 1)
        pr[-1], pi[-1] = 1.0, 0.0
        ar, ai = np.zeros(m), np.zeros(m)
        t = np.zeros(mc)
        for j in range(c * CHUNK, min(n, (c + 1) * CHUNK)):
            if move:
                _powers(x[j], K, pr, pi)
                for q in range(mc):
                    er, ei = _mode(pr, pi, idx, q)
                    t[q] = 2.0 * (cr[q] * er + ci[q] * ei)  # 2 Re(coef conj(e))
                for d in range(dim):
                    disp = 0.0
                    for q in range(mc):
                        disp += t[q] * kT[d, q]
                    y = x[j, d] + disp
                    if periodic:
                        y -= math.floor(y)
                        out[j, d] = 0.0 if y >= 1.0 else y
                    else:
                        out[j, d] = min(max(y, 0.0), BELOW_ONE)
            else:
                out[j, :] = x[j, :]
            _powers(out[j], K, pr, pi)
            for q in range(m):
                er, ei = _mode(pr, pi, idx, q)
                ar[q] += er
                ai[q] += ei
        sr[c, :] = ar
        si[c, :] = ai


BLOCK = 128  # points per vectorised block of :func:`_move_measure_pairs`


@numba.njit(cache=True, inline="always", fastmath=True)
def _cis(x):  # pragma: no cover (compiled)
    """``(cos 2πx, sin 2πx)`` to about 1 ulp, branch-free: ``x = q/4 + r`` with ``|r| <= 1/8``, Taylor
    series of ``sin``, ``cos`` at ``θ = 2πr`` (``|θ| <= π/4``, truncation below 1e-16), rotated by
    ``q`` quarter turns."""
    q = np.rint(4.0 * x)
    t = 2.0 * math.pi * (x - 0.25 * q)
    t2 = t * t
    s = t * (1.0 + t2 * (-1.0 / 6 + t2 * (1.0 / 120 + t2 * (-1.0 / 5040 + t2 * (1.0 / 362880 + t2 * (
        -1.0 / 39916800 + t2 * (1.0 / 6227020800 + t2 * (-1.0 / 1307674368000))))))))
    c = 1.0 + t2 * (-0.5 + t2 * (1.0 / 24 + t2 * (-1.0 / 720 + t2 * (1.0 / 40320 + t2 * (-1.0 / 3628800 + t2 * (
        1.0 / 479001600 + t2 * (-1.0 / 87178291200 + t2 * (1.0 / 20922789888000))))))))
    k = q - 4.0 * np.floor(0.25 * q)  # quarter turns, 0..3
    c1 = c if k == 0.0 else (-s if k == 1.0 else (-c if k == 2.0 else s))
    s1 = s if k == 0.0 else (c if k == 1.0 else (-s if k == 2.0 else -c))
    return c1, s1


@numba.njit(cache=True, inline="always")
def _powers_block(xb, nb, K, pr, pi):  # pragma: no cover (compiled)
    """:func:`_powers` for the ``nb`` points of a block ``xb`` ``(D, BLOCK)``: ``pr + i pi`` ``(P, BLOCK)``
    at row ``d (2K+1) + K + m`` is ``exp(-2πi m x_d)``; the last row is 1."""
    L = 2 * K + 1
    for d in range(xb.shape[0]):
        o = d * L + K
        for t in range(nb):  # vectorises (no libm call)
            c, s = _cis(xb[d, t])
            pr[o, t], pi[o, t], pr[o + 1, t], pi[o + 1, t] = 1.0, 0.0, c, -s
        for m in range(2, K + 1):
            for t in range(nb):  # vectorises
                qr, qi, wr, wi = pr[o + m - 1, t], pi[o + m - 1, t], pr[o + 1, t], pi[o + 1, t]
                pr[o + m, t], pi[o + m, t] = qr * wr - qi * wi, qr * wi + qi * wr
        for m in range(1, K + 1):
            for t in range(nb):
                pr[o - m, t], pi[o - m, t] = pr[o + m, t], -pi[o + m, t]
    for t in range(nb):
        pr[pr.shape[0] - 1, t], pi[pr.shape[0] - 1, t] = 1.0, 0.0


@numba.njit(parallel=True, fastmath=True, cache=True)
def _move_measure_pairs(x, idx, kT, K, cr, ci, move, measure, periodic, out, sr, si):  # pragma: no cover (compiled)
    """:func:`_move_measure` for modes of at most two factors (``idx`` ``(M, 2)``: every 2-D mode and
    every mode of a 2-D projection), in blocks of ``BLOCK`` points with the loops over points
    innermost (vectorised). ``measure`` False: skip the sums (``sr``, ``si`` left as they are)."""
    n, dim = x.shape
    m, mc = idx.shape[0], cr.shape[0]
    rows = dim * (2 * K + 1) + 1
    for c in numba.prange(sr.shape[0]):
        pr, pi = np.empty((rows, BLOCK)), np.empty((rows, BLOCK))
        xb, disp, tq = np.empty((dim, BLOCK)), np.empty((dim, BLOCK)), np.empty(BLOCK)
        ar, ai = np.zeros(m), np.zeros(m)
        for b0 in range(c * CHUNK, min(n, (c + 1) * CHUNK), BLOCK):
            nb = min(BLOCK, n - b0)
            for d in range(dim):
                for t in range(nb):
                    xb[d, t] = x[b0 + t, d]
            if move:
                _powers_block(xb, nb, K, pr, pi)
                disp[:, :nb] = 0.0
                for q in range(mc):
                    a, b, wr, wi = idx[q, 0], idx[q, 1], 2.0 * cr[q], 2.0 * ci[q]
                    for t in range(nb):  # 2 Re(coef conj(e_q))
                        er = pr[a, t] * pr[b, t] - pi[a, t] * pi[b, t]
                        ei = pr[a, t] * pi[b, t] + pi[a, t] * pr[b, t]
                        tq[t] = wr * er + wi * ei
                    for d in range(dim):
                        kd = kT[d, q]
                        if kd != 0.0:
                            for t in range(nb):
                                disp[d, t] += tq[t] * kd
                for d in range(dim):
                    for t in range(nb):
                        y = xb[d, t] + disp[d, t]
                        if periodic:
                            y -= math.floor(y)
                            y = 0.0 if y >= 1.0 else y
                        else:
                            y = min(max(y, 0.0), BELOW_ONE)
                        xb[d, t] = y
                        out[b0 + t, d] = y
            else:
                for d in range(dim):
                    for t in range(nb):
                        out[b0 + t, d] = xb[d, t]
            if measure:
                _powers_block(xb, nb, K, pr, pi)
                for q in range(m):
                    a, b = idx[q, 0], idx[q, 1]
                    s_r, s_i = 0.0, 0.0
                    for t in range(nb):
                        s_r += pr[a, t] * pr[b, t] - pi[a, t] * pi[b, t]
                        s_i += pr[a, t] * pi[b, t] + pi[a, t] * pr[b, t]
                    ar[q] += s_r
                    ai[q] += s_i
        sr[c, :] = ar
        si[c, :] = ai


def _run(x, modes, coef=None, periodic=True, measure=True):
    """Move by the field of ``coef`` (on the first ``len(coef)`` modes; None: no move), then measure
    all ``modes`` (``measure`` False: skip it, ``S`` is then None): returns ``(points (N, D), S (M,)
    complex128)``."""
    n = x.shape[0]
    K = int(np.abs(modes).max()) if len(modes) else 0
    out = np.empty_like(x)
    sr, si = np.zeros(((n + CHUNK - 1) // CHUNK, len(modes))), np.zeros(((n + CHUNK - 1) // CHUNK, len(modes)))
    coef = np.zeros(0, np.complex128) if coef is None else np.asarray(coef, np.complex128)
    kT = np.ascontiguousarray(modes[:len(coef)].T, np.float64)
    idx = _factors(modes, K)
    args = (x, idx, kT, K, np.ascontiguousarray(coef.real), np.ascontiguousarray(coef.imag), bool(np.any(coef != 0)))
    if idx.shape[1] == 2:
        _move_measure_pairs(*args, bool(measure), bool(periodic), out, sr, si)
    else:
        _move_measure(*args, bool(periodic), out, sr, si)
    return out, (sr.sum(0) + 1j * si.sum(0)) if measure else None


def _as_points(points):
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] < 1:
        raise InputError(f"points must have shape (N, D), got {np.shape(points)} (e.g. (1024, 2))")
    if not np.all(np.isfinite(x)):
        raise InputError("points contain NaN or Inf; pass finite coordinates in [0, 1)")
    return np.ascontiguousarray(wrap(x))


def _as_modes(modes, dim):
    k = np.asarray(modes)
    if k.ndim != 2 or k.shape[1] != dim or (k.size and not np.array_equal(k, np.round(k))):
        raise InputError(f"modes must be integer vectors of shape (M, {dim}), e.g. low_modes({dim}, 7)")
    return np.ascontiguousarray(k, np.int64)


def measure(points, modes):
    """``S_k = Σ_j exp(-2πi k·x_j)`` for points ``(N, D)`` and modes ``(M, D)``: ``(M,)`` complex128."""
    x = _as_points(points)
    return _run(x, _as_modes(modes, x.shape[1]))[1]


def _coefficients(S, T, modes, n, step):
    """Diagonal Gauss–Newton coefficients ``a_k = s (S_k - T_k) / (2πi N |k|²)``."""
    k2 = (modes.astype(np.float64) ** 2).sum(1)
    return step * (S - T) / (2j * math.pi * n * k2)


def global_step(points, modes, target=None, step=1.0, periodic=True):
    """One Gauss–Newton step on the modes (module docstring).

    Parameters
    ----------
    points : ``(N, D)`` in ``[0, 1)`` (torus).
    modes : ``(M, D)`` integer wavevectors, one of each ``±k`` pair (e.g. :func:`low_modes`).
    target : ``(M,)`` complex ``T_k`` or None (0: uniform); e.g. :func:`mode_target`.
    step : float, the factor ``s`` (1: full Gauss–Newton step).
    periodic : bool, wrap moved points (torus); False: clamp them to ``[0, 1)`` (a bounded region).

    Returns
    -------
    float64 ``(N, D)`` in ``[0, 1)``.
    """
    x = _as_points(points)
    modes = _as_modes(modes, x.shape[1])
    if len(modes) == 0 or len(x) < 2:
        return x
    S = _run(x, modes)[1]
    T = np.zeros(len(modes)) if target is None else np.asarray(target, np.complex128)
    return _run(x, modes, _coefficients(S, T, modes, len(x), step), periodic, measure=False)[0]


def _descend_nufft(x, modes, steps, step, eps):
    """:func:`descend` in 2D on a non-uniform FFT (finufft, one thread: its sums do not depend on a
    thread count): per step one type-2 transform for the field, ``δ_x + i δ_y = Σ_k (k_x + i k_y)
    (a_k e^{2πik·x} + conj(a_k) e^{-2πik·x})`` at the points (grid ``|k_d| <= K``), and one type-1
    transform for ``S_k``; O(N log N + K² log K) each."""
    import finufft  # only this path needs it (the commands' start-up does not pay for it)

    K, n = int(np.abs(modes).max()), len(x)
    opts = dict(eps=eps, nthreads=1)
    pos, neg = (modes[:, 0] + K, modes[:, 1] + K), (K - modes[:, 0], K - modes[:, 1])  # k and -k on the grid
    kc, ones = modes[:, 0] + 1j * modes[:, 1], np.ones(n, np.complex128)

    def measure_at(t):
        return finufft.nufft2d1(t[0], t[1], ones, (2 * K + 1,) * 2, isign=-1, **opts)[pos]

    t = 2.0 * math.pi * np.ascontiguousarray(x.T)
    S = measure_at(t)
    for s in range(int(steps)):
        a = _coefficients(S, 0.0, modes, n, step)
        field = np.zeros((2 * K + 1, 2 * K + 1), np.complex128)
        field[pos], field[neg] = a * kc, np.conj(a) * kc
        d = finufft.nufft2d2(t[0], t[1], field, isign=1, **opts)
        x = wrap(x + np.stack([d.real, d.imag], 1))
        if s + 1 < steps:
            t = 2.0 * math.pi * np.ascontiguousarray(x.T)
            S = measure_at(t)
    return np.ascontiguousarray(x)


def use_nufft(modes):
    """Whether :func:`descend` takes the NUFFT path: 2D modes, at least ``NUFFT_MODES`` of them."""
    return modes.shape[1] == 2 and len(modes) >= NUFFT_MODES


def descend(points, modes, steps, step=1.0, nufft=None, eps=NUFFT_EPS):
    """The stage as a filter runs it: ``steps`` diagonal Gauss–Newton steps of factor ``step`` on
    ``modes`` toward ``T = 0`` on the torus, without backtracking (what the training's
    ``global_step_torch`` does ``steps`` times). One measuring pass, then one pass per step that moves and re-measures.

    ``points`` ``(N, D)``, ``modes`` ``(M, D)``; returns float64 ``(N, D)`` in ``[0, 1)``. ``nufft``:
    True/False forces the path, None picks it (:func:`use_nufft`); ``eps``: finufft's tolerance."""
    x = _as_points(points)
    modes = _as_modes(modes, x.shape[1])
    if len(modes) == 0 or len(x) < 2:
        return x
    if use_nufft(modes) if nufft is None else nufft:
        return _descend_nufft(x, modes, steps, step, eps)
    S = _run(x, modes)[1]
    for s in range(int(steps)):  # the last step's modes are not needed
        x, S = _run(x, modes, _coefficients(S, np.zeros(len(modes)), modes, len(x), step), measure=s + 1 < steps)
    return x


def separate(points, radius, passes=6, skin=0.1):
    """The stage's repair of ρ_min: every pair closer than ``radius`` (torus units) is pushed apart
    along its line, each point by half the shortfall, ``passes`` times (a pushed pair may meet
    another). It moves only the few points of such pairs, by dipoles, so the low modes barely change.
    Pairs come from one cell-list search within ``(1 + skin) radius``; later passes look only at the
    pairs of moved points, and a point that has moved more than ``skin radius / 2`` has its pairs
    searched again (among the points whose first coordinate was near: strips of one counting sort;
    a new search above 64 such points).

    ``points`` ``(N, D)`` in ``[0, 1)``; returns float64 ``(N, D)`` in ``[0, 1)``."""
    x = _as_points(points).copy()
    reach, moved = (1.0 + skin) * radius, np.zeros(len(x))
    I, J = pairs_within_cells(x, reach)
    look, start, order, total = np.ones(len(I), bool), x[:, 0].copy(), None, np.zeros(len(x))
    for _ in range(int(passes)):
        far = np.flatnonzero(moved > 0.5 * skin * radius)
        if len(far) > 64:
            (I, J), moved[:] = pairs_within_cells(x, reach), 0.0
            look = np.ones(len(I), bool)
        if 0 < len(far) <= 64 and order is None:  # strips of the first coordinates at the start
            strips = max(1, int(0.5 / reach))
            order, bounds = cell_sort(start[:, None], [strips])
        for i in far if len(far) <= 64 else ():
            c, span = int(x[i, 0] * strips), int(math.ceil((reach + total.max()) * strips))  # moved <= total.max()
            near = np.concatenate([order[bounds[s]:bounds[s + 1]] for s in
                                   sorted({(c + o) % strips for o in range(-span, span + 1)})])
            d = torus_offset(x[i], x[near])
            js = np.unique(near[((d * d).sum(1) < reach * reach) & (near != i)])
            keep = (I != i) & (J != i)  # i's pairs, replaced by the new search's
            I, J = np.concatenate([I[keep], np.minimum(i, js)]), np.concatenate([J[keep], np.maximum(i, js)])
            moved[i], look = 0.0, np.concatenate([look[keep], np.ones(len(js), bool)])
        sel = np.flatnonzero(look)
        d = torus_offset(x[I[sel]], x[J[sel]])
        r = np.sqrt((d * d).sum(1))
        close = r < radius
        if not close.any():
            break
        a, b = I[sel[close]], J[sel[close]]
        push = (0.5 * (radius - r[close]) / np.maximum(r[close], 1e-300))[:, None] * d[close]
        np.add.at(x, a, -push)  # sequential: the same sums in any thread count
        np.add.at(x, b, push)
        ends = np.unique(np.concatenate([a, b]))
        x[ends], step = wrap(x[ends]), np.zeros(len(x))
        for end in (a, b):
            np.add.at(step, end, np.sqrt((push * push).sum(1)))
        moved, total = moved + step, total + step
        look = (step[I] > 0) | (step[J] > 0)
    return x
