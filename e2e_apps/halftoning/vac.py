"""Void-and-cluster dither masks (Ulichney 1993): a compiled implementation and the numpy reference.

:func:`void_and_cluster` is the fast one (numba). The energy of a binary pattern is the pattern
filtered with a toroidal kernel (a Gaussian of std ``sigma`` truncated to a disc of radius ``4 sigma`` px, or any
2-D kernel, e.g. one derived from a blur, :mod:`e2e_apps.halftoning.viewer`), kept up to date by
adding or removing the kernel's window around the pixel that changes. The tightest cluster (the
largest energy among candidates) is found with a two-level max structure: the maximum of every 8×8
tile of pixels and a tournament tree over the tiles. It is lazy: a key that falls only marks its
tile for a re-scan if it was the tile's maximum, and a marked tile is re-scanned when it reaches the
top of the tree. A step costs O(window + log N) instead of a full argmax (about two 64-pixel tile
scans per rank), and a mask of N pixels O(N·window).

:func:`void_and_cluster_numpy` is the implementation the package had before (a full argmax per
rank, O(N²)); it stays as the reference the tests and ``scripts/bench/bench_halftone.py`` compare with.
Both return exact uniform levels ``(rank + 1/2)/N`` as float64 ``(H, W)``; toroidal (tileable).

>>> m = void_and_cluster(16, seed=1)
>>> sorted((m * 256 - 0.5).round().astype(int).ravel().tolist()) == list(range(256))
True
"""
import math

import numba
import numpy as np

from ..errors import InputError

__all__ = ["void_and_cluster", "void_and_cluster_numpy", "gaussian_kernel", "torus_window"]

_SHIFT = 3
_TILE = 1 << _SHIFT  # side of the tiles of the max structure (their order breaks ties: keep it)
_NEG = -np.inf


# ----------------------------------------------------------------------------- kernels

def gaussian_kernel(sigma, truncate=4.0):
    """A 2-D Gaussian of std ``sigma`` px, peak 1, zero beyond the radius ``truncate·sigma`` (a disc):
    ``(2R+1, 2R+1)`` with ``R = floor(truncate·sigma)``."""
    r = int(math.floor(truncate * sigma))
    x = np.arange(-r, r + 1)
    d2 = x[:, None] ** 2 + x[None, :] ** 2
    return np.where(d2 <= (truncate * sigma) ** 2, np.exp(-d2 / (2.0 * sigma * sigma)), 0.0)


def torus_window(kernel, shape, rel=0.0):
    """A centred 2-D ``kernel`` (odd sides) wrapped onto the ``(H, W)`` torus: the kernel's periodic
    images are summed where it is larger than the torus. Returns int offsets ``(oy, ox)`` and float64
    weights ``wt`` ``(K,)``, each torus offset once; weights ``<= rel·max`` are dropped."""
    k = np.asarray(kernel, dtype=np.float64)
    if k.ndim != 2 or k.shape[0] % 2 == 0 or k.shape[1] % 2 == 0 or not np.isfinite(k).all():
        raise InputError(f"a kernel must be a finite 2-D array with odd sides, got shape {k.shape}")
    h, w = shape
    ry, rx = k.shape[0] // 2, k.shape[1] // 2
    oy = np.arange(-ry, ry + 1)
    ox = np.arange(-rx, rx + 1)
    if 2 * ry + 1 > h or 2 * rx + 1 > w:  # fold onto the torus: offsets in [-(n//2), n - n//2)
        folded = np.zeros((min(h, 2 * ry + 1), min(w, 2 * rx + 1)))
        fy = (oy + h // 2) % h - h // 2 if 2 * ry + 1 > h else oy
        fx = (ox + w // 2) % w - w // 2 if 2 * rx + 1 > w else ox
        uy, iy = np.unique(fy, return_inverse=True)
        ux, ix = np.unique(fx, return_inverse=True)
        folded = np.zeros((uy.size, ux.size))
        np.add.at(folded, (iy[:, None], ix[None, :]), k)
        k, oy, ox = folded, uy, ux
    yy, xx = np.meshgrid(oy, ox, indexing="ij")
    keep = k > rel * k.max()
    return yy[keep].astype(np.int64), xx[keep].astype(np.int64), k[keep]


# ----------------------------------------------------------------------------- the max structure
# A search over flat keys ``key`` (N,) (``±energy``; ``-inf``: not a candidate) keeps, for every
# tile of 8×8 pixels, ``tmax`` (T,): an upper bound of its largest key, exact where ``dirty`` is 0,
# with ``targ``: its first pixel in scan order; and ``tree`` (2P,): a tournament tree of tile ids
# over P >= T leaves (-1 padding), ties to the lower tile. A key that falls only marks its tile
# dirty if it is the tile's maximum, and a dirty tile is re-maxed when it reaches the top (lazy);
# a key that rises updates its tile at once. So the top is the pixel a full argmax with these ties
# would give, at the cost of about two 64-pixel scans per step.

@numba.njit(cache=True, inline="always")
def _retile(t, h, w, ntx, key, tmax, targ, dirty):  # pragma: no cover (compiled)
    ty, tx = t // ntx, t % ntx
    best, arg = _NEG, -1
    x0, x1 = tx << _SHIFT, min(w, (tx + 1) << _SHIFT)
    for y in range(ty << _SHIFT, min(h, (ty + 1) << _SHIFT)):
        for q in range(y * w + x0, y * w + x1):
            if key[q] > best:
                best, arg = key[q], q
    tmax[t] = best
    targ[t] = arg
    dirty[t] = 0


@numba.njit(cache=True, inline="always")
def _fix(t, tmax, tree):  # pragma: no cover (compiled)
    """Replay tile ``t``'s matches up the tree, stopping where the winner stays another tile."""
    i = (tree.size // 2 + t) // 2
    while i >= 1:
        a, b = tree[2 * i], tree[2 * i + 1]
        c = a if b < 0 or (a >= 0 and tmax[a] >= tmax[b]) else b
        if tree[i] == c and c != t:
            break
        tree[i] = c
        i //= 2


@numba.njit(cache=True)
def _search(key, h, w):  # pragma: no cover (compiled)
    """The max structure ``(ntx, tmax, targ, dirty, tree)`` of the keys ``key`` (N,)."""
    ntx = (w + _TILE - 1) >> _SHIFT
    nt = ((h + _TILE - 1) >> _SHIFT) * ntx
    leaves = 1
    while leaves < nt:
        leaves *= 2
    tmax = np.full(nt, _NEG)
    targ = np.full(nt, -1, np.int64)
    dirty = np.zeros(nt, np.uint8)
    tree = np.full(2 * leaves, -1, np.int64)
    for t in range(nt):
        _retile(t, h, w, ntx, key, tmax, targ, dirty)
        tree[leaves + t] = t
    for i in range(leaves - 1, 0, -1):
        a, b = tree[2 * i], tree[2 * i + 1]
        tree[i] = a if b < 0 or (a >= 0 and tmax[a] >= tmax[b]) else b
    return ntx, tmax, targ, dirty, tree


@numba.njit(cache=True, inline="always")
def _top(h, w, ntx, key, tmax, targ, dirty, tree):  # pragma: no cover (compiled)
    """The tile of the largest key: re-max dirty tiles at the top until the top is exact."""
    t = tree[1]
    while dirty[t]:
        _retile(t, h, w, ntx, key, tmax, targ, dirty)
        _fix(t, tmax, tree)
        t = tree[1]
    return t


@numba.njit(cache=True)
def _rise(q, t, u, tmax, targ, dirty, tree):  # pragma: no cover (compiled)
    """Pixel ``q`` of tile ``t`` has the risen key ``u >= tmax[t]``: it becomes the tile's maximum
    unless the tile is dirty and ``u`` only ties its bound, or a pixel before it ties."""
    if u > tmax[t] or (not dirty[t] and q <= targ[t]):
        tmax[t] = u
        targ[t] = q
        dirty[t] = 0
        _fix(t, tmax, tree)


@numba.njit(cache=True, inline="always")
def _pixel(p, k, y, x, inner, h, w, oy, ox, fo):  # pragma: no cover (compiled)
    """The flat pixel at window offset ``k`` of pixel ``p = (y, x)``, wrapped on the torus."""
    if inner:
        return p + fo[k]
    yy = y + oy[k]
    xx = x + ox[k]
    yy = yy + h if yy < 0 else (yy - h if yy >= h else yy)
    xx = xx + w if xx < 0 else (xx - w if xx >= w else xx)
    return yy * w + xx


@numba.njit(cache=True)
def _energy_of(pattern, h, w, oy, ox, wt):  # pragma: no cover (compiled)
    """The toroidal energy ``(N,)`` of the flat binary ``pattern`` for the window ``oy, ox, wt``."""
    e = np.zeros(h * w)
    fo = oy * w + ox
    ry, rx = np.abs(oy).max(), np.abs(ox).max()
    for p in range(h * w):
        if pattern[p]:
            y, x = p // w, p % w
            inner = ry <= y < h - ry and rx <= x < w - rx
            for k in range(oy.size):
                e[_pixel(p, k, y, x, inner, h, w, oy, ox, fo)] += wt[k]
    return e


@numba.njit(cache=True, inline="always")
def _move(p, h, w, ntx, oy, ox, wt, ka, ta, ga, da, ra, kb, tb, gb, db, rb):  # pragma: no cover (compiled)
    """Pixel ``p``, the top of search ``a`` (keys ``ka``, tiles ``ta, ga, da``, tree ``ra``),
    joins search ``b``: around it ``a``'s keys fall by the kernel and ``b``'s rise (the two keys of
    a pixel are ``±energy``)."""
    y, x = p // w, p % w
    for k in range(oy.size):
        yy = y + oy[k]
        xx = x + ox[k]
        yy = yy + h if yy < 0 else (yy - h if yy >= h else yy)
        xx = xx + w if xx < 0 else (xx - w if xx >= w else xx)
        q = yy * w + xx
        t = (yy >> _SHIFT) * ntx + (xx >> _SHIFT)
        ka[q] -= wt[k]
        kb[q] += wt[k]
        if ka[q] > _NEG:  # a candidate of a (p included)
            if ga[t] == q:
                da[t] = 1
        elif kb[q] >= tb[t] and kb[q] > _NEG:
            _rise(q, t, kb[q], tb, gb, db, rb)
    kb[p] = -ka[p]  # the new energy of p, with its sign for b
    ka[p] = _NEG
    t = (y >> _SHIFT) * ntx + (x >> _SHIFT)
    if kb[p] >= tb[t]:
        _rise(p, t, kb[p], tb, gb, db, rb)


@numba.njit(cache=True)
def _initial(proto, h, w, oy, ox, wt):  # pragma: no cover (compiled)
    """Move the tightest cluster (largest energy among ones) to the largest void (smallest energy
    among zeros) until the move would put it back; ``proto`` (N,) bool, updated and returned."""
    n = h * w
    energy = _energy_of(proto, h, w, oy, ox, wt)
    k0 = np.where(proto, energy, _NEG)  # clusters: +energy of the ones
    k1 = np.where(proto, _NEG, -energy)  # voids: -energy of the zeros
    ntx, t0, g0, d0, r0 = _search(k0, h, w)
    _, t1, g1, d1, r1 = _search(k1, h, w)
    for _ in range(10 * n):
        c = g0[_top(h, w, ntx, k0, t0, g0, d0, r0)]
        _move(c, h, w, ntx, oy, ox, wt, k0, t0, g0, d0, r0, k1, t1, g1, d1, r1)
        v = g1[_top(h, w, ntx, k1, t1, g1, d1, r1)]
        _move(v, h, w, ntx, oy, ox, wt, k1, t1, g1, d1, r1, k0, t0, g0, d0, r0)
        if v == c:
            break
    for q in range(n):
        proto[q] = k0[q] > _NEG
    return proto


@numba.njit(cache=True)
def _rank_phase(key, h, w, oy, ox, wt, ranks, first, step, count):  # pragma: no cover (compiled)
    """Rank ``count`` pixels by falling keys ``key`` (N,) (``±energy``, ``-inf`` for pixels that are
    not candidates; updated in place): repeatedly take the largest, give it rank ``first + i·step``,
    make it ``-inf`` and lower the keys of its window by the kernel (a cluster leaves or a void
    fills). ``isarg[q]``: 1 + the tile whose ``targ`` pixel ``q`` is, else 0."""
    ntx, tmax, targ, dirty, tree = _search(key, h, w)
    isarg = np.zeros(h * w, np.int32)
    for t in range(tmax.size):
        if targ[t] >= 0:
            isarg[targ[t]] = t + 1
    fo = oy * w + ox
    ry, rx = np.abs(oy).max(), np.abs(ox).max()
    for i in range(count):
        t = tree[1]
        while dirty[t]:
            isarg[targ[t]] = 0
            _retile(t, h, w, ntx, key, tmax, targ, dirty)
            if targ[t] >= 0:
                isarg[targ[t]] = t + 1
            _fix(t, tmax, tree)
            t = tree[1]
        c = targ[t]
        ranks[c] = first + i * step
        key[c] = _NEG
        dirty[t] = 1
        y, x = c // w, c % w
        if ry <= y < h - ry and rx <= x < w - rx:
            for k in range(oy.size):
                q = c + fo[k]
                key[q] -= wt[k]
                if isarg[q]:
                    dirty[isarg[q] - 1] = 1
        else:
            for k in range(oy.size):
                q = _pixel(c, k, y, x, False, h, w, oy, ox, fo)
                key[q] -= wt[k]
                if isarg[q]:
                    dirty[isarg[q] - 1] = 1



def _check(size, seed, sigma, initial_density):
    from .levels import _check_seed, parse_size

    hw = parse_size(size)
    seed = _check_seed(seed)
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float, np.floating)) or not 0.3 <= sigma <= 64:
        raise InputError(f"sigma must be a number in [0.3, 64], got {sigma!r} (e.g. sigma=1.5)")
    if isinstance(initial_density, bool) or not isinstance(initial_density, (int, float)) \
            or not 0.0 < initial_density <= 0.5:
        raise InputError(f"initial_density must be in (0, 0.5], got {initial_density!r} (e.g. 0.1)")
    return hw, seed


def void_and_cluster(size, seed=0, sigma=1.5, initial_density=0.1, kernel=None):
    """Ulichney's void-and-cluster dither mask (1993), toroidal, exact uniform levels; compiled.

    Parameters
    ----------
    size : int or (H, W)
        Any size, non-square included.
    seed : int
        The random initial pattern (``initial_density`` of the pixels, seeded; no global RNG).
    sigma : float
        Std (px) of the Gaussian energy kernel, truncated to a disc of radius ``4 sigma`` px (weights
        beyond are below 3.4e-4 of the peak; at ``3 sigma`` the mean leakage rises by about 0.006).
        Ignored when ``kernel`` is given.
    kernel : 2-D array with odd sides, optional
        Any non-negative energy kernel, centred (e.g. the autocorrelation of a blur); wrapped onto the
        torus where it is larger.

    1. *Initial pattern*: the seeded random pattern; the tightest cluster (largest energy among
       ones) moves to the largest void (smallest energy among zeros) until the move would put it back.
    2. *Phase 1*: remove tightest clusters from it one by one; ranks count down.
    3. *Phase 2*: from the initial pattern, fill largest voids up to half the pixels; ranks count up.
    4. *Phase 3*: the tightest clusters of the zeros (now the minority), on the energy of the zero
       pattern, get the next ranks until all are ranked.

    Returns float64 ``(H, W)``: ``(rank + 1/2)/N``. Cost O(N·window): at sigma 1.5 on one core,
    256² in about 0.05 s, 1024² in about 3 s. Deterministic per seed."""
    (h, w), seed = _check(size, seed, sigma, initial_density)
    n = h * w
    if n == 1:
        return np.full((1, 1), 0.5)
    if kernel is None:
        kernel = gaussian_kernel(float(sigma))
    oy, ox, wt = torus_window(kernel, (h, w))
    if (wt < 0).any() or not ((oy == 0) & (ox == 0) & (wt > 0)).any():
        raise InputError("a void-and-cluster kernel must be non-negative with a positive centre")
    rng = np.random.default_rng(seed)
    ones = max(1, min(n // 2, int(round(initial_density * n))))
    proto = np.zeros(n, dtype=np.bool_)
    proto[rng.choice(n, size=ones, replace=False)] = True
    proto = _initial(proto, h, w, oy, ox, wt)
    ranks = np.full(n, n, np.int64)
    energy = _energy_of(proto, h, w, oy, ox, wt)
    _rank_phase(np.where(proto, energy, _NEG), h, w, oy, ox, wt, ranks, ones - 1, -1, ones)
    half = max(n // 2, ones)
    _rank_phase(np.where(proto, _NEG, -energy), h, w, oy, ox, wt, ranks, ones, 1, half - ones)
    zeros = ranks >= half  # the pixels not ranked yet: the zeros of the half-full pattern
    _rank_phase(np.where(zeros, _energy_of(zeros, h, w, oy, ox, wt), _NEG), h, w, oy, ox, wt, ranks, half, 1, n - half)
    return ((ranks + 0.5) / n).reshape(h, w)


# ----------------------------------------------------------------------------- the numpy reference

def _gaussian_1d(n, sigma, radius):
    """Offsets and weights of a periodic 1-D Gaussian on a ring of ``n`` pixels, truncated at
    ``radius`` (all ``n`` offsets when the ring is shorter than the window)."""
    if 2 * radius + 1 >= n:
        offs = np.arange(n) - n // 2
    else:
        offs = np.arange(-radius, radius + 1)
    images = np.arange(-3, 4)[:, None] * n  # periodic images: exact on small tori
    wts = np.exp(-((offs[None, :] + images) ** 2) / (2.0 * sigma * sigma)).sum(axis=0)
    return offs, wts


class _Energy:
    """Toroidal Gaussian energy of a binary pattern, with O(window) incremental updates."""

    def __init__(self, shape, sigma):
        h, w = shape
        radius = int(math.ceil(5.3 * sigma))  # exp(-r^2 / 2 sigma^2) < 1e-6 beyond the window
        oy, gy = _gaussian_1d(h, sigma, radius)
        ox, gx = _gaussian_1d(w, sigma, radius)
        self.kernel = gy[:, None] * gx[None, :]
        self.rows = (np.arange(h)[:, None] + oy[None, :]) % h  # row indices of the window around y
        self.cols = (np.arange(w)[:, None] + ox[None, :]) % w
        full = np.zeros(shape)
        full[np.ix_(oy % h, ox % w)] = self.kernel
        self.kernel_fft = np.fft.rfft2(full)
        self.shape = shape

    def of(self, pattern):
        """Energy of ``pattern`` everywhere (FFT circular convolution)."""
        return np.fft.irfft2(np.fft.rfft2(pattern.astype(np.float64)) * self.kernel_fft, s=self.shape)

    def window(self, y, x):
        return self.rows[y][:, None], self.cols[x][None, :]


def void_and_cluster_numpy(size, seed=0, sigma=1.5, initial_density=0.1):
    """The reference void-and-cluster (numpy; a full argmax per rank, O(N²); about 2 s at 256²):
    the same phases as :func:`void_and_cluster`, a Gaussian window of ±ceil(5.3 sigma) px, energies
    by FFT once per phase then updated incrementally. Same seed, same initial pattern."""
    (h, w), seed = _check(size, seed, sigma, initial_density)
    n = h * w
    if n == 1:
        return np.full((1, 1), 0.5)
    en = _Energy((h, w), sigma)
    kernel = en.kernel
    rng = np.random.default_rng(seed)
    ones = max(1, min(n // 2, int(round(initial_density * n))))
    proto = np.zeros(n, dtype=bool)
    proto[rng.choice(n, size=ones, replace=False)] = True
    proto = proto.reshape(h, w)
    energy = en.of(proto)
    cluster = np.where(proto, energy, -np.inf)
    void = np.where(proto, np.inf, energy)
    for _ in range(10 * n):
        c = int(cluster.argmax())
        cy, cx = divmod(c, w)
        win = en.window(cy, cx)
        energy[win] -= kernel
        cluster[win] -= kernel
        void[win] -= kernel
        cluster[cy, cx] = -np.inf
        void[cy, cx] = energy[cy, cx]
        proto[cy, cx] = False
        v = int(void.argmin())
        vy, vx = divmod(v, w)
        win = en.window(vy, vx)
        energy[win] += kernel
        cluster[win] += kernel
        void[win] += kernel
        void[vy, vx] = np.inf
        cluster[vy, vx] = energy[vy, vx]
        proto[vy, vx] = True
        if v == c:
            break
    ranks = np.empty(n, dtype=np.int64)
    energy = en.of(proto)
    cluster = np.where(proto, energy, -np.inf)
    for r in range(ones - 1, -1, -1):
        c = int(cluster.argmax())
        cy, cx = divmod(c, w)
        ranks[c] = r
        cluster[en.window(cy, cx)] -= kernel
        cluster[cy, cx] = -np.inf
    half = n // 2
    pattern = proto.copy()
    void = np.where(pattern, np.inf, energy)
    for r in range(ones, half):
        v = int(void.argmin())
        vy, vx = divmod(v, w)
        ranks[v] = r
        void[en.window(vy, vx)] += kernel
        void[vy, vx] = np.inf
        pattern[vy, vx] = True
    zeros = ~pattern
    zenergy = en.of(zeros)
    cluster = np.where(zeros, zenergy, -np.inf)
    for r in range(max(half, ones), n):
        c = int(cluster.argmax())
        cy, cx = divmod(c, w)
        ranks[c] = r
        cluster[en.window(cy, cx)] -= kernel
        cluster[cy, cx] = -np.inf
    return ((ranks + 0.5) / n).reshape(h, w)
