"""Prototype measurements of the global stage (:mod:`e2e_apps.core.spectral`) on ``blue-d2`` output.

Held-out seeds 100, 101, … . Metrics (all exact on the torus, no histogram FFT):

* ``P(2-6)``: mean of the radially averaged periodogram over the shells 1.5 < |k| < 6.5
  (:func:`e2e_apps.analysis.radial_spectrum`, direct sums; white noise = 1).
* ``rho_min``: d_min / d_max, d_max = sqrt(2 / (sqrt(3) N)) (:func:`analysis.relative_radius`).
* ``hi dP``: largest relative change of the radial spectrum over the shells 8 … min(2√N, 96).
* ``mse/jit``: MSE of integrating periodic Gaussians of width 0.08 with random shifts, relative to
  jittered sampling. ``exact``: the shift-averaged MSE, ``(2πσ²)² / N² Σ_{k≠0} e^{-4π²σ²|k|²} |S_k|²``
  (direct sums up to |k| <= 12; the weight at 12 is 1e-16); ``mc``: :func:`analysis.integration_error`
  with 256 random integrands (same σ), a noisy cross-check. Jittered: ``initial_points(n, 2, "jitter")``.

Usage: ``python scripts/studies/proto_global_stage.py [--quick]``.
"""
import argparse
import math
import time

import numba
import numpy as np

from e2e_apps.core.apply import apply_filter
import e2e_apps
from e2e_apps import analysis
from e2e_apps.core import spectral as sp
from e2e_apps.core.points import initial_points

import global_stage as gs  # beside this script

SIGMA = 0.08
SEED = 100
FILTER = e2e_apps.load_filter("blue-d2")
MSE_MODES = sp.low_modes(2, 12)
MSE_WEIGHT = np.exp(-4 * math.pi**2 * SIGMA**2 * (MSE_MODES**2).sum(1))


def realisations(n, quick):
    r = 16 if n <= 1024 else 8 if n <= 4096 else 4
    return max(2, r // 4) if quick else r


def mse_exact(sets):
    """Shift-averaged MSE of the width-SIGMA periodic Gaussian, mean over the sets ``(R, N, 2)``."""
    n = sets.shape[1]
    return float(np.mean([(2 * math.pi * SIGMA**2) ** 2 * 2
                          * np.sum(MSE_WEIGHT * np.abs(sp.measure(x, MSE_MODES)) ** 2) / n**2
                          for x in sets]))


_JITTER = {}


def jitter_mse(n):
    if n not in _JITTER:
        _JITTER[n] = mse_exact(np.stack([initial_points(n, 2, "jitter", seed=s) for s in range(SEED, SEED + 32)]))
    return _JITTER[n]


def band_power(sets):
    return float(analysis.radial_spectrum(sets, 8)[1][1:6].mean())


def high_change(before, after):
    """Largest |P_after / P_before - 1| over the shells 8 … min(2√N, 96), and that shell / √N."""
    n = before.shape[1]
    fmax = min(96, int(round(2 * math.sqrt(n))))
    Pb, Pa = analysis.radial_spectrum(before, fmax)[1][7:], analysis.radial_spectrum(after, fmax)[1][7:]
    change = np.abs(Pa / Pb - 1)
    return float(change.max()), float((8 + change.argmax()) / math.sqrt(n))


def mse_mc(sets):
    return analysis.integration_error(sets, "gaussian", count=256, seed=0, widths=(SIGMA, SIGMA))


def blue(n, seeds):
    return np.stack([e2e_apps.sample(n, filter=FILTER, seed=s) for s in seeds])


def timed_stage(sets, **kw):
    t = time.perf_counter()
    out = np.stack([gs.global_stage(x, **kw) for x in sets])
    return out, (time.perf_counter() - t) / len(sets)


def row(*cells):
    print("  ".join(f"{c:>10}" if not isinstance(c, float) else f"{c:>10.3g}" for c in cells))


def main_table(ns, quick):
    print("\n== 1. blue-d2 ± global stage (K_max 7, 2 steps, step 1, diag); stage time at 2 threads ==")
    gs.global_stage(initial_points(512, 2, "jitter", seed=0))  # load the compiled kernel before timing
    row("N", "variant", "P(2-6)", "rho_min", "hi dP", "at f/√N", "mse/jit", "mc/jit", "stage s")
    cache = {}
    for n in ns:
        seeds = range(SEED, SEED + realisations(n, quick))
        base = blue(n, seeds)
        after, t_after = timed_stage(base)
        init = np.stack([initial_points(n, 2, FILTER.init, seed=s) for s in seeds])
        pre, t_pre = timed_stage(init)
        before = apply_filter(FILTER, pre)
        both, t_both = timed_stage(before)
        jit, jit_mc = jitter_mse(n), mse_mc(np.stack([initial_points(n, 2, "jitter", seed=s) for s in seeds]))
        cache[n] = base
        for name, sets, t in (("filter", base, 0.0), ("after", after, t_after), ("before", before, t_pre),
                              ("both", both, t_both)):
            hi = (0.0, 0.0) if sets is base else high_change(base, sets)
            row(n, name, band_power(sets), analysis.relative_radius(sets)[0], *hi, mse_exact(sets) / jit,
                mse_mc(sets) / jit_mc, t)
    return cache


def kmax_table(cache):
    print("\n== 2. K_max (stage after the filter, 2 steps) ==")
    row("N", "K_max", "K used", "P(2-6)", "P(7-8)", "mse/jit", "rho_min")
    for n, base in cache.items():
        for kmax in (3, 4, 5, 6, 7, 8, 10):
            after = np.stack([gs.global_stage(x, K_max=kmax) for x in base])
            P = analysis.radial_spectrum(after, 8)[1]
            row(n, kmax, sp.default_K(n, 2, kmax), float(P[1:6].mean()), float(P[6:8].mean()),
                mse_exact(after) / jitter_mse(n), analysis.relative_radius(after)[0])


def steps_table(cache):
    print("\n== 3. steps and step factor (energy Σ|S_k|² over the constrained modes, relative) ==")
    row("N", "steps", "step", "E/E0", "P(2-6)", "mse/jit")
    for n in (min(cache), max(cache)):
        base = cache[n]
        for steps, step in ((1, 1.0), (2, 1.0), (4, 1.0), (4, 0.7)):
            out = [gs.global_stage(x, steps=steps, step=step, return_energy=True) for x in base]
            ratio = float(np.mean([e[-1] / e[0] for _, e in out]))
            pts = np.stack([p for p, _ in out])
            row(n, steps, step, ratio, band_power(pts), mse_exact(pts) / jitter_mse(n))


def mse_sweep(quick):
    print("\n== 4. the integration bar: mse/jit <= 0.2 at every N (exact shift-averaged MSE) ==")
    row("N", "K", "filter", "after", "after K10", "jitter mse", "rho filt", "rho after")
    for e in range(8, 17):
        n = 2**e
        base = blue(n, range(SEED, SEED + realisations(n, quick)))
        after = np.stack([gs.global_stage(x) for x in base])
        after10 = np.stack([gs.global_stage(x, K_max=10) for x in base])
        jit = jitter_mse(n)
        row(n, sp.default_K(n, 2), mse_exact(base) / jit, mse_exact(after) / jit, mse_exact(after10) / jit, jit,
            analysis.relative_radius(base)[0], analysis.relative_radius(after)[0])


def timing():
    print("\n== 5. time per stage, numba threads = 1 (min of 3; K = 7, M = 74 modes) ==")
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    row("N", "points", "solve", "steps", "seconds")
    try:
        for n, pts, name in ((10**5, e2e_apps.sample(10**5, filter=FILTER, seed=SEED), "blue-d2"),
                             (10**6, initial_points(10**6, 2, "jitter", seed=SEED), "jitter")):
            for solve, steps in (("diag", 1), ("diag", 2), ("diag", 4), ("gram", 2)):
                best = math.inf
                for _ in range(3):
                    t = time.perf_counter()
                    gs.global_stage(pts, steps=steps, solve=solve)
                    best = min(best, time.perf_counter() - t)
                row(n, name, solve, steps, best)
    finally:
        numba.set_num_threads(threads)


def rho(p):
    return (1.0 + 0.6 * np.cos(2 * np.pi * p[:, 0]) * np.sin(2 * np.pi * p[:, 1])
            + 0.2 * np.cos(2 * np.pi * (2 * p[:, 0] + p[:, 1])))


def residual_band(x, density, K=7):
    """Mean over the modes 1.5 < |k| < 6.5 of |S_k - T_k|² / N (white noise: 1)."""
    k = sp.low_modes(2, K)
    r = np.linalg.norm(k, axis=1)
    use = (r > 1.5) & (r < 6.5)
    return float(np.mean(np.abs(sp.measure(x, k) - gs.mode_target(k, len(x), density))[use] ** 2) / len(x))


def adaptive(quick):
    print("\n== 6. density-adaptive use ==")

    n = 4096
    row("case", "solve", "res before", "res after", "max move", "wrapped")
    rng = np.random.default_rng(SEED)
    c = rng.random((8 * n, 2))
    white = c[rng.random(len(c)) * 1.8 < rho(c)][:n]  # periodic smooth density, white noise
    dens_t = lambda x: 1.0 + 0.6 * np.cos(2 * np.pi * x[..., 0]) * np.sin(2 * np.pi * x[..., 1]) \
        + 0.2 * np.cos(2 * np.pi * (2 * x[..., 0] + x[..., 1]))
    filtered = apply_filter(FILTER, white, density=dens_t)  # blue-d2 with the adaptive reach
    spacing = 1 / math.sqrt(n)
    for name, x, density in (("torus white", white, rho), ("torus blue-d2", filtered, rho)):
        for solve in ("diag", "gram"):
            y = gs.global_stage(x, density=density, solve=solve, steps=4)
            d = y - x
            row(name, solve, residual_band(x, density), residual_band(y, density),
                float(np.abs(d - np.round(d)).max() / spacing), int(np.sum(np.abs(d) > 0.5)))
    # bounded: an image density that is not periodic (a ramp and a dark disc), adaptive_sample output
    H, W = 96, 128
    yy, xx = np.mgrid[0:H, 0:W] + 0.5
    img = 0.2 + xx / W + 1.5 * np.exp(-((xx - 40) ** 2 + (yy - 50) ** 2) / (2 * 15**2))
    pts = e2e_apps.adaptive_sample(img, n, seed=SEED) / [W, H]  # x = column, y = row, in [0, 1)
    spacing = math.sqrt(1 / n)
    for solve, periodic in (("diag", True), ("gram", True), ("gram", False)):
        y = gs.global_stage(pts, density=img, solve=solve, steps=4, periodic=periodic)
        d = y - pts
        row("image" if periodic else "image clamp", solve, residual_band(pts, img), residual_band(y, img),
            float(np.abs(d - np.round(d)).max() / spacing), int(np.sum(np.abs(d) > 0.5)))
    y = gs.global_stage(pts, density=img, steps=4, periodic=False)
    edge = lambda p: np.minimum.reduce([p[:, 0], 1 - p[:, 0], p[:, 1], 1 - p[:, 1]])
    strip = 0.25 * spacing
    print(f"  image: points within {strip:.4f} (1/4 spacing) of the border: before {int(np.sum(edge(pts) < strip))}, "
          f"after {int(np.sum(edge(y) < strip))}; largest move of those points "
          f"{float(np.abs(((y - pts) - np.round(y - pts))[edge(pts) < strip]).max() / spacing):.3f} spacings")


def projections(quick):
    print("\n== 7. projections: blue-proj-d3, N = 4096 (P(2-6) of the 2-D projections, mean of 3; of the 3-D set) ==")
    filt, n = e2e_apps.load_filter("blue-proj-d3"), 4096
    base = np.stack([e2e_apps.sample(n, filter=filt, seed=s) for s in range(SEED, SEED + (2 if quick else 4))])
    pairs = [(0, 1), (0, 2), (1, 2)]
    row("stage", "P2 proj", "P1 proj", "P 3-D", "rho 3-D", "mse2/jit", "seconds")
    jit = jitter_mse(n)
    for name, axes_list in (("none", None), ("2-D pairs", pairs), ("pairs+3-D", pairs + [(0, 1, 2)])):
        t = time.perf_counter()
        sets = base if axes_list is None else np.stack([gs.global_stage(x, axes_list=axes_list) for x in base])
        t = (time.perf_counter() - t) / len(base) if axes_list else 0.0
        p2 = float(analysis.projection_spectra(sets, 2, 8)[1][:, 1:6].mean())
        p1 = float(analysis.projection_spectra(sets, 1, 8)[1][:, 1:6].mean())
        p3 = float(analysis.radial_spectrum(sets, 8)[1][1:6].mean())
        mse2 = np.mean([mse_exact(np.ascontiguousarray(sets[..., list(a)])) for a in pairs]) / jit
        row(name, p2, p1, p3, analysis.relative_radius(sets)[0], float(mse2), t)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer realisations")
    args = ap.parse_args()
    t0 = time.time()
    cache = main_table((1024, 4096, 16384, 65536), args.quick)
    kmax_table(cache)
    steps_table(cache)
    mse_sweep(args.quick)
    timing()
    adaptive(args.quick)
    projections(args.quick)
    print(f"\n(total {time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
