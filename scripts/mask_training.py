#!/usr/bin/env python
"""Training of the learned dither mask filter ``bluemask-d3`` on the viewer's error in closed form:
the ``mask`` kind of ``scripts/recipes.toml``.

    python scripts/train.py bluemask-d3               # the recipe: train, evaluate, write filters/bluemask-d3.v7.npz
    python scripts/mask_training.py --steps 20 --out build/mask_try --no-manifest   # a quick try

The mask is a gridded 3-D pattern (pixel centres fixed, one value per pixel). The filter is the
core's gridded stencil (:func:`e2e_apps.training.grid.filter_grid`, a ``Filter(3, fixed=(0, 1),
unit=True)`` with the value-adaptive slabs of :mod:`e2e_apps.halftoning.gridded` and re-ranking
between iterations), applied to a randomised Bayer start (no void-and-cluster anywhere). The loss
is the exact mean over all grey levels of the squared error of the blurred halftone
(:mod:`e2e_apps.halftoning.viewer`): ``E = (C − ½ Σ A(i − j)|r_i − r_j|)/N`` on the re-ranked
output ``r`` (straight-through), ``A = g ⋆ g`` for the blur ``g`` (default ``gaussian:1.5``).
Adam, exponential learning-rate decay, fresh starts every step, a fixed seed. With ``--passes P``
the batch also holds starts already refined 1..P-1 times by the current filter, and the mask is made
with P passes. The file stores the mask settings (slabs, passes, re-ranking); the manifest entry
says how it was trained and how well it does on held-out seeds (flat-grey PSNR of the blurred
halftones against void-and-cluster at 64², 256² and 1024²).
"""
import argparse
import copy
import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from e2e_apps import __version__
from e2e_apps.core import grid
from e2e_apps.core.files import save_filter, sha256
from e2e_apps.halftoning import gridded, viewer
from e2e_apps.halftoning.learned import make_learned
from e2e_apps.halftoning.vac import void_and_cluster
from e2e_apps.names import filters_dir
from e2e_apps.training import grid as tgrid
from e2e_apps.training.filter import Filter

FILTER_ID = "bluemask-d3.v7"


@dataclass
class MaskConfig:
    tile: int = 64
    batch: int = 4
    iterations: int = 6
    reach: float = 2.0
    slabs: list = field(default_factory=lambda: [2.0, 16.0, 2.0])  # b_min, b_max, factor
    rbfs: int = 32
    width: float = 0.3
    steps: int = 100
    lr: float = 1e-3
    lr_final: float = 2e-4
    passes: int = 2
    blur: str = "gaussian:1.5"
    seed: int = 0

    @property
    def bands(self):
        return gridded.slab_bands(*self.slabs)

    def settings(self):
        return {"bands": list(self.bands), "passes": self.passes, "rerank": True, "start": "randomised-bayer",
                "blur": self.blur}


def viewer_loss(z, window):
    """The closed-form viewer's error ``E`` of value images ``z`` ``(B, H, W)``, averaged over the
    batch, on their exact uniform levels (straight-through: the gradient is ``A``'s sign sum)."""
    bsz, h, w = z.shape
    n = h * w
    r = tgrid._ranked(z.reshape(-1), bsz).reshape(bsz, h, w)
    oy, ox, a = window
    total = 0.0
    for dy, dx, wt in zip(oy, ox, a):
        if (dy, dx) < (0, 0):  # (o, -o) give the same sum: count one of each pair twice
            continue
        factor = 1.0 if (dy, dx) == (0, 0) else 2.0
        total = total + factor * wt * (r - torch.roll(r, (int(dy), int(dx)), (1, 2))).abs().sum((1, 2))
    c = (n + 1) / 2 - (n + 1) * (2 * n + 1) / (6 * n)
    return ((c - 0.5 * total) / n).mean()


def make_batch(cfg, step, filt):
    """Fresh randomised Bayer starts seeded by ``(seed, step, i)``; tile ``i`` refined ``i % passes``
    times by the current filter (no gradient), so the filter learns to improve its own output."""
    frozen = copy.deepcopy(filt).double() if cfg.passes > 1 else None
    tiles = []
    for i in range(cfg.batch):
        seed = int(np.random.SeedSequence([cfg.seed, step, i]).generate_state(1)[0])
        v = gridded.randomised_bayer((cfg.tile, cfg.tile), seed)
        if frozen is not None and i % cfg.passes:
            v = gridded.rank_levels(grid.refine(frozen, v, cfg.bands, i % cfg.passes, True,
                                                band_of=gridded.band_of(cfg.bands)))
        tiles.append(v)
    return torch.as_tensor(np.stack(tiles), dtype=torch.float32)


def train(cfg, progress=True, log=None):
    torch.manual_seed(cfg.seed)
    filt = Filter(3, cfg.iterations, cfg.rbfs, cfg.reach, cfg.width, "rbf", fixed=(0, 1), init="randomised-bayer",
                  unit=True).float()
    opt = torch.optim.Adam(filt.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, (cfg.lr_final / cfg.lr) ** (1.0 / cfg.steps))
    window = viewer.viewer_window(cfg.blur, (cfg.tile, cfg.tile))
    keep = window[2] > 1e-4 * window[2].max()
    window = tuple(x[keep] for x in window)
    t0 = time.perf_counter()
    logf = open(log, "a", buffering=1) if log else None
    bar = tqdm(range(cfg.steps), disable=not progress, desc="train mask", unit="step")
    start_loss = None
    for step in bar:
        v0 = make_batch(cfg, step, filt)
        z = tgrid.filter_grid(filt, v0, cfg.bands, rerank=True, band_of=gridded.band_of(cfg.bands))
        loss = viewer_loss(z, window)
        if not torch.isfinite(loss):
            raise SystemExit(f"training diverged at step {step}; lower --lr (now {cfg.lr})")
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        psnr = 10 * np.log10(1 / loss.item())
        start_loss = psnr if start_loss is None else start_loss
        bar.set_postfix(psnr=f"{psnr:.2f}")
        if logf:
            logf.write(json.dumps({"step": step, "loss": loss.item(), "psnr_db": psnr}) + "\n")
    if logf:
        logf.close()
    out = filt.exact_copy()
    out.settings = cfg.settings()
    return out, {"seconds": round(time.perf_counter() - t0, 1), "final_batch_psnr_db": round(psnr, 3)}


def evaluate(filt, sizes=(64, 256, 1024), seeds=(1000, 1001, 1002), blur="gaussian:1.5"):
    """Flat-grey PSNR (dB, :func:`viewer_psnr`) of learned masks on held-out seeds, beside
    void-and-cluster (sigma 1.5) and the randomised Bayer start of the same seeds; times."""
    out = {}
    for size in sizes:
        rows = {"learned": [], "void-and-cluster": [], "randomised-bayer": [], "seconds": []}
        for s in seeds[: 1 if size >= 1024 else len(seeds)]:
            t0 = time.perf_counter()
            m = make_learned(filt, (size, size), s)
            rows["seconds"].append(time.perf_counter() - t0)
            rows["learned"].append(viewer.viewer_psnr(m, blur))
            rows["void-and-cluster"].append(viewer.viewer_psnr(void_and_cluster(size, seed=s), blur))
            rows["randomised-bayer"].append(viewer.viewer_psnr(gridded.randomised_bayer((size, size), s), blur))
        out[str(size)] = {k: {"mean": round(float(np.mean(v)), 3), "spread": round(float(np.ptp(v)), 3)}
                          for k, v in rows.items()}
        out[str(size)]["learned_minus_vac_db"] = round(out[str(size)]["learned"]["mean"]
                                                        - out[str(size)]["void-and-cluster"]["mean"], 3)
    return out


def write_manifest(entry):
    path = filters_dir() / "manifest.json"
    data = json.loads(path.read_text())
    data["filters"] = [e for e in data["filters"] if not e["id"].startswith("bluemask-d3.")] + [entry]
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    d = MaskConfig()
    for k, v in asdict(d).items():
        if isinstance(v, list):
            ap.add_argument(f"--{k}", type=float, nargs=len(v), default=v)
        else:
            ap.add_argument(f"--{k}", type=type(v), default=v)
    ap.add_argument("--out", default=str(filters_dir()), help="folder for the filter file")
    ap.add_argument("--no-manifest", action="store_true", help="do not touch filters/manifest.json")
    ap.add_argument("--log", default=None, help="JSON-lines loss log")
    ap.add_argument("-q", "--quiet", action="store_true")
    args = ap.parse_args(argv)
    cfg = MaskConfig(**{k: getattr(args, k) for k in asdict(d)})
    filt, report = train(cfg, progress=not args.quiet, log=args.log)
    ev = evaluate(filt, blur=cfg.blur)
    print(json.dumps({"training": report, "evaluation": ev}, indent=1))
    path = Path(args.out) / f"{FILTER_ID}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    digest = save_filter(filt, path, settings=cfg.settings())
    print(f"wrote {path} (sha256 {digest[:12]})")
    if not args.no_manifest:
        entry = {"id": FILTER_ID, "file": path.name, "sha256": sha256(path), **filt.config(),
                 "program": f"viewer's error in closed form (scripts/mask_training.py: C - 1/2 sum A|r_i - r_j|, "
                            f"A = g*g, g = {cfg.blur}) on grid(s, xy), re-ranked",
                 "target_provenance": "analytic (the blur's autocorrelation); no external data",
                 "licence": "same as the package", "N_train": cfg.tile * cfg.tile,
                 "dimensions": {"free": [2], "fixed": [0, 1]}, "settings_in_file": cfg.settings(),
                 "training": {**asdict(cfg), **report, "script": "scripts/train.py", "recipe": FILTER_ID},
                 "evaluation": ev, "package_version": __version__}
        write_manifest(entry)
        print("updated filters/manifest.json")


if __name__ == "__main__":
    main()
