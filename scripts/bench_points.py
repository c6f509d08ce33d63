#!/usr/bin/env python
"""Quality benchmark for point patterns: a learned filter side by side with the standard samplers.

Issue 2, "Quality bar for blue-d2". On the unit torus, N = 1024, 10 realisations of each method,
all measured in the same run with :mod:`e2e_apps.analysis`:

- ``white``:   uniform random points;
- ``jitter``:  jittered (stratified) sampling, 32 x 32 strata;
- ``sobol``:   scrambled Sobol (Owen scrambling, a new scramble per realisation);
- ``poisson``: ``scipy.stats.qmc.PoissonDisk(...).fill_space()`` (Bridson dart throwing). Its
  radius is calibrated once so that a maximal fill gives slightly more than N points
  (about 1-3 % more); each realisation then drops the excess at random to keep exactly N
  (taking the first N would leave a hole, as Bridson grows outwards from one seed). PoissonDisk
  works on the unit square, not the torus, so pairs across the border may violate the radius;
  this is the library's standard alternative as a user would call it;
- ``bnot``:    the 10 BNOT sets from ``<targets>/pointsets/bnot-d2-n1024/`` (when present);
- ``ours``:    ``e2e_apps.sample(N, filter=--filter, seed=...)``.

Metrics (columns): ``L1`` = Σ_{f=1..63} |P(f) - P_BNOT(f)| of the radial mean to the BNOT target
table (a sum over shells: BNOT's own sets ≈ 2.5, white ≈ 45); ``P(1)``, ``P(2)``; ``ρ_min``,
``ρ_avg`` (relative radius); ``aniso`` = mean anisotropy over 0.5-2 sqrt(N) in dB (isotropic with
10 realisations: -10 dB); ``ν_eff`` = effective Nyquist (Heck et al., units of sqrt(N)); ``L2*`` =
L2-star discrepancy; ``MSE-G``/``MSE-H`` = MC integration error on 256 random (periodic) Gaussians
and Heaviside half-planes as a ratio to the exact white-noise expectation; ``s/set`` = seconds
to generate one set (``ms/set``), and its ratio to PoissonDisk's (``×PD``).

Then a scaling table for ``ours`` (and white noise) at N = 256, 16384, 65536: ρ_min, ρ_avg and the
mean low-frequency power over f <= 0.5 sqrt(N), with the ratio to white noise.

Writes ``--json`` (default ``<out>/bench_points.json``) and ``<out>/bench_points.png`` (radial spectra
of all methods on one plot, plus their PCFs).

Usage::

    python scripts/bench_points.py                        # the shipped blue-d2 filter
    python scripts/bench_points.py --filter my.npz --out out/
"""
import argparse
import math
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.stats import qmc

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import e2e_apps  # noqa: E402
from e2e_apps import analysis  # noqa: E402
from e2e_apps.core import losses  # noqa: E402
from e2e_apps.core.points import initial_points  # noqa: E402
from e2e_apps.errors import E2EError  # noqa: E402

L1_FMAX = 63
BARS = {  # issue 2, "Quality bar for blue-d2": (key, comparison, bar, goal)
    "L1": ("<=", 6.0, 3.5),
    "P1": ("<=", 0.3, 0.02),
    "P2": ("<=", 0.3, 0.02),
    "rho_min": (">=", 0.65, None),
    "rho_avg": (">=", 0.83, None),
    "anisotropy_db": ("<=", None, None),  # -9 dB at 10 realisations: isotropic -10 log10(R), + 1 dB
}
SCALING_RHO_MIN = 0.6


# ----------------------------------------------------------------------------- generators

def gen_simple(method):
    def generate(n, r, seed):
        sets, times = [], []
        for i in range(r):
            t = time.perf_counter()
            sets.append(initial_points(n, 2, method, seed=seed + i))
            times.append(time.perf_counter() - t)
        return np.stack(sets), float(np.median(times))
    return generate


def poisson_radius(n, seed):
    """Radius for which a maximal PoissonDisk fill holds between N and ~1.03 N points."""
    radius = math.sqrt(0.60 / n)  # Bridson fills reach N r² ≈ 0.61-0.62 in 2D
    for _ in range(20):
        count = len(qmc.PoissonDisk(d=2, radius=radius, rng=np.random.default_rng([seed, 99])).fill_space())
        if n <= count <= 1.03 * n:
            return radius
        radius *= math.sqrt(count / (1.015 * n))
    return radius


def gen_poisson(n, r, seed):
    radius = poisson_radius(n, seed)
    sets, times = [], []
    for i in range(r):
        rng = np.random.default_rng(seed + i)
        rad = radius
        t = time.perf_counter()
        while True:
            x = qmc.PoissonDisk(d=2, radius=rad, rng=rng).fill_space()
            if len(x) >= n:
                break
            rad *= 0.99  # rare: this fill came out short
        x = x[np.sort(rng.choice(len(x), n, replace=False))]
        times.append(time.perf_counter() - t)
        sets.append(np.mod(x, 1.0))
    return np.stack(sets), float(np.median(times)), radius


def gen_ours(filt):
    def generate(n, r, seed):
        sets, times = [], []
        for i in range(r):
            t = time.perf_counter()
            sets.append(e2e_apps.sample(n, filter=filt, seed=seed + i))
            times.append(time.perf_counter() - t)
        return np.stack(sets), float(np.median(times))
    return generate


# ----------------------------------------------------------------------------- metrics

def metrics(x, target, seed):
    n = x.shape[1]
    f, P = analysis.radial_spectrum(x)
    out = {"P1": float(P[0]), "P2": float(P[1])}
    if target is not None:
        _, P63 = analysis.radial_spectrum(x, L1_FMAX)
        out["L1"] = float(np.abs(P63 - target).sum())
    else:
        out["L1"] = None
    out["rho_min"], out["rho_avg"] = analysis.relative_radius(x)
    out["anisotropy_db"] = analysis.anisotropy_db(x, band=(0.5, 2.0))[2]
    out["effective_nyquist"] = analysis.effective_nyquist(x)
    out["l2_star"] = analysis.l2_star_discrepancy(x)
    for kind in ("gaussian", "heaviside"):
        fam = analysis.IntegrandFamily(kind, 2, 256, seed, periodic=True)
        mse = float(np.mean([((fam(a).mean(1) - fam.integrals) ** 2).mean() for a in x]))
        out[f"mse_{kind}"] = mse
        out[f"mse_{kind}_vs_white"] = mse / fam.white_noise_mse(n)
    out["low_frequency_power"] = float(P[: int(0.5 * math.sqrt(n))].mean())
    return out, f, P


def low_power(x):
    n = x.shape[1]
    fcut = max(1, int(0.5 * math.sqrt(n)))
    _, P = analysis.radial_spectrum(x, fcut)
    return float(P.mean())


def fmt(v, spec):
    if v is None:
        return "n/a"
    return format(v, spec)


# ----------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--filter", default="blue-d2", help="shipped filter id or .npz file ('ours')")
    ap.add_argument("-n", type=int, default=1024, help="points per set in the main table")
    ap.add_argument("--realisations", type=int, default=10, help="sets per method")
    ap.add_argument("--scaling-n", type=int, nargs="*", default=[256, 16384, 65536],
                    help="point counts of the scaling table (none: skip it)")
    ap.add_argument("--scaling-realisations", type=int, default=10, help="sets per point count in the scaling table")
    ap.add_argument("--seed", type=int, default=0, help="first seed (realisation i uses seed + i)")
    ap.add_argument("--out", default="out", help="output folder")
    ap.add_argument("--json", default=None, help="JSON path (default <out>/bench_points.json)")
    ap.add_argument("-q", "--quiet", action="store_true", help="only the tables")
    args = ap.parse_args(argv)
    if args.n < 16 or args.realisations < 1:
        ap.error(f"need -n >= 16 and --realisations >= 1, got -n {args.n} --realisations {args.realisations}")
    out = Path(args.out)
    json_path = Path(args.json) if args.json else out / "bench_points.json"
    png_path = out / "bench_points.png"
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))

    try:
        filt = e2e_apps.load_filter(args.filter)
    except (E2EError, OSError) as exc:
        print(f"bench_points: error: cannot load --filter {args.filter!r}: {exc}", file=sys.stderr)
        return 2
    if filt.dim != 2:
        print(f"bench_points: error: --filter {args.filter!r} is {filt.dim}D; this benchmark is 2D", file=sys.stderr)
        return 2

    n, R, seed = args.n, args.realisations, args.seed
    tdir = losses.targets_dir()
    try:
        target = losses.resolve_target("bnot", 2, n).values(n, 2, L1_FMAX)
        target_name = "bnot"
    except E2EError as exc:
        target, target_name = None, None
        log(f"note: no BNOT target table ({exc}); the L1 column is n/a")

    t_start = time.perf_counter()
    sets, seconds, notes = {}, {}, {}
    for name, gen in (("white", gen_simple("random")), ("jitter", gen_simple("jitter")),
                      ("sobol", gen_simple("sobol"))):
        log(f"generating {name} ...")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sets[name], seconds[name] = gen(n, R, seed)
    log("generating poisson (scipy.stats.qmc.PoissonDisk) ...")
    sets["poisson"], seconds["poisson"], radius = gen_poisson(n, R, seed)
    notes["poisson"] = f"radius {radius:.5f} (calibrated), fill_space then random subsample to N; unit square, not periodic"
    folder = tdir / "pointsets" / f"bnot-d2-n{n}"
    if folder.is_dir():
        bnot = losses.load_pointsets(folder)
        bnot = np.mod(bnot, 1.0)
        sets["bnot"], seconds["bnot"] = bnot, None
        notes["bnot"] = f"{len(bnot)} precomputed sets from {folder}"
    else:
        log(f"note: no BNOT point sets in {folder}; the bnot row is skipped")
    log(f"generating ours ({args.filter}) ...")
    e2e_apps.sample(n, filter=filt, seed=seed)  # warm-up (imports, allocator)
    sets["ours"], seconds["ours"] = gen_ours(filt)(n, R, seed + 1000)
    notes["ours"] = f"e2e_apps.sample(N, filter={args.filter!r}, seed={seed + 1000}+i)"

    results, spectra, pcfs = {}, {}, {}
    for name, x in sets.items():
        log(f"measuring {name} ...")
        m, f, P = metrics(x, target, seed)
        m["seconds_per_set"] = seconds[name]
        m["realisations"] = int(len(x))
        results[name] = m
        spectra[name] = P
        pcfs[name] = analysis.pcf(x)
    t_main = time.perf_counter() - t_start

    # ------------------------------------------------------------------ main table
    pd_time = seconds["poisson"]
    header = (f"{'method':<8} {'L1':>6} {'P(1)':>7} {'P(2)':>7} {'ρ_min':>6} {'ρ_avg':>6} {'aniso':>7} "
              f"{'ν_eff':>6} {'L2*':>8} {'MSE-G':>8} {'MSE-H':>8} {'ms/set':>8} {'×PD':>7}")
    lines = [f"Points on the torus, N = {n}, {R} realisations per method"
             + (f" (bnot: its {len(sets['bnot'])} reference sets)" if "bnot" in sets else ""),
             "L1 = Σ_{f=1..63} |P - P_BNOT|; aniso in dB over 0.5-2√N; ν_eff in √N; MSE as ratio to white noise;",
             "×PD = generation time / PoissonDisk's in this run", "", header, "-" * len(header)]
    for name, m in results.items():
        s = m["seconds_per_set"]
        lines.append(f"{name:<8} {fmt(m['L1'], '6.2f'):>6} {m['P1']:7.3f} {m['P2']:7.3f} {m['rho_min']:6.3f} "
                     f"{m['rho_avg']:6.3f} {m['anisotropy_db']:7.2f} {m['effective_nyquist']:6.3f} "
                     f"{m['l2_star']:8.2e} {m['mse_gaussian_vs_white']:8.2e} {m['mse_heaviside_vs_white']:8.2e} "
                     f"{fmt(None if s is None else 1e3 * s, '8.3g'):>8} {fmt(None if s is None else s / pd_time, '7.2g'):>7}")
    print("\n".join(lines))

    ours = results["ours"]
    ratios = {}
    print()
    if "bnot" in results:
        b = results["bnot"]
        ratios["ours_vs_bnot"] = {k: (ours[k] / b[k] if b[k] else None) for k in ("L1", "rho_min", "rho_avg") if ours[k] is not None}
        print("ours / BNOT:  " + "  ".join(f"{k} {v:.2f}x" for k, v in ratios["ours_vs_bnot"].items() if v is not None))
    w = results["white"]
    ratios["ours_vs_white"] = {"low_frequency_power": ours["low_frequency_power"] / w["low_frequency_power"],
                               "mse_gaussian": ours["mse_gaussian"] / w["mse_gaussian"],
                               "mse_heaviside": ours["mse_heaviside"] / w["mse_heaviside"]}
    print("ours / white: " + "  ".join(f"{k} {v:.3g}x" for k, v in ratios["ours_vs_white"].items()))
    ratios["ours_time_vs_poissondisk"] = ours["seconds_per_set"] / pd_time
    print(f"ours / PoissonDisk generation time at N = {n}: {ratios['ours_time_vs_poissondisk']:.3f}x "
          f"({ours['seconds_per_set'] * 1e3:.1f} ms vs {pd_time * 1e3:.1f} ms per set)")

    bars = {}
    print(f"\nquality bar for {args.filter} (issue 2):")
    for key, (op, bar, goal) in BARS.items():
        if key == "anisotropy_db":
            bar = round(-10 * math.log10(len(sets["ours"])) + 1.0, 2)
        v = ours.get(key)
        if v is None:
            bars[key] = None
            print(f"  {key:<14} n/a")
            continue
        ok = v <= bar if op == "<=" else v >= bar
        reach = None if goal is None else (v <= goal if op == "<=" else v >= goal)
        bars[key] = {"value": v, "bar": bar, "pass": bool(ok), "goal": goal, "goal_met": reach}
        print(f"  {key:<14} {v:8.3f}  bar {op} {bar:<6} {'PASS' if ok else 'FAIL'}"
              + ("" if goal is None else f"   goal {op} {goal}: {'met' if reach else 'not met'}"))

    # ------------------------------------------------------------------ scaling table
    scaling = []
    if args.scaling_n:
        for ns in args.scaling_n:
            log(f"scaling: N = {ns} ...")
            rs = args.scaling_realisations
            xo, so = gen_ours(filt)(ns, rs, seed + 2000)
            xw, _ = gen_simple("random")(ns, rs, seed + 3000)
            rho_min, rho_avg = analysis.relative_radius(xo)
            lo, lw = low_power(xo), low_power(xw)
            scaling.append({"n": ns, "realisations": rs, "rho_min": rho_min, "rho_avg": rho_avg,
                            "low_frequency_power": lo, "white_low_frequency_power": lw, "ratio_to_white": lo / lw,
                            "seconds_per_set": so, "rho_min_pass": bool(rho_min >= SCALING_RHO_MIN)})
        print(f"\nscaling of {args.filter}: {args.scaling_realisations} realisations per N; "
              f"low P = mean P over f <= 0.5√N (white noise: 1)")
        head = f"{'N':>7} {'ρ_min':>6} {'ρ_avg':>6} {'low P':>8} {'white':>7} {'ratio':>8} {'s/set':>8}  ρ_min ≥ {SCALING_RHO_MIN}"
        print(head)
        print("-" * len(head))
        for row in scaling:
            print(f"{row['n']:>7} {row['rho_min']:6.3f} {row['rho_avg']:6.3f} {row['low_frequency_power']:8.4f} "
                  f"{row['white_low_frequency_power']:7.3f} {row['ratio_to_white']:8.4f} {row['seconds_per_set']:8.3f}  "
                  f"{'PASS' if row['rho_min_pass'] else 'FAIL'}")

    # ------------------------------------------------------------------ outputs
    data = {
        "benchmark": "bench_points", "filter": str(args.filter), "n": n, "realisations": R, "seed": seed,
        "torus": True, "l1_fmax": L1_FMAX, "target": target_name, "targets_dir": str(tdir),
        "notes": notes, "methods": results, "ratios": ratios, "bars": bars, "scaling": scaling,
        "radial_spectra": {k: v.tolist() for k, v in spectra.items()},
        "seconds_main": round(t_main, 1), "seconds_total": round(time.perf_counter() - t_start, 1),
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "numpy": np.__version__, "package": getattr(e2e_apps, "__version__", "?")},
    }
    analysis.write_json(data, json_path)
    plot(spectra, pcfs, target, n, png_path, args.filter)
    print(f"\nwrote {json_path} and {png_path} ({data['seconds_total']:.0f} s)")
    return 0


def plot(spectra, pcfs, target, n, path, filter_name):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 5), dpi=110)
    a, b = fig.subplots(1, 2)
    scale = math.sqrt(n)
    colours = {"white": "0.6", "jitter": "C1", "sobol": "C4", "poisson": "C2", "bnot": "k", "ours": "C3"}
    for name, P in spectra.items():
        f = np.arange(1, len(P) + 1) / scale
        a.plot(f, P, lw=2.0 if name == "ours" else 1.0, color=colours.get(name), label=name)
    if target is not None:
        a.plot(np.arange(1, len(target) + 1) / scale, target, ls="--", lw=1.0, color="k", alpha=0.6, label="BNOT target")
    a.axhline(1.0, color="0.8", lw=0.6)
    top = max(2.2, 1.05 * max(float(np.max(P[: int(2 * scale)])) for P in spectra.values()))
    a.set(xlabel=r"frequency $f/\sqrt{N}$", ylabel="radial mean P(f)", xlim=(0, 2), ylim=(0, top),
          title=f"radial spectra, N = {n} (ours = {filter_name})")
    a.legend(fontsize=8, ncol=2)
    for name, (r, g) in pcfs.items():
        b.plot(r, g, lw=2.0 if name == "ours" else 1.0, color=colours.get(name), label=name)
    b.axhline(1.0, color="0.8", lw=0.6)
    b.set(xlabel="distance r / h  (h = 1/√N)", ylabel="g(r)", xlim=(0, 2.5), title="pair correlation")
    b.legend(fontsize=8)
    fig.tight_layout()
    analysis.save_figure(fig, path)


if __name__ == "__main__":
    raise SystemExit(main())
