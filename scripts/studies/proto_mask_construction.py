#!/usr/bin/env python
"""Design study behind "The learned mask, honestly" (docs/halftoning.md): masks built by the
closed-form viewer loss with no void-and-cluster and no filter, to see how far local moves get.

Three stages, each scored (flat greys, probe field, the six photos and the held-out photos of
``scripts/bench/bench_halftone.py``) against void-and-cluster:

1. **Coarse-to-fine Bayer recursion chosen by the loss**: an 8² randomised Bayer array; at each
   doubling the fine rank is ``digit · N_coarse + coarse rank``, and the permutation of the four
   digits of every 2×2 block (all 24) is picked greedily on the exact loss (2 sweeps).
2. **Projected gradient with re-ranking**, ``m ← rank(m + η ∇)``, ∇ = Σ_j A(i − j) sign(m_i − m_j).
3. **Greedy swaps with a value-adaptive reach**: the partner of a pixel of value v is drawn within
   ``3 / sqrt(min(v, 1 − v))`` px and within ``min(v, 1 − v)`` in value; a swap is kept if the exact
   loss improves.

    python scripts/studies/proto_mask_construction.py [--size 256] [--seeds 0 1 2]   # about a minute per seed
"""
import argparse
import itertools
import time

import numba
import numpy as np

from e2e_apps.halftoning import gridded, halftone, viewer
from e2e_apps.halftoning.metrics import benchmark_images, blurred_psnr
from e2e_apps.halftoning.vac import void_and_cluster

# The photos and the photo metric of scripts/bench/bench_halftone.py, the same definitions
# (tests/test_scripts.py checks they agree): a study imports nothing from the benchmarks' folder.
IMAGES = ("camera", "astronaut", "coffee", "moon", "chelsea", "brick")
HELD_OUT = ("rocket", "coins", "grass", "gravel", "clock", "immunohistochemistry")


def photo_psnr(mask, images, blur="gaussian:1.5"):
    """Mean PSNR (dB) over ``images`` of the ``blur``-blurred halftones (``linear=False``)."""
    return float(np.mean([blurred_psnr(halftone(img, mask=mask, linear=False), img, blur) for img in images.values()]))


BLUR = "gaussian:1.5"
PERMS = np.array(list(itertools.permutations(range(4))), np.int64)


def window(shape):
    """The loss's pair weights A(offset) on the torus, cut where A < 1e-4 max."""
    oy, ox, a = viewer.viewer_window(BLUR, shape)
    keep = a > 1e-4 * a.max()
    return oy[keep], ox[keep], a[keep]


@numba.njit(cache=True)
def _block_gain(m, ys, xs, vals, oy, ox, a):  # pragma: no cover (compiled)
    """Σ A|v_p − m_q| over the pairs of a 2×2 block holding ``vals`` (the loss falls as this grows)."""
    h, w = m.shape
    total = 0.0
    for b in range(4):
        for k in range(oy.size):
            yy, xx = (ys[b] + oy[k]) % h, (xs[b] + ox[k]) % w
            inside = -1
            for c in range(4):
                if ys[c] == yy and xs[c] == xx:
                    inside = c
            total += a[k] * abs(vals[b] - vals[inside]) if inside >= 0 else 2.0 * a[k] * abs(vals[b] - m[yy, xx])
    return total


@numba.njit(cache=True)
def _double(coarse, digits, oy, ox, a, sweeps, seed, perms):  # pragma: no cover (compiled)
    np.random.seed(seed)
    hc, wc = coarse.shape
    nc, n = hc * wc, 4 * hc * wc
    m = np.empty((2 * hc, 2 * wc))
    for y in range(hc):
        for x in range(wc):
            for s in range(4):
                m[2 * y + s // 2, 2 * x + s % 2] = (digits[y, x, s] * nc + int(coarse[y, x] * nc) + 0.5) / n
    ys, xs, vals = np.empty(4, np.int64), np.empty(4, np.int64), np.empty(4)
    for _ in range(sweeps):
        order = np.random.permutation(nc)
        for o in range(nc):
            y, x = order[o] // wc, order[o] % wc
            r = int(coarse[y, x] * nc)
            for s in range(4):
                ys[s], xs[s] = 2 * y + s // 2, 2 * x + s % 2
            best, choice = -1.0, 0
            for p in range(perms.shape[0]):
                for s in range(4):
                    vals[s] = (perms[p, s] * nc + r + 0.5) / n
                gain = _block_gain(m, ys, xs, vals, oy, ox, a)
                if gain > best:
                    best, choice = gain, p
            for s in range(4):
                m[ys[s], xs[s]] = (perms[choice, s] * nc + r + 0.5) / n
    return m


@numba.njit(cache=True)
def _gradient(m, oy, ox, a):  # pragma: no cover (compiled)
    h, w = m.shape
    g = np.zeros((h, w))
    for y in range(h):
        for x in range(w):
            for k in range(oy.size):
                u = m[(y + oy[k]) % h, (x + ox[k]) % w]
                g[y, x] += a[k] * (1.0 if m[y, x] > u else (-1.0 if m[y, x] < u else 0.0))
    return g


@numba.njit(cache=True)
def _adaptive_swaps(m, oy, ox, a, sweeps, seed, reach, tries):  # pragma: no cover (compiled)
    np.random.seed(seed)
    h, w = m.shape
    n = h * w
    for _ in range(sweeps):
        for _ in range(n):
            i = np.random.randint(n)
            yi, xi = i // w, i % w
            v = m[yi, xi]
            tail = max(min(v, 1 - v), 1.0 / n)
            r = min(reach / np.sqrt(tail), 0.5 * min(h, w) - 1)
            for _ in range(tries):
                dy, dx = (2 * np.random.random() - 1) * r, (2 * np.random.random() - 1) * r
                if dy * dy + dx * dx > r * r:
                    continue
                j = ((yi + int(np.floor(dy + 0.5))) % h) * w + (xi + int(np.floor(dx + 0.5))) % w
                if j == i or abs(v - m[j // w, j % w]) > tail:
                    continue
                if viewer._swap_delta(m, i, j, oy, ox, a) > 0:
                    m[yi, xi], m[j // w, j % w] = m[j // w, j % w], m[yi, xi]
                break


def coarse_to_fine(size, seed, sweeps=2, start=8):
    """Stage 1: (size, size) mask, size = start · 2^k."""
    m = gridded.randomised_bayer((start, start), seed)
    while m.shape[0] < size:
        oy, ox, a = window((2 * m.shape[0],) * 2)
        digits = PERMS[np.random.default_rng([seed, m.shape[0]]).integers(0, 24, m.shape)]
        m = _double(m, digits, oy, ox, a, sweeps, seed + m.shape[0], PERMS)
    return m


def projected_gradient(m, steps=30, eta=1.0):
    """Stage 2: the best of ``steps`` re-ranked gradient steps (by the flat-grey PSNR)."""
    oy, ox, a = window(m.shape)
    best, score = m, viewer.viewer_psnr(m)
    for _ in range(steps):
        m = gridded.rank_levels(m + eta * _gradient(m, oy, ox, a))
        if (s := viewer.viewer_psnr(m)) > score:
            best, score = m, s
    return best


def adaptive_swaps(m, seed, sweeps=50, reach=3.0, tries=20):
    """Stage 3."""
    oy, ox, a = window(m.shape)
    m = m.copy()
    _adaptive_swaps(m, oy, ox, a, sweeps, seed, reach, tries)
    return m


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--size", type=int, default=256, help="mask side, 8 · 2^k")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = p.parse_args()
    six, held = benchmark_images(IMAGES), benchmark_images(HELD_OUT)
    print(f"{'mask':<28} seed  flat   probe  six     held-out  seconds")
    for seed in args.seeds:
        t0 = time.perf_counter()
        stages = [("void-and-cluster", void_and_cluster(args.size, seed=seed))]
        m = coarse_to_fine(args.size, seed)
        stages.append(("1 coarse-to-fine", m))
        m = projected_gradient(m)
        stages.append(("2 + projected gradient", m))
        stages.append(("3 + adaptive swaps", adaptive_swaps(m, seed)))
        for name, mask in stages:
            print(f"{name:<28} {seed:>4}  {viewer.viewer_psnr(mask):.2f}  {viewer.probe_psnr(mask, BLUR):.2f}  "
                  f"{photo_psnr(mask, six):.3f}  {photo_psnr(mask, held):.3f}", flush=True)
        print(f"{'':<28} {seed:>4}  {time.perf_counter() - t0:.0f} s for the three stages and scoring")


if __name__ == "__main__":
    main()
