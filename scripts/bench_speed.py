#!/usr/bin/env python
"""Speed benchmark of applying a learned filter (issue 2, "Speed bar").

In one run, on this machine:
1. ``e2e_apps.sample(10^5)`` against ``scipy.stats.qmc.PoissonDisk(radius).fill_space()`` at the
   same count (radius calibrated so the fill holds about 10^5 points), as a ratio;
2. ``e2e_apps.sample(10^6)`` in a fresh subprocess: wall time and peak RSS;
3. the filter's training time, from its manifest entry.

    python scripts/bench_speed.py [--filter blue-d2] [--json out/bench_speed.json]
"""
import argparse
import json
import math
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
import e2e_apps
t = time.perf_counter()
x = e2e_apps.sample({n}, filter={filt!r}, seed=0)
dt = time.perf_counter() - t
print(dt, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 ** 2, x.shape[0])
"""


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--filter", default="blue-d2")
    p.add_argument("--json", default=str(ROOT / "out" / "bench_speed.json"))
    args = p.parse_args()
    rows = {}

    n = 100_000
    radius = math.sqrt(0.61 / n)  # Bridson fills reach N r² ≈ 0.61 in 2D
    t_pd, pts = timed(lambda: qmc.PoissonDisk(d=2, radius=radius, rng=np.random.default_rng(0)).fill_space())
    e2e_apps.sample(1000, filter=args.filter)  # warm up imports and the filter file
    t_ours, _ = timed(lambda: e2e_apps.sample(len(pts), filter=args.filter, seed=0))
    rows["1e5"] = {"n": len(pts), "poisson_disk_s": round(t_pd, 2), "ours_s": round(t_ours, 2),
                   "speedup": round(t_pd / t_ours, 1)}

    out = subprocess.run([sys.executable, "-c", CHILD.format(root=str(ROOT), n=1_000_000, filt=args.filter)],
                         capture_output=True, text=True, check=True).stdout.split()
    rows["1e6"] = {"n": int(out[2]), "ours_s": round(float(out[0]), 1), "peak_rss_gb": round(float(out[1]), 2)}

    entry = next((e for e in manifest()["filters"] if e["id"].startswith(args.filter + ".v") or e["id"] == args.filter), None)
    rows["training"] = {"seconds": entry["training"]["seconds"] if entry else None,
                        "steps": entry["training"]["steps"] if entry else None}

    print(f"{'case':<34}{'ours':>10}{'alternative':>14}{'ratio':>10}")
    r = rows["1e5"]
    print(f"{'sample ' + str(r['n']) + ' pts vs PoissonDisk':<34}{r['ours_s']:>9.2f}s{r['poisson_disk_s']:>13.2f}s{r['speedup']:>9.1f}x")
    r = rows["1e6"]
    print(f"{'sample 10^6 pts (time, peak RSS)':<34}{r['ours_s']:>9.1f}s{r['peak_rss_gb']:>12.2f}GB")
    t = rows["training"]
    print(f"{'training ' + args.filter:<34}{(t['seconds'] or float('nan')) / 60:>8.1f}min  ({t['steps']} steps)")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")


if __name__ == "__main__":
    main()
