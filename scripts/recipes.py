"""Training recipes of the shipped filters (shared by the per-filter scripts ``train_*.py``).

Each recipe trains, evaluates on held-out realisations (seeds never used in training) and writes
the filter plus its manifest entry into ``filters/``. Rerunning resumes from ``runs/ID.ckpt``.
"""
import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import e2e_apps  # noqa: E402
from e2e_apps import analysis  # noqa: E402
from e2e_apps.core import losses  # noqa: E402
from e2e_apps.core.files import register_filter  # noqa: E402
from e2e_apps.core.points import initial_points  # noqa: E402
from e2e_apps.core.train import train  # noqa: E402

BNOT_SOURCE = ("BNOT radial mean power spectrum (N=1024) from the public code release of 'Deep Point "
               "Correlation Design' (Leimkühler et al., SIGGRAPH Asia 2019), BSD-3-Clause; read at "
               "training time from ../shared/targets/spectra/bnot-powspec-radialmean-d2-n1024.txt, not "
               "redistributed")


def held_out_metrics(filt, target, n=1024, realisations=10, seed=10_000):
    """Metrics of the filter on ``realisations`` fresh point sets of size ``n``."""
    x = initial_points(n, filt.dim, filt.init, seed=seed, batch=realisations)
    y = filt.apply(x)
    out = analysis.report(y)
    f, P = analysis.radial_spectrum(y, 63)
    ref = losses.resolve_target(target, filt.dim, n).values(n, filt.dim, 63)
    out["l1_to_target_f1_63"] = float(np.abs(P - ref).sum())
    return {k: (round(v, 5) if isinstance(v, float) else v) for k, v in out.items()}


def run(filter_id, recipe, provenance, argv=None):
    """Command-line driver: ``python scripts/train_X.py [--steps S] [--device cuda] [--dry-run]``."""
    p = argparse.ArgumentParser(description=f"Train the shipped filter {filter_id}.")
    p.add_argument("--steps", type=int, default=recipe["steps"])
    p.add_argument("--device", default="cpu")
    p.add_argument("--dry-run", action="store_true", help="train and evaluate, but do not write filters/")
    args = p.parse_args(argv)
    options = dict(recipe, steps=args.steps)
    program = options.pop("program")
    runs = ROOT / "runs"
    runs.mkdir(exist_ok=True)
    t0 = time.time()
    filt, rep = train(program, checkpoint=runs / f"{filter_id}.ckpt", log=runs / f"{filter_id}.log.jsonl",
                      device=args.device, **options)
    metrics = held_out_metrics(filt, options["target"])
    print(json.dumps(metrics, indent=2))
    entry = {
        "program": program,
        "target": options["target"],
        "target_provenance": provenance,
        "licence": "BSD-3-Clause (this package)",
        "N_train": options.get("n", 1024),
        "dimensions": {"free": [d for d in range(filt.dim) if d not in filt.fixed], "fixed": list(filt.fixed)},
        "training": {**rep["config"], "seconds": rep["seconds"], "device": args.device,
                     "machine": f"{platform.machine()}, {torch.get_num_threads()} threads",
                     "script": f"scripts/train_{filter_id.replace('-', '_')}.py"},
        "evaluation": {"realisations": 10, "n": 1024, "seeds": "10000 (held out)", **metrics},
        "package_version": e2e_apps.__version__,
    }
    if not args.dry_run:
        path = register_filter(filt, f"{filter_id}.v1", entry)
        print(f"wrote {path} ({time.time() - t0:.0f} s)")
    return filt, entry
