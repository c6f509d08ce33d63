"""Training recipes of the shipped filters (shared by the per-filter scripts ``train_*.py``).

Each recipe trains, evaluates on held-out realisations (seeds never used in training) and writes
the filter plus its manifest entry into ``filters/``. Rerunning resumes from ``runs/ID.ckpt``.
"""
import argparse
import json
import platform
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import e2e_apps  # noqa: E402
from e2e_apps import analysis  # noqa: E402
from e2e_apps.core import losses  # noqa: E402
from e2e_apps.core.files import read_filter, register_filter, save_filter  # noqa: E402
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


def run(filter_id, stages, provenance, argv=None):
    """Command-line driver: ``python scripts/train_X.py [--device cuda] [--dry-run]``.

    ``stages`` is a list of :func:`train` option dicts (each with ``program``); stage ``k > 0``
    fine-tunes the result of stage ``k - 1``. Finished stages are kept in ``runs/`` and skipped
    when the script is rerun; an interrupted stage resumes from its checkpoint."""
    p = argparse.ArgumentParser(description=f"Train the shipped filter {filter_id}.")
    p.add_argument("--device", default="cpu")
    p.add_argument("--dry-run", action="store_true", help="train and evaluate, but do not write filters/")
    args = p.parse_args(argv)
    runs = ROOT / "runs"
    runs.mkdir(exist_ok=True)
    reports, start = [], ""
    for k, stage in enumerate(stages):
        out, record = runs / f"{filter_id}-stage{k}.npz", runs / f"{filter_id}-stage{k}.json"
        if out.exists() and record.exists():
            reports.append(json.loads(record.read_text()))
        else:
            options = dict(stage, start=start)
            program = options.pop("program")
            filt, rep = train(program, checkpoint=runs / f"{filter_id}-stage{k}.ckpt", device=args.device,
                              log=runs / f"{filter_id}-stage{k}.log.jsonl", **options)
            save_filter(filt, out)
            record.write_text(json.dumps(rep, indent=2))
            reports.append(rep)
        start = str(out)
    filt = read_filter(start)
    target = stages[-1]["target"]
    metrics = held_out_metrics(filt, target)
    print(json.dumps(metrics, indent=2))
    seconds = round(sum(r["seconds"] for r in reports), 1)
    entry = {
        "program": stages[0]["program"] if len(stages) == 1 else [st["program"] for st in stages],
        "target": target,
        "target_provenance": provenance,
        "licence": "BSD-3-Clause (this package)",
        "N_train": [st.get("n", 1024) for st in stages],
        "dimensions": {"free": [d for d in range(filt.dim) if d not in filt.fixed], "fixed": list(filt.fixed)},
        "training": {"seconds": seconds, "steps": sum(r["config"]["steps"] for r in reports),
                     "stages": [{**r["config"], "seconds": r["seconds"]} for r in reports], "device": args.device,
                     "machine": f"{platform.machine()}, {torch.get_num_threads()} torch threads",
                     "script": f"scripts/train_{filter_id.replace('-', '_')}.py"},
        "evaluation": {"realisations": 10, "n": 1024, "seeds": "10000 (held out)", **metrics},
        "package_version": e2e_apps.__version__,
    }
    if not args.dry_run:
        path = register_filter(filt, f"{filter_id}.v1", entry)
        print(f"wrote {path} (training {seconds:.0f} s)")
    return filt, entry
