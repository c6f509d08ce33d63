#!/usr/bin/env python
"""Where the learned mask's quality comes from: its start, its filter and its seams, side by side.

    python scripts/bench_mask_ablation.py                    # 256² masks, seeds 0, 1, 2
    python scripts/bench_mask_ablation.py --seeds 4 --out docs/halftone

One run builds, for every seed, the masks below at ``--size`` and scores them with the measures of
``scripts/bench_halftone.py`` (blurred-halftone PSNR and SSIM over its six images, mean and worst
low-frequency leakage, spectral peak), then prints their means over the seeds:

- ``V&C``: void-and-cluster (σ = 1.5) at the full size, the benchmark's reference;
- ``V&C tile, tiled``: one void-and-cluster tile of the learned start's block size, repeated. No
  seams, but a repeated spectrum: the best a start of such tiles could do if seams cost nothing;
- ``filter on the tiled tile``: the learned filter applied to that seamless tiling — what the
  filter does where nothing needs repair;
- ``start``: the learned mask's start (:func:`e2e_apps.halftoning.masks.void_and_cluster_tiles`);
- ``filter everywhere``: the learned filter applied to the start, its output kept everywhere (the
  use of ``bluemask-d3.v5``);
- ``learned``: the shipped learned mask (its output kept near the seams only).

Times are of each row's own step (the filter rows exclude the mask they start from). Writes ``OUT/bench_mask_ablation.json``.
"""
import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from bench_halftone import IMAGES, table  # noqa: E402
from e2e_apps.io.outputs import atomic_write  # noqa: E402
from e2e_apps.core.grid import refine  # noqa: E402
from e2e_apps.halftoning import halftone  # noqa: E402
from e2e_apps.halftoning.learned import make_learned, mask_settings, shipped_filter, start_values  # noqa: E402
from e2e_apps.halftoning.masks import rank_normalise, void_and_cluster  # noqa: E402
from e2e_apps.halftoning.metrics import benchmark_images, blurred_psnr_ssim, mask_metrics  # noqa: E402


def masks(filt, entry, size, seed):
    """``{name: (mask, seconds)}`` for one seed (see the module docstring)."""
    tile = int(entry["grid"].get("init_tile", 64))
    reps = -(-size // tile)
    out = {}

    def timed(name, fn):
        t0 = time.perf_counter()
        out[name] = (fn(), time.perf_counter() - t0)

    timed("V&C", lambda: void_and_cluster(size, seed))
    timed("V&C tile, tiled", lambda: np.tile(void_and_cluster(tile, seed), (reps, reps))[:size, :size])
    tiled = out["V&C tile, tiled"][0]
    timed("filter on the tiled tile", lambda: rank_normalise(refine(filt, tiled, *mask_settings(entry))))
    timed("start", lambda: start_values(entry, (size, size), seed))
    start = out["start"][0]
    timed("filter everywhere", lambda: rank_normalise(refine(filt, start, *mask_settings(entry))))
    timed("learned", lambda: make_learned(filt, entry, (size, size), seed))
    return out


def score(mask, images):
    quality = [blurred_psnr_ssim(halftone(img, mask=mask, linear=False), img) for img in images.values()]
    d = mask_metrics(mask)
    return {"psnr": float(np.mean([q[0] for q in quality])), "ssim": float(np.mean([q[1] for q in quality])),
            "leakage_mean": d["leakage_mean"], "leakage_worst": d["leakage_worst"], "peak": d["peak"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=256, help="mask side (pixels)")
    ap.add_argument("--seeds", type=int, default=3, help="seeds 0 .. N-1; means are reported")
    ap.add_argument("--out", default=os.path.join("build", "bench_halftone"), help="folder for the JSON")
    args = ap.parse_args(argv)
    if args.size < 16 or args.seeds < 1:
        ap.error("--size must be >= 16 and --seeds >= 1")
    try:
        filt, entry = shipped_filter()
    except NotImplementedError as exc:
        print(f"bench_mask_ablation: {exc}", file=sys.stderr)
        return 1
    images = benchmark_images(IMAGES)
    runs = {}
    for seed in range(args.seeds):
        for name, (m, seconds) in masks(filt, entry, args.size, seed).items():
            runs.setdefault(name, []).append({**score(m, images), "seconds": seconds})
        print(f"seed {seed} done", file=sys.stderr, flush=True)
    keys = ("psnr", "ssim", "leakage_mean", "leakage_worst", "peak", "seconds")
    means = {name: {k: float(np.mean([r[k] for r in rs])) for k in keys} for name, rs in runs.items()}
    print(f"Learned mask ablation ({entry['id']}, {args.size}x{args.size}, mean over seeds 0..{args.seeds - 1}; "
          f"PSNR/SSIM of blurred halftones of {len(images)} images)")
    f3 = lambda v: f"{v:.3f}"  # noqa: E731
    table([[name] + [d[k] for k in keys] for name, d in means.items()],
          ["mask", "PSNR (dB)", "SSIM", "leak mean", "leak worst", "peak", "seconds (own step)"],
          [str, lambda v: f"{v:.2f}", lambda v: f"{v:.4f}", f3, f3, lambda v: f"{v:.2f}", lambda v: f"{v:.2f}"])
    ref = means["V&C"]["psnr"]
    print("PSNR against V&C: " + ", ".join(f"{n} {d['psnr'] - ref:+.2f} dB" for n, d in means.items() if n != "V&C"))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "bench_mask_ablation.json"
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(
        {"filter": entry["id"], "size": args.size, "seeds": args.seeds, "mean": means, "runs": runs}, indent=1)))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
