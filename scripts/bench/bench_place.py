#!/usr/bin/env python
"""Benchmark for coloured-noise placement (``e2e_apps.place``): spectra, borders and speed, in one run.

1. **Spectra.** ``place(N, colour, periodic=True)`` in the unit square, N = 1024, ``R`` realisations
   each (default 10), for every colour whose filter is shipped. Columns: ``P(≤6)`` = mean radial
   power over f = 1..6; ``P(≤.5√N)`` = mean over f ≤ 0.5 √N (and its maximum); ``peak`` = the
   largest P over 0.45-0.75 √N and where it is (in units of √N); ``P(.75√N)`` = mean over f within
   ±2 of 0.75 √N. Bars: pink P(≤6) ≥ 2.5 and P(.75√N) within 1 ± 0.25 ("about 1");
   green peak ≥ 2.5 at 0.45-0.75 √N; blue P(≤.5√N) ≤ 0.1 (mean).
2. **Borders.** In the bounded (non-periodic) rectangle 2 × 1 (and 6 × 1 for blue, where the tile
   repeats), N = 4096, ``R`` seeds: the density
   in the 5 % border strip (x within 0.05 W of a side or y within 0.05 H) over the interior's,
   pooled over the seeds, with its standard error. Bar: within 10 % of 1. Alternatives measured
   alongside: ``scipy.stats.qmc.PoissonDisk`` (Bridson, bounded), scaled to the rectangle, and
   ``clamped``: blue-d2's torus pattern stretched over the rectangle grown by 5 % on each side, then
   clamped into it (what naive clamping does: a pile-up on the edges).
3. **Speed.** 10 000 instances of three types, end to end: points, GLB (nodes and
   EXT_mesh_gpu_instancing), CSV and a 1024-pixel preview; best of ``--repeat`` runs. Bars:
   GLB < 1 s, end to end ≤ 5 s. Alternative: the same scene exported by trimesh (one geometry per
   type instanced through its scene graph).

Writes ``<out>/bench_place.json`` and ``<out>/bench_place.png`` (the radial spectra).

    python scripts/bench/bench_place.py                 # about a minute on one core; writes into docs/
    python scripts/bench/bench_place.py --realisations 4 --out out/
"""
import argparse
import json
import math
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.stats import qmc

import docpages  # scripts/bench/docpages.py: rewrites the docs tables from this benchmark's JSON

from e2e_apps import analysis
from e2e_apps.io.outputs import atomic_write
from e2e_apps.placement import available_noises, gltf, place
from e2e_apps.placement.points import torus_points

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"

N_SPECTRUM, N_BORDER, N_SPEED = 1024, 4096, 10000
REGION = (2.0, 1.0)
STRIP = 0.05


def spectra(colours, r, seed):
    rows, curves = [], {}
    root = math.sqrt(N_SPECTRUM)
    for colour in colours:
        pts = np.stack([place(N_SPECTRUM, colour, periodic=True, seed=seed + i).positions[:, :2] for i in range(r)])
        f, p = analysis.radial_spectrum(pts)
        curves[colour] = (f, p)
        low6, half = p[f <= 6], p[f <= 0.5 * root]
        band = (f >= 0.45 * root) & (f <= 0.75 * root)
        k = int(np.argmax(np.where(band, p, -np.inf)))
        tail = p[np.abs(f - 0.75 * root) <= 2].mean()
        row = dict(colour=colour, p_low6=float(low6.mean()), p_low6_min=float(low6.min()),
                   p_half=float(half.mean()), p_half_max=float(half.max()), peak=float(p[k]),
                   peak_at=float(f[k] / root), p_tail=float(tail))
        bar = {"pink": (row["p_low6"] >= 2.5 and abs(row["p_tail"] - 1) <= 0.25, "P(≤6) ≥ 2.5, P(.75√N) ≈ 1"),
               "green": (row["peak"] >= 2.5, "peak ≥ 2.5 at 0.45-0.75 √N"),
               "blue": (row["p_half"] <= 0.1, "P(≤.5√N) ≤ 0.1")}.get(colour)
        row["bar"], row["pass"] = (bar[1], bool(bar[0])) if bar else ("-", None)
        rows.append(row)
    return rows, curves


def strip_counts(xy, region):
    w, h = region
    edge = (xy[:, 0] < STRIP * w) | (xy[:, 0] > (1 - STRIP) * w) | (xy[:, 1] < STRIP * h) | (xy[:, 1] > (1 - STRIP) * h)
    return int(edge.sum()), int((~edge).sum())


def border_ratio(sets, region):
    """Pooled strip/interior density ratio and its standard error over the seeds."""
    inner_area = (1 - 2 * STRIP) ** 2 * region[0] * region[1]
    edge_area = region[0] * region[1] - inner_area
    per = np.array([strip_counts(x, region) for x in sets], float)
    ratios = (per[:, 0] / edge_area) / (per[:, 1] / inner_area)
    pooled = (per[:, 0].sum() / edge_area) / (per[:, 1].sum() / inner_area)
    return float(pooled), float(ratios.std(ddof=1) / math.sqrt(len(ratios)))


def poisson_rect(n, region, seed):
    """scipy's PoissonDisk in the unit square, scaled to the region, thinned at random to n."""
    rng = np.random.default_rng(seed)
    scale = np.asarray(region) / max(region)
    radius = math.sqrt(0.6 * scale[0] * scale[1] / n)
    engine = qmc.PoissonDisk(d=2, radius=radius, l_bounds=[0, 0], u_bounds=scale, rng=rng)
    x = engine.fill_space()
    while len(x) < n:
        radius *= 0.98
        x = qmc.PoissonDisk(d=2, radius=radius, l_bounds=[0, 0], u_bounds=scale, rng=rng).fill_space()
    return x[rng.choice(len(x), n, replace=False)] * max(region)


def clamped(n, region, seed):
    """A naive bounded version: blue noise on a larger square, pushed into the rectangle by clamping."""
    x = torus_points(int(n * 1.21), "blue", seed=seed) * 1.1 * np.asarray(region) - 0.05 * np.asarray(region)
    return np.clip(x, 0, np.asarray(region) * (1 - 1e-9))[:n]


def borders(colours, r, seed):
    rows = []
    long = (6.0, 1.0)  # longer than 4:1: the tile repeats along the long side
    methods = [(c, REGION, lambda s, c=c: place(N_BORDER, c, region=REGION, seed=s).positions[:, :2])
               for c in colours]
    methods += [("blue 6 x 1", long, lambda s: place(N_BORDER, "blue", region=long, seed=s).positions[:, :2]),
                ("PoissonDisk", REGION, lambda s: poisson_rect(N_BORDER, REGION, s)),
                ("clamped blue", REGION, lambda s: clamped(N_BORDER, REGION, s))]
    for name, region, make in methods:
        ratio, se = border_ratio([make(seed + i) for i in range(r)], region)
        rows.append(dict(method=name, region=list(region), ratio=ratio, stderr=se, passed=bool(abs(ratio - 1) <= 0.1)))
    return rows


def speed(noise, repeat, seed, folder):
    best = None
    for rep in range(repeat):
        t = {}
        t0 = time.perf_counter()
        scene = place(N_SPEED, noise, region=REGION, objects=["flower", "tree:0.5", "rock:0.3"], seed=seed + rep)
        t["points"] = time.perf_counter() - t0
        s = time.perf_counter()
        scene.to_gltf(folder / "bench.glb")
        t["glb"] = time.perf_counter() - s
        s = time.perf_counter()
        scene.to_csv(folder / "bench.csv")
        t["csv"] = time.perf_counter() - s
        s = time.perf_counter()
        scene.render(folder / "bench_preview.png", size=1024)
        t["preview"] = time.perf_counter() - s
        t["total"] = time.perf_counter() - t0
        s = time.perf_counter()
        gltf.glb_bytes(scene, gpu_instancing=True)
        t["glb_gpu"] = time.perf_counter() - s
        s = time.perf_counter()
        trimesh_export(scene)
        t["trimesh_glb"] = time.perf_counter() - s
        best = t if best is None or t["total"] < best["total"] else best
    return best


def trimesh_export(scene):
    """The alternative: the same instances through trimesh's scene graph, exported as GLB."""
    import trimesh

    tm = trimesh.Scene()
    for obj in scene.objects:
        mesh = obj.mesh.to_trimesh() if hasattr(obj.mesh, "to_trimesh") else obj.mesh  # built-ins are arrays
        tm.add_geometry(mesh, geom_name=obj.name, node_name=f"{obj.name}.proto")
    t, _, _ = gltf.instance_transforms(scene.positions, scene.rotations, scene.scales)
    for i, (k, rot, s) in enumerate(zip(scene.object_ids, scene.rotations, scene.scales)):
        m = trimesh.transformations.rotation_matrix(rot, [0, 1, 0])
        m[:3, :3] *= s
        m[:3, 3] = t[i]
        tm.graph.update(frame_to=f"i{i}", frame_from=tm.graph.base_frame, matrix=m,
                        geometry=scene.objects[k].name)
    return tm.export(file_type="glb")


def plot(curves, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    colour_of = {"white": "0.5", "blue": "tab:blue", "green": "tab:green", "pink": "hotpink", "red": "tab:red",
                 "violet": "tab:purple"}
    for name, (f, p) in curves.items():
        ax.plot(f / math.sqrt(N_SPECTRUM), p, color=colour_of.get(name), label=name, lw=1.4)
    ax.axhline(1, color="k", lw=0.6, ls=":")
    ax.set_xlabel("frequency / √N")
    ax.set_ylabel("radial power P(f)")
    ax.set_title(f"place(..., periodic=True): N = {N_SPECTRUM}")
    ax.legend(frameon=False)
    fig.tight_layout()
    analysis.save_figure(fig, path)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--realisations", type=int, default=10, help="realisations per colour (spectra, borders)")
    ap.add_argument("--repeat", type=int, default=3, help="speed runs (best is reported)")
    ap.add_argument("--speed-noise", default="pink", help="noise of the speed run (falls back to blue)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(DOCS), help="folder for bench_place.json and bench_place.png")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    colours = available_noises()
    print(f"colours shipped: {', '.join(colours)}; {platform.processor() or platform.machine()}, "
          f"{args.realisations} realisations")

    rows, curves = spectra(colours, args.realisations, args.seed)
    print(f"\nSpectra, periodic unit square, N = {N_SPECTRUM}, {args.realisations} realisations")
    print(f"{'colour':8s} {'P(≤6)':>7s} {'min':>6s} {'P(≤.5√N)':>9s} {'max':>6s} {'peak':>6s} {'at √N':>6s} "
          f"{'P(.75√N)':>9s}  bar")
    for r in rows:
        verdict = "" if r["pass"] is None else ("PASS" if r["pass"] else "FAIL")
        print(f"{r['colour']:8s} {r['p_low6']:7.2f} {r['p_low6_min']:6.2f} {r['p_half']:9.3f} {r['p_half_max']:6.2f} "
              f"{r['peak']:6.2f} {r['peak_at']:6.2f} {r['p_tail']:9.2f}  {r['bar']} {verdict}")

    brows = borders(colours, args.realisations, args.seed)
    print(f"\nBorders, rectangle {REGION[0]:g} x {REGION[1]:g}, N = {N_BORDER}, {args.realisations} seeds: "
          f"density in the {100 * STRIP:g} % border strip / interior (bar: within 10 %)")
    print(f"{'method':14s} {'ratio':>7s} {'± s.e.':>7s}  bar")
    for r in brows:
        print(f"{r['method']:14s} {r['ratio']:7.3f} {r['stderr']:7.3f}  {'PASS' if r['passed'] else 'FAIL'}")

    noise = args.speed_noise if args.speed_noise in colours else "blue"
    with tempfile.TemporaryDirectory() as scratch:  # the speed run's GLB, CSV and preview
        t = speed(noise, args.repeat, args.seed, Path(scratch))
    print(f"\nSpeed, {N_SPEED} instances ({noise} noise, 3 types), best of {args.repeat}, seconds")
    print(f"{'points':>7s} {'GLB':>6s} {'CSV':>6s} {'preview':>8s} {'total':>6s} | {'GLB gpu':>7s} "
          f"{'trimesh GLB':>11s} {'ratio':>6s}")
    print(f"{t['points']:7.2f} {t['glb']:6.2f} {t['csv']:6.2f} {t['preview']:8.2f} {t['total']:6.2f} | "
          f"{t['glb_gpu']:7.3f} {t['trimesh_glb']:11.2f} {t['trimesh_glb'] / t['glb']:5.1f}x")
    print(f"bars: GLB < 1 s {'PASS' if t['glb'] < 1 else 'FAIL'}; end to end <= 5 s "
          f"{'PASS' if t['total'] <= 5 else 'FAIL'}")

    plot(curves, out / "bench_place.png")
    result = {"spectra": rows, "borders": brows, "speed": {"noise": noise, **t}, "realisations": args.realisations,
              "machine": platform.platform()}
    text = json.dumps(result, indent=2) + "\n"
    atomic_write(out / "bench_place.json", lambda tmp: Path(tmp).write_text(text))
    print(f"\nwrote {out / 'bench_place.json'}, {out / 'bench_place.png'}")
    docpages.after_benchmark(out / "bench_place.json")


if __name__ == "__main__":
    main()
