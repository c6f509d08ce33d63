"""Spectra of point patterns: the radial mean and 2D periodogram, anisotropy, effective Nyquist
frequency and the spectra of projections (conventions: :mod:`e2e_apps.analysis`)."""
import hashlib
import itertools
import math

import numpy as np

from ..errors import InputError, check_count
from ._validate import _check_points
from .measures import default_fmax, frequencies, power, radial_mean

#: Bytes the periodogram may use at once; realisations are processed in chunks that fit it.
MEMORY_BUDGET = 2 << 30


def _check_fmax(fmax, n, dim):
    if fmax is None:
        return default_fmax(n, dim)
    return check_count("fmax", fmax, example=default_fmax(n, dim))


def _power_bytes(n, dim, fmax):
    """Peak bytes of :func:`.measures.power` for one pattern. Measured with tracemalloc for
    N = 1024..10^6, per entry of its ``(rows, N)`` phasor tables: 1D 16.5-17.0 B with ``fmax + 1``
    rows; 2D 48.6-51.4 B with ``fmax + 1`` rows (complex, then cosine/sine tables of both axes);
    above, 16.5-17.5 B with ``D (2 fmax + 1) + fmax + 1`` rows (the per-axis tables, the one being
    built and two blocks of :data:`.measures.BLOCK_BYTES`)."""
    if dim == 1:
        return 18 * n * (fmax + 1)
    if dim == 2:
        return 52 * n * (fmax + 1)
    return 18 * n * (dim * (2 * fmax + 1) + fmax + 1)


def _fits(n, dim, fmax):
    return _power_bytes(n, dim, fmax) <= MEMORY_BUDGET


def _auto_fmax(n, dim, fmax):
    """The largest ``fmax <= fmax`` whose periodogram of one pattern fits :data:`MEMORY_BUDGET`."""
    while fmax > 4 and not _fits(n, dim, fmax):
        fmax = int(fmax * 0.9)
    return fmax


_POWER_CACHE = {}  # (shape, fmax, digest) -> mean power; the last few, so report/plots reuse them


def _mean_power(arr, fmax):
    """Batch-averaged periodogram ``(M,)`` at :func:`.measures.frequencies` ``(dim, fmax)``,
    computed in chunks of realisations that fit :data:`MEMORY_BUDGET`. The last few results are
    cached by content, so :func:`report` and :func:`plot_sheet` compute each spectrum once."""
    r, n, dim = arr.shape
    key = (arr.shape, int(fmax), hashlib.sha1(np.ascontiguousarray(arr).view(np.uint8)).hexdigest())
    if key in _POWER_CACHE:
        return _POWER_CACHE[key].copy()
    per = _power_bytes(n, dim, fmax)
    if per > MEMORY_BUDGET:
        best = _auto_fmax(n, dim, fmax)
        raise InputError(f"fmax={fmax} needs about {per / 2**30:.1f} GiB for N={n} points in {dim}D; "
                         f"use fmax <= {best} (e.g. fmax={best})")
    chunk = max(1, int(MEMORY_BUDGET // per))
    total = 0.0
    for s in range(0, r, chunk):
        total = total + power(arr[s:s + chunk], fmax).sum(0)
    P = total / r
    while len(_POWER_CACHE) >= 4:
        _POWER_CACHE.pop(next(iter(_POWER_CACHE)))
    _POWER_CACHE[key] = P
    return P.copy()


def radial_spectrum(points, fmax=None):
    """Radially averaged periodogram.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
        One pattern or ``R`` realisations (the periodogram is averaged over them).
    fmax : int, optional
        Highest radial frequency; default ``2 N^(1/D)`` (:func:`.measures.default_fmax`).

    Returns
    -------
    f : ndarray int ``(fmax,)``
        Integer radial frequencies ``1..fmax`` (cycles per unit torus).
    P : ndarray float64 ``(fmax,)``
        Mean of ``|Σ_j exp(-2πi k·x_j)|² / N`` over the ``k`` in shell ``f`` (white noise: 1).
        Above 2D each shell is sampled along 48 directions, as in the training loss.
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    fmax = _check_fmax(fmax, n, dim)
    P = _mean_power(arr, fmax)
    return np.arange(1, fmax + 1), radial_mean(P[None], dim, fmax)[0]


def spectrum_2d(points, fmax=None):
    """Batch-averaged 2D periodogram as an image, DC at the centre (for plots).

    Parameters
    ----------
    points : array ``(N, 2)`` or ``(R, N, 2)`` in ``[0, 1)``
    fmax : int, optional
        Half-width of the image in integer frequencies; default ``2 sqrt(N)``.

    Returns
    -------
    ndarray float64 ``(2 fmax + 1, 2 fmax + 1)``
        ``S[ky + fmax, kx + fmax] = P(kx, ky)`` (row index is ``ky``: show with ``origin="lower"``).
        The DC term (centre) is set to 0. The image is symmetric, ``P(-k) = P(k)``.
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    if dim != 2:
        raise InputError(f"spectrum_2d needs 2D points, got D={dim}; pass a 2D projection, e.g. points[..., :2]")
    fmax = _check_fmax(fmax, n, dim)
    full = int(math.ceil(fmax * math.sqrt(2.0))) + 1  # every k of the square lies in a shell <= full
    P = _mean_power(arr, full)
    K, _ = frequencies(2, full)
    keep = (np.abs(K[:, 0]) <= fmax) & (np.abs(K[:, 1]) <= fmax)
    kx, ky, p = K[keep, 0], K[keep, 1], P[keep]
    image = np.zeros((2 * fmax + 1, 2 * fmax + 1))
    image[ky + fmax, kx + fmax] = p
    image[-ky + fmax, -kx + fmax] = p
    return image


def anisotropy_db(points, fmax=None, band=(0.5, 2.0)):
    """Anisotropy of the batch-averaged periodogram per radial shell, in dB.

    ``A(f) = 10 log10(var(P) / mean(P)²)`` over the frequencies of shell ``f``. With ``M``
    realisations, an isotropic pattern (white noise included) gives about ``-10 log10(M)`` dB,
    because the periodogram averaged over ``M`` sets fluctuates with relative variance ``1/M``.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    fmax : int, optional
        Highest shell; default ``2 N^(1/D)``.
    band : (float, float)
        Shells averaged into ``mean_db``, in units of ``N^(1/D)`` (default 0.5–2, that is
        0.5–2 sqrt(N) in 2D).

    Returns
    -------
    f : ndarray int ``(fmax,)``
        Shells ``1..fmax``.
    A_db : ndarray float64 ``(fmax,)``
        Anisotropy per shell in dB (NaN for shells with fewer than two frequencies).
    mean_db : float
        ``10 log10`` of the mean of ``var/mean²`` over the shells in ``band`` — the dB value of
        the training loss ``anisotropy`` (:mod:`e2e_apps.training.losses`).
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    fmax = _check_fmax(fmax, n, dim)
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise InputError("band must be two numbers (low, high) in units of N^(1/D), "
                         f"got {band!r} (e.g. band=(0.5, 2.0))") from None
    if not (0 <= lo < hi):
        raise InputError(f"band must satisfy 0 <= low < high, got {band!r} (e.g. band=(0.5, 2.0))")
    P = _mean_power(arr, fmax)
    _, shell = frequencies(dim, fmax)
    counts = np.bincount(shell, minlength=fmax + 1)[1:].astype(np.float64)
    mean = np.bincount(shell, weights=P, minlength=fmax + 1)[1:] / np.maximum(counts, 1)
    msq = np.bincount(shell, weights=P * P, minlength=fmax + 1)[1:] / np.maximum(counts, 1)
    ratio = np.where(counts > 1, (msq - mean**2) / np.maximum(mean, 1e-12) ** 2, np.nan)
    f = np.arange(1, fmax + 1)
    nu = f / n ** (1.0 / dim)
    use = (nu >= lo) & (nu <= hi) & (counts > 1)
    if not use.any():
        raise InputError(f"band {band!r} holds no shell with two or more frequencies for N={n}, fmax={fmax}; "
                         f"widen it or raise fmax (e.g. band=(0.5, 2.0))")
    with np.errstate(divide="ignore", invalid="ignore"):
        a_db = 10.0 * np.log10(ratio)
    return f, a_db, float(10.0 * np.log10(np.mean(ratio[use])))


def effective_nyquist(points, threshold=0.1, fmax=None):
    """Effective Nyquist frequency (Heck, Schlömer, Deussen 2013), in units of ``N^(1/D)``.

    The largest ``ν`` such that the radial mean spectrum stays below ``threshold`` (0.1) for all
    frequencies below ``ν``: the frequency where the piecewise-linear interpolant of the shell
    values ``P(1), P(2), …`` first reaches ``threshold``. 0 when ``P(1) >= threshold`` (white
    noise); ``fmax / N^(1/D)`` (a lower bound) when it never does.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    threshold : float
    fmax : int, optional
        Highest shell examined; default ``2 N^(1/D)``.

    Returns
    -------
    float
    """
    arr, _ = _check_points(points)
    n, dim = arr.shape[1:]
    f, P = radial_spectrum(arr, fmax)
    scale = n ** (1.0 / dim)
    above = np.flatnonzero(P >= threshold)
    if len(above) == 0:
        return float(f[-1] / scale)
    i = int(above[0])
    if i == 0:
        return 0.0
    f0, f1, p0, p1 = f[i - 1], f[i], P[i - 1], P[i]
    return float((f0 + (threshold - p0) / (p1 - p0) * (f1 - f0)) / scale)


# 2D and k-dimensional projections

def _projection_axes(dim, k):
    k = check_count("k", k, example=2)
    if k > dim:
        raise InputError(f"k must be at most the dimension D={dim}, got k={k} (e.g. k=2)")
    return list(itertools.combinations(range(dim), k))


def projection_spectra(points, k=2, fmax=None):
    """Radial mean periodograms of every ``k``-dimensional axis projection of a pattern.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``
    k : int
        Dimension of the projections, ``1 <= k <= D`` (``k = D`` is the pattern itself).
    fmax : int, optional
        Highest radial frequency; default ``2 N^(1/k)``. Frequencies are those of the projected
        pattern, so divide by ``N^(1/k)`` for the normalised frequency.

    Returns
    -------
    f : ndarray int ``(fmax,)``
    P : ndarray float64 ``(C, fmax)``
        One row per projection, ``C = comb(D, k)``, in the order of ``axes``; each row is
        :func:`radial_spectrum` of that projection (white noise: 1). ``P.mean(0)`` is the mean
        projection spectrum.
    axes : list of tuple
        The kept axes of each projection, e.g. ``[(0, 1), (0, 2), (1, 2)]`` for ``D = 3, k = 2``.
    """
    arr, _ = _check_points(points)
    _, n, dim = arr.shape
    axes = _projection_axes(dim, k)
    fmax = _check_fmax(fmax, n, k)
    rows = [radial_spectrum(np.ascontiguousarray(arr[..., list(a)]), fmax)[1] for a in axes]
    return np.arange(1, fmax + 1), np.stack(rows), axes


def projection_spectrum_2d(points, fmax=None):
    """Mean 2D periodogram image over all ``comb(D, 2)`` 2D axis projections of a pattern.

    Parameters
    ----------
    points : array ``(N, D)`` or ``(R, N, D)`` in ``[0, 1)``, ``D >= 2``
    fmax : int, optional
        Half-width of the image; default ``2 sqrt(N)``.

    Returns
    -------
    ndarray float64 ``(2 fmax + 1, 2 fmax + 1)``, laid out as :func:`spectrum_2d` (DC at the
    centre, set to 0; row index ``ky``).
    """
    arr, _ = _check_points(points)
    axes = _projection_axes(arr.shape[2], 2)
    images = [spectrum_2d(np.ascontiguousarray(arr[..., list(a)]), fmax) for a in axes]
    return np.mean(images, axis=0)
