#!/usr/bin/env python
"""Monte Carlo integration error against N: learned blue noise side by side with the standard samplers.

For N = 64 … 4096 (powers of two) and six families of random 2D integrands with exactly known
integrals (:class:`e2e_apps.analysis.IntegrandFamily`), the MSE of the sample mean, averaged over
the integrands and over the realisations of each sampler, all in the same run:

========================  ===================================================================
narrow Gaussian           σ log-uniform in 0.02–0.05; periodic (wrapped on the torus) or not
wide Gaussian             σ log-uniform in 0.15–0.5;  periodic (wrapped on the torus) or not
Heaviside, periodic       indicators of disks on the torus, radius 0.1–0.4 (no border)
Heaviside, non-periodic   half-planes through a random point with a random normal
========================  ===================================================================

Samplers: ``white`` (uniform random), ``jitter`` (jittered, one point per stratum; at N that are
not squares, 128, 512 and 2048, the strata come from slabs of near-equal counts and are less even,
which shows as bumps in its curves),
``owen`` (Sobol with nested uniform scrambling, a new scramble per realisation), ``bnot`` (the
fixed BNOT sets in ``<targets>/pointsets/bnot-d2-n*``: only at the N they exist for, 256 and
1024 at the time of writing, 10 sets each) and ``ours`` (``e2e_apps.sample(N, --filter)``).

Seeds: realisation ``i`` of a sampler uses the seed ``--seed + i`` (default 1000, at every N), held
out from training (whose sets came from the seed lists ``(0, step)`` and ``(2, step)``); the
integrands use ``--integrand-seed``.

Tables: the MSE of each sampler as a ratio to the exact white-noise expectation
``mean Var(f) / N`` (so white noise ≈ 1; lower is better) at every N, the convergence slope
(least-squares fit of log MSE against log N; white noise: -1), and ``ours / jitter`` and
``ours / bnot`` ratios. A verdict lists where each goal holds and, plainly, where toroidal blue
noise loses. Writes ``<out>/integration.png`` (MSE against N, log-log, one panel per integrand
family) and ``<out>/bench_integration.json``.

Then the "Core v2" bar (``--bar-ns``, N = 256 … 65536; skip with ``--bar-ns``): periodic Gaussians of
one width σ = 0.08 at 1024 random centres (random shifts), for ``--filter`` (``blue-d2``, now v3),
``--compare`` (``blue-d2.v1``), jittered and BNOT, on the seeds ``--seed + i`` and, beside them, a
second held-out set ``--seed2 + i`` (default 5000); 32 sets per N up to 16384, 16 at 32768, 8 at
65536. Bars: ours <= 0.2× jittered's MSE at every N (goal 0.05×), <= 30× BNOT's at N = 1024 (goal
3×). Spread: min..max over the sets of each set's MSE over jittered's mean. Up to 65536 points the
direct evaluation (N × integrands × images) is too slow, so the same integrands (the
:class:`~e2e_apps.analysis.IntegrandFamily` with its centres and σ) are evaluated through their
Fourier series, exactly: with ``S_k = Σ_j exp(-2πi k·x_j)`` and ``ĝ(k) = 2πσ² exp(-2π²σ²|k|²)``
the error of the sample mean at centre ``c`` is ``(2/N) Re Σ_k ĝ(k) e^{-2πi k·c} conj(S_k)`` over
one of each ``±k``, ``0 < |k| <= 15`` (``ĝ`` at 15 is 4e-13 of ``ĝ(0)``); the run checks this against
the direct evaluation at N = 1024. ``exact`` is the same MSE averaged over all shifts,
``(2/N²) Σ_k ĝ(k)² |S_k|²`` (no integrand noise).

Then the "Core v3" bar (``--v3-ns``, N = 1024, 4096, 16384; 16, 16, 8 sets per seed set): the MSE as a
ratio to jittered's for periodic Gaussians of widths 0.01, 0.02, 0.04 and 0.08 (averaged over all
centres, exactly, from ``S_k`` on a NUFFT grid: ``analysis.measures.mode_sums``) and for ``--bar-integrands``
half-planes with integer normals (:class:`V3Integrands`), for both filters, Owen-scrambled Sobol,
jittered and BNOT (N = 1024). Bars: ``--filter`` at or below Sobol for every integrand, N and seed
set; at N = 1024 within 1.2× of BNOT (goal 0.8×).

Usage::

    python scripts/bench/bench_integration.py --out docs
    python scripts/bench/bench_integration.py --realisations 8 --integrands 64 --out out   # quicker
    python scripts/bench/bench_integration.py --quick --out out     # smoke run: few sets, bar up to N = 16384
    python scripts/bench/bench_integration.py --ns --out out        # only the Core v2 bar
"""
import math
import sys
from pathlib import Path

import numpy as np

import docpages  # scripts/bench/docpages.py: rewrites the docs tables from this benchmark's JSON
from tqdm import tqdm

import e2e_apps
from e2e_apps import analysis
from e2e_apps.analysis import measures
from e2e_apps.cli.common import entry, parser
from e2e_apps.training import losses
from e2e_apps.core.points import initial_points
from e2e_apps.errors import InputError
from e2e_apps.names import find_filter

#: (key, label, kind, periodic, widths)
FAMILIES = [
    ("gauss-narrow-per", "narrow Gaussian, periodic", "gaussian", True, (0.02, 0.05)),
    ("gauss-narrow-np", "narrow Gaussian, non-periodic", "gaussian", False, (0.02, 0.05)),
    ("gauss-wide-per", "wide Gaussian, periodic", "gaussian", True, (0.15, 0.5)),
    ("gauss-wide-np", "wide Gaussian, non-periodic", "gaussian", False, (0.15, 0.5)),
    ("heavi-per", "Heaviside (disks), periodic", "disk", True, (0.1, 0.4)),
    ("heavi-np", "Heaviside (half-planes), non-periodic", "heaviside", False, None),
]
METHODS = ("white", "jitter", "owen", "bnot", "ours")
BAR_SIGMA, BAR_K = 0.08, 15  # Core v2 bar: width of its Gaussians; highest |k| of their Fourier series
BAR_JITTER, BAR_JITTER_GOAL, BAR_BNOT, BAR_BNOT_GOAL, BAR_BNOT_N = 0.2, 0.05, 30.0, 3.0, 1024


def bar_realisations(n):
    """Sets per N in the bar: 32 up to N = 16384, then halving (8 at 65536)."""
    return int(min(32, max(8, 2**19 // n)))


class ShiftedGaussians:
    """The periodic Gaussians of an :class:`analysis.IntegrandFamily` (width ``BAR_SIGMA``, random
    centres) integrated through their Fourier series (module docstring): ``mse(x)`` is the MC
    MSE over the integrands, ``exact(x)`` its average over all shifts, both from one set of mode sums."""

    def __init__(self, count, seed):
        self.family = analysis.IntegrandFamily("gaussian", 2, count, seed, True, (BAR_SIGMA, BAR_SIGMA))
        K = BAR_K
        k = np.indices((2 * K + 1, K + 1)).reshape(2, -1).T - [K, 0]  # kx in -K..K, ky in 0..K
        self.half = ((k[:, 1] > 0) | (k[:, 0] > 0)) & ((k * k).sum(1) <= K * K)  # one of each ±k, 0 < |k| <= K
        k = k[self.half]
        s2 = self.family.sigma[:, None] ** 2
        self.coef = (2 * math.pi * s2 * np.exp(-2 * math.pi**2 * s2 * (k * k).sum(1))
                     * np.exp(-2j * math.pi * self.family.centre @ k.T))  # (integrands, modes)
        self.weight = (2 * math.pi * BAR_SIGMA**2) ** 2 * np.exp(-4 * math.pi**2 * BAR_SIGMA**2 * (k * k).sum(1))

    def mode_sums(self, x):
        """``S_k`` at the modes, direct sums in float64 (separable: ``E_x^T E_y``)."""
        ex = np.exp(-2j * math.pi * np.outer(x[:, 0], np.arange(-BAR_K, BAR_K + 1)))
        ey = np.exp(-2j * math.pi * np.outer(x[:, 1], np.arange(0, BAR_K + 1)))
        return (ex.T @ ey).ravel()[self.half]

    def __call__(self, x):
        """``(mse, exact)`` of one set ``(N, 2)``."""
        S, n = self.mode_sums(x), len(x)
        err = 2 / n * (self.coef * np.conj(S)).real.sum(1)
        return float(np.mean(err**2)), float(2 / n**2 * np.sum(self.weight * np.abs(S) ** 2))

    def direct(self, x):
        """The MC MSE by evaluating the integrands at the points (the cross-check)."""
        return float(((self.family(x).mean(1) - self.family.integrals) ** 2).mean())


def core_bar(args, labels, filters, bnot):
    """The Core v2 integration bar: per N, method and seed set, the per-set ``(mse, exact)``."""
    gauss = ShiftedGaussians(args.bar_integrands, args.integrand_seed)
    seeds = [args.seed] + ([args.seed2] if args.seed2 >= 0 else [])
    rows = []
    for n in tqdm(args.bar_ns, desc="Core v2 bar: N", disable=args.quiet):
        r = bar_realisations(n) if args.bar_realisations is None else args.bar_realisations
        row = {"n": n, "realisations": r, "sets": {}}
        for s in seeds:
            for m in (*labels, "jitter"):
                x = (np.stack([e2e_apps.sample(n, filter=filters[m], seed=s + i) for i in range(r)]) if m in filters
                     else initial_points(n, 2, "jitter", seed=s, batch=r))
                row["sets"][f"{m} @{s}"] = [gauss(a) for a in x]
                if n == BAR_BNOT_N and s == seeds[0]:
                    row.setdefault("direct_check", {})[m] = [(gauss(a)[0], gauss.direct(a)) for a in x[:4]]
        if n in bnot:
            row["sets"]["bnot"] = [gauss(a) for a in np.mod(bnot[n], 1.0)]
        rows.append(row)
    return rows, gauss.family.white_noise_mse


V3_SIGMAS, V3_NORMAL, V3_BNOT, V3_BNOT_GOAL = (0.01, 0.02, 0.04, 0.08), 8, 1.2, 0.8


def v3_realisations(n):
    """Sets per N and seed set in the Core v3 bar: 16 up to N = 4096, then 8."""
    return 16 if n <= 4096 else 8


class V3Integrands:
    """The Core v3 bar's integrands on the torus. Periodic Gaussians of width ``σ`` (V3_SIGMAS): the
    MSE averaged over all centres, exactly, ``Σ_{k≠0} ĝ(k)² |S_k|² / N²`` with ``ĝ(k) =
    exp(-2π²σ²|k|²)`` (integral 1) over ``|k_d| <= 1/σ_min`` (``ĝ²`` there: 7e-18). Half-planes with
    integer normals (the half-planes that are periodic): ``f(x) = [frac(n·x + φ) < 1/2]``, ``n``
    uniform over the integer vectors with ``0 < |n| <= V3_NORMAL`` (one of each ``±n``), ``φ``
    uniform; ``count`` of them, evaluated at the points (integral 1/2)."""

    def __init__(self, count, seed):
        rng = np.random.default_rng([seed, 27])
        g = np.indices((2 * V3_NORMAL + 1,) * 2).reshape(2, -1).T - V3_NORMAL
        r2 = (g * g).sum(1)
        g = g[(r2 > 0) & (r2 <= V3_NORMAL**2) & ((g[:, 0] > 0) | ((g[:, 0] == 0) & (g[:, 1] > 0)))]
        self.normals = g[rng.integers(0, len(g), count)].astype(np.float64)  # (count, 2)
        self.phase = rng.random(count)
        self.K = int(math.ceil(1.0 / min(V3_SIGMAS)))
        r2 = measures.grid_radii(self.K) ** 2
        self.weights = {s: np.exp(-4 * math.pi**2 * s * s * r2) for s in V3_SIGMAS}
        for w in self.weights.values():
            w[self.K, self.K] = 0.0  # DC: the integral itself

    def __call__(self, x):
        """``{integrand: MSE}`` of one set ``(N, 2)``: ``gauss-σ`` for each width and ``halfplanes``."""
        n = len(x)
        P = np.abs(measures.mode_sums(x, self.K)) ** 2
        out = {f"gauss-{s:g}": float((w * P).sum() / n**2) for s, w in self.weights.items()}
        err = np.concatenate([(((x @ nn.T + ph) % 1.0) < 0.5).mean(0) - 0.5 for nn, ph in
                              zip(np.array_split(self.normals, 8), np.array_split(self.phase, 8))])
        out["halfplanes"] = float(np.mean(err**2))
        return out


def core_v3_bar(args, labels, filters, bnot):
    """The Core v3 integration bar: per N in ``--v3-ns``, method and seed set, the mean MSE over the
    sets of each :class:`V3Integrands` integrand, beside Owen-scrambled Sobol, jittered and BNOT."""
    fam = V3Integrands(args.bar_integrands, args.integrand_seed)
    seeds = [args.seed] + ([args.seed2] if args.seed2 >= 0 else [])
    rows = []
    for n in tqdm(args.v3_ns, desc="Core v3 bar: N", disable=args.quiet):
        r = v3_realisations(n)
        row = {"n": n, "realisations": r, "mse": {}}
        for s in seeds:
            for m in (*labels, "owen", "jitter"):
                x = (np.stack([e2e_apps.sample(n, filter=filters[m], seed=s + i) for i in range(r)]) if m in filters
                     else initial_points(n, 2, m, seed=s, batch=r))
                per = [fam(a) for a in x]
                row["mse"][f"{m} @{s}"] = {k: float(np.mean([p[k] for p in per])) for k in per[0]}
        if n in bnot:
            per = [fam(a) for a in np.mod(bnot[n], 1.0)]
            row["mse"]["bnot"] = {k: float(np.mean([p[k] for p in per])) for k in per[0]}
        rows.append(row)
    return rows


def v3_report(rows, labels, seeds):
    """Print the Core v3 table (MSE / jittered's, same seed set) and return its bars."""
    main, checks = labels[0], []
    keys = [f"gauss-{s:g}" for s in V3_SIGMAS] + ["halfplanes"]
    print("\n## Core v3 bar: MSE / jittered's MSE (same seeds; lower is better); periodic Gaussians averaged over "
          f"all centres (exact), half-planes with integer normals 0 < |n| <= {V3_NORMAL}")
    print("| N | sets | sampler | seeds | " + " | ".join(keys) + " |")
    print("|---:|---:|---|---:|" + "---:|" * len(keys))
    for row in rows:
        n = row["n"]
        for name, mse in row["mse"].items():
            s = name.rsplit("@", 1)[1] if "@" in name else str(seeds[0])
            jit = row["mse"][f"jitter @{s}"]
            print(f"| {n} | {row['realisations'] if '@' in name else 10} | {name.split(' @')[0]} | "
                  f"{s if '@' in name else 'fixed'} | " + " | ".join(f"{mse[k] / jit[k]:.3g}" for k in keys) + " |")
        for m in labels:
            for s in seeds:
                ours, owen = row["mse"][f"{m} @{s}"], row["mse"][f"owen @{s}"]
                for k in keys:
                    checks.append((f"N={n} {k} {m} @{s} MSE / owen <= 1", ours[k] / owen[k], "<=", 1.0, 1.0, m != main))
                if "bnot" in row["mse"]:
                    for k in keys:
                        checks.append((f"N={n} {k} {m} @{s} MSE / bnot <= {V3_BNOT}", ours[k] / row["mse"]["bnot"][k],
                                       "<=", V3_BNOT, V3_BNOT_GOAL, m != main))
    print("\n| bar | value | limit | verdict | goal |")
    print("|---|---:|---:|---|---|")
    out = []
    for name, v, op, bar, goal, ref in checks:
        ok, met = v <= bar, v <= goal
        print(f"| {name}{' (reference)' if ref else ''} | {v:.3g} | {op} {bar:g} | {'PASS' if ok else 'FAIL'} | "
              f"{op} {goal:g}: {'met' if met else 'not met'} |")
        out.append({"bar": name, "value": float(v), "op": op, "limit": bar, "goal": goal, "pass": bool(ok),
                    "goal_met": bool(met), "reference": ref})
    main_fail = [c for c in out if not c["pass"] and not c["reference"]]
    print(f"\nCore v3 bar, {main}: {sum(not c['reference'] for c in out) - len(main_fail)}/"
          f"{sum(not c['reference'] for c in out)} pass" + "".join(f"\n  FAIL {c['bar']}: {c['value']:.3g}"
                                                            for c in main_fail))
    return out


def bar_report(rows, labels, seeds, white_mse):
    """Print the bar tables; returns the bars, each a dict with its verdict (``reference``: a
    ``--compare`` filter, shown but not held to the bar)."""
    main, checks = labels[0], []

    def stats(row, key, col=0):  # per-set MSE (col 0) or shift-averaged MSE (col 1); None if absent
        return np.array([t[col] for t in row["sets"][key]]) if key in row["sets"] else None

    print(f"\n## Core v2 bar: periodic Gaussians σ = {BAR_SIGMA}, random centres; MSE as a ratio to jittered's "
          f"(mean [min..max over the sets] of set MSE / jitter mean MSE, same seeds); exact = averaged over all shifts")
    cols = [f"{m} @{s}" for m in labels for s in seeds]
    print("| N | sets | jitter MSE | jitter / white | " + " | ".join(f"{c} / jitter" for c in cols)
          + f" | {main} exact / jitter | bnot / jitter | {main} / bnot |")
    print("|---:|---:|---:|---:|" + "---:|" * (len(cols) + 3))
    for row in rows:
        n, cells = row["n"], []
        jit = {s: stats(row, f"jitter @{s}").mean() for s in seeds}
        for c in cols:
            v = stats(row, c) / jit[int(c.rsplit("@", 1)[1])]
            cells.append(f"{v.mean():.2e} [{v.min():.1e}..{v.max():.1e}]")
        exact = stats(row, f"{main} @{seeds[0]}", 1).mean() / stats(row, f"jitter @{seeds[0]}", 1).mean()
        b = stats(row, "bnot")
        vb = "—" if b is None else f"{b.mean() / jit[seeds[0]]:.3g}"
        ob = stats(row, f"{main} @{seeds[0]}") / b.mean() if b is not None else None
        ob_cell = "—" if ob is None else f"{ob.mean():.3g} [{ob.min():.2g}..{ob.max():.2g}]"
        print(f"| {n} | {row['realisations']} | {jit[seeds[0]]:.3g} | {jit[seeds[0]] / white_mse(n):.3g} | "
              + " | ".join(cells) + f" | {exact:.2e} | {vb} | {ob_cell} |")
        for m in labels:
            ref = m != main
            for s in seeds:
                v = stats(row, f"{m} @{s}").mean() / jit[s]
                checks.append((f"N={n} {m} @{s} MSE / jitter <= {BAR_JITTER}", v, "<=",
                               BAR_JITTER, BAR_JITTER_GOAL, ref))
            if b is not None and n == BAR_BNOT_N:
                v = stats(row, f"{m} @{seeds[0]}").mean() / b.mean()
                checks.append((f"N={n} {m} @{seeds[0]} MSE / bnot <= {BAR_BNOT}", v, "<=",
                               BAR_BNOT, BAR_BNOT_GOAL, ref))
    for row in rows:
        if "direct_check" in row:
            dev = max(abs(a / d - 1) for pairs in row["direct_check"].values() for a, d in pairs)
            print(f"\nFourier-series MSE against direct evaluation of the same integrands at N = {row['n']} "
                  f"(first 4 sets of each method): largest relative difference {dev:.1e}")
    print("\n| bar | value | limit | verdict | goal |")
    print("|---|---:|---:|---|---|")
    out = []
    for name, v, op, bar, goal, ref in checks:
        ok = v <= bar
        met = v <= goal
        print(f"| {name}{' (reference)' if ref else ''} | {v:.3g} | {op} {bar:g} | {'PASS' if ok else 'FAIL'} | "
              f"{op} {goal:g}: {'met' if met else 'not met'} |")
        out.append({"bar": name, "value": float(v), "op": op, "limit": bar, "goal": goal, "pass": bool(ok),
                    "goal_met": bool(met), "reference": ref})
    return out


def full_id(name):
    """The shipped id a filter name resolves to (``blue-d2`` -> ``blue-d2.v3``); a file: its stem."""
    entry = find_filter(name)
    return entry["id"] if entry else Path(str(name)).stem


def bnot_sets():
    """``{N: (S, N, 2) array}`` of the BNOT point sets found under the targets folder."""
    out = {}
    for folder in sorted((losses.targets_dir() / "pointsets").glob("bnot-d2-n*")):
        try:
            out[int(folder.name.rsplit("-n", 1)[1])] = losses.load_pointsets(folder)
        except (InputError, ValueError, OSError):
            continue
    return out


def generate(method, n, r, seed, filt, bnot):
    """``(r, n, 2)`` point sets of ``method`` (BNOT: its fixed sets, or None if there are none at n)."""
    if method == "bnot":
        return bnot.get(n)
    if method == "ours":
        return np.stack([e2e_apps.sample(n, filter=filt, seed=seed + i) for i in range(r)])
    init = {"white": "random", "jitter": "jitter", "owen": "owen"}[method]
    return initial_points(n, 2, init, seed=seed, batch=r)


def slope(ns, mse):
    """Least-squares slope of log MSE against log N over the finite entries (None below 2)."""
    ns, mse = np.asarray(ns, float), np.asarray(mse, float)
    ok = np.isfinite(mse) & (mse > 0)
    if ok.sum() < 2:
        return None
    return float(np.polyfit(np.log(ns[ok]), np.log(mse[ok]), 1)[0])


def fmt(v, spec=".3f"):
    return "—" if v is None or not np.isfinite(v) else format(v, spec)


def plot(results, ns, path, bar_rows, labels, seed):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(17, 7.5), dpi=90)
    grid = fig.subplots(2, 4)
    axes = grid[:, :3].T.ravel()  # columns: narrow, wide, Heaviside; rows: periodic, not
    styles = {"white": ("0.5", "o"), "jitter": ("C0", "s"), "owen": ("C2", "^"), "bnot": ("C1", "D"),
              "ours": ("C3", "*")}
    if bar_rows:  # last column: the Core v2 bar (MSE, and the ratio to jittered)
        top, bottom = grid[:, 3]
        bns = [row["n"] for row in bar_rows]
        mean = {m: [np.mean([t[0] for t in row["sets"][f"{m} @{seed}"]]) for row in bar_rows]
                for m in (*labels, "jitter")}
        for m, (c, mk) in zip((*labels, "jitter"), (("C3", "*"), ("C4", "v"), ("C0", "s"))):
            top.loglog(bns, mean[m], color=c, marker=mk, ms=4, lw=1.2, label=m)
            if m != "jitter":
                bottom.loglog(bns, np.array(mean[m]) / mean["jitter"], color=c, marker=mk, ms=4, lw=1.2,
                              label=f"{m} / jitter")
        b = [(row["n"], np.mean([t[0] for t in row["sets"]["bnot"]])) for row in bar_rows if "bnot" in row["sets"]]
        if b:
            top.loglog(*zip(*b), "D", color="C1", label="bnot")
        bottom.axhline(BAR_JITTER, color="k", ls="--", lw=0.8, label=f"bar {BAR_JITTER}")
        bottom.axhline(BAR_JITTER_GOAL, color="k", ls=":", lw=0.8, label=f"goal {BAR_JITTER_GOAL}")
        top.set(title=f"Core v2 bar: periodic Gaussian σ = {BAR_SIGMA}", xlabel="N", ylabel="MSE")
        bottom.set(title="MSE / jittered's", xlabel="N", ylabel="ratio")
        for ax in (top, bottom):
            ax.grid(True, which="major", lw=0.3)
            ax.legend(fontsize=7)
    else:
        for ax in grid[:, 3]:
            ax.set_visible(False)
    for ax, (key, label, *_rest) in zip(axes, FAMILIES):
        res = results[key]
        if not ns:
            ax.set_visible(False)
            continue
        for m in METHODS:
            mse = np.array([np.nan if v is None else v for v in res[m]["mse"]])
            if not np.isfinite(mse).any():
                continue
            c, mk = styles[m]
            s = res[m]["slope"]
            ax.loglog(ns, mse, color=c, marker=mk, ms=4, lw=1.2, label=f"{m} ({fmt(s, '.2f')})" if s is not None else m)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("N")
        ax.set_ylabel("MSE")
        ax.grid(True, which="major", lw=0.3)
        ax.legend(fontsize=7, title="sampler (slope)", title_fontsize=7)
    fig.suptitle("Monte Carlo integration error against N (2D); BNOT exists at fixed N only")
    fig.tight_layout()
    analysis.save_compact_figure(fig, path)


def run(argv):
    ap = parser("bench_integration", __doc__.split("\n\n")[0])
    ap.add_argument("--filter", default="blue-d2", help="shipped filter id or .npz file ('ours')")
    ap.add_argument("--compare", default="blue-d2.v1",
                    help="a second filter beside --filter in the Core v2 bar ('': none)")
    ap.add_argument("--ns", type=int, nargs="*", default=[64, 128, 256, 512, 1024, 2048, 4096],
                    help="point counts of the six families (none: skip them)")
    ap.add_argument("--realisations", type=int, default=32, help="sets per sampler and N (BNOT: all its sets)")
    ap.add_argument("--integrands", type=int, default=256, help="random integrands per family")
    ap.add_argument("--bar-ns", type=int, nargs="*", default=[2**e for e in range(8, 17)],
                    help="point counts of the Core v2 bar (none: skip it)")
    ap.add_argument("--v3-ns", type=int, nargs="*", default=[1024, 4096, 16384],
                    help="point counts of the Core v3 bar (none: skip it)")
    ap.add_argument("--bar-realisations", type=int, default=None,
                    help="sets per N and seed set in the bar (default: 32 up to N = 16384, 16 at 32768, 8 at 65536)")
    ap.add_argument("--bar-integrands", type=int, default=1024, help="random shifts (integrands) in the bar")
    ap.add_argument("--seed", type=int, default=1000,
                    help="first held-out seed of the samplers (realisation i: seed + i)")
    ap.add_argument("--seed2", type=int, default=5000, help="first seed of the bar's second held-out set (-1: none)")
    ap.add_argument("--integrand-seed", type=int, default=0, help="seed of the random integrands")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 4 sets and 64 integrands per family, bar up to N = 16384 with 4 sets")
    ap.add_argument("--out", default="out", help="output folder (integration.png, bench_integration.json)")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.quick:  # smaller defaults; options given explicitly stay as given
        quick = {"realisations": 4, "integrands": 64, "bar_ns": [256, 1024, 4096, 16384], "bar_realisations": 4}
        for name, value in quick.items():
            if getattr(args, name) == ap.get_default(name):
                setattr(args, name, value)
    for name in ("realisations", "integrands", "bar_integrands"):
        if getattr(args, name) < 1:
            raise InputError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.bar_realisations is not None and args.bar_realisations < 1:
        raise InputError(f"--bar-realisations must be >= 1, got {args.bar_realisations}")
    if min(args.ns + args.bar_ns, default=4) < 4:
        raise InputError(f"--ns and --bar-ns must all be >= 4, got {args.ns} and {args.bar_ns}")
    most = max([args.realisations] + [args.bar_realisations or bar_realisations(n) for n in args.bar_ns])
    if args.seed2 >= 0 and abs(args.seed2 - args.seed) < most:
        raise InputError(f"--seed2 {args.seed2} overlaps the seeds from --seed {args.seed}; "
                         "choose a disjoint range (e.g. 5000)")
    ns = sorted(set(args.ns))
    filters = {}
    for name in [args.filter] + ([args.compare] if args.compare else []):
        f = e2e_apps.load_filter(name)
        if f.dim != 2:
            raise InputError(f"filter {name!r} is {f.dim}D; this benchmark is 2D (e.g. --filter blue-d2)")
        filters[full_id(name)] = f
    labels = list(filters)
    filt = filters[labels[0]]
    for f in filters.values():
        e2e_apps.sample(256, filter=f, seed=0)  # warm-up (compiled kernels); not measured
    bnot = bnot_sets()
    families = {key: analysis.IntegrandFamily(kind, 2, args.integrands, args.integrand_seed, periodic, widths)
                for key, _, kind, periodic, widths in FAMILIES}
    results = {key: {m: {"mse": [], "stderr": []} for m in METHODS} for key, *_ in FAMILIES}
    white_expect = {key: [fam.white_noise_mse(n) for n in ns] for key, fam in families.items()}
    bar = tqdm(total=len(ns) * len(METHODS), desc="samplers × N", disable=args.quiet)
    for n in ns:
        for m in METHODS:
            x = generate(m, n, args.realisations, args.seed, filt, bnot)
            for key, fam in families.items():
                if x is None:
                    results[key][m]["mse"].append(None)
                    results[key][m]["stderr"].append(None)
                    continue
                per_set = np.array([((fam(a).mean(1) - fam.integrals) ** 2).mean() for a in x])
                results[key][m]["mse"].append(float(per_set.mean()))
                results[key][m]["stderr"].append(float(per_set.std(ddof=1) / math.sqrt(len(per_set)))
                                                 if len(per_set) > 1 else None)
            bar.update()
    bar.close()
    for key in results:
        for m in METHODS:
            results[key][m]["slope"] = slope(ns, [np.nan if v is None else v for v in results[key][m]["mse"]])

    bnot_ns = sorted(k for k in bnot if k in ns)
    lines = family_report(results, ns, args, bnot, bnot_ns, white_expect) if ns else []
    bar_rows, bar_checks = [], []
    if args.bar_ns:
        bar_rows, white_mse = core_bar(args, labels, filters, bnot)
        seeds = [args.seed] + ([args.seed2] if args.seed2 >= 0 else [])
        bar_checks = bar_report(bar_rows, labels, seeds, white_mse)

    v3_rows, v3_checks = [], []
    if args.v3_ns:
        v3_rows = core_v3_bar(args, labels, filters, bnot)
        v3_checks = v3_report(v3_rows, labels, [args.seed] + ([args.seed2] if args.seed2 >= 0 else []))

    out = Path(args.out)
    plot(results, ns, out / "integration.png", bar_rows, labels, args.seed)
    analysis.write_json({"ns": ns, "filter": args.filter, "compare": args.compare or None, "labels": labels,
                         "realisations": args.realisations, "integrands": args.integrands, "seed": args.seed,
                         "seed2": args.seed2, "integrand_seed": args.integrand_seed, "bnot_n": bnot_ns,
                         "families": {k: {"label": lab, "kind": kd, "periodic": p, "widths": w}
                                      for k, lab, kd, p, w in FAMILIES},
                         "white_noise_mse": white_expect, "results": results, "verdict": lines,
                         "core_v2_bar": {"sigma": BAR_SIGMA, "fourier_kmax": BAR_K, "integrands": args.bar_integrands,
                                         "rows": bar_rows, "checks": bar_checks},
                         "core_v3_bar": {"sigmas": list(V3_SIGMAS), "normal_max": V3_NORMAL,
                                         "integrands": args.bar_integrands, "rows": v3_rows, "checks": v3_checks}},
                        out / "bench_integration.json")
    docpages.after_benchmark(out / "bench_integration.json")
    print(f"\nwrote {out / 'integration.png'} and {out / 'bench_integration.json'}", file=sys.stderr)


def family_report(results, ns, args, bnot, bnot_ns, white_expect):
    print(f"# MC integration MSE / exact white-noise MSE (lower is better); {args.integrands} integrands per family, "
          f"{args.realisations} sets per sampler and N; "
          f"BNOT: fixed sets at N = {', '.join(map(str, bnot_ns)) or 'none found'}"
          f" ({', '.join(f'{len(bnot[k])} sets' for k in bnot_ns)}); ours = {args.filter}; slope = least-squares fit "
          f"of log MSE on log N over the N a sampler has (BNOT: {len(bnot_ns)} N)")
    for key, label, *_ in FAMILIES:
        res = results[key]
        print(f"\n## {label}")
        print("| sampler | " + " | ".join(f"N={n}" for n in ns) + " | slope |")
        print("|---|" + "---:|" * (len(ns) + 1))
        for m in METHODS:
            cells = [fmt(v / w if v is not None else None, ".3g") for v, w in zip(res[m]["mse"], white_expect[key])]
            print(f"| {m} | " + " | ".join(cells) + f" | {fmt(res[m]['slope'], '.2f')} |")
        for other in ("jitter", "bnot"):
            cells = [fmt(a / b if a is not None and b is not None else None, ".2f")
                     for a, b in zip(res["ours"]["mse"], res[other]["mse"])]
            print(f"| ours / {other} | " + " | ".join(cells) + " | |")

    print("\n## Verdict")
    lines = verdict(results, ns)
    for line in lines:
        print(f"- {line}")
    return lines


def _where(ns, mask):
    picked = [str(n) for n, ok in zip(ns, mask) if ok]
    return "all N" if len(picked) == len(ns) else ("N = " + ", ".join(picked) if picked else "no N")


def verdict(results, ns):
    """Plain sentences, computed from the measured MSEs: the goals and where blue noise loses."""
    lines = []
    label = {k: lab for k, lab, *_ in FAMILIES}

    def mse(key, m):
        return np.array([np.nan if v is None else v for v in results[key][m]["mse"]])

    for key in ("gauss-narrow-per", "gauss-narrow-np"):
        win = mse(key, "ours") < mse(key, "jitter")
        lines.append(f"goal 'ours beats jittered on narrow Gaussians' — {label[key]}: "
                     f"{'met' if win.all() else 'NOT met'} (ours lower at {_where(ns, win)})")
        ratio = mse(key, "ours") / mse(key, "jitter")
        best = int(np.nanargmin(ratio))
        if ratio[-1] > 2 * ratio[best]:  # the margin shrinks with N: report the trend plainly
            lines.append(f"{label[key]}: the margin shrinks with N — ours / jittered rises from {ratio[best]:.2f} "
                         f"at N = {ns[best]} to {ratio[-1]:.2f} at N = {ns[-1]}; ours' MSE falls only like "
                         f"N^{slope(ns[best:], mse(key, 'ours')[best:]):.2f} there (jittered: "
                         f"N^{slope(ns[best:], mse(key, 'jitter')[best:]):.2f}), so jittered overtakes it at larger N")
    below = [(label[k], mse(k, "ours") < mse(k, "white")) for k, *_ in FAMILIES]
    ok = all(b.all() for _, b in below)
    lines.append("goal 'ours below white noise everywhere': " + ("met (every family, every N)" if ok else
                 "NOT met: " + "; ".join(f"{lab}: lower only at {_where(ns, b)}" for lab, b in below if not b.all())))
    for key, *_ in FAMILIES:
        for m in ("bnot", "ours"):
            a, j = mse(key, m), mse(key, "jitter")
            have = np.isfinite(a)
            lose = have & (j < a)
            if lose.any():
                worst = np.nanmax(np.where(lose, a / j, np.nan))
                lines.append(f"toroidal blue noise loses — {label[key]}: jittered beats {m} at {_where(ns, lose)}"
                             + (f" (of the N where {m} exists)" if not have.all() else "")
                             + f", by up to {worst:.2f}×")
        o, own = mse(key, "ours"), mse(key, "owen")
        lose = own < o
        if lose.any():
            lines.append(f"{label[key]}: Owen-scrambled Sobol beats ours at {_where(ns, lose)}, "
                         f"by up to {np.nanmax(np.where(lose, o / own, np.nan)):.2f}×")
    return lines


run.__module__ = "scripts.bench_integration"  # errors read "e2e-bench_integration: error: ..."
main = entry(run)

if __name__ == "__main__":
    main()
