#!/usr/bin/env python
"""Benchmark dither masks side by side: mask spectra, halftone quality, tone drift and speed.

    python scripts/bench_halftone.py                       # learned (if available), V&C, Bayer 8x8, white
    python scripts/bench_halftone.py --masks void-and-cluster,bayer,white --size 64

One run measures every mask at the same size (``--size``, default 256) plus Floyd–Steinberg, and
prints three tables (mask metrics, halftone quality, speed with ratios against void-and-cluster
measured in the same run), checks the quality bars of the halftoning issue, and writes
``OUT/bench_halftone.json``, ``OUT/masks_spectra.png`` (each mask, a crop of it, its mean
threshold-slice spectrum and its radial power) and ``OUT/before_after.png`` (a crop of the camera
image and its halftones). ``learned`` is skipped with a note while the learned mask is pending.

Definitions: :mod:`e2e_apps.halftoning.metrics`. Images: scikit-image's camera, astronaut, coffee,
moon, chelsea and brick, converted to grey and taken as linear intensities (``linear=False``).
"""
import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from e2e_apps.io.outputs import atomic_write  # noqa: E402
from e2e_apps.halftoning import floyd_steinberg, halftone, load_mask  # noqa: E402
from e2e_apps.halftoning.metrics import (LEVELS, benchmark_images, blurred_psnr_ssim, mask_metrics,  # noqa: E402
                                       radial_power, ramp_drift, slice_periodogram)
from e2e_apps.halftoning.masks import rank_normalise, white_noise  # noqa: E402

IMAGES = ("camera", "astronaut", "coffee", "moon", "chelsea", "brick")
BARS = {"leakage_mean": 0.13, "leakage_extremes": 0.10, "leakage_worst": 0.30, "peak": 2.0,
        "anisotropy_rel": 1.8, "ssim": 0.86, "ramp_drift": 0.003, "halftone_4096_s": 1.0}
LABEL = {"learned": "learned", "void-and-cluster": "V&C", "bayer": "Bayer 8x8", "white": "white",
         "floyd-steinberg": "Floyd-Steinberg"}


def best_of(fn, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def make_mask(name, size, seed):
    """Seconds to make the mask and the mask, after a 16² warm-up (imports, compiled-code caches)."""
    spec = "bayer8" if name == "bayer" else name
    load_mask(spec, size=16, seed=seed)
    return best_of(lambda: load_mask(spec, size=size, seed=seed), 1)


def table(rows, headers, fmt):
    widths = [max(len(h), *(len(fmt[i](r[i])) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths))
    print(line)
    print("-" * len(line))
    for r in rows:
        print("  ".join(fmt[i](r[i]).ljust(w) for i, w in enumerate(widths)))
    print()


def f3(v):
    return "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))


def mark(ok):
    return "ok" if ok else "FAIL"


def gallery(masks, images, halftones, path_spectra, path_crop):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(masks)
    fig, axes = plt.subplots(len(names), 3, figsize=(10.5, 3.3 * len(names)), squeeze=False)
    for row, name in enumerate(names):
        m = rank_normalise(masks[name])
        crop = m[:64, :64]
        spec = np.zeros(m.shape)
        for t in LEVELS:
            spec += slice_periodogram(m, t)[0]
        spec /= len(LEVELS)
        spec[0, 0] = np.nan
        ax = axes[row]
        ax[0].imshow(crop, cmap="gray", interpolation="nearest", vmin=0, vmax=1)
        ax[0].set_title(f"{LABEL.get(name, name)}: 64x64 crop")
        ax[1].imshow(np.log10(np.fft.fftshift(spec) + 1e-3), cmap="magma", vmin=-2, vmax=1,
                     extent=(-0.5, 0.5, -0.5, 0.5))
        ax[1].set_title("mean slice spectrum (log10 P)")
        f, p = radial_power(m)
        ax[2].plot(f, p, lw=1)
        ax[2].axhline(1, color="gray", lw=0.5, ls="--")
        ax[2].set_ylim(0, max(3, float(np.nanmax(p[1:])) * 1.05 if p.size > 1 else 3))
        ax[2].set_xlim(0, 0.5)
        ax[2].set_xlabel("|f| (cycles/pixel)")
        ax[2].set_title("radial power (white = 1)")
        for a in ax[:2]:
            a.set_xticks([])
            a.set_yticks([])
    fig.tight_layout()
    atomic_write(path_spectra, lambda tmp: fig.savefig(tmp, dpi=72))
    plt.close(fig)

    cam = images["camera"][160:288, 200:328]
    panels = [("camera (linear)", cam)] + [(LABEL.get(k, k), v[160:288, 200:328]) for k, v in halftones.items()]
    fig, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels), 2.9))
    for ax, (title, img) in zip(np.atleast_1d(axes), panels):
        ax.imshow(img, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
        ax.set_title(title, fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    atomic_write(path_crop, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--masks", default="learned,void-and-cluster,bayer,white",
                    help="comma-separated: learned, void-and-cluster, bayer (8x8 tiled), white")
    ap.add_argument("--size", type=int, default=256, help="mask size (square) for every mask")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--speed-size", type=int, default=4096, help="image side for the halftoning timing")
    ap.add_argument("--no-vac-512", dest="vac_512", action="store_false",
                    help="skip timing void-and-cluster at 512^2 (its scaling against the learned mask's)")
    ap.add_argument("--repeat", type=int, default=3, help="timing repetitions (best is reported)")
    ap.add_argument("--out", default=os.path.join("build", "bench_halftone"), help="folder for JSON and PNGs")
    ap.add_argument("--no-plots", action="store_true")
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.masks.split(",") if n.strip()]
    known = ("learned", "void-and-cluster", "bayer", "white")
    bad = [n for n in names if n not in known]
    if bad:
        ap.error(f"unknown mask(s) {', '.join(bad)}; choose from {', '.join(known)}")
    os.makedirs(args.out, exist_ok=True)
    size = args.size
    print(f"bench_halftone: masks {size}x{size}, seed {args.seed}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, numpy {np.__version__}\n")

    # ---- masks and their generation time --------------------------------------------------
    masks, gen_time, notes = {}, {}, []
    for name in names:
        try:
            dt, m = make_mask(name, size, args.seed)
        except NotImplementedError as exc:
            notes.append(f"skipped {name}: {exc}")
            print(f"note: skipping mask '{name}' ({exc})")
            continue
        masks[name], gen_time[name] = m, dt
    if not masks:
        print("no masks to benchmark")
        return 1
    vac_time = gen_time.get("void-and-cluster") if size == 256 else None
    if vac_time is None:  # the speed reference is always V&C at 256x256
        vac_time = best_of(lambda: load_mask("void-and-cluster", size=256, seed=args.seed + 1), 1)[0]
    extra_times = {}
    if "learned" in masks:
        for s in (256, 512, 1024):
            extra_times[f"learned_{s}"] = best_of(lambda s=s: load_mask("learned", size=s, seed=args.seed + 7), 1)[0]
        if args.vac_512:  # how the two scale: V&C is superlinear in the pixel count, the filter linear
            extra_times["void-and-cluster_512"] = best_of(lambda: load_mask("void-and-cluster", size=512,
                                                                            seed=args.seed + 7), 1)[0]
    print()

    # ---- mask metrics -----------------------------------------------------------------------
    white_ref = mask_metrics(white_noise(size, seed=args.seed + 12345))["anisotropy"]
    metrics = {}
    for name, m in masks.items():
        d = mask_metrics(m)
        d["anisotropy_rel"] = d["anisotropy"] / white_ref
        metrics[name] = d
    rows = []
    for name, d in metrics.items():
        rows.append((LABEL[name], d["leakage_mean"], d["leakage_extremes"], d["leakage_worst"], d["leakage_mid"],
                     d["peak"], d["peak_worst"], d["anisotropy_rel"],
                     "exact" if d["exact_uniform"] else f"{d['distinct_values']} values"))
    print(f"Mask metrics ({size}x{size}, 63 levels t=k/64; leakage: white = 1; peak: white = 1; "
          f"anisotropy relative to white noise = {white_ref:.3f})")
    table(rows, ["mask", "leak mean", "leak sh/hl", "leak worst", "leak 50%", "peak", "peak worst", "aniso/white",
                 "histogram"], [str] + [f3] * 7 + [str])
    print(f"bars: leak mean <= {BARS['leakage_mean']}, sh/hl <= {BARS['leakage_extremes']}, worst <= "
          f"{BARS['leakage_worst']}, peak <= {BARS['peak']}, aniso <= {BARS['anisotropy_rel']}x white, "
          f"exact uniform levels")
    for name, d in metrics.items():
        checks = [d["leakage_mean"] <= BARS["leakage_mean"], d["leakage_extremes"] <= BARS["leakage_extremes"],
                  d["leakage_worst"] <= BARS["leakage_worst"], d["peak"] <= BARS["peak"],
                  d["anisotropy_rel"] <= BARS["anisotropy_rel"], d["exact_uniform"]]
        d["passes_mask_bars"] = bool(all(checks))
        print(f"  {LABEL[name]:<16} {'  '.join(mark(c) for c in checks)}")
    print()

    # ---- halftone quality -------------------------------------------------------------------
    images = benchmark_images(IMAGES)
    methods = list(masks) + ["floyd-steinberg"]
    quality, halftones, fs_time = {}, {}, None
    for meth in methods:
        per = {}
        for iname, img in images.items():
            if meth == "floyd-steinberg":
                t0 = time.perf_counter()
                out = floyd_steinberg(img, linear=False)
                if iname == "camera":
                    fs_time = time.perf_counter() - t0
            else:
                out = halftone(img, mask=masks[meth], linear=False)
            psnr, ssim = blurred_psnr_ssim(out, img)
            per[iname] = {"psnr": psnr, "ssim": ssim}
            if iname == "camera":
                halftones[meth] = out
        if meth == "floyd-steinberg":
            drift = ramp_drift(lambda r: floyd_steinberg(r, linear=False))
        else:
            drift = ramp_drift(lambda r, m=masks[meth]: halftone(r, mask=m, linear=False))
        quality[meth] = {"images": per, "psnr_mean": float(np.mean([v["psnr"] for v in per.values()])),
                         "ssim_mean": float(np.mean([v["ssim"] for v in per.values()])), "ramp_drift": drift}
    rows = []
    for meth, q in quality.items():
        rows.append([LABEL[meth]] + [f"{q['images'][i]['psnr']:.2f}/{q['images'][i]['ssim']:.3f}" for i in images]
                    + [q["psnr_mean"], q["ssim_mean"], q["ramp_drift"]])
    print("Halftone quality: PSNR (dB) / SSIM of Gaussian-blurred (sigma 1.5) halftone vs blurred image; "
          "tone-ramp drift (RMSE of blurred column means)")
    table(rows, ["method"] + list(images) + ["PSNR mean", "SSIM mean", "ramp drift"],
          [str] * (1 + len(images)) + [lambda v: f"{v:.2f}", f3, lambda v: f"{v:.4f}"])
    ref_psnr = quality.get("void-and-cluster", {}).get("psnr_mean")
    print(f"bars: PSNR >= V&C ({'-' if ref_psnr is None else f'{ref_psnr:.2f}'} dB), SSIM >= {BARS['ssim']}, "
          f"ramp drift <= {BARS['ramp_drift']}")
    for meth, q in quality.items():
        checks = [ref_psnr is None or q["psnr_mean"] >= ref_psnr - 1e-9, q["ssim_mean"] >= BARS["ssim"],
                  q["ramp_drift"] <= BARS["ramp_drift"]]
        q["passes_halftone_bars"] = bool(all(checks))
        print(f"  {LABEL[meth]:<16} {'  '.join(mark(c) for c in checks)}")
    print()

    # ---- speed ------------------------------------------------------------------------------
    rng = np.random.default_rng(args.seed)
    big = rng.random((args.speed_size, args.speed_size), dtype=np.float32)
    ht_time = {}
    for name, m in masks.items():
        ht_time[name] = best_of(lambda m=m: halftone(big, mask=m), args.repeat)[0]
    del big
    rows = []
    for name in masks:
        rows.append((LABEL[name], gen_time[name], gen_time[name] / vac_time, vac_time / gen_time[name],
                     ht_time[name]))
    print(f"Speed (V&C {256}x{256} reference: {vac_time:.2f} s, measured in this run)")
    table(rows, ["mask", f"make {size}^2 (s)", "time / V&C-256", "speed-up vs V&C-256",
                 f"halftone {args.speed_size}^2 (s)"],
          [str, lambda v: f"{v:.3f}", lambda v: f"{v:.3f}", lambda v: f"{v:.1f}x", lambda v: f"{v:.3f}"])
    if fs_time is not None:
        print(f"Floyd-Steinberg on camera 512x512 (pure Python loop): {fs_time:.2f} s")
    for k, v in extra_times.items():
        print(f"{k.replace('_', ' ')}^2 mask: {v:.2f} s")
    print(f"learned vs V&C at 256^2: {vac_time / extra_times['learned_256']:.1f}x faster" if "learned_256" in extra_times else "",
          f"; at 512^2: {extra_times['void-and-cluster_512'] / extra_times['learned_512']:.1f}x faster"
          if "void-and-cluster_512" in extra_times else "")
    print(f"bar: halftoning {args.speed_size}^2 <= {BARS['halftone_4096_s']} s: "
          + ", ".join(f"{LABEL[n]} {mark(t <= BARS['halftone_4096_s'])}" for n, t in ht_time.items()))
    if "learned" in extra_times or "learned_256" in extra_times:
        t256 = extra_times["learned_256"]
        print(f"bar: learned 256^2 >= 5x faster than V&C 256^2: {mark(vac_time / t256 >= 5)}; "
              f"learned 1024^2 <= 20 s: {mark(extra_times['learned_1024'] <= 20)}")
    print()

    result = {
        "size": size, "seed": args.seed, "notes": notes, "bars": BARS,
        "machine": {"cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                    "python": platform.python_version(), "numpy": np.__version__},
        "mask_metrics": metrics, "white_anisotropy_reference": white_ref,
        "halftone_quality": quality,
        "timing_s": {"void_and_cluster_256": vac_time, "make_mask": gen_time, "halftone_big": ht_time,
                     "halftone_big_size": args.speed_size, "floyd_steinberg_camera": fs_time, **extra_times},
    }
    path_json = os.path.join(args.out, "bench_halftone.json")
    atomic_write(path_json, lambda tmp: Path(tmp).write_text(json.dumps(result, indent=1)))
    print(f"wrote {path_json}")
    if not args.no_plots:
        p1 = os.path.join(args.out, "masks_spectra.png")
        p2 = os.path.join(args.out, "before_after.png")
        gallery(masks, images, halftones, p1, p2)
        print(f"wrote {p1}\nwrote {p2}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
