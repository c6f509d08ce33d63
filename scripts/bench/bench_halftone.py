#!/usr/bin/env python
"""Benchmark the dither masks side by side: the default mask, blur-matched masks, the learned mask, speed.

    python scripts/bench/bench_halftone.py                 # everything; writes docs/bench_halftone.json, figures
    python scripts/bench/bench_halftone.py --quick         # 2 seeds, no 1024² learned/V&C photo runs (smoke test)
    python scripts/bench/bench_halftone.py --palette ARGS  # the palette benchmark instead: bench_palette.py ARGS

One run, one machine, every alternative measured beside the others:

1. **Default mask** (compiled void-and-cluster, sigma 1.5; the shipped masks are its seed-0 output)
   against the numpy reference implementation (:func:`e2e_apps.halftoning.vac.void_and_cluster_numpy`)
   at 64² and 256² over the seeds; the mask bars (leakage, peak, anisotropy, exact levels,
   tileability) at 64², 256² and 1024²; Bayer 8×8 and white noise for context.
2. **Photos**: PSNR (dB) and SSIM of the Gaussian-blurred (sigma 1.5) halftone against the blurred
   image, on scikit-image's camera, astronaut, coffee, moon, chelsea and brick, and on held-out
   photos not among them (rocket, coins, grass, gravel, clock, immunohistochemistry), per seed;
   Floyd–Steinberg for context.
3. **Blur-matched masks**: for each blur (5×5 binomial, 3×3 box, Gaussian 1.5), the PSNR of that
   blur on the six photos for V&C sigma 1.5, every single-sigma V&C of the grid 0.5, 0.6, .., 3.0 px
   (the best is picked on the photos, with hindsight)
   and the matched mask (:func:`e2e_apps.halftoning.viewer.matched_mask`), over the seeds; held-out
   photos beside.
4. **Learned mask** (``bluemask-d3``, trained from randomised Bayer on the closed-form loss) against
   V&C at 256² and 1024², over the seeds; its randomised Bayer start beside it.
5. **Speed**: a shipped mask's load, the compiled V&C at 256² and 1024² (wall and CPU seconds), the
   numpy reference at 256² (ratio), a matched 256² mask.

Each bar (see docs/benchmarks.md) prints ``ok`` or ``FAIL`` with the numbers.
"""
import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

import docpages  # scripts/bench/docpages.py: rewrites the docs tables from this benchmark's JSON
from e2e_apps.halftoning import floyd_steinberg, halftone, load_mask
from e2e_apps.halftoning.levels import rank_normalise
from e2e_apps.halftoning.masks import bayer, shipped_mask, white_noise
from e2e_apps.halftoning.metrics import (LEVELS, _ring_index, benchmark_images, blurred_psnr, blurred_psnr_ssim,
                                         mask_metrics, slice_periodogram)
from e2e_apps.halftoning.vac import void_and_cluster, void_and_cluster_numpy
from e2e_apps.halftoning.viewer import matched_mask, viewer_psnr, viewer_window
from e2e_apps.io.outputs import atomic_write

IMAGES = ("camera", "astronaut", "coffee", "moon", "chelsea", "brick")
HELD_OUT = ("rocket", "coins", "grass", "gravel", "clock", "immunohistochemistry")
BLURS = ("binomial:5", "box:3", "gaussian:1.5")
SIGMAS = tuple(round(0.5 + 0.1 * k, 2) for k in range(26))  # the single-sigma V&C sweep, 0.5..3.0 px
BARS = {"default_psnr_gap_db": 0.02, "default_leakage_gap": 0.005, "leakage_mean": 0.13, "peak": 2.0,
        "anisotropy_rel": 1.8, "matched_gain_db": 0.2, "learned_gap_db": -0.3, "load_s": 0.05, "vac_256_s": 0.1,
        "vac_1024_s": 10.0, "matched_256_s": 30.0, "speedup_256": 30.0}


def timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t0, time.process_time() - c0, out


def mean_spread(values):
    v = np.asarray(values, dtype=np.float64)
    return {"mean": round(float(v.mean()), 4), "min": round(float(v.min()), 4), "max": round(float(v.max()), 4)}


def paired_se(a, b):
    """Standard error (same units) of the mean of the per-seed differences a − b."""
    d = np.asarray(a, float) - np.asarray(b, float)
    return float(d.std(ddof=1) / np.sqrt(d.size)) if d.size > 1 else float("nan")


def photo_psnr(mask, images, blur="gaussian:1.5"):
    """Mean PSNR (dB) over ``images`` of the ``blur``-blurred halftones (``linear=False``)."""
    return float(np.mean([blurred_psnr(halftone(img, mask=mask, linear=False), img, blur) for img in images.values()]))


def radial_power(mask, t=None):
    """Radially averaged normalised periodogram ``(f, P(f))`` of a slice (``t``) or averaged over
    :data:`~e2e_apps.halftoning.metrics.LEVELS` (``t=None``); rings of width ``1/min(H, W)`` up to Nyquist."""
    m = rank_normalise(mask)
    idx = _ring_index(m.shape)
    levels = LEVELS if t is None else (t,)
    acc = np.zeros(m.shape)
    for level in levels:
        acc += slice_periodogram(m, level)[0]
    acc /= len(levels)
    ok = idx >= 0
    counts = np.bincount(idx[ok])
    sums = np.bincount(idx[ok], weights=acc[ok])
    keep = counts > 0
    f = np.arange(counts.size) / min(m.shape)
    return f[keep], sums[keep] / counts[keep]


def seam_ratio(mask, blur="gaussian:1.5", width=3):
    """How a mask behaves across its tile edge: the mean closed-form pair term ``Σ_j A(i−j)|m_i − m_j|``
    (:mod:`e2e_apps.halftoning.viewer`; larger is better) of the pixels within ``width`` px of the
    tile's edges, relative to that of all pixels. About 1 for a mask that tiles seamlessly; a mask
    cut from a larger one, or with a seam, scores below (its pairs across the edge are arbitrary)."""
    m = rank_normalise(mask)
    oy, ox, a = viewer_window(blur, m.shape)
    term = np.zeros(m.shape)
    for dy, dx, wt in zip(oy, ox, a):
        term += wt * np.abs(m - np.roll(m, (int(dy), int(dx)), (0, 1)))
    edge = np.zeros(m.shape, bool)
    edge[:width] = edge[-width:] = True
    edge[:, :width] = edge[:, -width:] = True
    return float(term[edge].mean() / term.mean())


def mark(ok):
    return "ok" if ok else "FAIL"


def table(rows, headers):
    cols = [[str(h)] + [str(r[i]) for r in rows] for i, h in enumerate(headers)]
    widths = [max(len(c) for c in col) for col in cols]
    print("  ".join(h.ljust(w) for h, w in zip(headers, widths)))
    print("-" * (sum(widths) + 2 * len(widths)))
    for r in rows:
        print("  ".join(str(v).ljust(w) for v, w in zip(r, widths)))
    print()


def section_default(seeds, quick, gap_seeds):
    """Fast V&C against the numpy reference (over ``gap_seeds[size]`` seeds: a gap of 0.02 dB needs
    more than three), and the mask bars at 64², 256², 1024² over ``seeds``."""
    out = {"fast_vs_reference": {}, "mask_bars": {}}
    images = benchmark_images(IMAGES)
    for size in (64, 256):
        rows = {"fast": {"psnr": [], "leakage": []}, "reference": {"psnr": [], "leakage": []}}
        for s in range(gap_seeds[size]):
            for name, fn in (("fast", void_and_cluster), ("reference", void_and_cluster_numpy)):
                m = fn(size, seed=s)
                rows[name]["psnr"].append(photo_psnr(m, images))
                rows[name]["leakage"].append(mask_metrics(m)["leakage_mean"])
        gap_p = float(np.mean(rows["fast"]["psnr"]) - np.mean(rows["reference"]["psnr"]))
        gap_l = float(np.mean(rows["fast"]["leakage"]) - np.mean(rows["reference"]["leakage"]))
        out["fast_vs_reference"][str(size)] = {k: {q: mean_spread(v) for q, v in d.items()} for k, d in rows.items()}
        out["fast_vs_reference"][str(size)].update(
            psnr_gap_db=round(gap_p, 4), leakage_gap=round(gap_l, 4), seeds=gap_seeds[size],
            psnr_gap_se_db=round(paired_se(rows["fast"]["psnr"], rows["reference"]["psnr"]), 4))
    print("1. Default mask: compiled V&C vs the numpy reference (sigma 1.5; PSNR: six photos, Gaussian 1.5 blur)")
    table([(s, d["seeds"], f"{d['fast']['psnr']['mean']:.3f}", f"{d['reference']['psnr']['mean']:.3f}",
            f"{d['psnr_gap_db']:+.3f} ± {d['psnr_gap_se_db']:.3f}", f"{d['fast']['leakage']['mean']:.4f}",
            f"{d['reference']['leakage']['mean']:.4f}", f"{d['leakage_gap']:+.4f}",
            mark(abs(d["psnr_gap_db"]) <= BARS["default_psnr_gap_db"]
                 and abs(d["leakage_gap"]) <= BARS["default_leakage_gap"]))
           for s, d in out["fast_vs_reference"].items()],
          ["size", "seeds", "PSNR fast", "PSNR ref", "gap ± s.e.", "leak fast", "leak ref", "gap", "bar"])
    rows = []
    for size in (64, 256) + (() if quick else (1024,)):
        white = np.mean([mask_metrics(white_noise(size, seed=900 + s))["anisotropy"] for s in seeds[:2]])
        per = []
        for s in seeds:
            m = load_mask("void-and-cluster", size=size, seed=s)
            d = mask_metrics(m)
            per.append({"leakage_mean": d["leakage_mean"], "peak": d["peak"], "anisotropy_rel": d["anisotropy"] / white,
                        "exact_uniform": d["exact_uniform"], "seam_ratio": seam_ratio(m)})
        agg = {k: mean_spread([p[k] for p in per]) for k in ("leakage_mean", "peak", "anisotropy_rel", "seam_ratio")}
        agg["exact_uniform"] = all(p["exact_uniform"] for p in per)
        ok = (agg["leakage_mean"]["max"] <= BARS["leakage_mean"] and agg["peak"]["max"] <= BARS["peak"]
              and agg["anisotropy_rel"]["max"] <= BARS["anisotropy_rel"] and agg["exact_uniform"])
        agg["passes"] = bool(ok)
        out["mask_bars"][str(size)] = agg
        rows.append((size, f"{agg['leakage_mean']['mean']:.4f} ({agg['leakage_mean']['max']:.4f})",
                     f"{agg['peak']['mean']:.3f} ({agg['peak']['max']:.3f})",
                     f"{agg['anisotropy_rel']['mean']:.3f} ({agg['anisotropy_rel']['max']:.3f})",
                     "exact" if agg["exact_uniform"] else "NOT exact", f"{agg['seam_ratio']['mean']:.4f}", mark(ok)))
    print(f"   mask bars over seeds {list(seeds)}: mean (worst); bars leakage <= {BARS['leakage_mean']}, peak <= "
          f"{BARS['peak']}, anisotropy <= {BARS['anisotropy_rel']}x white, exact levels; seam ratio ~1 = tileable")
    table(rows, ["size", "leakage", "peak", "aniso/white", "levels", "seam ratio", "bar"])
    return out


def section_photos(seeds, size):
    images = {**benchmark_images(IMAGES)}
    held = benchmark_images(HELD_OUT)
    masks = {"void-and-cluster": lambda s: load_mask("void-and-cluster", size=size, seed=s),
             "learned": lambda s: load_mask("learned", size=size, seed=s),
             "bayer8": lambda s: bayer(size, 8), "white": lambda s: white_noise(size, seed=s)}
    out = {}
    for name, make in masks.items():
        try:
            ms = [make(s) for s in seeds]
        except NotImplementedError as exc:
            out[name] = {"skipped": str(exc)}
            continue
        res = {"six": [], "held_out": [], "ssim_six": []}
        for m in ms:
            hts = {k: halftone(v, mask=m, linear=False) for k, v in images.items()}
            ps = [blurred_psnr_ssim(hts[k], images[k]) for k in images]
            res["six"].append(float(np.mean([p for p, _ in ps])))
            res["ssim_six"].append(float(np.mean([q for _, q in ps])))
            res["held_out"].append(photo_psnr(m, held))
        out[name] = {k: mean_spread(v) for k, v in res.items()}
    fs = [blurred_psnr_ssim(floyd_steinberg(v, linear=False), v) for v in images.values()]
    out["floyd-steinberg"] = {"six": mean_spread([np.mean([p for p, _ in fs])]),
                              "ssim_six": mean_spread([np.mean([q for _, q in fs])]),
                              "held_out": mean_spread([np.mean([blurred_psnr(floyd_steinberg(v, linear=False), v)
                                                                for v in held.values()])])}
    print(f"2. Photos at {size}^2 masks (PSNR dB of the Gaussian-1.5-blurred halftone; mean [min, max] over seeds)")
    table([(k, *(f"{v[q]['mean']:.3f} [{v[q]['min']:.3f}, {v[q]['max']:.3f}]" for q in ("six", "held_out")),
            f"{v['ssim_six']['mean']:.4f}") for k, v in out.items() if "skipped" not in v],
          ["mask", "PSNR six photos", "PSNR held-out photos", "SSIM six"])
    return out


def section_matched(seeds, size):
    images = benchmark_images(IMAGES)
    held = benchmark_images(HELD_OUT)
    out = {}
    vac = {s: {sg: void_and_cluster(size, seed=s, sigma=sg) for sg in SIGMAS} for s in seeds}
    for blur in BLURS:
        six = {sg: [photo_psnr(vac[s][sg], images, blur) for s in seeds] for sg in SIGMAS}  # per seed
        sweep = {sg: float(np.mean(v)) for sg, v in six.items()}
        best = max(sweep, key=sweep.get)
        matched, info, times = [], [], []
        for s in seeds:
            dt, _, (m, inf) = timed(lambda s=s: matched_mask(size, blur, seed=s, return_info=True))
            matched.append(m)
            info.append(inf)
            times.append(dt)
        matched_six = [photo_psnr(m, images, blur) for m in matched]

        def scores(masks, on_six):
            return {"six": mean_spread(on_six), "held_out": mean_spread([photo_psnr(m, held, blur) for m in masks]),
                    "flat_grey": mean_spread([viewer_psnr(m, blur) for m in masks])}
        res = {
            "vac_1.5": scores([vac[s][1.5] for s in seeds], six[1.5]),
            "best_single_sigma": {"sigma": best, **scores([vac[s][best] for s in seeds], six[best])},
            "matched": {"kernel": [i["kernel"] for i in info], **scores(matched, matched_six),
                        "seconds": mean_spread(times)},
            "sigma_sweep_six": {f"{k:g}": round(v, 4) for k, v in sweep.items()},
        }
        res["gain_vs_vac_1.5_db"] = round(res["matched"]["six"]["mean"] - res["vac_1.5"]["six"]["mean"], 4)
        res["gain_vs_best_sigma_db"] = round(res["matched"]["six"]["mean"] - res["best_single_sigma"]["six"]["mean"], 4)
        res["gain_vs_best_sigma_se_db"] = round(paired_se(matched_six, six[best]), 4)
        res["gain_vs_vac_1.5_held_out_db"] = round(res["matched"]["held_out"]["mean"]
                                                   - res["vac_1.5"]["held_out"]["mean"], 4)
        out[blur] = res
    print(f"3. Blur-matched masks at {size}^2: PSNR (dB) under each blur, six photos (held-out photos), "
          "mean over seeds")
    rows = []
    for blur, r in out.items():
        bar = "-" if blur.startswith("gaussian") else mark(r["gain_vs_vac_1.5_db"] >= BARS["matched_gain_db"]
                                                           and r["gain_vs_best_sigma_db"] >= 0)
        rows.append((blur, f"{r['vac_1.5']['six']['mean']:.3f} ({r['vac_1.5']['held_out']['mean']:.3f})",
                     f"{r['best_single_sigma']['sigma']:g}: {r['best_single_sigma']['six']['mean']:.3f} "
                     f"({r['best_single_sigma']['held_out']['mean']:.3f})",
                     f"{r['matched']['six']['mean']:.3f} ({r['matched']['held_out']['mean']:.3f})",
                     f"{r['gain_vs_vac_1.5_db']:+.3f}",
                     f"{r['gain_vs_best_sigma_db']:+.3f} ± {r['gain_vs_best_sigma_se_db']:.3f}",
                     ",".join(sorted(set(r["matched"]["kernel"]))), f"{r['matched']['seconds']['max']:.1f}", bar))
    table(rows, ["blur", "V&C 1.5", "best single sigma", "matched", "gain vs 1.5", "vs best ± s.e.", "kernel", "s",
                 "bar"])
    return out


def section_learned(seeds, sizes):
    images = benchmark_images(IMAGES)
    held = benchmark_images(HELD_OUT)
    from e2e_apps.halftoning.gridded import randomised_bayer

    out = {}
    for size in sizes:
        use = seeds if size < 1024 else seeds[:2]
        try:
            lm = [load_mask("learned", size=size, seed=s) for s in use]
        except NotImplementedError as exc:
            return {"skipped": str(exc)}
        vm = [load_mask("void-and-cluster", size=size, seed=s) for s in use]
        rb = [randomised_bayer((size, size), s) for s in use]
        res = {}
        for name, ms in (("learned", lm), ("void-and-cluster", vm), ("randomised-bayer", rb)):
            res[name] = {"six": mean_spread([photo_psnr(m, images) for m in ms]),
                         "held_out": mean_spread([photo_psnr(m, held) for m in ms]),
                         "flat_grey": mean_spread([viewer_psnr(m) for m in ms]),
                         "leakage": mean_spread([mask_metrics(m)["leakage_mean"] for m in ms])}
        res["gap_db"] = round(res["learned"]["six"]["mean"] - res["void-and-cluster"]["six"]["mean"], 4)
        res["gap_held_out_db"] = round(res["learned"]["held_out"]["mean"]
                                       - res["void-and-cluster"]["held_out"]["mean"], 4)
        res["seeds"] = list(use)
        out[str(size)] = res
    print("4. Learned mask (from randomised Bayer, trained on the closed-form loss) vs V&C: PSNR dB, six photos "
          "(held-out), flat-grey viewer PSNR, mean leakage")
    table([(size, *(f"{r[k]['six']['mean']:.3f} ({r[k]['held_out']['mean']:.3f}) "
                     f"flat {r[k]['flat_grey']['mean']:.2f} "
                     f"leak {r[k]['leakage']['mean']:.3f}"
                     for k in ("learned", "void-and-cluster", "randomised-bayer")),
            f"{r['gap_db']:+.3f}", mark(r["gap_db"] >= BARS["learned_gap_db"])) for size, r in out.items()],
          ["size", "learned", "V&C", "randomised Bayer", "gap", f"bar >= {BARS['learned_gap_db']}"])
    return out


def section_speed(quick):
    void_and_cluster(16)  # compile caches
    out = {}
    loads = {}
    for size in (64, 128, 256, 512):
        from e2e_apps.halftoning import masks as masks_module

        masks_module._SHIPPED.clear()  # a cold load: manifest, hash check, the array
        loads[str(size)] = round(timed(lambda s=size: shipped_mask(s))[0], 4)
    out["shipped_load_s"] = loads
    fast = [timed(lambda: void_and_cluster(256, seed=0))[:2] for _ in range(7)]  # best of 7; the same mask
    out["vac_256_wall_s"], out["vac_256_cpu_s"] = min(f[0] for f in fast), min(f[1] for f in fast)
    refs = [timed(lambda: void_and_cluster_numpy(256, seed=0))[:2] for _ in range(3)]  # best of 3
    ref = out["numpy_256_wall_s"], out["numpy_256_cpu_s"] = min(r[0] for r in refs), min(r[1] for r in refs)
    out["speedup_256_wall"] = round(ref[0] / out["vac_256_wall_s"], 1)
    out["speedup_256_cpu"] = round(ref[1] / out["vac_256_cpu_s"], 1)
    if not quick:
        out["vac_1024_wall_s"], out["vac_1024_cpu_s"] = timed(lambda: void_and_cluster(1024, seed=0))[:2]
    out["matched_256_wall_s"] = timed(lambda: matched_mask(256, "box:3", seed=0))[0]
    print("5. Speed (wall s, CPU s; this machine's load at the start: "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs)")
    print(f"   shipped mask load (cold): {loads}  bar <= {BARS['load_s']}: "
          f"{mark(max(loads.values()) <= BARS['load_s'])}")
    print(f"   compiled V&C 256^2: {out['vac_256_wall_s']:.3f} s wall, {out['vac_256_cpu_s']:.3f} s CPU; "
          f"numpy reference {ref[0]:.2f} s wall, {ref[1]:.2f} s CPU: {out['speedup_256_wall']}x wall, "
          f"{out['speedup_256_cpu']}x CPU (bars: <= {BARS['vac_256_s']} s "
          f"{mark(out['vac_256_wall_s'] <= BARS['vac_256_s'])}, >= {BARS['speedup_256']}x "
          f"{mark(out['speedup_256_wall'] >= BARS['speedup_256'])})")
    if "vac_1024_wall_s" in out:
        print(f"   compiled V&C 1024^2: {out['vac_1024_wall_s']:.2f} s wall, {out['vac_1024_cpu_s']:.2f} s CPU "
              f"(bar <= {BARS['vac_1024_s']} s: {mark(out['vac_1024_wall_s'] <= BARS['vac_1024_s'])})")
    print(f"   matched mask 256^2 (box:3): {out['matched_256_wall_s']:.1f} s (bar <= {BARS['matched_256_s']} s: "
          f"{mark(out['matched_256_wall_s'] <= BARS['matched_256_s'])})\n")
    return out


def figures(out_dir, size=256):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masks = {"V&C sigma 1.5": load_mask("void-and-cluster", size=size),
             "matched box:3": matched_mask(size, "box:3"),
             "matched binomial:5": matched_mask(size, "binomial:5")}
    try:
        masks["learned"] = load_mask("learned", size=size)
    except NotImplementedError:
        pass
    masks["white"] = white_noise(size)
    fig, axes = plt.subplots(len(masks), 3, figsize=(10.5, 3.3 * len(masks)), squeeze=False)
    for row, (name, m) in enumerate(masks.items()):
        m = rank_normalise(m)
        spec = sum(slice_periodogram(m, t)[0] for t in LEVELS) / len(LEVELS)
        spec[0, 0] = np.nan
        ax = axes[row]
        ax[0].imshow(m[:64, :64], cmap="gray", interpolation="nearest", vmin=0, vmax=1)
        ax[0].set_title(f"{name}: 64x64 crop")
        ax[1].imshow(np.log10(np.fft.fftshift(spec) + 1e-3), cmap="magma", vmin=-2, vmax=1,
                     extent=(-0.5, 0.5, -0.5, 0.5))
        ax[1].set_title("mean slice spectrum (log10 P)")
        f, p = radial_power(m)
        ax[2].plot(f, p, lw=1)
        ax[2].axhline(1, color="gray", lw=0.5, ls="--")
        ax[2].set_ylim(0, 3)
        ax[2].set_xlabel("|f| (cycles/pixel)")
        ax[2].set_title("radial power (white = 1)")
        for a in ax[:2]:
            a.set_xticks([])
            a.set_yticks([])
    fig.tight_layout()
    p1 = os.path.join(out_dir, "masks_spectra.png")
    atomic_write(p1, lambda tmp: fig.savefig(tmp, dpi=72, format="png"))
    plt.close(fig)
    cam = benchmark_images(("camera",))["camera"]
    crop = (slice(160, 288), slice(200, 328))
    panels = [("camera", cam[crop])] + [(k, halftone(cam, mask=m, linear=False)[crop]) for k, m in masks.items()]
    fig, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels), 2.9))
    for ax, (title, img) in zip(axes, panels):
        ax.imshow(img, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        ax.set_title(title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    p2 = os.path.join(out_dir, "before_after.png")
    atomic_write(p2, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return [p1, p2]


def palette(args):
    """Run the palette benchmark, ``scripts/bench/bench_palette.py``, with its arguments ``args``."""
    import bench_palette  # beside this script

    bench_palette.main(list(args))
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--quick", action="store_true", help="2 seeds, no 1024² runs")
    ap.add_argument("--gap-seeds", type=int, nargs=2, default=[32, 6], metavar=("N64", "N256"),
                    help="seeds of the compiled-vs-reference comparison at 64² and 256²")
    ap.add_argument("--out", default="docs", help="folder for bench_halftone.json")
    ap.add_argument("--figures", default=os.path.join("docs", "halftone"), help="folder for the figures")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--palette", nargs=argparse.REMAINDER, metavar="ARG",
                    help="run the palette benchmark (scripts/bench/bench_palette.py) instead, with the arguments "
                    "that follow; --palette --help lists them")
    args = ap.parse_args(argv)
    if args.palette is not None:
        return palette(args.palette)
    seeds = tuple(args.seeds[:2] if args.quick else args.seeds)
    load = os.getloadavg()[0]
    print(f"bench_halftone: seeds {list(seeds)}, {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"load {load:.2f}\n")
    t0, c0 = time.perf_counter(), time.process_time()
    result = {"seeds": list(seeds), "bars": BARS, "load_at_start": load,
              "machine": {"cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                          "python": platform.python_version(), "numpy": np.__version__}}
    result["speed"] = section_speed(args.quick)
    gap_seeds = dict(zip((64, 256), (2, 2) if args.quick else args.gap_seeds))
    result["default_mask"] = section_default(seeds, args.quick, gap_seeds)
    result["photos_256"] = section_photos(seeds, 256)
    result["matched_256"] = section_matched(seeds, 256)
    result["learned"] = section_learned(seeds, (256,) if args.quick else (256, 1024))
    result["seconds"] = {"wall": round(time.perf_counter() - t0, 1), "cpu": round(time.process_time() - c0, 1),
                         "load_at_end": os.getloadavg()[0]}
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "bench_halftone.json")
    atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(result, indent=1)))
    print(f"wrote {path} ({result['seconds']['wall']} s wall, {result['seconds']['cpu']} s CPU)")
    docpages.after_benchmark(path)
    if not args.no_plots:
        os.makedirs(args.figures, exist_ok=True)
        for p in figures(args.figures):
            print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
