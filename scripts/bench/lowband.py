"""The low band of a 2D point set, shared by ``bench_points.py`` and ``bench_integration.py``:
``S_k = Σ_j exp(-2πi k·x_j)`` on the whole grid ``|k_d| <= K`` from one type-1 non-uniform FFT
(finufft, tolerance 1e-12, one thread), and the band powers of the Core v3 bars."""
import math

import numpy as np


def mode_sums(x, K):
    """``S`` ``(2K+1, 2K+1)`` complex128 of points ``x`` ``(N, 2)`` in ``[0, 1)``: ``S[a, b]`` is
    ``S_k`` at ``k = (a - K, b - K)``."""
    import finufft

    t = 2.0 * math.pi * np.ascontiguousarray(np.asarray(x, np.float64).T)
    return finufft.nufft2d1(t[0], t[1], np.ones(len(t[0]), np.complex128), (2 * K + 1,) * 2, isign=-1,
                            eps=1e-12, nthreads=1)


def radii(K):
    """``|k|`` ``(2K+1, 2K+1)`` on the grid of :func:`mode_sums`."""
    k = np.arange(-K, K + 1)
    return np.hypot(k[:, None], k[None, :])


def band_power(x, lo, hi):
    """Mean of ``P(k) = |S_k|² / N`` over the integer ``k`` with ``lo < |k| <= hi`` (white noise: 1)."""
    K = int(math.floor(hi))
    P = np.abs(mode_sums(x, K)) ** 2 / len(x)
    r = radii(K)
    return float(P[(r > lo) & (r <= hi)].mean())
