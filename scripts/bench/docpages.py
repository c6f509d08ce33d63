"""Write the measured tables of `docs/*.md` from the JSON files the benchmarks write.

A page marks each table it takes from a benchmark::

    <!-- generated: speed (scripts/bench/docpages.py, from bench_speed.json) -->
    ...
    <!-- end generated -->

Each benchmark calls `refresh()` after writing its JSON into `docs/`, so its page follows its numbers;
`python scripts/bench/docpages.py` rewrites every block from the JSON that is there, and `--check` exits 1
naming each block that differs from its JSON (the test suite runs it, so no page drifts from its data).
Prose around a block says what the numbers mean; it does not repeat them.

    python scripts/bench/docpages.py [--check] [--docs docs]
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs"
BLOCK = re.compile(r"(<!-- generated: (?P<name>[\w-]+) \(scripts/bench/docpages\.py, from (?P<src>[\w./-]+)\) -->\n)"
                   r"(?P<body>.*?)(<!-- end generated -->)", re.S)
RENDERERS = {}


def renders(name):
    """Register `fn(data: dict) -> markdown` as the renderer of block `name`."""
    def register(fn):
        RENDERERS[name] = fn
        return fn
    return register


def g(x, digits=2):
    """A number in `digits` significant figures, e.g. 7.3e-10, 0.0024, 5.73, 236."""
    if x is None:
        return "—"
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e5):
        return f"{x:.{max(digits - 1, 0)}e}".replace("e-0", "e-").replace("e+0", "e")
    return f"{x:.{digits}g}" if abs(x) < 10 ** digits else f"{x:.0f}"


def table(header, rows):
    """A markdown table: `header` a list of column names, `rows` lists of cells (str)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(map(str, r)) + " |" for r in rows]) + "\n"


def superscript(n):
    """10**k as '10⁵' for exact powers of ten, else the number."""
    k = len(str(n)) - 1
    return "10" + str(k).translate(str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")) if n == 10 ** k else f"{n:,}"


@renders("points")
def _points(d):
    m, ours, old = d["methods"], d["labels"][0], d["labels"][1]
    held = d["second_seed_set"][ours]
    lines = [f"N = {d['n']}, {d['realisations']} realisations, seeds {d['seed']}+ and, held out, {d['seed2']}+. "
             f"L1 to the `{d['target']}` target over f = 1..{d['l1_fmax']}: `{ours}` {m[ours]['L1']:.2f} "
             f"(held out {held['L1']:.2f}), BNOT's own sets {m['bnot']['L1']:.2f}, white noise {m['white']['L1']:.1f}. "
             f"ρ_min {m[ours]['rho_min']:.3f} ({held['rho_min']:.3f}), ρ_avg {m[ours]['rho_avg']:.3f} "
             f"({held['rho_avg']:.3f}), anisotropy {m[ours]['anisotropy_db']:.2f} dB.", "",
             "Mean power over 1.5 < |f| < 6.5 (white noise = 1), mean over sets [min, max]:", ""]
    rows = []
    at, held_at = f" @{d['seed']}", f" @{d['seed2']}"
    for row in d["low_frequencies"]:
        def cell(key):
            r = row["methods"].get(key)
            return f"{g(r['mean'])} [{g(r['min'])}, {g(r['max'])}]" if r else "—"
        rows.append([row["n"], row["realisations"], cell(ours + at), cell(ours + held_at), cell(old + at),
                     cell("jitter" + at), cell("bnot")])
    lines.append(table(["N", "sets", f"`{ours}`", "held out", f"`{old}`", "jittered", "BNOT"], rows).rstrip())
    big = d["scaling"]
    top = max(r["n"] for r in big)
    rho = {r["filter"]: r for r in big if r["n"] == top}
    lines += ["", f"ρ_min at N = {top}: " + ", ".join(f"`{f}` {r['rho_min']:.3f} (held out {r['rho_min_seed2']:.3f})"
                                                    for f, r in rho.items()) + ".", "",
              "Projective filters: the mean power over f ≤ 0.5√N of each 2D projection, worst projection "
              "(held out in brackets):", ""]
    prow = []
    at, held_at = f" @{d['seed']}", f" @{d['seed2']}"
    for p in d["projective"]:
        lf = p["projection_low_frequency_power"]
        new, v1 = p["ids"]
        below = sum(a < b for a, b in zip(lf[new + at], lf["sobol" + at]))
        prow.append([f"`{p['filter']}`", f"{max(lf[new + at]):.3f} ({max(lf[new + held_at]):.3f})",
                     f"{max(lf[v1 + at]):.3f}", f"{max(lf['sobol' + at]):.3f}", f"{below}/{len(p['axes'])}"])
    lines.append(table(["filter", "v2", "v1", "Owen-Sobol", "v2's projections below Sobol's"],
                       prow).rstrip())
    return "\n".join(lines) + "\n"


@renders("integration")
def _integration(d):
    bar = d["core_v2_bar"]
    ratio = {}  # (N, column) -> MSE ratio, from the benchmark's own checks
    for c in bar["checks"]:
        n, rest = c["bar"].split(" ", 1)
        ratio[int(n[2:]), rest.split(" <=")[0]] = c["value"]
    columns = list(dict.fromkeys(col for _, col in ratio))
    rows = [[r["n"]] + [g(ratio.get((r["n"], col))) for col in columns] for r in bar["rows"]]
    return (f"MSE over {bar['integrands']} periodic Gaussians of width {bar['sigma']} (random shifts), "
            f"{bar['rows'][0]['realisations']} sets per N; ratios of MSEs (bar ≤ 0.2 against jittered, "
            f"goal ≤ 0.05; ≤ 30 against BNOT, goal ≤ 3):\n\n"
            + table(["N"] + [c.replace(" MSE / jitter", " ÷ jittered").replace(" MSE / bnot", " ÷ BNOT")
                             .replace(f" @{d['seed2']}", " (held out)").replace(f" @{d['seed']}", "")
                             for c in columns], rows))


@renders("speed")
def _speed(d):
    def row(tree, key, r):
        return [tree, superscript(r["n"]), *(g(r[k], 3) for k in ("wall_s", "cpu_s", "peak_rss_gb", "init_cpu_s",
                                                                  "local_cpu_s", "stage_cpu_s"))]
    rows = [row("now", k, r) for k, r in d["ours"].items()]
    base = d.get("baseline") or {}
    rows += [row(f"before ({base['revision']})", k, r) for k, r in base.items() if isinstance(r, dict)]
    p = d["poisson_disk"]
    return (f"One run, one thread, load {d['load_before']} → {d['load_after']} on {d['cpu_count']} CPUs, "
            f"`{d['filter']}`; phases in CPU seconds:\n\n"
            + table(["tree", "N", "wall s", "CPU s", "peak RSS GB", "init", "local", "stage"], rows)
            + f"\nAt {p['n']:,} points `e2e_apps.sample` takes {p['ours_s']:.2f} s against "
              f"`scipy.stats.qmc.PoissonDisk.fill_space`'s {p['poisson_disk_s']:.1f} s: {p['speedup']:.0f}×.\n")


@renders("stipple")
def _stipple(d):
    rows = []
    for r in d["results"]:
        o, f, lloyd = r["ours"], r["filter"], r["lloyd"]
        lo, hi = o["spread"]["ssim_half"]
        rows.append([f"{r['image']}{'*' if r['held_out'] else ''}, {r['n'] // 1000}k",
                     f"{o['ssim_half']:.3f} [{lo:.3f}, {hi:.3f}]", f"{f['ssim_half']:.3f}", f"{lloyd['ssim_half']:.3f}",
                     f"{o['ssim_full']:.3f}", f"{f['ssim_full']:.3f}", f"{lloyd['ssim_full']:.3f}",
                     f"{r['seconds']['cli']:.1f} s", f"{r['seconds']['lloyd']:.0f} s" + "†" * r["lloyd_cached"]])
    big = d["large"]
    return (table(["image, dots", "SSIM h/2: ours [seeds min, max]", "filter only", "Lloyd", "SSIM h: ours",
                   "filter only", "Lloyd", "`e2e-stipple` (start-up included)", "Lloyd"], rows)
            + f"\n† Lloyd's points from an earlier run of the same code (cached), so its time is that run's. "
              f"Load {d['load_average_at_start'][0]:.1f} at the start on {d['machine'].split(', ')[-1]}, "
              f"{d['threads']} thread(s). {big['n']:,} dots on a {big['size']}² image: {big['seconds']:.1f} s wall, "
              f"{big['cpu_seconds']:.1f} s CPU. `e2e-stipple --help`: {min(d['cli_help']):.2f} s.\n")


@renders("stipple-summary")
def _stipple_summary(d):
    res = d["results"]
    five = [r for r in res if r["n"] == min(x["n"] for x in res)]
    fresh = [r for r in five if not r["lloyd_cached"]]

    def lead(key):
        gains = [r["ours"][key] - r["lloyd"][key] for r in res]
        return f"{min(gains):+.3f} to {max(gains):+.3f}"

    def split(key):
        return ", ".join(f"{r['image']} " + " / ".join(f"{r[m][key]:.3f}" for m in ("ours", "filter", "lloyd"))
                         for r in five)
    tone = {(t["method"], t["crop"]): t["low_frequency_power"] for t in d["constant_tone"]}
    crops = list(dict.fromkeys(c for _, c in tone))

    def tones(method):
        return " and ".join(f"{tone[method, c]:.4f} ({c.split(' ')[0]})" for c in crops)
    behind = all(r["filter"]["ssim_half"] < r["lloyd"]["ssim_half"] for r in res)
    cli = [r["seconds"]["cli"] for r in five]
    lloyd = [r["seconds"]["lloyd"] for r in fresh]
    cpu = [r["cpu_seconds"]["lloyd"] / r["cpu_seconds"]["cli"] for r in fresh]
    k = f"{five[0]['n'] // 1000}k"
    return "\n".join([
        f"- Ours − Lloyd, SSIM below the dot spacing (h/2): {lead('ssim_half')}; at the spacing (h): "
        f"{lead('ssim_full')}. The filter alone is "
        + ("behind Lloyd below the spacing on every image." if behind else "not behind Lloyd on every image."),
        f"- SSIM at h/2 split by pixels, {k} dots (ours / filter only / Lloyd). Edges, where the tone changes by "
        f"more than 0.1 per spacing: {split('ssim_half_edges')}. Flat parts, less than 0.02 per spacing: "
        f"{split('ssim_half_flat')}.",
        f"- Constant tone ({', '.join(crops)}), mean power below half the principal frequency (white noise = 1): "
        f"ours {tones('ours')}, the filter alone {tones('filter')}, Lloyd {tones('lloyd')}.",
        f"- Speed at {k} dots: the CLI, start-up included, {min(cli):.1f}–{max(cli):.1f} s wall against Lloyd's "
        f"{min(lloyd):.0f}–{max(lloyd):.0f} s in the same run; in CPU seconds Lloyd takes "
        f"{min(cpu):.0f}–{max(cpu):.0f}× as long.",
    ]) + "\n"


@renders("task")
def _task(d):
    rows = []
    for family, r in d["results"].items():
        ref = r["rows"]["sobol"]["rmse"]
        trained = [k for k in r["rows"] if k.startswith("task-")][0]
        rows.append([f"{family}, N = {r['n']}", *(f"{r['rows'][k]['rmse'] / ref:.3g}" for k in ("jittered", "blue-d2")),
                     f"{r['rows'][trained]['rmse'] / ref:.3g} (`{trained}`)"])
    return "Held-out RMSE as a ratio to Owen-scrambled Sobol's:\n\n" + table(
        ["family", "jittered", "`blue-d2`", "task-trained"], rows)


@renders("zoo")
def _zoo(d):
    rows = [[f"`{fid}`", f"`{c['target']}`", f"`{c['init']}`", f"{c['ratio']:.3f}", "pass" if c["pass"] else "FAIL"]
            for fid, c in d["colours"].items()]
    out = [f"N = {d['n']}, held-out seeds {d['seed']}+. Colours: L1 of the radial mean to the target over f = 1..47, "
           "as a ratio to white noise's (bar ≤ 0.25):", "",
           table(["id", "target", "init", "L1 ÷ white", "bar"], rows).rstrip()]
    if "pcf" in d:
        e = d["pcf"]["errors"]
        out += ["", "PCF, RMS error to the BNOT sets' PCF over r < 2.5 spacings (bar ≤ 1/3 of dart throwing's): "
                + ", ".join(f"{k} {v:.3f}" for k, v in sorted(e.items(), key=lambda kv: kv[1])) + "."]
    if d.get("projective"):
        prow = []
        for fid, r in d["projective"].items():
            lp = r["projection_low_power"]
            prow.append([f"`{fid}`", *(f"{max(lp[k]):.3f}" for k in (fid, "Sobol", "Halton", "LHS")),
                         f"{r['rho_min'][fid]:.3f} ({r['rho_min']['Sobol']:.3f})",
                         "pass" if all(v for k, v in r.items() if k.startswith("pass")) else "FAIL"])
        out += ["", "Projective filters: low power of the worst 2D projection (bar ≤ 0.5 and below Latin hypercube's "
                "and Halton's on every projection) and full-dimensional ρ_min (Sobol's in brackets):", "",
                table(["id", "worst projection", "Sobol", "Halton", "Latin hypercube", "ρ_min", "bars"], prow).rstrip()]
    if "progressive" in d:
        lp = d["progressive"]["low_power"]
        out += ["", "Progressive prefixes N/4, N/2, N, low power (bar ≤ 0.3 each): "
                + "; ".join(f"{k} " + " / ".join(f"{v:.3f}" for v in vals) for k, vals in lp.items()) + "."]
    return "\n".join(out) + "\n"


@renders("place")
def _place(d):
    rows = [[r["colour"], g(r["p_low6"], 3), f"{r['p_half']:.3f}", f"{r['peak']:.2f} at {r['peak_at']:.2f}",
             f"{r['p_tail']:.2f}", r["bar"] if r["pass"] is None else f"{r['bar']}: {'pass' if r['pass'] else 'FAIL'}"]
            for r in d["spectra"]]
    brows = [[r["method"].replace(" 6 x 1", ""), " × ".join(f"{x:g}" for x in r["region"]),
              f"{r['ratio']:.3f} ± {r['stderr']:.3f}"] for r in d["borders"]]
    t = d["speed"]
    return ("Spectra of `place(1024, colour, periodic=True)`, " + f"{d['realisations']} realisations: P(≤6) is the "
            "mean radial power over f = 1..6, P(≤.5√N) over f ≤ 0.5 √N, the peak is the largest P over 0.45–0.75 √N "
            "(at f / √N), P(.75√N) the mean within ±2 of 0.75 √N.\n\n"
            + table(["noise", "P(≤6)", "P(≤.5√N)", "peak", "P(.75√N)", "bar"], rows)
            + "\nDensity of the 5 % border strip over the interior's, N = 4096 "
              "(bar: within 10 % of 1; ± one standard error):\n\n"
            + table(["method", "rectangle", "border ÷ interior"], brows)
            + f"\n10 000 instances ({t['noise']} noise, three types), best of the runs: points {t['points']:.2f} s, "
              f"GLB {t['glb']:.2f} s (trimesh's scene export of the same: {t['trimesh_glb']:.2f} s), CSV "
              f"{t['csv']:.2f} s, 1024-pixel preview {t['preview']:.2f} s; end to end {t['total']:.2f} s "
              "(bars: GLB < 1 s, end to end ≤ 5 s).\n")


def spread(r, digits=3):
    """'mean [min, max]' of a {mean, min, max} record."""
    return f"{r['mean']:.{digits}f} [{r['min']:.{digits}f}, {r['max']:.{digits}f}]"


@renders("mask-default")
def _mask_default(d):
    bars = d["bars"]
    rows = []
    for size, r in d["default_mask"]["fast_vs_reference"].items():
        se = f" ± {r['psnr_gap_se_db']:.3f}" if "psnr_gap_se_db" in r else ""
        rows.append([f"{size}²", r.get("seeds", len(d["seeds"])), spread(r["fast"]["psnr"]),
                     spread(r["reference"]["psnr"]), f"{r['psnr_gap_db']:+.3f}{se}",
                     f"{r['fast']['leakage']['mean']:.4f}", f"{r['reference']['leakage']['mean']:.4f}",
                     f"{r['leakage_gap']:+.4f}"])
    return (f"Bars: PSNR within {bars['default_psnr_gap_db']} dB, leakage within {bars['default_leakage_gap']}; "
            "the gap is the mean of the per-seed differences ± its standard error.\n\n"
            + table(["size", "seeds", "PSNR compiled", "PSNR reference", "gap", "leakage compiled",
                     "leakage reference", "gap"], rows))


@renders("mask-bars")
def _mask_bars(d):
    b = d["bars"]
    digits = {"leakage_mean": 4, "peak": 3, "anisotropy_rel": 3}
    rows = [[f"{size}²", *(f"{r[k]['mean']:.{n}f} ({r[k]['max']:.{n}f})" for k, n in digits.items()),
             "exact" if r["exact_uniform"] else "NOT exact", f"{r['seam_ratio']['mean']:.3f}"]
            for size, r in d["default_mask"]["mask_bars"].items()]
    return table(["size", f"leakage (≤ {b['leakage_mean']})", f"peak (≤ {b['peak']:g})",
                  f"anisotropy / white (≤ {b['anisotropy_rel']})", "levels", "seam ratio"], rows)


@renders("mask-photos")
def _mask_photos(d):
    rows = []
    for name, r in d["photos_256"].items():
        rows.append([name, spread(r["six"]), spread(r["held_out"]) if "held_out" in r else "—",
                     f"{r['ssim_six']['mean']:.3f}"])
    return table(["mask", "PSNR six", "PSNR held-out", "SSIM six"], rows)


@renders("mask-matched")
def _mask_matched(d):
    rows = []
    for blur, r in d["matched_256"].items():
        vac, best, m = r["vac_1.5"], r["best_single_sigma"], r["matched"]
        gain = {k: m[k]["mean"] - vac[k]["mean"] for k in ("six", "held_out")}
        kernels = ", ".join(dict.fromkeys("`A = g ⋆ g`" if k == "autocorrelation" else k for k in m["kernel"]))
        rows.append([blur, f"{vac['six']['mean']:.3f} ({vac['held_out']['mean']:.3f})",
                     f"σ {best['sigma']:g}: {best['six']['mean']:.3f} ({best['held_out']['mean']:.3f})",
                     f"{m['six']['mean']:.3f} ({m['held_out']['mean']:.3f})",
                     f"{gain['six']:+.3f} ({gain['held_out']:+.3f})",
                     f"{m['six']['mean'] - best['six']['mean']:+.3f}"
                     + (f" ± {r['gain_vs_best_sigma_se_db']:.3f}" if "gain_vs_best_sigma_se_db" in r else ""),
                     kernels, f"{m['seconds']['max']:.1f} s"])
    return table(["blur", "V&C σ 1.5", "best single σ", "matched", "gain vs σ 1.5", "vs best σ", "kernel chosen",
                  "time (worst seed)"], rows)


@renders("mask-speed")
def _mask_speed(d):
    s, b = d["speed"], d["bars"]

    def ok(value, bar, at_least=False):
        return "met" if (value >= bar if at_least else value <= bar) else "not met"
    loads = s["shipped_load_s"]
    rows = [["shipped mask load, cold (" + "…".join(f"{k}²" for k in (min(loads, key=int), max(loads, key=int))) + ")",
             f"{1000 * min(loads.values()):.0f}–{1000 * max(loads.values()):.0f} ms",
             f"≤ {1000 * b['load_s']:.0f} ms: {ok(max(loads.values()), b['load_s'])}"],
            ["compiled V&C 256²", f"{s['vac_256_wall_s']:.3f} s wall, {s['vac_256_cpu_s']:.3f} s CPU",
             f"≤ {b['vac_256_s']} s: {ok(s['vac_256_cpu_s'], b['vac_256_s'])}"],
            ["numpy reference V&C 256²", f"{s['numpy_256_wall_s']:.2f} s wall, {s['numpy_256_cpu_s']:.2f} s CPU", ""],
            ["speed-up at 256²", f"{s['speedup_256_wall']:.1f}× wall, {s['speedup_256_cpu']:.1f}× CPU",
             f"≥ {b['speedup_256']:.0f}×: {ok(s['speedup_256_cpu'], b['speedup_256'], at_least=True)}"],
            ["compiled V&C 1024²", f"{s['vac_1024_wall_s']:.2f} s wall, {s['vac_1024_cpu_s']:.2f} s CPU",
             f"≤ {b['vac_1024_s']:.0f} s: {ok(s['vac_1024_cpu_s'], b['vac_1024_s'])}"],
            ["matched mask 256² (box:3)", f"{s['matched_256_wall_s']:.1f} s wall",
             f"≤ {b['matched_256_s']:.0f} s: {ok(s['matched_256_wall_s'], b['matched_256_s'])}"]]
    return (f"Load {d['load_at_start']:.1f} at the start on {d['machine']['cpus']} CPUs; the bars are judged on CPU "
            "seconds, which a shared machine inflates least.\n\n" + table(["", "time", "bar"], rows))


@renders("mask-learned")
def _mask_learned(d):
    rows = []
    for size, r in d["learned"].items():
        for name in ("learned", "void-and-cluster", "randomised-bayer"):
            m = r[name]
            rows.append([f"{size}²", name, spread(m["six"]), spread(m["held_out"]), f"{m['flat_grey']['mean']:.2f}",
                         f"{m['leakage']['mean']:.4f}"])
    gaps = "; ".join(f"{size}²: {r['gap_db']:+.2f} dB ({r['gap_held_out_db']:+.2f} held out)"
                     for size, r in d["learned"].items())
    return (table(["size", "mask", "PSNR six", "PSNR held-out", "PSNR flat greys", "leakage"], rows)
            + f"\nLearned − V&C: {gaps} (bar ≥ {d['bars']['learned_gap_db']} dB).\n")


@renders("palette-quality")
def _palette_quality(d):
    names = {"benchmark": "benchmark", "dev": "dev", "held_out": "held out"}
    bars = d["bars"]
    rows = []
    for set_name, palettes in d["summary"].items():
        for pal, r in palettes.items():
            fs_bar = bars.get(f"{set_name}/{pal}/ordered<=1.3*fs")
            ratio = f"{r['ordered_vs_fs']:.2f}"
            rows.append([names.get(set_name, set_name), pal,
                         f"{r['ordered']:.2f} ({r['ordered_seed_min']:.2f}–{r['ordered_seed_max']:.2f})",
                         f"{r['nearest']:.2f}", f"{r['floyd-steinberg']:.2f}", f"{r['ordered_vs_nearest']:.2f}",
                         f"**{ratio}**" if fs_bar is False else ratio, f"{r['worst_image_ordered_vs_fs']:.2f}"])
    c = d["config"]
    return (f"Mask {c['mask']}, seeds {', '.join(map(str, c['seeds']))}; σ = {c['sigma']} px. Bold: a bar missed "
            "(the dev set carries none).\n\n"
            + table(["set", "palette", "ordered (seeds)", "nearest", "F–S", "ordered / nearest (bar ≤ 0.8)",
                     "ordered / F–S (bar ≤ 1.3)", "worst image, ordered / F–S"], rows))


@renders("palette-ramp")
def _palette_ramp(d):
    r = d["ramp"]
    pals = list(dict.fromkeys(k.split("/")[0] for k in r))

    def scores(method):
        return " / ".join(f"{r[f'{p}/{method}']['banding']:.1f}" for p in pals)
    return (f"Banding score (the largest step of the blurred CIELAB error over 8 px along the ramp) for "
            f"{' / '.join(pals)}: ordered {scores('ordered')}, Floyd–Steinberg {scores('floyd-steinberg')}, "
            f"nearest {scores('nearest')}.\n")


@renders("palette-speed")
def _palette_speed(d):
    sp, c = d["speed"], d["config"]
    rows = [[m, f"{t['cpu_s']:.2f}", f"{t['wall_s']:.2f}"] for m, t in sp.items() if isinstance(t, dict)]
    load = c.get("load_average")
    return (f"A {sp['size']}² RGB image to `pico8` (16 colours), one thread, best of the runs"
            + (f", load average {load[0]:.1f} on {c['cpus']} CPUs" if load else "") + " (bars: ordered ≤ 2 s, "
            "every error-diffusion kernel ≤ 4 s):\n\n" + table(["method", "CPU s", "wall s"], rows))


@renders("palette-tried")
def _palette_tried(d):
    names = {"benchmark": "benchmark", "dev": "dev", "held_out": "held out"}
    sets = d["sets"]
    pals = list(next(iter(sets.values()))["ordered_vs_fs"])
    variants = list(next(iter(next(iter(sets.values()))["ordered_vs_fs"].values())))
    header = ["variant"] + [f"{names.get(s, s)} {p}" for s in sets for p in pals]
    rows = [[f"`{v}`"] + [f"{sets[s]['ordered_vs_fs'][p][v]:.2f}" for s in sets for p in pals] for v in variants]
    c = d["config"]
    return (f"Ordered / F–S (the ratio of set means), mask {c['mask']}, seeds {', '.join(map(str, c['seeds']))}, "
            f"σ = {c['sigma']} px:\n\n" + table(header, rows))


@renders("palette-flat")
def _palette_flat(d):
    flat = d["flat_bw"]
    masks = [k for k in next(iter(flat.values())) if k != "floyd-steinberg"]
    rows = [[t, f"{r['floyd-steinberg']:.2f}"] + [f"{r[m]:.2f}" for m in masks] for t, r in flat.items()]
    return ("Uniform greys to `bw`: Floyd–Steinberg's blurred CIEDE2000, and ordered / F–S for each mask:\n\n"
            + table(["linear tone", "F–S"] + [f"`{m}`" for m in masks], rows))


@renders("palette-viewing")
def _palette_viewing(d):
    v = d["viewing"]
    sigmas = list(next(iter(v.values())))
    rows = [[f"`{pal}`", method] + [f"{r[sg][method]:.3f}" for sg in sigmas]
            for pal, r in v.items() for method in ("shipped", "own-colour")]
    return ("Ordered / F–S on the dev and benchmark sets with the measure's blur at σ px (a closer viewer to the "
            "left); `shipped` mixes the pre-filtered light, `own-colour` each pixel's own:\n\n"
            + table(["palette", "mixing"] + [f"σ {sg}" for sg in sigmas], rows))


@renders("stmask")
def _stmask(d):
    rows = [[r["mask"], g(r["frame1"], 3), g(r["frame64"], 3), g(r.get("single_slice_mean"), 3),
             "—" if r["time_s"] is None else f"{r['time_s']:.1f}", r["note"]] for r in d["rows"]]
    bars = "\n".join(f"- {'PASS' if b['pass'] else 'FAIL'}: {b['bar']}" for b in d["bars"])
    text = (f"FAST's measure, 128×128×64, Gaussian σ 1.3435 px × EMA α 0.1, 256 strata (load {d['load']}, "
            "one thread):\n\n"
            + table(["mask", "frame 1", "frame 64", "one slice, mean", "time (s)", "note"], rows) + "\n" + bars + "\n")
    if d.get("vectors"):
        text += ("\nVector kinds, one 128² frame under FAST's one-frame measures (naive: independent blur-matched "
                 "scalar masks through the area-preserving maps, our start):\n\n"
                 + table(["kind", "filter", "ours", "naive", "white noise", "FAST's texture", "FAST, published",
                          "ours / FAST", "time (s)"],
                         [[v["kind"], v["blur"], g(v["ours"], 3), g(v["naive"], 3), g(v["white"], 3), g(v["fast"], 3),
                           g(v["published"], 3), "—" if v["fast"] is None else f"{v['ours'] / v['fast']:.3f}",
                           f"{v['time_s']:.1f}"] for v in d["vectors"]]))
    if d.get("spheres"):
        text += ("\nUnit length, per-component KS p-values against the target distribution and each component's "
                 "mean power at 0 < |f| < 1/8 cycles/px (white noise = 1), gaussian:1.0:\n\n"
                 + table(["kind", "max ‖v‖ − 1", "KS p (x, y, z)", "low-frequency power (x, y, z)", "bars"],
                         [[x["kind"], g(x["unit_error"], 2), ", ".join(f"{p:.3f}" for p in x["ks_p"]),
                           ", ".join(f"{p:.3f}" for p in x["low_power"]), "PASS" if x["pass"] else "FAIL"]
                          for x in d["spheres"]]))
    return text


def render(text, docs):
    """`text` with every generated block rewritten; returns (new text, names of blocks that changed)."""
    changed = []

    def fill(m):
        src = docs / m["src"]
        if not src.exists():
            return m[0]
        body = RENDERERS[m["name"]](json.loads(src.read_text()))
        if body != m["body"]:
            changed.append(m["name"])
        return m[1] + body + m[5]
    return BLOCK.sub(fill, text), changed


def refresh(docs=DOCS, check=False):
    """Rewrite (or, with `check`, only compare) every generated block of `docs/*.md`; returns the stale ones."""
    docs = Path(docs)
    stale = []
    for page in sorted(docs.glob("*.md")):
        text = page.read_text()
        new, changed = render(text, docs)
        stale += [f"{page.name}: {name}" for name in changed]
        if changed and not check:
            tmp = page.with_suffix(".md.tmp")
            tmp.write_text(new)
            tmp.replace(page)
    return stale


def after_benchmark(json_path):
    """Called by a benchmark once it has written `json_path`: refresh the pages if that is under `docs/`."""
    if DOCS in Path(json_path).resolve().parents:
        for name in refresh():
            print(f"docs: rewrote {name}", file=sys.stderr)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--check", action="store_true", help="only report blocks that differ from their JSON")
    p.add_argument("--docs", default=str(DOCS))
    args = p.parse_args()
    stale = refresh(args.docs, check=args.check)
    for s in stale:
        print(("stale: " if args.check else "rewrote: ") + s)
    sys.exit(1 if stale and args.check else 0)


if __name__ == "__main__":
    main()
