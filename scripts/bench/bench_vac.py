#!/usr/bin/env python
"""Time the compiled void-and-cluster against the numpy reference, and its quality gap over many seeds.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python scripts/bench/bench_vac.py               # speed, 256² and 1024²
    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python scripts/bench/bench_vac.py --gap 64 16   # + the gap at 64², 16 seeds

Speed: the best of ``--repeats`` runs (wall and CPU seconds; compilation excluded, it is cached) of
:func:`e2e_apps.halftoning.vac.void_and_cluster` at 256² (seeds 0, 1, 2 in turn) and 1024², and of
:func:`~e2e_apps.halftoning.vac.void_and_cluster_numpy` at 256² in the same run, with the ratio and
``/proc/loadavg`` before and after (the machine may be shared). Gap: the ``default_mask`` metric of
``scripts/bench/bench_halftone.py`` (mean Gaussian-1.5 blurred PSNR over its six photos, held-out photos
beside; mean leakage) per seed, fast minus reference: mean, per-seed sd and standard error.
"""
import argparse
import os
import time

import numpy as np

from e2e_apps.halftoning.vac import void_and_cluster, void_and_cluster_numpy


def loadavg():
    try:
        with open("/proc/loadavg") as fh:
            return " ".join(fh.read().split()[:3])
    except OSError:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())


def best(fn, repeats):
    """Best wall and CPU seconds of ``fn(i)`` over ``repeats`` runs."""
    wall = cpu = float("inf")
    for i in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(i)
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu


def speed(repeats, big):
    void_and_cluster(16)  # load the compiled functions
    print(f"load before: {loadavg()} ({os.cpu_count()} CPUs)")
    w, c = best(lambda i: void_and_cluster(256, seed=i % 3), repeats)
    rw, rc = best(lambda i: void_and_cluster_numpy(256, seed=0), 2)
    print(f"compiled V&C 256^2: {w:.4f} s wall, {c:.4f} s CPU (best of {repeats}); numpy reference {rw:.2f} s wall, "
          f"{rc:.2f} s CPU (best of 2): {rw / w:.1f}x wall, {rc / c:.1f}x CPU")
    if big:
        w, c = best(lambda i: void_and_cluster(1024, seed=0), 2)
        print(f"compiled V&C 1024^2: {w:.2f} s wall, {c:.2f} s CPU (best of 2)")
    print(f"load after: {loadavg()}")


def gap(size, seeds):
    from bench_halftone import HELD_OUT, IMAGES, photo_psnr

    from e2e_apps.halftoning.metrics import benchmark_images, mask_metrics

    six, held = benchmark_images(IMAGES), benchmark_images(HELD_OUT)
    rows = []
    for s in range(seeds):
        f, r = void_and_cluster(size, seed=s), void_and_cluster_numpy(size, seed=s)
        rows.append([photo_psnr(f, six) - photo_psnr(r, six), photo_psnr(f, held) - photo_psnr(r, held),
                     mask_metrics(f)["leakage_mean"] - mask_metrics(r)["leakage_mean"]])
    d = np.array(rows)
    for j, name in enumerate(("PSNR six photos (dB)", "PSNR held-out (dB)", "mean leakage")):
        v = d[:, j]
        sd = v.std(ddof=1) if len(v) > 1 else 0.0
        print(f"{size}^2 fast - reference, {name}: {v.mean():+.4f} (per-seed sd {sd:.4f}, s.e. "
              f"{sd / np.sqrt(len(v)):.4f}, min {v.min():+.4f}, max {v.max():+.4f}; seeds 0..{seeds - 1})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--no-1024", action="store_true", help="skip the 1024² timing")
    ap.add_argument("--gap", type=int, nargs=2, metavar=("SIZE", "SEEDS"), help="also the quality gap")
    args = ap.parse_args(argv)
    speed(args.repeats, not args.no_1024)
    if args.gap:
        gap(*args.gap)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
