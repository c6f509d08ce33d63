#!/usr/bin/env python
"""Quality benchmark for point patterns: learned filters side by side with the standard samplers.

The blue-noise quality bars of `blue-d2` (v1, v2 and v3). On the unit torus, all measured in the same
run with :mod:`e2e_apps.analysis`, on held-out seeds (training drew its sets from the seed lists
``(0, step)`` and ``(2, step)``; here realisation ``i`` uses the integer seed ``--seed + i``,
default 1000, and a second, disjoint held-out set ``--seed2 + i``, default 5000, is reported
beside it wherever a bar is checked):

- ``white``:   uniform random points;
- ``jitter``:  jittered (stratified) sampling, 32 x 32 strata at N = 1024;
- ``sobol``:   scrambled Sobol (Owen scrambling, a new scramble per realisation);
- ``poisson``: ``scipy.stats.qmc.PoissonDisk(...).fill_space()`` (Bridson dart throwing). Its
  radius is calibrated once so that a maximal fill gives slightly more than N points
  (about 1-3 % more); each realisation then drops the excess at random to keep exactly N
  (taking the first N would leave a hole, as Bridson grows outwards from one seed). PoissonDisk
  works on the unit square, not the torus, so pairs across the border may violate the radius;
  this is the library's standard alternative as a user would call it;
- ``bnot``:    the 10 BNOT sets from ``<targets>/pointsets/bnot-d2-n1024/`` (when present);
- the filters ``--filter`` (default ``blue-d2``, now ``blue-d2.v3``) and ``--compare`` (default
  ``blue-d2.v1``): ``e2e_apps.sample(N, filter=..., seed=...)``, rows named by their full id.

Sections:

1. Main table, N = 1024, 10 realisations. Columns: ``L1`` = Σ_{f=1..63} |P(f) - P_BNOT(f)| of the
   radial mean to the BNOT target table (BNOT's own sets ≈ 2.5, white ≈ 45); ``P(1)``, ``P(2)``;
   ``ρ_min``, ``ρ_avg`` (relative radius); ``aniso`` = mean anisotropy over 0.5-2 sqrt(N) in dB
   (isotropic with 10 realisations: -10 dB); ``ν_eff`` = effective Nyquist (units of sqrt(N));
   ``L2*`` = L2-star discrepancy; ``MSE-G``/``MSE-H`` = MC integration error on 256 random
   (periodic) Gaussians and Heaviside half-planes as a ratio to the exact white-noise expectation;
   ``ms/set`` and its ratio to PoissonDisk's (``×PD``). Bars (both filters, both seed sets):
   L1 <= 3, P(1), P(2) <= 0.3, ρ_min >= 0.75, ρ_avg >= 0.85, aniso <= -9.5 dB.
2. Low frequencies: the mean radially averaged power over the shells 1.5 < |f| < 6.5 (f = 2..6;
   exact direct sums over the integer k, white noise = 1) at N = 1024 … 65536 with 16/8/4/2
   sets, mean and min..max over the sets, for both filters, jittered and BNOT (N = 1024 only).
   Bar for ``--filter``: <= 1e-3 at every N (goal <= 1e-4).
3. Scaling of both filters at N = 256, 16384, 65536: ρ_min (bar 0.6; 0.7 at N >= 65536), ρ_avg and
   the mean low-frequency power over f <= 0.5 sqrt(N) with its ratio to white noise.
4. Projective filters (``--projective``, default ``blue-proj-d3/d4/d5`` and their ``.v1``), N = 1024,
   10 sets: the mean power over 1 <= f <= 0.5 sqrt(N) of every 2D projection (bar <= 0.3, goal
   <= 0.15, and below Owen-scrambled Sobol's on that projection) and the full-dimensional ρ_min
   (bar >= 0.5).

5. Core v3 (``--v3-n``, default N = 1024, 16384, 65536 and 10^6 with 10/4/2/1 sets): the band
   power, the mean of ``|S_k|²/N`` over the integer k with 7 < |k| <= 14 at N = 1024 (bar <= 2e-3)
   and with 1.5 < |k| <= 0.25 sqrt(N) above (bar <= 5e-4, goal 1e-4), from one NUFFT
   (``analysis.measures.band_power``), and ρ_min (bar >= 0.73), ρ_avg (bar >= 0.85), for both filters, Owen-scrambled
   Sobol, jittered and BNOT (N = 1024), on both seed sets.

A summary lists every bar with PASS/FAIL. Writes ``--json`` (default ``<out>/bench_points.json``) and
``<out>/bench_points.png`` (radial spectra at N = 1024, PCFs, low-frequency power against N).

Usage::

    python scripts/bench/bench_points.py --out docs            # blue-d2 (v2) beside blue-d2.v1
    python scripts/bench/bench_points.py --quick --out out     # fewer sets and N: a smoke run (~1 min)
    python scripts/bench/bench_points.py --filter my.npz --compare '' --projective --out out/
"""
import argparse
import math
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import docpages  # scripts/bench/docpages.py: rewrites the docs tables from this benchmark's JSON
from scipy.stats import qmc

import e2e_apps
from e2e_apps import analysis
from e2e_apps.analysis import measures
from e2e_apps.training import losses
from e2e_apps.core.points import initial_points
from e2e_apps.errors import E2EError
from e2e_apps.names import find_filter, id_version, short_id

L1_FMAX = 63
BARS = {  # N = 1024 (core v2): key -> (comparison, bar, goal)
    "L1": ("<=", 3.0, None),
    "P1": ("<=", 0.3, 0.02),
    "P2": ("<=", 0.3, 0.02),
    "rho_min": (">=", 0.75, None),
    "rho_avg": (">=", 0.85, None),
    "anisotropy_db": ("<=", -9.5, None),  # at 10 sets; isotropic: -10 log10(R) dB, so the bar is that + 0.5 dB
}
BAND_BAR, BAND_GOAL = 1e-3, 1e-4  # low frequencies: mean P over 1.5 < |f| < 6.5
PROJ_BAR, PROJ_GOAL, PROJ_RHO_MIN = 0.3, 0.15, 0.5
V3_BAND_1024, V3_BAND, V3_BAND_GOAL, V3_RHO_MIN, V3_RHO_AVG = 2e-3, 5e-4, 1e-4, 0.73, 0.85  # Core v3 bars


def v3_band(n):
    """The Core v3 band at ``n`` points: ``7 < |k| <= 14`` at N = 1024, else ``1.5 < |k| <= 0.25 √N``."""
    return (7.0, 14.0) if n == 1024 else (1.5, 0.25 * math.sqrt(n))


def scaling_rho_bar(n):
    return 0.7 if n >= 65536 else 0.6


# ----------------------------------------------------------------------------- generators

def full_id(name):
    """The shipped id a filter name resolves to (``blue-d2`` -> ``blue-d2.v3``); a file: its stem."""
    entry = find_filter(name)
    return entry["id"] if entry else Path(str(name)).stem


def gen_simple(method, dim=2):
    def generate(n, r, seed):
        sets, times = [], []
        for i in range(r):
            t = time.perf_counter()
            sets.append(initial_points(n, dim, method, seed=seed + i))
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


class Sets:
    """Point sets drawn once per (method, N, first seed) and shared by the sections; ``method`` is
    a loaded filter's label or an :func:`initial_points` method."""

    def __init__(self, filters):
        self.filters, self.cache = filters, {}

    def __call__(self, method, n, r, seed):
        key = (method, n, seed)
        if key not in self.cache or len(self.cache[key][0]) < r:
            gen = gen_ours(self.filters[method]) if method in self.filters else gen_simple(method)
            self.cache[key] = gen(n, r, seed)
        x, t = self.cache[key]
        return x[:r], t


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
    """Mean radial power over ``f = 1 .. floor(0.5 sqrt(N))`` of 2D sets ``(R, N, 2)`` (white = 1)."""
    n = x.shape[1]
    fcut = max(1, int(0.5 * math.sqrt(n)))
    _, P = analysis.radial_spectrum(x, fcut)
    return float(P.mean())


def band_power(x):
    """Per set ``(R,)``: the mean of the radial power over the shells f = 2..6, i.e. 1.5 < |k| < 6.5."""
    return np.array([analysis.radial_spectrum(a, 8)[1][1:6].mean() for a in x])


def fmt(v, spec):
    if v is None:
        return "n/a"
    return format(v, spec)


def check(checks, name, value, op, bar, goal=None, reference=False):
    """Record one bar: ``value op bar`` (and the goal) in ``checks``; returns 'PASS'/'FAIL'.
    ``reference``: a filter shown for comparison (``--compare``, the ``.v1`` ids), not held to the bar."""
    ok = value <= bar if op == "<=" else value >= bar
    met = None if goal is None else bool(value <= goal if op == "<=" else value >= goal)
    checks.append({"bar": name, "value": float(value), "op": op, "limit": bar, "goal": goal,
                   "pass": bool(ok), "goal_met": met, "reference": bool(reference)})
    return "PASS" if ok else "FAIL"


# ----------------------------------------------------------------------------- sections

def main_table(args, labels, sets_of, target, tdir, checks, log):
    n, R, seed = args.n, args.realisations, args.seed
    sets, seconds, notes = {}, {}, {}
    for name, method in (("white", "random"), ("jitter", "jitter"), ("sobol", "sobol")):
        log(f"generating {name} ...")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sets[name], seconds[name] = sets_of(method, n, R, seed)
    log("generating poisson (scipy.stats.qmc.PoissonDisk) ...")
    sets["poisson"], seconds["poisson"], radius = gen_poisson(n, R, seed)
    notes["poisson"] = (f"radius {radius:.5f} (calibrated), fill_space then random subsample to N; "
                        "unit square, not periodic")
    folder = tdir / "pointsets" / f"bnot-d2-n{n}"
    if folder.is_dir():
        sets["bnot"], seconds["bnot"] = np.mod(losses.load_pointsets(folder), 1.0), None
        notes["bnot"] = f"{len(sets['bnot'])} precomputed sets from {folder}"
    else:
        log(f"note: no BNOT point sets in {folder}; the bnot row is skipped")
    for lab in labels:
        log(f"generating {lab} ...")
        sets[lab], seconds[lab] = sets_of(lab, n, R, seed)
        notes[lab] = f"e2e_apps.sample(N, filter={lab!r}, seed={seed}+i)"

    results, spectra, pcfs = {}, {}, {}
    for name, x in sets.items():
        log(f"measuring {name} ...")
        m, _, P = metrics(x, target, 0)
        m["seconds_per_set"], m["realisations"] = seconds[name], int(len(x))
        results[name], spectra[name], pcfs[name] = m, P, analysis.pcf(x)
    second = {}  # the second held-out seed set of the filters
    if args.seed2 >= 0:
        for lab in labels:
            log(f"measuring {lab} on seeds {args.seed2}+ ...")
            second[lab] = metrics(sets_of(lab, n, R, args.seed2)[0], target, 0)[0]

    pd_time = seconds["poisson"]
    header = (f"{'method':<12} {'L1':>6} {'P(1)':>7} {'P(2)':>7} {'ρ_min':>6} {'ρ_avg':>6} {'aniso':>7} "
              f"{'ν_eff':>6} {'L2*':>8} {'MSE-G':>8} {'MSE-H':>8} {'ms/set':>8} {'×PD':>7}")
    lines = [f"== 1. Points on the torus, N = {n}, {R} realisations per method, seeds {seed}+"
             + (f" (bnot: its {len(sets['bnot'])} reference sets)" if "bnot" in sets else ""),
             "L1 = Σ_{f=1..63} |P - P_BNOT|; aniso in dB over 0.5-2√N; ν_eff in √N; MSE as ratio to white noise;",
             "×PD = generation time / PoissonDisk's in this run", "", header, "-" * len(header)]
    for name, m in results.items():
        s = m["seconds_per_set"]
        lines.append(f"{name:<12} {fmt(m['L1'], '6.2f'):>6} {m['P1']:7.3f} {m['P2']:7.3f} {m['rho_min']:6.3f} "
                     f"{m['rho_avg']:6.3f} {m['anisotropy_db']:7.2f} {m['effective_nyquist']:6.3f} "
                     f"{m['l2_star']:8.2e} {m['mse_gaussian_vs_white']:8.2e} {m['mse_heaviside_vs_white']:8.2e} "
                     f"{fmt(None if s is None else 1e3 * s, '8.3g'):>8} "
                     f"{fmt(None if s is None else s / pd_time, '7.2g'):>7}")
    print("\n".join(lines))

    ratios = {}
    print()
    for lab in labels:
        ours, r = results[lab], {}
        if "bnot" in results:
            b = results["bnot"]
            r["vs_bnot"] = {k: ours[k] / b[k] for k in ("L1", "rho_min", "rho_avg") if ours[k] is not None and b[k]}
            print(f"{lab} / BNOT:  " + "  ".join(f"{k} {v:.2f}x" for k, v in r["vs_bnot"].items()))
        w = results["white"]
        r["vs_white"] = {k: ours[k] / w[k] for k in ("low_frequency_power", "mse_gaussian", "mse_heaviside")}
        print(f"{lab} / white: " + "  ".join(f"{k} {v:.3g}x" for k, v in r["vs_white"].items()))
        r["time_vs_poissondisk"] = ours["seconds_per_set"] / pd_time
        print(f"{lab} / PoissonDisk generation time: {r['time_vs_poissondisk']:.3f}x "
              f"({ours['seconds_per_set'] * 1e3:.1f} ms vs {pd_time * 1e3:.1f} ms per set)")
        ratios[lab] = r

    cols = [(lab, s, results[lab] if s == seed else second[lab]) for lab in labels
            for s in ([seed] + ([args.seed2] if args.seed2 >= 0 else []))]
    print(f"\nbars at N = {n}, {R} sets; columns: filter @ first seed")
    print(f"{'key':<14} {'bar':>9}  " + "  ".join(f"{f'{lab} @{s}':>23}" for lab, s, _ in cols))
    for key, (op, bar, goal) in BARS.items():
        if key == "anisotropy_db":
            bar = round(-10 * math.log10(R) + 0.5, 2)
        cells = []
        for lab, s, m in cols:
            if m.get(key) is None:
                cells.append(f"{'n/a':>23}")
                continue
            verdict = check(checks, f"N={n} {key} {op} {bar} [{lab} @{s}]", m[key], op, bar, goal, lab != labels[0])
            cells.append(f"{m[key]:>14.3f} {verdict:>8}")
        print(f"{key:<14} {op + ' ' + str(bar):>9}  " + "  ".join(cells)
              + ("" if goal is None else f"   (goal {op} {goal})"))
    return {"methods": results, "second_seed_set": second, "ratios": ratios, "notes": notes,
            "radial_spectra": {k: v.tolist() for k, v in spectra.items()}}, spectra, pcfs


def core_v3(args, labels, sets_of, tdir, checks, log):
    """Section 5: the Core v3 band power (:func:`v3_band`; mean ``|S_k|²/N`` over the integer ``k``
    of the band, finufft type 1) and ρ_min, ρ_avg at ``--v3-n``, both seed sets; BNOT at 1024."""
    bnot = {}
    for folder in sorted((tdir / "pointsets").glob("bnot-d2-n*")):
        bnot[int(folder.name.rsplit("-n", 1)[1])] = np.mod(losses.load_pointsets(folder), 1.0)
    seeds = [args.seed] + ([args.seed2] if args.seed2 >= 0 else [])
    rows = []
    print("\n== 5. Core v3: band power (mean |S_k|²/N over the integer k of the band, white = 1; "
          "7 < |k| <= 14 at N = 1024, else 1.5 < |k| <= 0.25 sqrt(N)), rho_min, rho_avg; mean [min..max] over the sets")
    print("| N | band | sets | method | seeds | band power | rho_min | rho_avg |")
    print("|---:|---|---:|---|---:|---|---:|---:|")
    for n, r in zip(args.v3_n, args.v3_realisations):
        log(f"core v3: N = {n} ...")
        lo, hi = v3_band(n)
        cases = [(m, s, lambda m=m, s=s: sets_of(m, n, r, s)[0]) for m in (*labels, "owen", "jitter") for s in seeds]
        if n in bnot:
            cases.append(("bnot", "-", lambda: bnot[n]))
        for method, s, make in cases:
            x = make()
            p = np.array([measures.band_power(a, lo, hi) for a in x])
            rho_min, rho_avg = analysis.relative_radius(x)
            rows.append({"n": n, "band": [lo, hi], "method": method, "seed": s, "sets": len(x),
                         "band_power": float(p.mean()), "band_min": float(p.min()), "band_max": float(p.max()),
                         "rho_min": rho_min, "rho_avg": rho_avg})
            print(f"| {n} | ({lo:g}, {hi:g}] | {len(x)} | {method} | {s} | {p.mean():.2e} "
                  f"[{p.min():.1e}..{p.max():.1e}] | {rho_min:.3f} | {rho_avg:.3f} |", flush=True)
            if method in labels:
                ref = method != labels[0]
                bar = V3_BAND_1024 if n == 1024 else V3_BAND
                check(checks, f"N={n} band ({lo:g}, {hi:g}] <= {bar:g} [{method} @{s}]", p.mean(), "<=", bar,
                      V3_BAND_GOAL if n != 1024 else None, reference=ref)
                for key, value, lim in (("rho_min", rho_min, V3_RHO_MIN), ("rho_avg", rho_avg, V3_RHO_AVG)):
                    check(checks, f"N={n} {key} >= {lim} [{method} @{s}]", value, ">=", lim, reference=ref)
    return rows


def low_frequencies(args, labels, sets_of, tdir, checks, log):
    bnot = {}
    for folder in sorted((tdir / "pointsets").glob("bnot-d2-n*")):
        bnot[int(folder.name.rsplit("-n", 1)[1])] = np.mod(losses.load_pointsets(folder), 1.0)
    seeds = [args.seed] + ([args.seed2] if args.seed2 >= 0 else [])
    rows = []
    for n, r in zip(args.lowf_n, args.lowf_realisations):
        log(f"low frequencies: N = {n} ...")
        row = {"n": n, "realisations": r, "methods": {}}
        for method in (*labels, "jitter"):
            for s in seeds:
                p = band_power(sets_of(method, n, r, s)[0])
                row["methods"][f"{method} @{s}"] = {"mean": float(p.mean()), "min": float(p.min()),
                                                    "max": float(p.max())}
        if n in bnot:
            p = band_power(bnot[n])
            row["methods"]["bnot"] = {"mean": float(p.mean()), "min": float(p.min()), "max": float(p.max()),
                                      "sets": len(p)}
        rows.append(row)

    main = labels[0]
    print("\n== 2. Low frequencies: mean radial power over 1.5 < |f| < 6.5 (shells 2..6; exact sums over integer k; "
          "white = 1), mean [min..max] over the sets")
    names = [f"{m} @{s}" for m in (*labels, "jitter") for s in seeds] + ["bnot"]
    print(f"{'N':>6} {'sets':>4}  " + "  ".join(f"{nm:>27}" for nm in names))
    for row in rows:
        cells = []
        for nm in names:
            m = row["methods"].get(nm)
            cells.append(f"{'—':>27}" if m is None else f"{m['mean']:9.2e} [{m['min']:7.1e}..{m['max']:7.1e}]")
        print(f"{row['n']:>6} {row['realisations']:>4}  " + "  ".join(cells))
    print(f"\nratios of the means (seeds {args.seed}+), and the bar for {main}: <= {BAND_BAR:g} at every N, "
          f"goal <= {BAND_GOAL:g}")
    others = [*labels[1:], "jitter", "bnot"]
    print(f"{'N':>6}  " + "  ".join(f"{main + ' / ' + o:>24}" for o in others) + "  "
          + "  ".join(f"{'bar @' + str(s):>16}" for s in seeds))
    for row in rows:
        m = row["methods"]
        a = m[f"{main} @{args.seed}"]["mean"]
        cells = []
        for o in others:
            b = m.get(o if o == "bnot" else f"{o} @{args.seed}")
            cells.append(f"{'—' if b is None else format(a / b['mean'], '.2e'):>24}")
        verdicts = []
        for s in seeds:
            v = m[f"{main} @{s}"]["mean"]
            verdict = check(checks, f"N={row['n']} low-frequency power <= {BAND_BAR:g} [{main} @{s}]", v, "<=",
                            BAND_BAR, BAND_GOAL)
            verdicts.append(f"{verdict + (' goal' if v <= BAND_GOAL else ' (no goal)'):>16}")
        print(f"{row['n']:>6}  " + "  ".join(cells) + "  " + "  ".join(verdicts))
    return rows


def scaling(args, labels, sets_of, checks, log):
    rows = []
    rs = args.scaling_realisations
    for ns in args.scaling_n:
        log(f"scaling: N = {ns} ...")
        lw = low_power(sets_of("random", ns, rs, args.seed)[0])
        for lab in labels:
            xo, so = sets_of(lab, ns, rs, args.seed)
            rho_min, rho_avg = analysis.relative_radius(xo)
            per_set = [analysis.relative_radius(a)[0] for a in xo]  # the spread of ρ_min over the sets
            rho_min2, per_set2 = None, []
            if args.seed2 >= 0:
                x2 = sets_of(lab, ns, rs, args.seed2)[0]
                rho_min2, per_set2 = analysis.relative_radius(x2)[0], [analysis.relative_radius(a)[0] for a in x2]
            lo = low_power(xo)
            bar = scaling_rho_bar(ns)
            rows.append({"n": ns, "filter": lab, "realisations": rs, "rho_min": rho_min, "rho_avg": rho_avg,
                         "rho_min_seed2": rho_min2, "rho_min_per_set": per_set, "rho_min_per_set_seed2": per_set2,
                         "low_frequency_power": lo, "white_low_frequency_power": lw,
                         "ratio_to_white": lo / lw, "seconds_per_set": so, "rho_min_bar": bar,
                         "rho_min_pass": check(checks, f"N={ns} rho_min >= {bar} [{lab} @{args.seed}]", rho_min, ">=",
                                               bar, reference=lab != labels[0]) == "PASS"})
            if rho_min2 is not None:
                rows[-1]["rho_min_seed2_pass"] = check(checks, f"N={ns} rho_min >= {bar} [{lab} @{args.seed2}]",
                                                       rho_min2, ">=", bar, reference=lab != labels[0]) == "PASS"
    print(f"\n== 3. Scaling: {rs} realisations per N, seeds {args.seed}+ (ρ_min also at {args.seed2}+); ρ_min is the "
          f"mean over the sets of each set's ρ_min [its min..max]; low P = mean P over f <= 0.5√N (white noise: 1); "
          f"bar ρ_min >= 0.6 (0.7 at N >= 65536)")
    head = (f"{'N':>7} {'filter':<12} {'ρ_min':>6} {'[min..max]':>14} {'ρ_min@2':>7} {'[min..max]':>14} {'ρ_avg':>6} "
            f"{'low P':>8} {'white':>7} {'ratio':>8} {'s/set':>7}  ρ_min bar")
    print(head)
    print("-" * len(head))
    for row in rows:
        ok = row["rho_min_pass"] and row.get("rho_min_seed2_pass", True)
        spread = ["" if not v else f"[{min(v):.3f}..{max(v):.3f}]"
                  for v in (row["rho_min_per_set"], row["rho_min_per_set_seed2"])]
        print(f"{row['n']:>7} {row['filter']:<12} {row['rho_min']:6.3f} {spread[0]:>14} "
              f"{fmt(row['rho_min_seed2'], '7.3f'):>7} {spread[1]:>14} {row['rho_avg']:6.3f} "
              f"{row['low_frequency_power']:8.4f} {row['white_low_frequency_power']:7.3f} "
              f"{row['ratio_to_white']:8.4f} {row['seconds_per_set']:7.3f}  >= {row['rho_min_bar']}: "
              f"{'PASS' if ok else 'FAIL'}")
    return rows


def projective(args, checks, log):
    """Every 2D projection's low-frequency power (recipes.low_power's band, 1 <= f <= 0.5 √N) against
    Owen-scrambled Sobol on the same projection, and the full-dimensional ρ_min."""
    n, r = 1024, args.projective_realisations
    seeds = [args.seed] + ([args.seed2] if args.seed2 >= 0 else [])
    fcut = int(0.5 * math.sqrt(n))
    out = []
    print(f"\n== 4. Projective filters, N = {n}, {r} sets per seed set: mean P over 1 <= f <= {fcut} of each 2D "
          f"projection (white = 1); bar <= {PROJ_BAR} (goal <= {PROJ_GOAL}) and < Owen-Sobol's on the same "
          f"projection (same seeds); full-dimensional ρ_min >= {PROJ_RHO_MIN}")
    for base in args.projective:
        ids = [full_id(base)]
        if id_version(ids[0]) != 1:
            ids.append(short_id(ids[0]) + ".v1")  # the version before, beside it
        filt = {i: e2e_apps.load_filter(i) for i in ids}
        dim = filt[ids[0]].dim
        log(f"projective: {base} ({dim}D) ...")
        cols, rho = {}, {}
        for s in seeds:
            x = np.stack([initial_points(n, dim, "owen", seed=s + i) for i in range(r)])
            cols[f"sobol @{s}"] = analysis.projection_spectra(x, 2, fcut)[1].mean(1)
            rho[f"sobol @{s}"] = analysis.relative_radius(x)
            for i in ids:
                x = np.stack([e2e_apps.sample(n, filter=filt[i], seed=s + j) for j in range(r)])
                _, P, axes = analysis.projection_spectra(x, 2, fcut)
                cols[f"{i} @{s}"] = P.mean(1)
                rho[f"{i} @{s}"] = analysis.relative_radius(x)
        names = list(cols)
        print(f"\n{base} ({dim}D): rows = projection axes")
        print(f"{'axes':<7} " + " ".join(f"{nm:>19}" for nm in names) + "  "
              + "  ".join(f"{ids[0] + '/sobol @' + str(s):>24}" for s in seeds))
        for a, ax in enumerate(axes):
            print(f"{ax!s:<7} " + " ".join(f"{cols[nm][a]:>19.4f}" for nm in names) + "  "
                  + "  ".join(f"{cols[f'{ids[0]} @{s}'][a] / cols[f'sobol @{s}'][a]:>24.3f}" for s in seeds))
        print(f"{'max':<7} " + " ".join(f"{cols[nm].max():>19.4f}" for nm in names))
        print(f"{'ρ_min':<7} " + " ".join(f"{rho[nm][0]:>19.3f}" for nm in names) + "   (full-dimensional)")
        print(f"{'ρ_avg':<7} " + " ".join(f"{rho[nm][1]:>19.3f}" for nm in names))
        for s in seeds:
            for i in ids:
                p, sob, rho_min, ref = cols[f"{i} @{s}"], cols[f"sobol @{s}"], rho[f"{i} @{s}"][0], i != ids[0]
                tag = f"[{i} @{s}]"
                a = check(checks, f"{base} max projection P <= {PROJ_BAR} {tag}", p.max(), "<=",
                          PROJ_BAR, PROJ_GOAL, ref)
                b = check(checks, f"{base} share of projections below Sobol's {tag}", (p < sob).mean(), ">=", 1.0,
                          reference=ref)
                c = check(checks, f"{base} rho_min >= {PROJ_RHO_MIN} {tag}", rho_min, ">=", PROJ_RHO_MIN, reference=ref)
                print(f"  {tag}: max {p.max():.4f} <= {PROJ_BAR} {a} (goal <= {PROJ_GOAL} "
                      f"{'met' if p.max() <= PROJ_GOAL else 'not met'}); "
                      f"below Sobol in {int((p < sob).sum())}/{len(p)} "
                      f"projections {b}; ρ_min {rho_min:.3f} >= {PROJ_RHO_MIN} {c}")
        out.append({"filter": base, "ids": ids, "dim": dim, "n": n, "realisations": r, "fcut": fcut,
                    "axes": [list(a) for a in axes],
                    "projection_low_frequency_power": {k: v.tolist() for k, v in cols.items()},
                    "rho_full": {k: list(v) for k, v in rho.items()}})
    return out


# ----------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--filter", default="blue-d2", help="shipped filter id or .npz file (its bars are checked)")
    ap.add_argument("--compare", default="blue-d2.v1", help="a second filter measured beside --filter ('': none)")
    ap.add_argument("-n", type=int, default=1024, help="points per set in the main table")
    ap.add_argument("--realisations", type=int, default=10, help="sets per method in the main table")
    ap.add_argument("--lowf-n", type=int, nargs="*", default=[1024, 4096, 16384, 65536],
                    help="point counts of the low-frequency table (none: skip it)")
    ap.add_argument("--lowf-realisations", type=int, nargs="*", default=[16, 8, 4, 2],
                    help="sets per point count of the low-frequency table (one per --lowf-n)")
    ap.add_argument("--scaling-n", type=int, nargs="*", default=[256, 16384, 65536],
                    help="point counts of the scaling table (none: skip it)")
    ap.add_argument("--scaling-realisations", type=int, default=10, help="sets per point count in the scaling table")
    ap.add_argument("--projective", nargs="*", default=["blue-proj-d3", "blue-proj-d4", "blue-proj-d5"],
                    help="projective filters (short ids; their .v1 is shown beside; none: skip)")
    ap.add_argument("--projective-realisations", type=int, default=10, help="sets per projective filter and seed set")
    ap.add_argument("--v3-n", type=int, nargs="*", default=[1024, 16384, 65536, 1000000],
                    help="point counts of the Core v3 section (none: skip it)")
    ap.add_argument("--v3-realisations", type=int, nargs="*", default=[10, 4, 2, 1],
                    help="sets per point count of the Core v3 section, one per --v3-n")
    ap.add_argument("--seed", type=int, default=1000, help="first held-out seed (realisation i uses seed + i)")
    ap.add_argument("--seed2", type=int, default=5000, help="first seed of the second held-out set (-1: none)")
    ap.add_argument("--quick", action="store_true", help="smoke run: 4 sets, N <= 16384, 4 projective sets")
    ap.add_argument("--out", default="out", help="output folder")
    ap.add_argument("--json", default=None, help="JSON path (default <out>/bench_points.json)")
    ap.add_argument("-q", "--quiet", action="store_true", help="only the tables")
    args = ap.parse_args(argv)
    if args.quick:  # smaller defaults; options given explicitly stay as given
        quick = {"realisations": 4, "scaling_realisations": 4, "projective_realisations": 4,
                 "lowf_n": [1024, 4096, 16384], "lowf_realisations": [4, 2, 1], "scaling_n": [256, 16384]}
        for name, value in quick.items():
            if getattr(args, name) == ap.get_default(name):
                setattr(args, name, value)
    if args.n < 16 or args.realisations < 1:
        ap.error(f"need -n >= 16 and --realisations >= 1, got -n {args.n} --realisations {args.realisations}")
    if len(args.v3_realisations) != len(args.v3_n):
        ap.error(f"give one --v3-realisations per --v3-n, got {args.v3_realisations} for {args.v3_n}")
    if len(args.lowf_realisations) != len(args.lowf_n):
        ap.error(f"give one --lowf-realisations per --lowf-n, got {args.lowf_realisations} for {args.lowf_n}")
    if args.seed2 >= 0 and abs(args.seed2 - args.seed) < max(args.realisations, args.scaling_realisations,
                                                             args.projective_realisations, *args.lowf_realisations, 1):
        ap.error(f"--seed2 {args.seed2} overlaps the seeds from --seed {args.seed}; "
                 "choose a disjoint range (e.g. 5000)")
    out = Path(args.out)
    json_path = Path(args.json) if args.json else out / "bench_points.json"
    png_path = out / "bench_points.png"
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))

    filters = {}
    for name in [args.filter] + ([args.compare] if args.compare else []):
        try:
            filt = e2e_apps.load_filter(name)
        except (E2EError, OSError) as exc:
            print(f"bench_points: error: cannot load filter {name!r}: {exc}", file=sys.stderr)
            return 2
        if filt.dim != 2:
            print(f"bench_points: error: filter {name!r} is {filt.dim}D; this benchmark is 2D", file=sys.stderr)
            return 2
        filters[full_id(name)] = filt
    labels = list(filters)
    for filt in filters.values():
        e2e_apps.sample(args.n, filter=filt, seed=0)  # warm-up (imports, compiled kernels); not measured

    tdir = losses.targets_dir()
    try:
        target = losses.resolve_target("bnot", 2, args.n).values(args.n, 2, L1_FMAX)
        target_name = "bnot"
    except E2EError as exc:
        target, target_name = None, None
        log(f"note: no BNOT target table ({exc}); the L1 column is n/a")

    t_start = time.perf_counter()
    sets_of, checks = Sets(filters), []
    main_res, spectra, pcfs = main_table(args, labels, sets_of, target, tdir, checks, log)
    t_main = time.perf_counter() - t_start
    lowf = low_frequencies(args, labels, sets_of, tdir, checks, log) if args.lowf_n else []
    scale = scaling(args, labels, sets_of, checks, log) if args.scaling_n else []
    proj = projective(args, checks, log) if args.projective else []
    v3 = core_v3(args, labels, sets_of, tdir, checks, log) if args.v3_n else []

    for ref in (False, True):
        group = [c for c in checks if c["reference"] == ref]
        failed = [c for c in group if not c["pass"]]
        print(f"\n== Summary{' (reference filters, not held to the bars)' if ref else ''}: "
              f"{len(group) - len(failed)}/{len(group)} bars pass" + (":" if failed else ""))
        for c in failed:
            print(f"  FAIL {c['bar']}: {c['value']:.4g}")

    data = {
        "benchmark": "bench_points", "filter": str(args.filter), "compare": args.compare or None, "labels": labels,
        "n": args.n, "realisations": args.realisations, "seed": args.seed, "seed2": args.seed2,
        "torus": True, "l1_fmax": L1_FMAX, "target": target_name, "targets_dir": str(tdir),
        **main_res, "low_frequencies": lowf, "scaling": scale, "projective": proj, "core_v3": v3,
        "checks": checks,
        "seconds_main": round(t_main, 1), "seconds_total": round(time.perf_counter() - t_start, 1),
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "numpy": np.__version__, "package": getattr(e2e_apps, "__version__", "?")},
    }
    analysis.write_json(data, json_path)
    docpages.after_benchmark(json_path)
    plot(spectra, pcfs, target, args.n, png_path, labels, lowf, args.seed)
    print(f"\nwrote {json_path} and {png_path} ({data['seconds_total']:.0f} s)")
    return 0


def plot(spectra, pcfs, target, n, path, labels, lowf, seed):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(18, 5), dpi=100)
    a, b, c = fig.subplots(1, 3)
    scale = math.sqrt(n)
    colours = {"white": "0.6", "jitter": "C1", "sobol": "C4", "poisson": "C2", "bnot": "k"}
    colours.update({lab: col for lab, col in zip(labels, ("C3", "C0"))})
    for name, P in spectra.items():
        f = np.arange(1, len(P) + 1) / scale
        a.plot(f, P, lw=2.0 if name in labels else 1.0, color=colours.get(name), label=name)
    if target is not None:
        a.plot(np.arange(1, len(target) + 1) / scale, target, ls="--", lw=1.0, color="k", alpha=0.6,
               label="BNOT target")
    a.axhline(1.0, color="0.8", lw=0.6)
    top = max(2.2, 1.05 * max(float(np.max(P[: int(2 * scale)])) for P in spectra.values()))
    a.set(xlabel=r"frequency $f/\sqrt{N}$", ylabel="radial mean P(f)", xlim=(0, 2), ylim=(0, top),
          title=f"radial spectra, N = {n}")
    a.legend(fontsize=8, ncol=2)
    for name, (r, g) in pcfs.items():
        b.plot(r, g, lw=2.0 if name in labels else 1.0, color=colours.get(name), label=name)
    b.axhline(1.0, color="0.8", lw=0.6)
    b.set(xlabel="distance r / h  (h = 1/√N)", ylabel="g(r)", xlim=(0, 2.5), title="pair correlation")
    b.legend(fontsize=8)
    if lowf:
        ns = [row["n"] for row in lowf]
        for name in (*labels, "jitter"):
            m = [row["methods"][f"{name} @{seed}"] for row in lowf]
            c.errorbar(ns, [v["mean"] for v in m],
                       yerr=[[v["mean"] - v["min"] for v in m], [v["max"] - v["mean"] for v in m]],
                       marker="o", ms=4, lw=1.2, capsize=3, color=colours.get(name), label=name)
        bn = [(row["n"], row["methods"]["bnot"]["mean"]) for row in lowf if "bnot" in row["methods"]]
        if bn:
            c.plot(*zip(*bn), "kD", label="bnot")
        c.axhline(BAND_BAR, color="C3", ls="--", lw=0.8, label=f"bar {BAND_BAR:g}")
        c.axhline(BAND_GOAL, color="C3", ls=":", lw=0.8, label=f"goal {BAND_GOAL:g}")
        c.set(xscale="log", yscale="log", xlabel="N", ylabel="mean P over 1.5 < |f| < 6.5",
              title="low frequencies (mean, min..max over sets)")
        c.legend(fontsize=8)
    fig.tight_layout()
    analysis.save_figure(fig, path)


if __name__ == "__main__":
    raise SystemExit(main())
