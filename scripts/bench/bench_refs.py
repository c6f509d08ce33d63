#!/usr/bin/env python
"""Application timings of this tree against a former revision, side by side in one run.

Each revision runs in its own child process (``PYTHONPATH`` = the tree; the former one exported
with ``git archive``), one thread (``OMP_NUM_THREADS=1``, numba 1 thread). A child loads the
compiled kernels with a warm-up call, then times each workload ``--repeat`` times (the minimum
counts); the children alternate (ours, theirs, ours, …), so load drifts hit both. Workloads:

- ``halftone``: ``e2e_apps.halftone`` of a 4096² grey ramp (ordered, the default mask);
- ``palette``: the pico8 palette halftone of a 2048² colour image;
- ``vac``: ``void_and_cluster`` 512² (seed 1: not the shipped mask);
- ``learned mask``: the learned dither mask 256²;
- ``place``: ``place(200000, noise="pink")`` in the unit square;
- ``sample 1e6``: ``e2e_apps.sample(10**6, filter="blue-d2.v2")`` (one filter in both trees: the
  short id moves with new versions, whose speed their own benchmarks judge).

Prints the table with the ratio ours/theirs (bar: within 10 %, ratio <= 1.10).

    python scripts/bench/bench_refs.py --baseline fd141cb [--repeat 3] [--json out.json]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BAR = 1.10

CHILD = r"""
import json, sys, time
import numpy as np
import e2e_apps
from e2e_apps.halftoning.vac import void_and_cluster

ramp = np.tile(np.linspace(0, 1, 4096), (4096, 1))
rng = np.random.default_rng(0)
small = ramp[::2, ::2]
colour = np.clip(np.stack([small, small.T, 1 - small], -1) + 0.05 * rng.random((2048, 2048, 3)), 0, 1)
work = {
    "halftone": lambda: e2e_apps.halftone(ramp),
    "palette": lambda: e2e_apps.halftone(colour, palette="pico8"),
    "vac": lambda: void_and_cluster(512, seed=1),
    "learned mask": lambda: e2e_apps.dither_mask(256, method="learned", seed=3),
    "place": lambda: e2e_apps.place(200000, noise="pink"),
    "sample 1e6": lambda: e2e_apps.sample(10**6, filter="blue-d2.v2"),
}
e2e_apps.sample(2000); e2e_apps.halftone(ramp[:64, :64]); e2e_apps.halftone(colour[:64, :64], palette="pico8")
void_and_cluster(16, seed=1); e2e_apps.dither_mask(32, method="learned"); e2e_apps.place(200, noise="pink")
out = {}
for name, fn in work.items():
    t = time.perf_counter(); fn(); out[name] = time.perf_counter() - t
print(json.dumps(out))
"""


def child(tree):
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1",
           "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    res = subprocess.run([sys.executable, "-c", CHILD], cwd=tree, env=env, capture_output=True, text=True)
    if res.returncode:
        sys.exit(f"{tree}: {res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, metavar="REV", help="the former revision, e.g. fd141cb")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_refs_") as tmp:
        theirs = Path(tmp)
        archive = subprocess.run(["git", "archive", args.baseline], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(theirs)], input=archive, check=True)
        best = {"ours": {}, "theirs": {}}
        for k in range(args.repeat):
            for side, tree in (("ours", ROOT), ("theirs", theirs)):
                print(f"run {k + 1}/{args.repeat}: {side}", file=sys.stderr)
                for name, t in child(tree).items():
                    best[side][name] = min(t, best[side].get(name, float("inf")))
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout
    print(f"| workload | {head.strip()} (s) | {args.baseline} (s) | ratio | bar ≤ {BAR:.2f} |")
    print("|---|---:|---:|---:|:---:|")
    for name, ours in best["ours"].items():
        ratio = ours / best["theirs"][name]
        print(f"| {name} | {ours:.3f} | {best['theirs'][name]:.3f} | {ratio:.3f} | {'✓' if ratio <= BAR else '✗'} |")
    if args.json:
        args.json.write_text(json.dumps({"baseline": args.baseline, "head": head.strip(), **best}, indent=1) + "\n")


if __name__ == "__main__":
    main()
