"""Design study for ``blue-d2.v3`` (issue "Core v3"): the global stage over the whole low band,
``K = min(K_max, c sqrt(N))`` on the NUFFT path, and where the stage sits among the local iterations.

For each variant (``c``, Gauss–Newton steps, local iterations after the stage) it applies
``blue-d2.v1``'s local iterations with the stage to held-out seeds and prints, per N, the band
powers of the issue's bars (white = 1, ``P(k) = |S_k|² / N`` averaged over the integer ``k`` of the
band), ρ_min / ρ_avg and the time per set (one thread)::

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python scripts/studies/proto_core_v3.py --n 1024 4096 16384
    python scripts/studies/proto_core_v3.py --c 0.25 0.45 --steps 2 4 --after 0 2 --sets 4

Band powers come from :func:`e2e_apps.analysis.measures.band_power` (finufft type 1, eps 1e-12, one thread).
"""
import argparse
import itertools
import math
import time

import numpy as np

import e2e_apps
from e2e_apps import analysis
from e2e_apps.analysis.measures import band_power
from e2e_apps.core.record import FilterRecord


def band_powers(x, bands):
    """:func:`e2e_apps.analysis.measures.band_power` of ``x`` ``(N, 2)`` for each ``(lo, hi)`` of ``bands``."""
    return [band_power(x, lo, hi) for lo, hi in bands]


def variant(base, c, steps, after, K_low=0, separation=0.0, K_max=999):
    """``base``'s local iterations with a stage of ``steps`` steps on ``|k| <= K`` (``K`` of
    :func:`e2e_apps.core.spectral.default_K` with ``fraction = c``, ``K_low``, ``K_max``) before its
    last ``after`` iterations, then ``separation`` (mean spacings; 0: none)."""
    cfg = {**base.config(), "global_steps": steps, "global_K": K_max, "global_fraction": c,
           "global_at": base.iterations - after, "global_step_size": 1.0, "global_K_low": K_low,
           "global_separation": separation}
    return FilterRecord(base.weights, base.settings, **cfg)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="*", default=[1024, 4096, 16384])
    ap.add_argument("--c", type=float, nargs="*", default=[0.25, 0.35, 0.45])
    ap.add_argument("--steps", type=int, nargs="*", default=[2, 4])
    ap.add_argument("--after", type=int, nargs="*", default=[0, 1, 2])
    ap.add_argument("--K-low", type=int, nargs="*", default=[0])
    ap.add_argument("--separation", type=float, nargs="*", default=[0.0], help="mean spacings")
    ap.add_argument("--sets", type=int, default=4)
    ap.add_argument("--seed", type=int, default=5000, help="first held-out seed")
    ap.add_argument("--base", default="blue-d2.v1")
    args = ap.parse_args()
    base = e2e_apps.load_filter(args.base)
    print("N      c     steps after Klow sep   K    P(7,14]   P(1.5,.25√N]  rho_min rho_avg  s/set")
    for n, c, steps, after, klow, sep in itertools.product(args.n, args.c, args.steps, args.after, args.K_low,
                                                          args.separation):
        filt = variant(base, c, steps, after, klow, sep)
        K = int(np.abs(filt.stage_modes(n)).max())
        rows, sec = [], 0.0
        for i in range(args.sets):
            t0 = time.perf_counter()
            x = e2e_apps.sample(n, filter=filt, seed=args.seed + i)
            sec += time.perf_counter() - t0
            rows.append([*band_powers(x, [(7, 14), (1.5, 0.25 * math.sqrt(n))]), *analysis.relative_radius(x)])
        m = np.mean(rows, 0)
        print(f"{n:<6d} {c:.2f}  {steps:<5d} {after:<5d} {klow:<4d} {sep:.2f}  {K:<4d} {m[0]:.2e}  {m[1]:.2e}"
              f"      {m[2]:.3f}   {m[3]:.3f}   {sec / args.sets:.3f}", flush=True)


if __name__ == "__main__":
    main()
