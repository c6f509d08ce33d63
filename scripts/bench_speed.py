#!/usr/bin/env python
"""Speed benchmark of applying a learned filter, side by side in one run.

1. ``e2e_apps.sample(10^5)`` against ``scipy.stats.qmc.PoissonDisk(radius).fill_space()`` at the
   same count (radius calibrated so the fill holds about 10^5 points), as a ratio;
2. ``e2e_apps.sample(10^6)`` and ``(10^7)`` in fresh subprocesses: wall time, peak RSS, and the
   part spent in the global stage (timed on its own on the filter's local output);
3. the filter's training time, from its manifest entry.

Every case runs on one thread (``OMP_NUM_THREADS=1``, numba and torch set to 1); the compiled
kernels are warmed up first (numba caches them on disk). Run it on a quiet machine.

    python scripts/bench_speed.py [--filter blue-d2] [--no-10m] [--json out/bench_speed.json]
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import qmc

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import e2e_apps  # noqa: E402
from e2e_apps.core.files import manifest  # noqa: E402

CHILD = """
import resource, sys, time
sys.path.insert(0, {root!r})
import numba, torch
numba.set_num_threads(1); torch.set_num_threads(1)
import e2e_apps
from e2e_apps.core.apply import apply_filter
from e2e_apps.core.points import initial_points
from e2e_apps.core.spectral import descend
filt = e2e_apps.load_filter({filt!r})
e2e_apps.sample(4096, filter=filt)  # warm: load the cached kernels
t = time.perf_counter()
x = e2e_apps.sample({n}, filter=filt, seed=0)
total = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 ** 2
stage = 0.0
if filt.global_steps:
    local = apply_filter(filt.part(0, filt.global_at), initial_points({n}, filt.dim, filt.init, seed=0))
    t = time.perf_counter()  # the stage exactly as apply_filter runs it
    descend(local, filt.stage_modes({n}), filt.global_steps, filt.global_step_size)
    stage = time.perf_counter() - t
print(total, rss, x.shape[0], stage)
"""


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def child(n, filt):
    env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD.format(root=str(ROOT), n=n, filt=filt)], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    return {"n": int(out[2]), "ours_s": round(float(out[0]), 2), "peak_rss_gb": round(float(out[1]), 2),
            "global_stage_s": round(float(out[3]), 2)}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--filter", default="blue-d2")
    p.add_argument("--no-10m", action="store_true", help="skip the 10^7-point case (about 1.5 minutes)")
    p.add_argument("--json", default=str(ROOT / "out" / "bench_speed.json"))
    args = p.parse_args()
    import numba
    import torch

    numba.set_num_threads(1)
    torch.set_num_threads(1)
    rows = {"load": os.getloadavg()[0]}

    n = 100_000
    radius = math.sqrt(0.61 / n)  # Bridson fills reach N r² ≈ 0.61 in 2D
    e2e_apps.sample(1000, filter=args.filter)  # warm up imports, the filter file and the kernels
    t_pd, pts = timed(lambda: qmc.PoissonDisk(d=2, radius=radius, rng=np.random.default_rng(0)).fill_space())
    t_ours, _ = timed(lambda: e2e_apps.sample(len(pts), filter=args.filter, seed=0))
    rows["1e5"] = {"n": len(pts), "poisson_disk_s": round(t_pd, 2), "ours_s": round(t_ours, 3),
                   "speedup": round(t_pd / t_ours, 1)}
    rows["1e6"] = child(1_000_000, args.filter)
    if not args.no_10m:
        rows["1e7"] = child(10_000_000, args.filter)
    entry = max((e for e in manifest()["filters"] if e["id"].rsplit(".v", 1)[0] == args.filter or e["id"] == args.filter),
                key=lambda e: int(e["id"].rsplit(".v", 1)[1]), default=None)
    rows["filter"] = entry["id"] if entry else args.filter
    trained = entry
    while trained and trained["training"].get("weights_from"):  # a stage added to another filter's weights
        trained = next(e for e in manifest()["filters"] if e["id"] == trained["training"]["weights_from"])
    rows["training"] = {"seconds": trained["training"]["seconds"] if trained else None,
                        "steps": trained["training"]["steps"] if trained else None,
                        "trained_as": trained["id"] if trained else None}

    print(f"{rows['filter']}, one thread, load {rows['load']:.2f}")
    print(f"{'case':<36}{'ours':>10}{'alternative':>14}{'ratio':>10}")
    r = rows["1e5"]
    print(f"{'sample ' + str(r['n']) + ' pts vs PoissonDisk':<36}{r['ours_s']:>9.2f}s{r['poisson_disk_s']:>13.2f}s"
          f"{r['speedup']:>9.1f}x")
    for key in ("1e6", "1e7"):
        if key in rows:
            r = rows[key]
            print(f"{'sample ' + key + ' pts (time, peak RSS)':<36}{r['ours_s']:>9.1f}s{r['peak_rss_gb']:>12.2f}GB"
                  f"   global stage {r['global_stage_s']:.1f} s of it")
    t = rows["training"]
    print(f"{'training ' + str(t['trained_as']):<36}{(t['seconds'] or float('nan')) / 60:>8.1f}min  ({t['steps']} steps)")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
