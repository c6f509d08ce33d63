#!/usr/bin/env python
"""Benchmark of applying a free point filter on one thread: the torch path vs the compiled one.

For ``blue-d2`` at 10^5 and 10^6 points (its own ``stratified`` initialisation, seed 0), each case
in a fresh subprocess with ``OMP_NUM_THREADS=1`` and ``numba.set_num_threads(1)``:

* ``pairs``: one neighbour search at the Verlet radius ``reach (1 + SKIN)`` forward uses —
  ``neighbours.pairs_within`` (cKDTree) vs ``cells.pairs_within_cells``;
* ``apply``: the whole filter — the torch path (spatial sort, ``Filter.forward`` in float32 under
  ``no_grad``, as ``Filter.apply`` did) vs ``fastpath.apply_fast`` (float64), and their largest
  toroidal difference from each other.

Times are wall and CPU seconds of the timed call (compiled code is loaded by a warm-up call on 2000
points first); RSS is the child's peak resident set, imports included (``import`` row: the
baseline of the imports and the input points alone).

    python scripts/bench/bench_apply.py [--sizes 100000 1000000] [--json out.json]
"""
import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
import numba, numpy as np, torch
numba.set_num_threads(1)
torch.set_num_threads(1)
import e2e_apps
from e2e_apps.core.cells import pairs_within_cells
from e2e_apps.core.fastpath import apply_fast
from e2e_apps.training.filter import SKIN, Filter
from e2e_apps.core.neighbours import pairs_within
from e2e_apps.core.points import initial_points

def torch_apply(filt, x):
    # the torch path: coarse spatial sort, forward in float32 without gradients, back to input order
    c = np.floor(np.clip(x, 0, 1 - 1e-12) * 64).astype(np.int64)
    order = np.argsort(c[:, 0] * 64 + c[:, 1], kind="stable")
    module = Filter.from_record(filt.to_record()).float()
    module.global_steps = 0
    with torch.no_grad():
        out = module(torch.as_tensor(x[order], dtype=torch.float32)[None])[0].double().numpy()
    res = np.empty_like(out)
    res[order] = out - np.floor(out)
    return np.where(res >= 1.0, 0.0, res)

case, n = {case!r}, {n}
filt = e2e_apps.load_filter("blue-d2")
x = initial_points(n, 2, filt.init, seed=0)
radius, scale = float(filt.reach[0]) * (1 + SKIN), np.full(2, n ** 0.5)
calls = dict(
    pairs_old=lambda: pairs_within(x, radius, scale),
    pairs_new=lambda: pairs_within_cells(x, radius, scale),
    apply_old=lambda: torch_apply(filt, x),
    apply_new=lambda: apply_fast(filt, x),
    imports=lambda: None,
)
warm = initial_points(2000, 2, filt.init, seed=1)
if case == "apply_new":
    apply_fast(filt, warm)
if case == "pairs_new":
    pairs_within_cells(warm, radius, np.full(2, 2000 ** 0.5))
t, c = time.perf_counter(), time.process_time()
out = calls[case]()
wall, cpu = time.perf_counter() - t, time.process_time() - c
info = dict(wall=wall, cpu=cpu, rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
if case.startswith("pairs"):
    info["pairs"] = int(len(out[0]))
if case == "apply_new" and n <= 200000:  # agreement with the torch path (float32 there)
    d = out - torch_apply(filt, x)
    info["max_diff"] = float(np.abs(d - np.round(d)).max())
print(json.dumps(info))
"""


def run(case, n):
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", CHILD.format(case=case, n=n)], env=env,
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000])
    ap.add_argument("--json", type=Path, help="also write the results here")
    args = ap.parse_args()
    rows = {}
    print(f"{'case':<8}{'N':>9} | {'old wall':>9}{'old cpu':>9}{'old RSS':>9} | {'new wall':>9}{'new cpu':>9}"
          f"{'new RSS':>9} | {'cpu ratio':>9}")
    for n in args.sizes:
        base = run("imports", n)
        print(f"{'import':<8}{n:>9} | {'':>27} | {'':>27} | (RSS {base['rss_mb']:.0f} MB)")
        for what in ("pairs", "apply"):
            old, new = run(what + "_old", n), run(what + "_new", n)
            rows[f"{what}-{n}"] = dict(old=old, new=new, imports_rss_mb=base["rss_mb"])
            extra = f"  max diff {new['max_diff']:.1e}" if "max_diff" in new else ""
            print(f"{what:<8}{n:>9} | {old['wall']:>8.2f}s{old['cpu']:>8.2f}s{old['rss_mb']:>6.0f} MB | "
                  f"{new['wall']:>8.2f}s{new['cpu']:>8.2f}s{new['rss_mb']:>6.0f} MB | "
                  f"{old['cpu'] / new['cpu']:>8.1f}x{extra}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
