"""Error diffusion (numba): the classic kernels, to K levels per channel or to a palette.

Each kernel spreads the quantisation error of a pixel to its unvisited neighbours with fixed
weights (``(dy, dx, weight)``, ``dx`` mirrored on right-to-left rows when ``serpentine``):

====================  ==========================================================================
name                  weights (``*`` = the current pixel)
====================  ==========================================================================
floyd-steinberg       ``* 7 / 3 5 1``, /16 (Floyd & Steinberg 1976)
jarvis-judice-ninke   ``* 7 5 / 3 5 7 5 3 / 1 3 5 3 1``, /48 (Jarvis, Judice & Ninke 1976)
stucki                ``* 8 4 / 2 4 8 4 2 / 1 2 4 2 1``, /42 (Stucki 1981)
atkinson              ``* 1 1 / 1 1 1 / 1``, /8: only 6/8 of the error is passed on (Atkinson, the
                      Macintosh); highlights and shadows clip, mid-tones keep contrast
burkes                ``* 8 4 / 2 4 8 4 2``, /32 (Burkes 1988)
sierra                ``* 5 3 / 2 4 5 4 2 / 2 3 2``, /32 (Sierra's three-row filter)
sierra-two-row        ``* 4 3 / 1 2 3 2 1``, /16
sierra-lite           ``* 2 / 1 1``, /4
====================  ==========================================================================

Levels: each channel separately, the error measured in linear light when ``linear`` (as
:func:`~e2e_apps.halftoning.dither.halftone`), the nearest level chosen in that space. Palette:
the error is a vector in linear light; the nearest palette colour is chosen in the opponent space
(:func:`~e2e_apps.halftoning.colour.opponent`, the metric of the palette's ordered dithering).
:func:`~e2e_apps.halftoning.dither.palette_indices` first moves each colour to the nearest point
of the palette's convex hull (the gamut mapping of ordered dithering), so every target can be
mixed, and then diffuses without clipping: the error stays bounded. Clipping value plus error
to the RGB cube instead raised the blurred CIEDE2000 of ``pico8`` from 2.9 to 6.0 (astronaut,
coffee, chelsea); diffusing raw out-of-gamut colours with neither scored the same on photos but
let error pile up into smears across whole regions of a colour ramp.
"""
import numba
import numpy as np

from ..jit import skip_blas_probe
from ..names import DIFFUSION_KERNELS

skip_blas_probe()

__all__ = ["KERNELS", "kernel_names", "kernel_weights", "diffuse_levels", "diffuse_palette"]

KERNELS = tuple(DIFFUSION_KERNELS)


def kernel_names():
    return KERNELS


def kernel_weights(name):
    """``(dy, dx, weight)`` arrays of kernel ``name`` (weights as fractions of the error)."""
    from ..errors import InputError

    if name not in DIFFUSION_KERNELS:
        raise InputError(f"unknown error-diffusion kernel {name!r}; known: {', '.join(KERNELS)}")
    div, rows = DIFFUSION_KERNELS[name]
    dy, dx, w = [], [], []
    for r, row in enumerate(rows):
        for i, v in enumerate(row):
            if v:
                dy.append(r)
                dx.append(i - 2)
                w.append(v / div)
    return np.array(dy, np.int64), np.array(dx, np.int64), np.array(w, np.float64)


@numba.njit(cache=True, inline="always")
def table_decode(decode, value):  # pragma: no cover (compiled)
    """A stored value in ``[0, 1]`` through the table ``decode`` (``T + 1`` entries over ``[0, 1]``,
    linearly interpolated): the kernels' sRGB (or identity) decode to their working space."""
    nt = decode.shape[0] - 1
    u = value * nt
    k = min(int(u), nt - 1)
    return decode[k] + (u - k) * (decode[k + 1] - decode[k])


@numba.njit(cache=True, inline="always")
def _scan(y, w, serpentine):
    if serpentine and y % 2 == 1:
        return w - 1, -1, -1
    return 0, w, 1


@numba.njit(cache=True)
def _levels_kernel(img, decode, lev, dy, dx, wt, serpentine, out):
    """``img`` (H, W, C) float32 stored values; ``decode`` table -> working space; ``lev`` level
    values in the working space (increasing). Writes level indices to ``out``."""
    h, w, nc = img.shape
    rows = dy.max() + 1
    err = np.zeros((rows, w + 4, nc))
    nl = lev.shape[0]
    ntap = dy.shape[0]
    slot = np.empty(ntap, np.int64)
    for y in range(h):
        start, stop, step = _scan(y, w, serpentine)
        r0 = y % rows
        for t in range(ntap):
            slot[t] = (y + dy[t]) % rows
        for x in range(start, stop, step):
            for c in range(nc):
                v = table_decode(decode, img[y, x, c]) + err[r0, x + 2, c]
                lo, hi = 0, nl - 1  # nearest level: binary search on the midpoints
                while lo < hi:
                    mid = (lo + hi) // 2
                    if v >= 0.5 * (lev[mid] + lev[mid + 1]):
                        lo = mid + 1
                    else:
                        hi = mid
                out[y, x, c] = lo
                e = v - lev[lo]
                for t in range(ntap):
                    err[slot[t], x + 2 + step * dx[t], c] += e * wt[t]
        err[r0] = 0.0  # this row is done: its slot becomes row y + rows


@numba.njit(cache=True)
def _palette_kernel(img, decode, P, W, lin, index, dy, dx, wt, serpentine, out):
    """Vector error diffusion: ``P`` (K, 3) palette in the opponent space (``W`` (3, 3) maps
    linear RGB there), ``lin`` (K, 3) palette in linear light. Writes ``index`` of the choice."""
    h, w = img.shape[0], img.shape[1]
    rows = dy.max() + 1
    k_n = P.shape[0]
    err = np.zeros((rows, w + 4, 3))
    v = np.empty(3)
    ntap = dy.shape[0]
    slot = np.empty(ntap, np.int64)
    for y in range(h):
        start, stop, step = _scan(y, w, serpentine)
        r0 = y % rows
        for t in range(ntap):
            slot[t] = (y + dy[t]) % rows
        for x in range(start, stop, step):
            for c in range(3):
                a = table_decode(decode, img[y, x, c]) + err[r0, x + 2, c]
                v[c] = a
            o0 = W[0, 0] * v[0] + W[0, 1] * v[1] + W[0, 2] * v[2]
            o1 = W[1, 0] * v[0] + W[1, 1] * v[1] + W[1, 2] * v[2]
            o2 = W[2, 0] * v[0] + W[2, 1] * v[1] + W[2, 2] * v[2]
            best, bd = 0, 1e300
            for j in range(k_n):
                dd = (P[j, 0] - o0) ** 2 + (P[j, 1] - o1) ** 2 + (P[j, 2] - o2) ** 2
                if dd < bd:
                    bd, best = dd, j
            out[y, x] = index[best]
            e0, e1, e2 = v[0] - lin[best, 0], v[1] - lin[best, 1], v[2] - lin[best, 2]
            for t in range(ntap):
                r, xx, wgt = slot[t], x + 2 + step * dx[t], wt[t]
                err[r, xx, 0] += e0 * wgt
                err[r, xx, 1] += e1 * wgt
                err[r, xx, 2] += e2 * wgt
        err[r0] = 0.0


def diffuse_levels(img, decode, lev, kernel="floyd-steinberg", serpentine=True):
    """Per-channel error diffusion. ``img`` float32 ``(H, W, C)``; ``decode`` float64 table of the
    transfer curve (``decode[i]`` = working value of ``i / (len - 1)``, linearly interpolated);
    ``lev`` the increasing level values in the working space. -> level indices int32 ``(H, W, C)``."""
    dy, dx, wt = kernel_weights(kernel)
    out = np.empty(img.shape, np.int32)
    _levels_kernel(np.ascontiguousarray(img, dtype=np.float32), decode, np.asarray(lev, np.float64), dy, dx, wt,
                   bool(serpentine), out)
    return out


def diffuse_palette(img, decode, lin, index, kernel="floyd-steinberg", serpentine=True):
    """Vector error diffusion to palette colours ``lin`` (linear light ``(K, 3)``, distinct), writing
    ``index[k]`` for colour ``k``. ``img`` float32 ``(H, W, 3)``. -> indices ``(H, W)``."""
    from .colour import opponent_matrix

    dy, dx, wt = kernel_weights(kernel)
    W = opponent_matrix()
    lin = np.ascontiguousarray(lin, dtype=np.float64)
    index = np.asarray(index, np.int32)
    out = np.empty(img.shape[:2], np.uint8 if index.max() < 256 else np.int32)
    _palette_kernel(np.ascontiguousarray(img, dtype=np.float32), decode, lin @ W.T, W, lin, index, dy, dx, wt,
                    bool(serpentine), out)
    return out
