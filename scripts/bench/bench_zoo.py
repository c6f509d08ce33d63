#!/usr/bin/env python
"""Benchmark of the pattern zoo: every shipped zoo filter against its bar and the named alternatives.

All methods are measured in the same run at N = 1024 on held-out seeds (10000 + i), with
:mod:`e2e_apps.analysis`. "Low power" is the mean radial power over f = 1 .. floor(0.5 sqrt(n))
(white noise = 1). Sections and bars:

- **colours** (``pink-d2``, ``green-d2``, ``red-d2``, ``violet-d2``): L1 over f = 1..47 of the
  radial mean to the colour's target (pink, green: the release's tables ``<name>-ref``, which the
  filters are trained on; red, violet: the analytic curves), averaged over 128 realisations, as a
  ratio to white noise's L1 to the same target in the same run. Bar: ratio <= 0.25. Also printed:
  jittered, the L1 of the analytic ``pink`` / ``green`` curves to the tables (the tables' own
  noise, a floor no pattern goes below), and the time per set relative to ``blue-d2``.
- **pcf** (``pcf-bnot-d2``): RMS error over r < 2.5 mean spacings between a method's PCF (10
  realisations) and the PCF of the 10 BNOT sets. Bar: <= 1/3 of dart throwing's (on the torus,
  radius 0.7 d_max). Also: ``scipy.stats.qmc.PoissonDisk``, jittered, white, blue-d2.
- **projective** (``blue-proj-d3/d4/d5``): low power of every 2D projection. Bars: each <= 0.5 and
  below Latin hypercube's and Halton's same projection; full-dimensional ρ_min (d_max in D
  dimensions) at least 3x random's. Also: Sobol, jittered.
- **progressive** (``blue-prog-d2``): low power of the prefixes N/4, N/2, N. Bar: each <= 0.3.
  Also: scrambled Sobol (the filter's input), white, blue-d2 (whose prefixes are random subsets).

Filters that are not shipped yet are reported as MISSING. Writes ``--out``/bench_zoo.json and
bench_zoo.png (colour spectra against their targets).

    python scripts/bench/bench_zoo.py [--out docs/] [--only colours,pcf,projective,progressive]
"""
import argparse
import math
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.stats import qmc

import docpages  # scripts/bench/docpages.py: rewrites the docs tables from this benchmark's JSON
import e2e_apps
from e2e_apps import analysis
from e2e_apps.core.points import initial_points
from e2e_apps.names import shipped as shipped_ids
from e2e_apps.training import losses
from e2e_apps.training.program import prefixes, projections

ROOT = Path(__file__).resolve().parents[2]

N = 1024
SEED = 10_000
COLOURS = {"pink-d2": "pink-ref", "green-d2": "green-ref", "red-d2": "red", "violet-d2": "violet"}
COLOUR_BAR, COLOUR_FMAX, COLOUR_REALISATIONS = 0.25, 47, 128
PCF_BAR, PROJ_BAR, PROJ_RHO_FACTOR, PROG_BAR = 1 / 3, 0.5, 3.0, 0.3
DART_RHO = 0.7


def verdict(ok):
    return "PASS" if ok else "FAIL"


def table(title, header, rows):
    """Print an aligned table; ``rows`` are lists of cells (floats are shown with 4 digits)."""
    cells = [[f"{c:.4g}" if isinstance(c, float) else str(c) for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(header)]
    print(f"\n{title}")
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    for r in cells:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))


def shipped(filter_id):
    return filter_id in shipped_ids()


# The two held-out measures that scripts/recipes.py records in the manifest, the same definitions
# (tests/test_scripts.py checks they agree): a benchmark imports nothing from the training folder.

def low_power(points):
    """Mean radial power over ``f = 1 .. floor(0.5 sqrt(n))`` of 2D sets ``(R, n, 2)`` (white = 1)."""
    n = points.shape[1]
    _, P = analysis.radial_spectrum(points, max(1, int(0.5 * np.sqrt(n))))
    return float(P.mean())


def pcf_error(points, target_g):
    """RMS difference over the bins of :func:`e2e_apps.analysis.pcf` (r < 2.5 mean spacings) between
    the PCF of ``points`` ``(R, n, 2)`` and ``target_g``."""
    _, g = analysis.pcf(points)
    return float(np.sqrt(np.mean((g - target_g) ** 2)))


def ours(filter_id, n, realisations, seed=SEED):
    return np.stack([e2e_apps.sample(n, filter_id, seed=seed + i) for i in range(realisations)])


def simple(method, n, dim, realisations, seed=SEED):
    return initial_points(n, dim, method, seed=seed, batch=realisations)


def dart_throwing(n, rng, rho=DART_RHO):
    """Classic dart throwing on the torus: uniform candidates, each kept if no kept point lies
    closer than ``rho * d_max``; ``n`` points (the radius is well below the jamming limit ≈ 0.78).
    A background grid of cells of side ``<= r / sqrt(2)`` holds at most one point each."""
    r = rho * analysis.packing_distance(n, 2)
    m = int(math.floor(math.sqrt(2) / r))
    grid = -np.ones((m, m), dtype=np.int64)
    pts = np.empty((n, 2))
    count = 0
    offsets = np.array([(a, b) for a in range(-2, 3) for b in range(-2, 3)])
    while count < n:
        for c in rng.random((4 * n, 2)):
            cell = (c * m).astype(np.int64)
            near = grid[(cell[0] + offsets[:, 0]) % m, (cell[1] + offsets[:, 1]) % m]
            near = near[near >= 0]
            if len(near):
                d = pts[near] - c
                d -= np.round(d)
                if np.min((d * d).sum(1)) < r * r:
                    continue
            pts[count] = c
            grid[cell[0], cell[1]] = count
            count += 1
            if count == n:
                break
    return pts


def poisson_disk(n, rng):
    """``scipy.stats.qmc.PoissonDisk`` (Bridson) filled to slightly more than ``n`` points, thinned
    at random to ``n`` (as in ``bench_points.py``); unit square, wrapped onto the torus."""
    radius = math.sqrt(0.60 / n)
    while True:
        x = qmc.PoissonDisk(d=2, radius=radius, rng=rng).fill_space()
        if len(x) >= n:
            return np.mod(x[np.sort(rng.choice(len(x), n, replace=False))], 1.0)
        radius *= 0.99


# ----------------------------------------------------------------------------- sections

def bench_colours(results, plot):
    white = simple("random", N, 2, COLOUR_REALISATIONS)
    jitter = simple("jitter", N, 2, COLOUR_REALISATIONS)
    t = time.perf_counter()
    ours("blue-d2", N, COLOUR_REALISATIONS)
    blue_ms = 1e3 * (time.perf_counter() - t) / COLOUR_REALISATIONS
    rows, shapes = [], []
    for fid, target in COLOURS.items():
        analytic = target.removesuffix("-ref")
        refs = {name: losses.resolve_target(name, 2, N).values(N, 2, COLOUR_FMAX) for name in {target, analytic}}
        l1 = lambda x, name: float(np.abs(analysis.radial_spectrum(x, COLOUR_FMAX)[1] - refs[name]).sum())
        w, j = l1(white, target), l1(jitter, target)
        floor = float(np.abs(refs[analytic] - refs[target]).sum()) if analytic != target else "-"
        if not shipped(fid):
            rows.append([fid, target, "MISSING", w, j, floor, "", "", "", f"<= {COLOUR_BAR}", "MISSING"])
            continue
        t = time.perf_counter()
        x = ours(fid, N, COLOUR_REALISATIONS)
        ms = 1e3 * (time.perf_counter() - t) / COLOUR_REALISATIONS
        o = l1(x, target)
        vs_analytic = l1(x, analytic) / l1(white, analytic)
        rows.append([fid, target, o, w, j, floor, o / w, vs_analytic, ms / blue_ms, f"<= {COLOUR_BAR}",
                     verdict(o / w <= COLOUR_BAR)])
        results["colours"][fid] = {"target": target, "l1": o, "white_l1": w, "jitter_l1": j,
                                   "analytic_vs_table_l1": floor, "ratio": o / w, "ratio_to_analytic": vs_analytic,
                                   "pass": o / w <= COLOUR_BAR}
        P = analysis.radial_spectrum(x, 63)[1]
        plot.append((fid, P, losses.resolve_target(target, 2, N).values(N, 2, 63)))
        init = e2e_apps.load_filter(fid).init
        peak = int(np.argmax(P[8:])) + 9  # the mid-frequency peak (f >= 9)
        shapes.append([fid, init, *[float(p) for p in P[:3]], float(P[:6].min()), float(P[:6].max()), peak,
                       peak / math.sqrt(N), float(P[peak - 1])])
        results["colours"][fid].update(init=init, P1_3=[float(p) for p in P[:3]], min_P_f1_6=float(P[:6].min()),
                                       peak_f=peak, peak_P=float(P[peak - 1]))
    table(f"Colours of noise: L1 over f = 1..{COLOUR_FMAX} of the radial mean to the target "
          f"({COLOUR_REALISATIONS} realisations, N = {N}); the bar is on 'ours/white' (to the training target)",
          ["filter", "target", "L1 ours", "L1 white", "L1 jitter", "L1 analytic-vs-table", "ours/white",
           "ours/white (analytic)", "time/blue-d2", "bar", "verdict"], rows)
    print(f"time/blue-d2: seconds per set of {N} points relative to blue-d2's ({blue_ms:.1f} ms) in this run")
    table("Colours of noise: the filter's initialisation and the radial mean at the lowest frequencies "
          "(f <= 6, which local moves cannot reach) and at its mid-frequency peak (f >= 9)",
          ["filter", "init", "P(1)", "P(2)", "P(3)", "min P(1..6)", "max P(1..6)", "peak f", "peak f/sqrt(N)",
           "peak P"], shapes)


def bench_pcf(results, realisations=10):
    target = losses.resolve_pcf_target("bnot", 2)
    seeded = lambda make: np.stack([make(N, np.random.default_rng([SEED, i])) for i in range(realisations)])
    methods = {
        "dart throwing": lambda: seeded(dart_throwing),
        "PoissonDisk": lambda: seeded(poisson_disk),
        "jittered": lambda: simple("jitter", N, 2, realisations),
        "white": lambda: simple("random", N, 2, realisations),
        "blue-d2": lambda: ours("blue-d2", N, realisations),
        "pcf-bnot-d2": lambda: ours("pcf-bnot-d2", N, realisations),
    }
    errors, seconds = {}, {}
    for name, make in methods.items():
        if name in ("blue-d2", "pcf-bnot-d2") and not shipped(name):
            continue
        t = time.perf_counter()
        x = make()
        seconds[name] = (time.perf_counter() - t) / realisations
        errors[name] = pcf_error(x, target)
    dart = errors["dart throwing"]
    rows = [[name, e, e / dart, seconds[name] * 1e3] for name, e in errors.items()]
    table(f"PCF: RMS error to the BNOT sets' PCF over r < 2.5 mean spacings ({realisations} realisations, N = {N})",
          ["method", "PCF RMS error", "/ dart throwing", "ms/set"], rows)
    if "pcf-bnot-d2" in errors:
        ratio = errors["pcf-bnot-d2"] / dart
        print(f"bar pcf-bnot-d2: error <= 1/3 of dart throwing's: {ratio:.3f} -> {verdict(ratio <= PCF_BAR)}")
    else:
        ratio = None
        print("bar pcf-bnot-d2: MISSING (filter not shipped)")
    results["pcf"] = {"errors": errors, "ratio_to_dart": ratio, "pass": ratio is not None and ratio <= PCF_BAR,
                      "dart_rho": DART_RHO}


def bench_projective(results, realisations=10):
    for dim in (3, 4, 5):
        fid = f"blue-proj-d{dim}"
        methods = {"white": "random", "LHS": "lhs", "Halton": "halton", "Sobol": "sobol", "jittered": "jitter"}
        sets = {name: simple(m, N, dim, realisations) for name, m in methods.items()}
        if shipped(fid):
            sets[fid] = ours(fid, N, realisations)
        power = {name: [low_power(p) for p in projections(x, 2)] for name, x in sets.items()}
        rho = {name: analysis.relative_radius(x)[0] for name, x in sets.items()}
        pairs = [f"{'xyzwv'[a]}{'xyzwv'[b]}" for a in range(dim) for b in range(a + 1, dim)]
        rows = [[name, *power[name], max(power[name]), rho[name], rho[name] / rho["white"]] for name in sets]
        table(f"Projective {dim}D: low power of each 2D projection, full-dimensional rho_min "
              f"({realisations} realisations, N = {N})",
              ["method", *pairs, "max", "rho_min", "rho/white"], rows)
        entry = {"projection_low_power": power, "rho_min": rho}
        if fid in sets:
            mine = np.array(power[fid])
            ok_abs = bool(mine.max() <= PROJ_BAR)
            ok_lhs = bool(np.all(mine < np.array(power["LHS"])))
            ok_halton = bool(np.all(mine < np.array(power["Halton"])))
            ok_rho = bool(rho[fid] >= PROJ_RHO_FACTOR * rho["white"])
            print(f"bar {fid}: every projection <= {PROJ_BAR}: max {mine.max():.3f} -> {verdict(ok_abs)}; "
                  f"below LHS on every projection -> {verdict(ok_lhs)}; below Halton on every projection -> "
                  f"{verdict(ok_halton)}; rho_min >= {PROJ_RHO_FACTOR:g}x random's: {rho[fid]:.3f} vs "
                  f"{rho['white']:.3f} -> {verdict(ok_rho)}")
            entry.update(pass_max=ok_abs, pass_lhs=ok_lhs, pass_halton=ok_halton, pass_rho=ok_rho)
        else:
            print(f"bar {fid}: MISSING (filter not shipped)")
        results["projective"][fid] = entry


def bench_progressive(results, realisations=10):
    fid = "blue-prog-d2"
    sets = {"white": simple("random", N, 2, realisations), "Sobol": simple("sobol", N, 2, realisations)}
    for name in ("blue-d2", fid):
        if shipped(name):
            sets[name] = ours(name, N, realisations)
    fractions = (0.25, 0.5, 1.0)
    power = {name: [low_power(p) for p in prefixes(x, fractions)] for name, x in sets.items()}
    counts = [int(math.ceil(f * N)) for f in fractions]
    table(f"Progressive: low power of the prefixes ({realisations} realisations)",
          ["method", *[f"n={c}" for c in counts]], [[name, *p] for name, p in power.items()])
    if fid in power:
        ok = [p <= PROG_BAR for p in power[fid]]
        values = ", ".join(f"{c}: {p:.3f}" for c, p in zip(counts, power[fid]))
        print(f"bar {fid}: every prefix <= {PROG_BAR}: {values} -> {verdict(all(ok))}")
        results["progressive"] = {"low_power": power, "pass": all(ok)}
    else:
        print(f"bar {fid}: MISSING (filter not shipped)")
        results["progressive"] = {"low_power": power, "pass": False}


def save_plot(plot, path):
    if not plot:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(plot), figsize=(4 * len(plot), 3.2), squeeze=False)
    f = np.arange(1, 64) / math.sqrt(N)
    for ax, (fid, P, ref) in zip(axes[0], plot):
        ax.plot(f, ref, "k--", lw=1, label="target")
        ax.plot(f, P, lw=1.2, label=fid)
        ax.axhline(1, color="0.7", lw=0.8)
        ax.set_xlabel("f / sqrt(N)")
        ax.set_title(fid)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("radial mean power")
    fig.tight_layout()
    analysis.save_figure(fig, path)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default=str(ROOT / "docs"), help="folder for bench_zoo.json and bench_zoo.png")
    p.add_argument("--only", default="colours,pcf,projective,progressive", help="comma-separated sections")
    args = p.parse_args(argv)
    if not (losses.targets_dir() / "spectra").is_dir():
        raise SystemExit(f"bench_zoo needs the reference targets in {losses.targets_dir()} (set E2E_TARGETS)")
    warnings.simplefilter("ignore", UserWarning)  # Sobol balance warnings for n != 2^k
    sections = args.only.split(",")
    results = {"n": N, "seed": SEED, "colours": {}, "projective": {}}
    plot = []
    t0 = time.perf_counter()
    if "colours" in sections:
        bench_colours(results, plot)
    if "pcf" in sections:
        bench_pcf(results)
    if "projective" in sections:
        bench_projective(results)
    if "progressive" in sections:
        bench_progressive(results)
    out = Path(args.out)
    analysis.write_json(results, out / "bench_zoo.json")
    docpages.after_benchmark(out / "bench_zoo.json")
    save_plot(plot, out / "bench_zoo.png")
    print(f"\nwrote {out / 'bench_zoo.json'} and {out / 'bench_zoo.png'} ({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
