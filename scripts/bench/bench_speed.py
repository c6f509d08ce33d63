#!/usr/bin/env python
"""Speed benchmark of sampling with a learned filter on one thread, side by side in one run.

1. ``e2e_apps.sample(~10^5)`` against ``scipy.stats.qmc.PoissonDisk(radius).fill_space()`` at the
   same count (radius calibrated so the fill holds about 10^5 points), as a ratio;
2. ``e2e_apps.sample(n)`` for n = 10^5, 10^6, 10^7, each in a fresh subprocess: wall and CPU
   seconds, peak RSS of that call (taken before anything else runs in the child), then the same
   work split into its phases, each timed on its own: ``init`` (the initial points), ``local``
   (the compiled local iterations, :func:`~e2e_apps.core.fastpath.apply_fast`) and ``stage`` (the
   global stage, :func:`~e2e_apps.core.spectral.descend`, exactly as ``apply_filter`` runs it, with
   its repair :func:`~e2e_apps.core.spectral.separate` where the filter has one);
3. with ``--baseline REV`` the same children also run a former revision of the package (exported
   with ``git archive`` into a temporary folder), so before and after come from one run;
4. the filter's training time, from its manifest entry.

Every case runs on one thread (``OMP_NUM_THREADS=1``, numba and torch set to 1); the compiled
kernels are loaded by a warm-up call first (numba caches them on disk; a fresh baseline tree
compiles once, outside the timings). Bars: 10^6 points in <= 6 s with peak RSS <= 1.5 GB,
10^7 in <= 90 s and <= 12 GB, 10^5 >= 60x faster than PoissonDisk. Run it on a quiet machine:

    python scripts/bench/bench_speed.py [--filter blue-d2] [--no-10m] [--baseline 41a3719]
                                        [--json docs/bench_speed.json]
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import docpages  # scripts/bench/docpages.py: rewrites the docs tables from this benchmark's JSON
from scipy.stats import qmc

ROOT = Path(__file__).resolve().parents[2]
BARS = {"1e6": (6.0, 1.5), "1e7": (90.0, 12.0)}  # seconds, GB
SPEEDUP_BAR = 60.0

CHILD = """
import json, resource, sys, time
import numba, torch
numba.set_num_threads(1); torch.set_num_threads(1)
import e2e_apps
from e2e_apps.core.fastpath import apply_fast
from e2e_apps.core.points import initial_points
from e2e_apps.core.spectral import descend
filt = e2e_apps.load_filter({filt!r})
e2e_apps.sample(4096, filter=filt)  # warm: load the cached kernels

def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, round(time.perf_counter() - w, 3), round(time.process_time() - c, 3)

x, wall, cpu = timed(lambda: e2e_apps.sample({n}, filter=filt, seed=0))
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 ** 2
del x
row = dict(n={n}, wall_s=wall, cpu_s=cpu, peak_rss_gb=round(rss, 2))
x0, row["init_wall_s"], row["init_cpu_s"] = timed(lambda: initial_points({n}, filt.dim, filt.init, seed=0))
first, last = filt.part(0, filt.global_at), filt.part(filt.global_at, filt.iterations)
x1, row["local_wall_s"], row["local_cpu_s"] = timed(lambda: apply_fast(first, x0))
x2, row["stage_wall_s"], row["stage_cpu_s"] = timed(
    lambda: descend(x1, filt.stage_modes({n}), filt.global_steps, filt.global_step_size) if filt.global_steps else x1)
if getattr(filt, "global_separation", 0):  # the stage's repair (blue-d2.v3 on), counted in the stage
    from e2e_apps.core.spectral import separate
    x2, w2, c2 = timed(lambda: separate(x2, filt.global_separation * {n} ** (-1.0 / filt.dim)))
    row["stage_wall_s"], row["stage_cpu_s"] = round(row["stage_wall_s"] + w2, 3), round(row["stage_cpu_s"] + c2, 3)
if last.iterations:
    _, w2, c2 = timed(lambda: apply_fast(last, x2))
    row["local_wall_s"], row["local_cpu_s"] = round(row["local_wall_s"] + w2, 3), round(row["local_cpu_s"] + c2, 3)
print(json.dumps(row))
"""


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def child(n, filt, root):
    """Time ``n`` points of ``filt`` in a fresh process that imports the package of the tree ``root``
    (it runs in ``root``: ``python -c`` puts its working directory first on its path)."""
    env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", CHILD.format(n=n, filt=filt)], env=env, cwd=root,
                         capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(f"bench_speed: the {n}-point child failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def export(rev, folder):
    """``git archive`` of ``rev``'s package and filters into ``folder``."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "e2e_apps", "filters"], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--filter", default="blue-d2")
    p.add_argument("--no-10m", action="store_true", help="skip the 10^7-point case (about a minute)")
    p.add_argument("--no-poisson", action="store_true", help="skip PoissonDisk (about 4 minutes; no speedup row)")
    p.add_argument("--baseline", metavar="REV", help="also time this git revision (e.g. 41a3719) in the same run")
    p.add_argument("--json", default=str(ROOT / "docs" / "bench_speed.json"))
    args = p.parse_args()
    import numba
    import torch

    import e2e_apps
    from e2e_apps.names import find_filter, manifest

    numba.set_num_threads(1)
    torch.set_num_threads(1)
    rows = {"load_before": round(os.getloadavg()[0], 2), "cpu_count": os.cpu_count()}

    n = 100_000
    radius = math.sqrt(0.61 / n)  # Bridson fills reach N r² ≈ 0.61 in 2D
    e2e_apps.sample(1000, filter=args.filter)  # warm up imports, the filter file and the kernels
    if not args.no_poisson:
        pts, t_pd, c_pd = timed(lambda: qmc.PoissonDisk(d=2, radius=radius, rng=np.random.default_rng(0)).fill_space())
        _, t_ours, c_ours = timed(lambda: e2e_apps.sample(len(pts), filter=args.filter, seed=0))
        rows["poisson_disk"] = {"n": len(pts), "poisson_disk_s": round(t_pd, 2), "poisson_disk_cpu_s": round(c_pd, 2),
                                "ours_s": round(t_ours, 3), "ours_cpu_s": round(c_ours, 3),
                                "speedup": round(t_pd / t_ours, 1)}
    sizes = [("1e5", 100_000), ("1e6", 1_000_000)] + ([] if args.no_10m else [("1e7", 10_000_000)])
    trees = [("ours", ROOT)]
    with tempfile.TemporaryDirectory() as tmp:
        if args.baseline:
            trees.append((args.baseline, export(args.baseline, Path(tmp))))
            child(4096, args.filter, trees[-1][1])  # compile the baseline's kernels outside the timings
        for key, size in sizes:
            for name, root in trees:
                rows.setdefault(name if name == "ours" else "baseline", {})[key] = child(size, args.filter, root)
    if args.baseline:
        rows["baseline"]["revision"] = args.baseline
    rows["load_after"] = round(os.getloadavg()[0], 2)
    entry = find_filter(args.filter)
    rows["filter"] = entry["id"] if entry else args.filter
    trained = entry
    while trained and trained["training"].get("weights_from"):  # a stage added to another filter's weights
        trained = next(e for e in manifest()["filters"] if e["id"] == trained["training"]["weights_from"])
    rows["training"] = {"seconds": trained["training"]["seconds"] if trained else None,
                        "steps": trained["training"]["steps"] if trained else None,
                        "trained_as": trained["id"] if trained else None}

    print(f"{rows['filter']}, one thread, load {rows['load_before']:.2f} -> {rows['load_after']:.2f} "
          f"({rows['cpu_count']} CPUs)")
    if "poisson_disk" in rows:
        r = rows["poisson_disk"]
        ok = r["speedup"] >= SPEEDUP_BAR
        print(f"sample {r['n']} pts: {r['ours_s']:.2f} s vs PoissonDisk.fill_space {r['poisson_disk_s']:.1f} s: "
              f"{r['speedup']:.0f}x (bar >= {SPEEDUP_BAR:.0f}x: {'pass' if ok else 'FAIL'})")
    head = (f"{'tree':<10}{'n':>6}{'wall s':>9}{'CPU s':>8}{'RSS GB':>8}{'init':>7}{'local':>7}{'stage':>7}"
            f"  (phases: CPU s)  bar")
    print(head)
    for name in [t[0] for t in trees]:
        for key, _ in sizes:
            c = rows["ours" if name == "ours" else "baseline"][key]
            bar = ""
            if key in BARS and name == "ours":
                t_bar, m_bar = BARS[key]
                met = c["wall_s"] <= t_bar and c["peak_rss_gb"] <= m_bar
                bar = f"<= {t_bar:.0f} s, {m_bar:g} GB: " + ("pass" if met else "FAIL")
            print(f"{name:<10}{key:>6}{c['wall_s']:>9.2f}{c['cpu_s']:>8.2f}{c['peak_rss_gb']:>8.2f}"
                  f"{c['init_cpu_s']:>7.2f}{c['local_cpu_s']:>7.2f}{c['stage_cpu_s']:>7.2f}  {bar}")
    if args.baseline:
        for key, _ in sizes:
            print(f"{key}: ours / {args.baseline} = {rows['ours'][key]['cpu_s'] / rows['baseline'][key]['cpu_s']:.2f} "
                  f"(CPU s)")
    t = rows["training"]
    print(f"training {t['trained_as']}: {(t['seconds'] or float('nan')) / 60:.1f} min ({t['steps']} steps)")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    docpages.after_benchmark(args.json)


if __name__ == "__main__":
    main()
