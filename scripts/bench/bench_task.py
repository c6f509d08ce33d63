#!/usr/bin/env python
"""Task-discrepancy benchmark: Monte Carlo error on held-out integrands, side by side.

For each integrand family, every sampler estimates the same ``--integrands`` held-out integrands
with ``--sets`` point sets each; every estimate uses its own random toroidal (Cranley–Patterson)
shift, and the integrands and shifts are the same for every sampler (common random numbers).

Held-out families (never seen in training):

- ``envmap``: irradiance (concentric map + Malley, N = 64 samples per estimate) of the procedural
  skies ``procedural_sky(256, seed)`` for seeds 100–107 (training uses the bundled seeds 0–3),
  random normals; fireflies clamped at the 99.9th luminance percentile. ``--envmap FILE|DIR``
  adds a row for the user's maps.
- ``font``: coverage of glyph-edge pixels (N = 16 samples per pixel) of DejaVu Serif, em sizes
  28–48 px, characters ``0-9 & @ % $ # ? ! ß æ ø Ω λ π`` (training uses DejaVu Sans, 10–24 px,
  Latin letters).

Samplers: ``white`` (uniform random), ``jittered`` (stratified), ``sobol`` (Owen-scrambled Sobol,
:func:`e2e_apps.core.points.initial_points` ``"owen"``), ``blue-d2`` and the family's task-trained
filter. Columns: ``RMSE`` of the estimates (the integrand's units: irradiance, coverage),
``MSE/white`` (the mean squared error over white noise's expected one, ``mean_t(Var f_t) / N``;
this is the ``task`` loss), the ratios ``×jit`` and ``×sobol`` of RMSE with a 95 % bootstrap
interval over the integrands, and the task-trained filter's RMSE ratio to ``blue-d2``, the filter it
was fine-tuned from. Goal: task-trained ``×jit < 1`` and ``×sobol <= 1.2``.

Writes ``<out>/bench_task.json`` and ``<out>/bench_task.png``. ``--task-filter FAMILY FILE``
evaluates one filter file on one family instead (the filter as ``task-trained``) and writes only
``--json``: the ``task`` recipes (``python scripts/train.py task-envmap-d2``) run it so to record this
evaluation in the manifest.

    python scripts/bench/bench_task.py                      # about 30 s on one core
    python scripts/bench/bench_task.py --envmap my_sky.exr --out out/
    python scripts/bench/bench_task.py --task-filter envmap runs/task-envmap-d2-stage0.npz --json out/envmap.json
"""
import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

import docpages  # scripts/bench/docpages.py: rewrites the docs tables from this benchmark's JSON
import e2e_apps
from e2e_apps.core.apply import apply_filter
from e2e_apps.core.points import initial_points
from e2e_apps.io.outputs import atomic_write
from e2e_apps.training.tasks.envmap import EnvmapFamily, procedural_sky
from e2e_apps.training.tasks.font import HELD_OUT_CHARS, GlyphFamily

HELD_OUT_SKIES = range(100, 108)
GOAL_JITTER, GOAL_SOBOL = 1.0, 1.2


def held_out_families(envmap=None):
    """``{name: (family, N, task filter id)}`` of the held-out integrand families."""
    out = {"envmap": (EnvmapFamily([procedural_sky(256, s) for s in HELD_OUT_SKIES],
                                   [f"procedural_sky(256, {s})" for s in HELD_OUT_SKIES]), 64, "task-envmap-d2"),
           "font": (GlyphFamily("DejaVu Serif", HELD_OUT_CHARS, (28.0, 48.0)), 16, "task-font-d2")}
    if envmap:
        out["envmap (user)"] = (EnvmapFamily.from_path(envmap), 64, "task-envmap-d2")
    return out


def point_sets(method, n, sets, seed):
    """``(sets, n, 2)`` point sets of a sampler: an initialisation name or a filter id."""
    if method in ("random", "jitter", "owen"):
        return initial_points(n, 2, method, seed=seed, batch=sets)
    filt = e2e_apps.load_filter(method)
    return apply_filter(filt, initial_points(n, 2, filt.init, seed=seed, batch=sets))


def bootstrap_ratio(a, b, rng, draws=1000):
    """95 % interval of ``sqrt(mean a / mean b)`` over resampled integrands (``a``, ``b``: ``(T,)``
    mean squared errors per integrand)."""
    idx = rng.integers(len(a), size=(draws, len(a)))
    r = np.sqrt(a[idx].mean(1) / b[idx].mean(1))
    return float(np.percentile(r, 2.5)), float(np.percentile(r, 97.5))


def evaluate(family, n, samplers, integrands=256, sets=32, seed=20_000, progress=True):
    """Rows ``{sampler: metrics}`` for one family; every sampler sees the same integrands and shifts."""
    per, rows, rng = {}, {}, np.random.default_rng(0)
    for name, method in tqdm(samplers.items(), desc=family.spec[:40], unit="sampler", disable=not progress):
        x = torch.as_tensor(point_sets(method, n, sets, seed))
        with torch.no_grad():
            err, batch = family.errors(x, integrands, seed)
        sq = (err**2).numpy()
        per[name] = sq.mean(1)
        white = batch.variance.numpy().mean() / n
        rows[name] = {"rmse": float(np.sqrt(sq.mean())), "mse_vs_white": float(sq.mean() / white)}
    for name in rows:
        for ref, key in (("jittered", "x_jitter"), ("sobol", "x_sobol"), ("blue-d2", "x_blue_d2")):
            rows[name][key] = rows[name]["rmse"] / rows[ref]["rmse"]
            rows[name][key + "_ci95"] = bootstrap_ratio(per[name], per[ref], rng)
    return rows


def table(name, n, rows, task_key):
    lines = [f"\n{name}: N = {n} samples per estimate",
             f"{'sampler':<16}{'RMSE':>11}{'MSE/white':>11}{'×jit':>8}{'95% CI':>15}{'×sobol':>8}{'95% CI':>15}",
             "-" * 84]
    for s, r in rows.items():
        cj, cs = r["x_jitter_ci95"], r["x_sobol_ci95"]
        lines.append(f"{s:<16}{r['rmse']:>11.4g}{r['mse_vs_white']:>11.3f}{r['x_jitter']:>8.3f}"
                     f"{f'{cj[0]:.2f}-{cj[1]:.2f}':>15}{r['x_sobol']:>8.3f}{f'{cs[0]:.2f}-{cs[1]:.2f}':>15}")
    t = rows[task_key]
    ok_j, ok_s = t["x_jitter"] < GOAL_JITTER, t["x_sobol"] <= GOAL_SOBOL
    cb = t["x_blue_d2_ci95"]
    lines.append(f"{task_key} vs blue-d2 (its starting point): RMSE ratio {t['x_blue_d2']:.3f}, "
                 f"95% CI {cb[0]:.2f}-{cb[1]:.2f}")
    lines.append(f"goal: {task_key} beats jittered ({'met' if ok_j else 'NOT met'}: ×jit {t['x_jitter']:.3f}), "
                 f"within {GOAL_SOBOL}× of Sobol ({'met' if ok_s else 'NOT met'}: ×sobol {t['x_sobol']:.3f})")
    return "\n".join(lines)


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(4.5 * len(results), 3.6), squeeze=False)
    for ax, (name, res) in zip(axes[0], results.items()):
        rows = res["rows"]
        names = list(rows)
        vals = [rows[s]["x_sobol"] for s in names]
        lo = [rows[s]["x_sobol"] - rows[s]["x_sobol_ci95"][0] for s in names]
        hi = [rows[s]["x_sobol_ci95"][1] - rows[s]["x_sobol"] for s in names]
        ax.bar(names, vals, yerr=[lo, hi], color=["0.7", "0.55", "0.4", "tab:blue", "tab:orange"][: len(names)])
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axhline(GOAL_SOBOL, color="tab:red", lw=0.8, ls="--", label=f"goal {GOAL_SOBOL}× Sobol")
        ax.set_title(f"{name} (N = {res['n']})")
        ax.set_ylabel("RMSE / RMSE(Sobol)")
        ax.tick_params(axis="x", rotation=30)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def samplers(task_filter):
    """The compared samplers: display name -> initialisation name or filter (id, path or Filter)."""
    name = task_filter if isinstance(task_filter, str) else "task-trained"
    return {"white": "random", "jittered": "jitter", "sobol": "owen", "blue-d2": "blue-d2", name: task_filter}


def evaluate_task_filter(family_name, path, json_path, integrands=256, sets=32, parser=None):
    """``--task-filter``: the rows of one filter file on one held-out family, printed and written to
    ``json_path`` as ``{family, spec, n, integrands, sets, rows}`` (what a ``task`` recipe records)."""
    families = held_out_families()
    if parser and (family_name not in families or not json_path):
        parser.error(f"--task-filter needs a family of {', '.join(families)} and --json")
    family, n, _ = families[family_name]
    rows = evaluate(family, n, samplers(e2e_apps.load_filter(path)), integrands, sets)
    print(table(family_name, n, rows, "task-trained"))
    result = {"family": family_name, "spec": family.spec, "n": n, "integrands": integrands, "sets": sets,
              "rows": rows}
    text = json.dumps(result, indent=2) + "\n"
    atomic_write(json_path, lambda tmp: Path(tmp).write_text(text))
    return result


def main(argv=None):
    p = argparse.ArgumentParser(description="Held-out Monte Carlo error of task-trained patterns "
                                            "vs the standard samplers.")
    p.add_argument("--envmap", help="an EXR/HDR map or a folder of them: an extra held-out row")
    p.add_argument("--integrands", type=int, default=256, help="held-out integrands per family")
    p.add_argument("--sets", type=int, default=32, help="point sets (realisations) per sampler")
    p.add_argument("--out", default="docs", help="folder for bench_task.json and bench_task.png")
    p.add_argument("--task-filter", nargs=2, metavar=("FAMILY", "FILE"),
                   help="evaluate the filter FILE on the held-out FAMILY (envmap or font) only; writes only --json")
    p.add_argument("--json", help="with --task-filter (and only then): where its JSON goes")
    args = p.parse_args(argv)
    if args.task_filter:
        return evaluate_task_filter(*args.task_filter, args.json, args.integrands, args.sets, p)
    if args.json:
        p.error("--json goes with --task-filter (the full run writes <out>/bench_task.json)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name, (family, n, task_filter) in held_out_families(args.envmap).items():
        t = time.perf_counter()
        rows = evaluate(family, n, samplers(task_filter), args.integrands, args.sets)
        results[name] = {"n": n, "integrands": args.integrands, "sets": args.sets, "family": family.spec,
                         "rows": rows, "seconds": round(time.perf_counter() - t, 1)}
        print(table(name, n, rows, task_filter), flush=True)
    meta = {"machine": f"{platform.machine()}, {torch.get_num_threads()} torch threads",
            "package_version": e2e_apps.__version__}
    text = json.dumps({**meta, "results": results}, indent=2) + "\n"
    atomic_write(out / "bench_task.json", lambda tmp: Path(tmp).write_text(text))
    docpages.after_benchmark(out / "bench_task.json")
    plot(results, out / "bench_task.png")
    print(f"\nwrote {out / 'bench_task.json'} and {out / 'bench_task.png'}")
    return results


if __name__ == "__main__":
    main()
