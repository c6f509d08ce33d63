"""The training driver of the shipped point filters: reads ``scripts/recipes.toml`` (the recipes as
data; ``scripts/train.py`` is the command) and holds the held-out metrics the recipes name.

Each recipe trains, evaluates on held-out realisations (seeds never used in training) and writes
the filter plus its manifest entry into ``filters/``; the entry names its recipe. Rerunning
resumes from the checkpoints in ``runs/``. A ``task`` recipe is evaluated by the task benchmark,
``scripts/bench/bench_task.py``, run on the trained filter (:func:`task_evaluation`).
"""
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import numpy as np
import torch

import e2e_apps
from e2e_apps import analysis
from e2e_apps.analysis.measures import band_power
from e2e_apps.core.apply import apply_filter
from e2e_apps.core.files import read_filter, save_filter
from e2e_apps.core.points import initial_points
from e2e_apps.core.record import FilterRecord
from e2e_apps.io.outputs import atomic_write
from e2e_apps.names import filters_dir, manifest, id_version, short_id
from e2e_apps.training import losses
from e2e_apps.training.train import train

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RECIPES = HERE / "recipes.toml"
BENCH_TASK = HERE / "bench" / "bench_task.py"  # run (never imported) by task_evaluation

BNOT_SOURCE = ("BNOT radial mean power spectrum (N=1024) from the public code release of 'Deep Point "
               "Correlation Design' (Leimkühler et al., SIGGRAPH Asia 2019), BSD-3-Clause; read at "
               "training time from ../shared/targets/spectra/bnot-powspec-radialmean-d2-n1024.txt, not "
               "redistributed")


def colour_source(colour):
    """Target provenance of a colour-of-noise filter: the release's table where one exists, else
    the analytic curve of :mod:`e2e_apps.training.losses`."""
    if colour in ("pink", "green"):
        return (f"{colour} radial mean power spectrum (N=1024) from the public code release of 'Deep Point "
                f"Correlation Design' (Leimkühler et al., SIGGRAPH Asia 2019), BSD-3-Clause; read at training "
                f"time from ../shared/targets/spectra/{colour}-powspec-radialmean-d2-n1024.txt, not redistributed "
                f"(the analytic '{colour}' target of e2e_apps.training.losses is fitted to it)")
    return f"analytic '{colour}' target (colours of noise), defined in e2e_apps.training.losses; no external data"


def register_filter(filt, filter_id, entry, folder=None):
    """Write ``filt`` as ``{folder}/{filter_id}.npz`` (default ``filters/``) and add or replace its
    manifest entry. ``entry`` holds program, training record, metrics, …"""
    folder = Path(folder or filters_dir())
    file = f"{filter_id}.npz"
    digest = save_filter(filt, folder / file)
    data = manifest(folder)
    data["filters"] = [e for e in data["filters"] if e["id"] != filter_id]
    data["filters"].append({"id": filter_id, "file": file, "sha256": digest, **filt.config(), **entry})
    data["filters"].sort(key=lambda e: e["id"])
    text = json.dumps(data, indent=2) + "\n"
    atomic_write(folder / "manifest.json", lambda tmp: Path(tmp).write_text(text))
    return folder / file


def fit_thomas(target, n=1024, fmax=8):
    """Parameters of a Thomas-process initialisation (``"thomas:MU:SIGMA"``, see
    :func:`e2e_apps.core.points.thomas`) fitted to the low-frequency part of ``target``.

    A filter of local moves cannot change the power at the lowest frequencies (regions larger than
    its reach keep their counts), so the input must already carry it there. The model
    ``1 + MU exp(-(2π SIGMA f / sqrt(n))²)`` is fitted (least L1, on a grid: MU in steps of 0.1,
    SIGMA of 0.05 mean spacings) to the target over ``f = 1..fmax``; the filter shapes the rest.
    Returns the init name."""
    f = np.arange(1, fmax + 1)
    ref = losses.resolve_target(target, 2, n).values(n, 2, fmax)
    mu, sigma = np.arange(1.0, 12.01, 0.1), np.arange(0.1, 1.501, 0.05)
    model = 1.0 + mu[:, None, None] * np.exp(-(2 * np.pi * sigma[None, :, None] * f / np.sqrt(n)) ** 2)
    i, j = np.unravel_index(np.argmin(np.abs(model - ref).sum(-1)), model.shape[:2])
    return f"thomas:{mu[i]:.1f}:{sigma[j]:.2f}"


def held_out_metrics(filt, target, n=1024, realisations=10, seed=10_000):
    """Metrics of the filter on ``realisations`` fresh point sets of size ``n``."""
    x = initial_points(n, filt.dim, filt.init, seed=seed, batch=realisations)
    y = apply_filter(filt, x)
    out = analysis.report(y)
    fmax = 63 if filt.dim <= 2 else losses.default_fmax(n, filt.dim)  # 2 N^(1/D) above 2D
    f, P = analysis.radial_spectrum(y, fmax)
    ref = losses.resolve_target(target, filt.dim, n).values(n, filt.dim, fmax)
    out[f"l1_to_target_f1_{fmax}"] = float(np.abs(P - ref).sum())
    return {k: (round(v, 5) if isinstance(v, float) else v) for k, v in out.items()}


def colour_metrics(filt, target, n=1024, realisations=128, seed=10_000, fmax=47):
    """The colour-of-noise bar on held-out sets: L1 over ``f = 1..fmax`` of the radial mean to
    ``target`` for the filter and for white noise (same count and number of realisations), and
    their ratio (the bar: <= 0.25). ``realisations`` sets average each spectrum: the periodogram
    at low ``f`` has few vectors per shell and a standard deviation equal to its mean."""
    ref = losses.resolve_target(target, filt.dim, n).values(n, filt.dim, fmax)
    ours = apply_filter(filt, initial_points(n, filt.dim, filt.init, seed=seed, batch=realisations))
    white = initial_points(n, filt.dim, "random", seed=seed, batch=realisations)
    l1 = {name: float(np.abs(analysis.radial_spectrum(x, fmax)[1] - ref).sum()) for name, x in
          (("ours", ours), ("white", white))}
    return {f"l1_to_target_f1_{fmax}": round(l1["ours"], 4), f"white_l1_to_target_f1_{fmax}": round(l1["white"], 4),
            "l1_ratio_to_white": round(l1["ours"] / l1["white"], 4), "colour_realisations": realisations}


def lowband_metrics(filt, ns=(1024, 16384, 65536), realisations=(10, 4, 2), seed=10_000):
    """The Core v3 bars on held-out sets: the band power (:func:`band_power`; ``7 < |k| <= 14`` at
    N = 1024, else ``1.5 < |k| <= 0.25 sqrt(N)``) and ρ_min, ρ_avg at each N of ``ns``."""
    out = {}
    for n, r in zip(ns, realisations):
        y = apply_filter(filt, initial_points(n, filt.dim, filt.init, seed=seed, batch=r))
        lo, hi = (7.0, 14.0) if n == 1024 else (1.5, 0.25 * math.sqrt(n))
        rho_min, rho_avg = analysis.relative_radius(y)
        out[f"band_power_{lo:g}_{hi:g}_n{n}"] = float(f"{np.mean([band_power(a, lo, hi) for a in y]):.3g}")
        out[f"rho_min_n{n}"], out[f"rho_avg_n{n}"] = round(rho_min, 4), round(rho_avg, 4)
    return out


def projective_stages(dim, reach, steps=600, n=512, batch=2, iterations=8, target="bnot", radius=0.6):
    """One training stage of a projective filter: ``bn(s) + K*proj(bn(s, fmax=F))`` with
    ``K = D(D-1)/2`` — the full-dimensional ``target`` table plus the sum over all ``K`` 2D
    projections of the 2D one (``proj`` averages, so ``K*`` makes it the sum), over the 2D shells
    ``f <= F = 0.7 sqrt(N)``: BNOT's dark band, where the projections' quality is decided — and a
    Poisson-disk hinge on full-dimensional pairs closer than ``radius * d_max`` (it raises ρ_min
    from about 0.3 to 0.55, at a small cost to the projections).

    Points that are close in a 2D projection are mostly far apart in ``D`` dimensions, out of the
    filter's reach, so a filter of local moves can hardly create even projections; the input is
    therefore scrambled Sobol, whose 2D projections are already even, and the filter spreads the
    points in ``D`` dimensions with moves small enough to keep them so. High-dimensional
    neighbourhoods are large (a ball of radius ``reach`` mean spacings holds about ``V_D reach^D``
    points), so the reach shrinks with ``D``, and training runs at N = 512, batch 2."""
    pairs = dim * (dim - 1) // 2
    band = int(round(0.7 * np.sqrt(n)))  # 2D shells up to 0.7 sqrt(N): BNOT's dark band and its rise
    program = f"bn(s) + {pairs}*proj(bn(s, fmax={band})) + 100*separation(s, radius={radius})"
    return [dict(program=program, target=target, dim=dim, n=n, kernel="radial", init="sobol", iterations=iterations,
                 rbfs=20, reach=[reach], steps=steps, batch=batch, lr=3e-3, lr_final=3e-4, seed=0)]


def projective_source(dim, target="bnot"):
    return (f"{target} radial mean power spectra in {dim}D and 2D from the public code release of 'Deep Point "
            f"Correlation Design' (Leimkühler et al., SIGGRAPH Asia 2019), BSD-3-Clause; read at training time from "
            f"../shared/targets/spectra/{target}-powspec-radialmean-d{{{dim},2}}-n*.txt (the table whose N is closest "
            f"to the training N = 512: n512 where it exists, else n1024), not redistributed")


def low_power(points):
    """Mean radial power over ``f = 1 .. floor(0.5 sqrt(n))`` of 2D sets ``(R, n, 2)`` (white = 1)."""
    n = points.shape[1]
    _, P = analysis.radial_spectrum(points, max(1, int(0.5 * np.sqrt(n))))
    return float(P.mean())


def projection_metrics(filt, n=1024, realisations=10, seed=10_000):
    """Held-out metrics of a filter in ``D > 2``: the low-frequency power of every 2D projection
    (:func:`low_power`; the bar: each <= 0.5) and the full-dimensional relative radius."""
    from e2e_apps.training.program import projections

    y = apply_filter(filt, initial_points(n, filt.dim, filt.init, seed=seed, batch=realisations))
    proj = [low_power(p) for p in projections(y, 2)]
    rho_min, rho_avg = analysis.relative_radius(y)
    return {"projection_low_frequency_power": [round(p, 4) for p in proj],
            "projection_low_frequency_power_max": round(max(proj), 4), "rho_min_full": round(rho_min, 4),
            "rho_avg_full": round(rho_avg, 4)}


def prefix_metrics(filt, n=1024, realisations=10, seed=10_000, fractions=(0.25, 0.5, 1.0)):
    """Held-out low-frequency power (:func:`low_power`) of the prefixes ``ceil(f n)`` of progressive
    sets (the bar: each <= 0.3)."""
    from e2e_apps.training.program import prefixes

    y = apply_filter(filt, initial_points(n, filt.dim, filt.init, seed=seed, batch=realisations))
    return {f"prefix_{int(np.ceil(f * n))}_low_frequency_power": round(low_power(p), 4)
            for f, p in zip(fractions, prefixes(y, fractions))}


def pcf_error(points, target_g):
    """RMS difference over the bins of :func:`e2e_apps.analysis.pcf` (r < 2.5 mean spacings) between
    the PCF of ``points`` ``(R, n, 2)`` and ``target_g``."""
    _, g = analysis.pcf(points)
    return float(np.sqrt(np.mean((g - target_g) ** 2)))


def pcf_metrics(filt, n=1024, realisations=10, seed=10_000):
    """Held-out PCF error of the filter to the BNOT PCF (:func:`pcf_error`)."""
    y = apply_filter(filt, initial_points(n, filt.dim, filt.init, seed=seed, batch=realisations))
    return {"pcf_rms_error_to_bnot": round(pcf_error(y, losses.resolve_pcf_target("bnot", filt.dim)), 5)}


def _relative(path):
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def train_stages(filter_id, stages, device="cpu", runs=None, version=1):
    """Train ``stages`` (:func:`train` option dicts, each with ``program``) one after another: stage
    ``k > 0`` fine-tunes stage ``k - 1``; stage 0 starts from its own ``start`` (default: fresh).
    Finished stages are kept in ``runs/ID-stageK.npz`` (+ ``.json`` report) and skipped when rerun;
    an interrupted stage resumes from its checkpoint. Returns ``(filter, reports)``, the filter as
    read back from its file (a :class:`~e2e_apps.core.record.FilterRecord`)."""
    runs = Path(runs) if runs else ROOT / "runs"
    runs.mkdir(exist_ok=True)
    reports, start = [], stages[0].get("start", "")
    for k, stage in enumerate(stages):
        tag = filter_id if version == 1 else f"{filter_id}.v{version}"
        out, record = runs / f"{tag}-stage{k}.npz", runs / f"{tag}-stage{k}.json"
        if out.exists() and record.exists():
            reports.append(json.loads(record.read_text()))
        else:
            options = dict(stage, start=start)
            program = options.pop("program")
            filt, rep = train(program, checkpoint=runs / f"{tag}-stage{k}.ckpt", device=device,
                              log=runs / f"{tag}-stage{k}.log.jsonl", **options)
            if k:  # the manifest records the previous stage relative to the repository
                rep["config"]["start"] = _relative(start)
            save_filter(filt, out)
            record.write_text(json.dumps(rep, indent=2))
            reports.append(rep)
        start = str(out)
    return read_filter(start), reports


def load_recipes(path=RECIPES):
    """``{name: recipe}`` from ``recipes.toml``; each recipe gets ``id`` (the filter version it
    makes; default its name) and ``shipped`` (default true)."""
    recipes = tomllib.loads(Path(path).read_text())
    for name, recipe in recipes.items():
        recipe.setdefault("id", name)
        recipe.setdefault("shipped", True)
    return recipes


def stages_of(recipe):
    """The :func:`train` option dicts of a ``train`` or ``task`` recipe: ``common`` merged into each
    of ``stages``, ``init = "fit-thomas:T"`` resolved by :func:`fit_thomas`."""
    stages = [dict(recipe["common"], **stage) for stage in recipe.get("stages", [{}])]
    for stage in stages:
        if stage.get("init", "").startswith("fit-thomas:"):
            stage["init"] = fit_thomas(stage["init"].split(":", 1)[1])
    return stages


def provenance_of(recipe):
    """The manifest's ``target_provenance``: ``bnot``, ``colour:C``, ``projective:D`` or the text itself."""
    text = recipe.get("provenance", "")
    if text == "bnot":
        return BNOT_SOURCE
    if text.startswith("colour:"):
        return colour_source(text.split(":", 1)[1])
    if text.startswith("projective:"):
        return projective_source(int(text.split(":", 1)[1]))
    return text


def extra_metrics(recipe):
    """``metrics(filt) -> dict`` named by the recipe's ``metrics``, or None."""
    name = recipe.get("metrics")
    if name is None:
        return None
    target = recipe.get("common", {}).get("target")
    return {"colour": lambda filt: colour_metrics(filt, target), "projection": projection_metrics,
            "prefix": prefix_metrics, "pcf": pcf_metrics, "lowband": lowband_metrics}[name]


def run(name, recipe, device="cpu", dry_run=False):
    """Make the filter of recipe ``name`` (see ``recipes.toml`` for the kinds), evaluate it on
    held-out sets and, unless ``dry_run``, register it with its manifest entry. Returns
    ``(filter, entry)``."""
    if recipe["kind"] == "stage":
        return add_stage(name, recipe, dry_run)
    if recipe["kind"] == "task":
        return ship_task_filter(name, recipe, stages_of(recipe)[0], device, dry_run)
    if recipe["kind"] == "mask":
        import mask_training

        argv = [str(a) for key, value in recipe["config"].items()
                for a in [f"--{key}", *(value if isinstance(value, list) else [value])]]
        return mask_training.main(argv + (["--no-manifest", "--out", str(ROOT / "runs")] if dry_run else []))
    filter_id, version = short_id(recipe["id"]), id_version(recipe["id"])
    stages = stages_of(recipe)
    filt, reports = train_stages(filter_id, stages, device, version=version)
    target = stages[-1]["target"]
    extra = extra_metrics(recipe)
    metrics = {**held_out_metrics(filt, target), **(extra(filt) if extra else {})}
    print(json.dumps(metrics, indent=2))
    seconds = round(sum(r["seconds"] for r in reports), 1)
    entry = {
        "program": stages[0]["program"] if len(stages) == 1 else [st["program"] for st in stages],
        "target": target,
        "target_provenance": provenance_of(recipe),
        "licence": "BSD-3-Clause (this package)",
        "N_train": [st.get("n", 1024) for st in stages],
        "dimensions": {"free": [d for d in range(filt.dim) if d not in filt.fixed], "fixed": list(filt.fixed)},
        "training": {"seconds": seconds, "steps": sum(r["config"]["steps"] for r in reports),
                     "stages": [{**r["config"], "seconds": r["seconds"]} for r in reports], "device": device,
                     "machine": f"{platform.machine()}, {torch.get_num_threads()} torch threads",
                     **recipe_record(name)},
        "evaluation": {"realisations": 10, "n": 1024, "seeds": "10000 (held out)", **metrics},
        "package_version": e2e_apps.__version__,
    }
    if not dry_run:
        path = register_filter(filt, recipe["id"], entry)
        print(f"wrote {path} (training {seconds:.0f} s)")
    return filt, entry


def task_evaluation(family, filter_path):
    """The held-out evaluation of a task-trained filter file: ``scripts/bench/bench_task.py`` run
    on it (``--task-filter FAMILY FILE``; it prints its table). Returns its JSON: ``family``
    (``"envmap"``, ``"font"``), ``spec`` (the held-out integrands), ``n``, ``integrands``, ``sets`` and
    ``rows`` (``{sampler: metrics}``, the filter as ``"task-trained"``)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "evaluation.json"
        subprocess.run([sys.executable, str(BENCH_TASK), "--task-filter", family, str(filter_path), "--json",
                        str(out)], check=True, cwd=ROOT)
        return json.loads(out.read_text())


def ship_task_filter(name, recipe, options, device="cpu", dry_run=False):
    """Train the ``task`` recipe ``name`` (``options``: its :func:`train` options with ``program``),
    evaluate it on the held-out family ``recipe["family"]`` (:func:`task_evaluation`) and, unless
    ``dry_run``, register it with its manifest entry. The trained filter is kept as
    ``runs/ID-stage0.npz`` (rerunning skips training; see :func:`train_stages`)."""
    os.chdir(ROOT)  # task families name their data relative to the repository root
    runs = ROOT / "runs"
    filt, (report,) = train_stages(short_id(recipe["id"]), [options], device, runs=runs)
    held = task_evaluation(recipe["family"], runs / f"{short_id(recipe['id'])}-stage0.npz")
    cfg = report["config"]
    entry = {
        "program": options["program"],
        "target": "none (the task loss has no spectral target)",
        "target_provenance": "integrands generated by this package: " + held["spec"].split(":")[0] + " family of "
                             "e2e_apps.training.tasks, training spec " + options["program"],
        "licence": "BSD-3-Clause (this package)",
        "N_train": cfg["n"],
        "dimensions": {"free": [0, 1], "fixed": []},
        "training": {"seconds": report["seconds"], "steps": cfg["steps"],
                     "stages": [{**cfg, "seconds": report["seconds"]}],
                     "device": device, "machine": f"{platform.machine()}, {torch.get_num_threads()} torch threads",
                     **recipe_record(name)},
        "evaluation": {"held_out_family": held["spec"], "n": held["n"], "integrands": held["integrands"],
                       "sets": held["sets"], "seeds": "integrands and shifts 20000, point sets 20000 (held out)",
                       "metric": "RMSE of the estimates; ratios to jittered and Owen-scrambled Sobol",
                       "rows": held["rows"]},
        "package_version": e2e_apps.__version__,
    }
    if not dry_run:
        path = register_filter(filt, recipe["id"], entry)
        print(f"wrote {path} (training {report['seconds']:.0f} s)")
    return filt, entry


def recipe_record(name):
    """The manifest's pointer to a recipe: ``{"script", "recipe"}``."""
    return {"script": "scripts/train.py", "recipe": name}


def add_stage(name, recipe, dry_run=False):
    """A ``stage`` recipe: ``start``'s trained local iterations plus a global stage (the
    ``global_*`` options of :class:`~e2e_apps.training.filter.Filter`; it has no weights) placed before
    the last ``before_last`` iterations; evaluated like :func:`run`. No training step is taken; the
    manifest says so."""
    start = recipe["start"]
    base = e2e_apps.load_filter(start)
    stage = dict(recipe["stage"], global_at=base.iterations - recipe.get("before_last", 0))
    filt = FilterRecord(base.weights, base.settings, **{**base.config(), **stage})
    base_entry = next(e for e in manifest()["filters"] if e["id"] == start)
    extra = extra_metrics(recipe)
    metrics = {**held_out_metrics(filt, base_entry["target"]), **(extra(filt) if extra else {})}
    print(json.dumps(metrics, indent=2))
    entry = {key: base_entry[key] for key in ("program", "target", "target_provenance", "licence", "N_train",
                                               "dimensions")}
    entry.update({
        "training": {"seconds": 0, "steps": 0, "weights_from": start, "stage": stage, **recipe_record(name),
                     "note": f"the local iterations are {start}'s (trained as its manifest entry says); the global "
                             f"stage has no weights, so nothing is trained"},
        "evaluation": {"realisations": 10, "n": 1024, "seeds": "10000 (held out)", **metrics},
        "package_version": e2e_apps.__version__,
    })
    if not dry_run:
        print(f"wrote {register_filter(filt, recipe['id'], entry)}")
    return filt, entry
