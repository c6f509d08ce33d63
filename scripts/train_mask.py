#!/usr/bin/env python
"""Train the learned dither-mask filter ``bluemask-d3.v6`` and write the shipped masks.

    python scripts/train_mask.py                 # train (resumes runs/bluemask-d3.v6.ckpt), evaluate, register
    python scripts/train_mask.py --dry-run       # train and evaluate only; nothing written to filters/ or assets/
    python scripts/train_mask.py --steps 20 --dry-run --no-eval   # smoke test

The filter is a gridded 3-D pattern filter (``Filter(3, fixed=(0, 1))``: pixel centres fixed, one
free value per pixel) with the value-adaptive reach of :mod:`e2e_apps.core.grid` (a pixel of value
``v`` filters in the frame of the slab ``b ≈ 1/min(v, 1 - v)``, quantised to the bands
``--slabs``). With ``--unit`` (the default) it also has the core's *unit channel*: a second kernel
whose moves are steps ``±reach/b`` in value, so it can order values that nearly coincide (an offset
move ``k d`` cannot). The default program ``bn(threshold(grid(s, xy), 0.25)) + 4*discrepancy(...)``
scores the soft threshold slices of the filtered mask at 32 fresh levels per step (a quarter of
them in the shadows and highlights, about as the benchmark weights them): ``bn`` wants no power
below half a slice's own blue-noise principal frequency (the benchmark's low-frequency band) and a
flat spectrum above (an analytic step target); ``discrepancy`` is the slice power that survives a
1–3 px Gaussian blur, what a halftone's viewer (and its blurred PSNR) sees. Training runs on small
tiles (128² by default) through :func:`e2e_apps.core.grid.filter_grid` with Adam and an
exponentially decaying learning rate; inputs are fresh starts every step (``--init``:
void-and-cluster tiles or a randomised Bayer array), seeded by ``(seed, step, i)``. ``--start``
warm-starts from a shipped mask filter: its kernels are refitted by least squares on the new RBF
basis, extra iterations and a new unit channel start as zero.

The shipped chain (each manifest entry records its full configuration):

* ``bluemask-d3.v1``: fixed slab 4, 20 RBFs, from scratch (``--id bluemask-d3.v1 --slabs 4,4,2
  --rbfs 20 --width 0.35 --iterations 6 --tile 64 --batch 8 --passes 2 --steps 400 --lr 0.02
  --lr-final 0.002 --start '' --no-unit --no-rerank --init randomised-bayer --program
  'bn(threshold(grid(s, xy)))'``; trained before the adaptive reach, with value_scale 0.5);
* ``bluemask-d3.v2``: adaptive slabs 2..64 from v1 (``--id bluemask-d3.v2 --slabs 2,64,2 --tile 64
  --batch 4 --passes 2 --steps 400 --lr 0.01 --lr-final 0.001 --start bluemask-d3.v1 --no-unit
  --no-rerank --init randomised-bayer --program 'bn(threshold(grid(s, xy), 0.25))'``);
* ``bluemask-d3.v3``: slabs 4..64 and the blur term, from v2 (``--id bluemask-d3.v3 --slabs 4,64,2
  --tile 64 --batch 4 --passes 2 --steps 150 --start bluemask-d3.v2 --no-unit --no-rerank --init
  randomised-bayer``, the program below);
* ``bluemask-d3.v4``: the unit channel and re-ranking before every iteration, from v3 (``--id
  bluemask-d3.v4 --start bluemask-d3.v3 --init randomised-bayer --tile 64 --batch 4 --steps 150
  --passes 2``);
* ``bluemask-d3.v5``: a *repair* filter, from zero weights (the identity), on the start
  ``void-and-cluster-tiles`` (:func:`e2e_apps.halftoning.masks.void_and_cluster_tiles`: two
  distinct void-and-cluster tiles per block size, interleaved; 64-px blocks in training, so that a
  128² training tile holds 2×2 blocks and their seams; 128-px blocks at use), one pass of 6
  iterations (``--id bluemask-d3.v5 --repair 0 --mask-pool 2``);
* ``bluemask-d3.v6`` (the defaults): v5's recipe; at use, its output is kept only within
  ``--repair 3`` px of the start's block seams (:func:`e2e_apps.halftoning.masks.tile_seams`), the
  mask keeps the start's order elsewhere, and the start has as many distinct tiles as the mask
  needs (``--mask-pool auto``: two for up to 4×4 blocks, eight for 8×8). Training is v5's (whole tiles are
  scored), so the two filters' weights agree; what changes is the use, because the filter lowers
  the blurred PSNR of a void-and-cluster tile's interior.

Checkpoints every 25 steps (``runs/``), a tqdm bar, a JSON-lines loss log,
and an evaluation with the benchmark's own measures (:func:`e2e_apps.halftoning.metrics.mask_metrics`)
on held-out seeds at 64², 128² and 256² at the end. It then registers the filter with its manifest
entry (program, training time and steps, metrics, target provenance) and writes the masks at 64²,
128², 256² (seed 0) as 16-bit PNG and ``.npy`` into ``assets/masks/``.
"""
import argparse
import copy
import json
import platform
import re
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import e2e_apps  # noqa: E402
from e2e_apps.errors import E2EError  # noqa: E402
from e2e_apps.core import grid  # noqa: E402
from e2e_apps.core.files import register_filter  # noqa: E402
from e2e_apps.core.filter import Filter  # noqa: E402
from e2e_apps.core.program import Program  # noqa: E402
from e2e_apps.core.train import resume_checkpoint, save_checkpoint  # noqa: E402
from e2e_apps.halftoning.learned import make_learned, start_values  # noqa: E402
from e2e_apps.halftoning.masks import void_and_cluster, white_noise  # noqa: E402
from e2e_apps.halftoning.metrics import mask_metrics  # noqa: E402

FILTER_ID = "bluemask-d3.v6"
TARGET_PROVENANCE = ("analytic: per threshold slice (minority density m), the normalised periodogram "
                     "is pushed to 0 for |f| <= sqrt(m)/2 (the benchmark's low-frequency band) and, at "
                     "weight 0.1, its radial mean towards a step (0 below 0.6 sqrt(m), 1 above); no "
                     "external data")


@dataclass
class MaskConfig:
    """Everything that determines a training run (stored in checkpoints and the manifest)."""

    program: str = "bn(threshold(grid(s, xy), 0.25)) + 4*discrepancy(threshold(grid(s, xy), 0.25))"
    tile: int = 128
    batch: int = 2
    iterations: int = 6
    reach: list = field(default_factory=lambda: [2.0])
    slabs: list = field(default_factory=lambda: [4.0, 64.0, 2.0])  # b_min, b_max, factor (grid.slab_bands)
    rbfs: int = 64
    width: float = 0.25
    steps: int = 120
    lr: float = 5e-3
    lr_final: float = 5e-4
    seed: int = 0
    passes: int = 1
    start: str = ""
    unit: bool = True
    rerank: bool = True
    init: str = "void-and-cluster-tiles"  # or "randomised-bayer"
    init_tile: int = 64  # px, the start's blocks in training (a 128² training tile holds 2×2, and their seams)
    mask_tile: int = 128  # px, the start's blocks at use (fewer seams; the filter is local)
    pool: int = 2  # distinct void-and-cluster tiles per block size in training
    mask_pool: str = "auto"  # at use: a number, or "auto" (masks.void_and_cluster_tiles: >= 2, ~blocks/8)
    repair: int = 3  # px: at use, the filter's output is kept this close to the start's block seams only (0: everywhere)
    dtype: str = "float32"

    @property
    def bands(self):
        return grid.slab_bands(*self.slabs)

    def grid_entry(self, training=False):
        """The manifest's ``grid`` settings (what :func:`e2e_apps.halftoning.learned.make_learned`
        reads); ``training``: with the training tiles' blocks."""
        return {"bands": list(self.bands), "passes": self.passes, "rerank": self.rerank, "init": self.init,
                "init_tile": self.init_tile if training else self.mask_tile,
                "init_pool": self.pool if training else (self.mask_pool if self.mask_pool == "auto" else int(self.mask_pool)),
                **({"repair": self.repair} if self.repair and not training else {})}


def make_filter(cfg):
    """A fresh filter of the configuration, warm-started from ``cfg.start`` if given: the start's
    kernel tables (each channel) are refitted by least squares on this basis (exact when the bases
    agree); iterations beyond the start's, and a unit channel the start lacks, begin as zero (the
    identity)."""
    reach = cfg.reach * cfg.iterations if len(cfg.reach) == 1 else cfg.reach
    filt = Filter(3, cfg.iterations, cfg.rbfs, reach, cfg.width, "rbf", fixed=(0, 1), init=cfg.init, unit=cfg.unit)
    if cfg.start:
        from e2e_apps.core.files import load_filter

        old = load_filter(cfg.start)
        if old.dim != 3 or tuple(old.fixed) != (0, 1) or old.iterations > cfg.iterations:
            raise SystemExit(f"train_mask: --start {cfg.start!r} is not a mask filter with at most {cfg.iterations} iterations")
        basis = filt.table_basis
        gram = basis.T @ basis + 1e-8 * torch.eye(basis.shape[1], dtype=basis.dtype)
        with torch.no_grad():
            for channel in range(2 if old.unit and filt.unit else 1):
                tables = torch.stack([old.kernel_table(l, channel=channel).reshape(-1) for l in range(old.iterations)], 1)
                cols = slice(channel * filt.rbfs, (channel + 1) * filt.rbfs)
                filt.weights[: old.iterations, cols] = torch.linalg.solve(gram, basis.T @ tables).T
    return filt


def batch(cfg, step, dtype, device, filt=None):
    """Fresh starts (``cfg.init``, blocks of ``init_tile`` px) seeded by ``(seed, step, i)``. With
    ``passes > 1``, tile ``i`` is first refined ``i % passes`` times by the current filter (no
    gradient), so the filter learns to improve its own output too: at use it is applied ``passes``
    times."""
    tiles = []
    frozen = copy.deepcopy(filt).to(device="cpu", dtype=torch.float64) if cfg.passes > 1 and filt is not None else None
    entry = {"grid": cfg.grid_entry(training=True)}
    for i in range(cfg.batch):
        seed = int(np.random.SeedSequence([cfg.seed, step, i]).generate_state(1)[0])
        v = start_values(entry, (cfg.tile, cfg.tile), seed)
        if frozen is not None and i % cfg.passes:
            v = grid.rank_levels(grid.refine(frozen, v, cfg.bands, i % cfg.passes, cfg.rerank))
        tiles.append(v)
    return torch.as_tensor(np.stack(tiles), dtype=dtype, device=device)


def train(cfg, checkpoint=None, log=None, device="cpu", progress=True):
    """Adam with exponential decay from ``lr`` to ``lr_final``; returns ``(filter, report)``."""
    torch.manual_seed(cfg.seed)
    dtype = getattr(torch, cfg.dtype)
    program = Program(cfg.program, target="step")
    if program.fixed != (0, 1):
        raise SystemExit(f"program {cfg.program!r} must grid the pixel axes: grid(s, xy)")
    filt = make_filter(cfg).to(device=device, dtype=dtype)
    opt = torch.optim.Adam(filt.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, (cfg.lr_final / cfg.lr) ** (1.0 / cfg.steps))
    start, elapsed = resume_checkpoint(checkpoint, filt, opt, sched, cfg)
    t0 = time.perf_counter() - elapsed
    logf = open(log, "a", buffering=1) if log else None  # line-buffered: survives interruption
    bar = tqdm(range(start, cfg.steps), initial=start, total=cfg.steps, disable=not progress, desc="train mask",
               unit="step")
    loss = torch.tensor(float("nan"))
    for step in bar:
        v0 = batch(cfg, step, dtype, device, filt)
        z = grid.filter_grid(filt, v0, cfg.bands, rerank=cfg.rerank)
        program.calls = step  # the threshold levels of this step: reproducible on resume
        loss = program(grid.grid_points(z))
        if not torch.isfinite(loss):
            raise SystemExit(f"training diverged at step {step} (loss {loss.item()}); lower --lr (now {cfg.lr})")
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        bar.set_postfix(loss=f"{loss.item():.4f}")
        if logf:
            logf.write(json.dumps({"step": step, "loss": loss.item(), "lr": sched.get_last_lr()[0]}) + "\n")
            logf.flush()
        if checkpoint and ((step + 1) % 25 == 0 or step + 1 == cfg.steps):
            save_checkpoint(checkpoint, filt, opt, sched, step + 1, time.perf_counter() - t0, cfg)
    if logf:
        logf.close()
    if start >= cfg.steps and log and Path(log).exists():  # resumed a finished run: its last logged loss
        lines = Path(log).read_text().split("\n")
        loss = torch.tensor(json.loads([ln for ln in lines if ln.strip()][-1])["loss"])
    return filt.exact_copy(), {"seconds": round(time.perf_counter() - t0, 1), "final_loss": round(float(loss.item()), 5)}


KEYS = ("leakage_mean", "leakage_extremes", "leakage_worst", "leakage_mid", "peak", "peak_worst", "anisotropy")


def summary(ms):
    """Mean of the scalar mask measures over masks (plus anisotropy relative to white noise)."""
    out = {k: round(float(np.mean([m[k] for m in ms])), 4) for k in KEYS}
    out["exact_uniform"] = bool(all(m["exact_uniform"] for m in ms))
    return out


def evaluate(filt, cfg, sizes=(64, 128, 256), realisations=(8, 4, 2), seed=10_000):
    """Benchmark measures of learned masks on held-out seeds (never used in training), with white
    noise and void-and-cluster (σ = 1.5) at 64² for context, and generation times."""
    out = {}
    for size, count in zip(sizes, realisations):
        ms, times = [], []
        for i in range(count):
            t0 = time.perf_counter()
            m = make_learned(filt, {"grid": cfg.grid_entry()}, (size, size), seed + i)
            times.append(time.perf_counter() - t0)
            ms.append(mask_metrics(m))
        white = summary([mask_metrics(white_noise(size, seed=seed + 500 + i)) for i in range(count)])
        res = summary(ms)
        res["anisotropy_rel_white"] = round(res["anisotropy"] / white["anisotropy"], 4)
        res["seconds_per_mask"] = round(float(np.median(times)), 4)
        res["realisations"] = count
        res["leakage_per_level"] = [round(float(v), 4) for v in np.mean([m["leakage_per_level"] for m in ms], 0)]
        out[f"{size}x{size}"] = res
    out["reference_64x64"] = {"white": summary([mask_metrics(white_noise(64, seed=seed + i)) for i in range(8)]),
                              "void_and_cluster": summary([mask_metrics(void_and_cluster(64, seed=seed + i))
                                                           for i in range(8)])}
    return out


def write_assets(filt, cfg, folder):
    from e2e_apps.halftoning.export import export_mask

    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for size in (64, 128, 256):
        m = make_learned(filt, {"grid": cfg.grid_entry()}, (size, size), 0)
        for ext in (".png", ".npy"):
            written.append(export_mask(m, folder / f"bluemask-{size}{ext}"))
    return written


def main(argv=None):
    defaults = MaskConfig()
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--id", default=FILTER_ID, help="filter id to register (the chain's earlier recipes: their own ids)")
    p.add_argument("--steps", type=int, default=defaults.steps)
    p.add_argument("--tile", type=int, default=defaults.tile, help="training tile side (pixels)")
    p.add_argument("--batch", type=int, default=defaults.batch)
    p.add_argument("--iterations", type=int, default=defaults.iterations)
    p.add_argument("--reach", default=",".join(str(r) for r in defaults.reach),
                   help="reach per iteration in mean spacings (one value, or one per iteration)")
    p.add_argument("--slabs", default=",".join(str(b) for b in defaults.slabs),
                   help="b_min,b_max,factor of the value-adaptive slab bands (slab b: spacing sqrt(b) px, 1/b in value)")
    p.add_argument("--start", default=defaults.start, help="warm-start from this shipped mask filter ('' for none)")
    p.add_argument("--unit", action=argparse.BooleanOptionalAction, default=defaults.unit,
                   help="give the filter a unit channel (steps at d = 0: it can order nearly equal values)")
    p.add_argument("--init", choices=("void-and-cluster-tiles", "randomised-bayer"), default=defaults.init,
                   help="the start the filter refines")
    p.add_argument("--init-tile", type=int, default=defaults.init_tile, help="px: the start's blocks in training")
    p.add_argument("--mask-tile", type=int, default=defaults.mask_tile, help="px: the start's blocks at use")
    p.add_argument("--pool", type=int, default=defaults.pool, help="distinct void-and-cluster tiles per block size in training")
    p.add_argument("--mask-pool", default=defaults.mask_pool,
                   help="distinct void-and-cluster tiles per block size at use: a number, or 'auto' (at least 2, "
                        "about one block per tile and symmetry)")
    p.add_argument("--repair", type=int, default=defaults.repair,
                   help="px: at use, keep the filter's output only this close to the start's block seams (0: everywhere); "
                        "training always scores whole tiles")
    p.add_argument("--rerank", action=argparse.BooleanOptionalAction, default=defaults.rerank,
                   help="re-rank the values before every iteration (bands and windows then follow threshold levels)")
    p.add_argument("--rbfs", type=int, default=defaults.rbfs)
    p.add_argument("--width", type=float, default=defaults.width)
    p.add_argument("--lr", type=float, default=defaults.lr)
    p.add_argument("--lr-final", type=float, default=defaults.lr_final)
    p.add_argument("--seed", type=int, default=defaults.seed)
    p.add_argument("--passes", type=int, default=defaults.passes,
                   help="applications of the filter per mask (re-ranked in between); trained on its own output")
    p.add_argument("--program", default=defaults.program)
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (1: reproducible, polite on shared CPUs)")
    p.add_argument("--run", default=str(ROOT / "runs"), help="folder for checkpoint and loss log")
    p.add_argument("--dry-run", action="store_true", help="train and evaluate; write nothing to filters/ or assets/")
    p.add_argument("--no-eval", action="store_true", help="skip the held-out evaluation")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    reach = [float(r) for r in args.reach.split(",") if r.strip()]
    slabs = [float(b) for b in args.slabs.split(",") if b.strip()]
    if args.mask_pool != "auto" and not (args.mask_pool.isdigit() and int(args.mask_pool) >= 1):
        p.error(f"--mask-pool must be 'auto' or a whole number >= 1, got {args.mask_pool!r}")
    if len(slabs) != 3:
        p.error(f"--slabs needs b_min,b_max,factor, got {args.slabs!r}")
    if len(reach) not in (1, args.iterations):
        p.error(f"--reach needs 1 or {args.iterations} values, got {len(reach)}")
    cfg = MaskConfig(program=args.program, tile=args.tile, batch=args.batch, iterations=args.iterations, reach=reach,
                     slabs=slabs, start=args.start, unit=args.unit, rerank=args.rerank, init=args.init, init_tile=args.init_tile,
                     mask_tile=args.mask_tile, pool=args.pool, mask_pool=args.mask_pool, repair=args.repair, rbfs=args.rbfs, width=args.width, steps=args.steps,
                     lr=args.lr, lr_final=args.lr_final, seed=args.seed, passes=args.passes)
    run = Path(args.run)
    run.mkdir(parents=True, exist_ok=True)
    if not re.fullmatch(r"bluemask-d3\.v\d+", args.id):
        p.error(f"--id must be bluemask-d3.vK (what learned_mask looks up), got {args.id!r}")
    stem = args.id
    try:
        filt, rep = train(cfg, checkpoint=run / f"{stem}.ckpt", log=run / f"{stem}.log.jsonl", device=args.device,
                          progress=not args.no_progress)
    except E2EError as exc:  # e.g. a checkpoint from another configuration
        raise SystemExit(f"train_mask: error: {exc}") from None
    print(f"trained {cfg.steps} steps in {rep['seconds']} s, final loss {rep['final_loss']}")
    metrics = {} if args.no_eval else evaluate(filt, cfg)
    for size, res in metrics.items():
        if size.startswith("reference"):
            continue
        print(f"{size}: " + ", ".join(f"{k} {res[k]}" for k in KEYS + ("anisotropy_rel_white", "seconds_per_mask")))
    if metrics:
        for name, res in metrics["reference_64x64"].items():
            print(f"64x64 {name}: " + ", ".join(f"{k} {res[k]}" for k in KEYS))
    entry = {
        "program": cfg.program,
        "target": "step (per-slice, see target_provenance)",
        "target_provenance": TARGET_PROVENANCE,
        "licence": "BSD-3-Clause (this package)",
        "N_train": cfg.tile * cfg.tile,
        "dimensions": {"free": [2], "fixed": [0, 1], "meaning": "x = column, y = row (pixel centres), v = mask value"},
        "grid": {**cfg.grid_entry(),
                 "spacing": "a pixel of value v uses the band slab b nearest 1/min(v, 1-v): sqrt(b) px in x, y and 1/b in value "
                            "(e2e_apps.core.grid.band_index)",
                 "use": "e2e_apps.halftoning.learned.make_learned(filter, entry, (H, W), seed): the start (init, init_tile), "
                        "passes of the filter, its order kept within repair px of the start's seams (if set), rank "
                        "normalisation"},
        "training": {**asdict(cfg), "seconds": rep["seconds"], "final_loss": rep["final_loss"], "device": args.device,
                     "machine": f"{platform.machine()}, {torch.get_num_threads()} torch thread(s)",
                     "script": "scripts/train_mask.py"},
        "evaluation": {"seeds": "10000+ (held out; training used (seed, step, i))", "measures": "e2e_apps.halftoning.metrics.mask_metrics",
                       **metrics},
        "package_version": e2e_apps.__version__,
    }
    if args.dry_run:
        print(json.dumps({k: v for k, v in entry.items() if k != "evaluation"}, indent=1))
        return 0
    path = register_filter(filt, args.id, entry)
    print(f"wrote {path}")
    for f in write_assets(filt, cfg, ROOT / "assets" / "masks"):
        print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
