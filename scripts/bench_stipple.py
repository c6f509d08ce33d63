#!/usr/bin/env python
"""Benchmark stippling side by side: ours (blue-d2, adaptive) vs weighted Voronoi and white noise.

    python scripts/bench_stipple.py                          # camera, astronaut, coffee; n = 5k, 20k
    python scripts/bench_stipple.py --images camera --sizes 5000 --lloyd-iterations 10 --out /tmp/b

Methods, all following the same density (the darkness of the image, gamma 1):

- ``ours``: :func:`e2e_apps.stipple` (stratified points warped through the inverse CDF, then the
  ``blue-d2`` filter with the adaptive receptive field);
- ``lloyd``: weighted Voronoi stippling (Secord 2002): white-noise sites, then ``--lloyd-iterations``
  Lloyd steps on the density upsampled (bilinear) to about ``--cell-pixels`` pixels per Voronoi
  cell; nearest-site assignment with ``scipy.spatial.cKDTree``, weighted centroids with
  ``np.bincount``;
- ``white``: plain importance sampling (i.i.d. pixels drawn by density, uniform inside the pixel).

Score: the dots are rendered as tone-matched discs (:func:`e2e_apps.stippling.tone_radii`,
:func:`e2e_apps.stippling.render_dots`) at the image's resolution; the render and the image are
blurred with σ = √(HW/n) (the mean dot spacing) and compared with SSIM and PSNR. Images are
scikit-image's camera, astronaut and coffee in grey, taken as linear intensities.

Constant tone: a two-tone test image (darkness 0.3 | 0.7) is stippled and a square crop from the
interior of each half is analysed: its periodogram (points rescaled to the crop), the mean power
below half the principal frequency (white noise = 1) and the relative radius ρ_min.

Prints the score table, the speed table (ratios against Lloyd in the same run), the constant-tone
table, the bars of the stippling issue, and writes ``OUT/bench_stipple.json``,
``OUT/stipple_gallery.png`` (each image next to its stipples) and ``OUT/stipple_spectrum.png``.
"""
import argparse
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from e2e_apps import analysis  # noqa: E402
from e2e_apps.halftoning.metrics import benchmark_images, blurred_psnr_ssim  # noqa: E402
from e2e_apps.stippling import darkness, render_dots, stipple, tone_radii  # noqa: E402

IMAGES = ("camera", "astronaut", "coffee")
BARS = {"ssim_margin": 0.02, "speed_ratio": 10.0, "seconds_100k_2048": 60.0}


def white_stipple(density, n, seed=0):
    """Plain importance sampling: ``n`` pixels drawn with probability ∝ ``density``, then a uniform
    point in each. Returns ``(n, 2)`` pixel coordinates (x, y)."""
    rng = np.random.default_rng(seed)
    h, w = density.shape
    flat = density.ravel() / density.sum()
    k = rng.choice(flat.size, n, p=flat)
    return np.column_stack([k % w, k // w]) + rng.random((n, 2))


def lloyd_stipple(density, n, iterations=50, seed=0, cell_pixels=500, quiet=False):
    """Weighted Voronoi stippling (Secord 2002). ``density`` ``(H, W)`` is upsampled (bilinear) by
    ``f = sqrt(cell_pixels · n / HW)`` so a Voronoi cell holds about ``cell_pixels`` fine pixels;
    each Lloyd step assigns every fine pixel to its nearest site and moves the sites to the
    density-weighted centroids. Returns ``(n, 2)`` pixel coordinates (x, y) of the input grid."""
    from scipy.ndimage import zoom
    from scipy.spatial import cKDTree
    from tqdm import tqdm

    h, w = density.shape
    f = max(1.0, float(np.sqrt(cell_pixels * n / (h * w))))
    fine = np.maximum(zoom(density, f, order=1, grid_mode=True, mode="nearest"), 0.0)
    fh, fw = fine.shape
    sites = white_stipple(fine, n, seed)
    rows = max(1, 1_000_000 // fw)  # fine rows per chunk (about a million pixels)
    for _ in tqdm(range(iterations), desc=f"lloyd n={n}", leave=False, disable=quiet):
        tree = cKDTree(sites)
        mass, mx, my = np.zeros(n), np.zeros(n), np.zeros(n)
        for y0 in range(0, fh, rows):
            yy, xx = np.mgrid[y0:min(fh, y0 + rows), 0:fw]
            px, py = xx.ravel() + 0.5, yy.ravel() + 0.5
            wgt = fine[y0:y0 + rows].ravel()
            _, idx = tree.query(np.column_stack([px, py]))
            mass += np.bincount(idx, wgt, n)
            mx += np.bincount(idx, wgt * px, n)
            my += np.bincount(idx, wgt * py, n)
        ok = mass > 0
        sites[ok] = np.column_stack([mx[ok], my[ok]]) / mass[ok, None]
    return sites * np.array([w / fw, h / fh])


def score(points, image, n):
    """(SSIM, PSNR) of the tone-matched disc render against the image, both blurred at the mean
    dot spacing."""
    tone = darkness(image)
    render = render_dots(points, tone_radii(points, tone, tone), image.shape)
    psnr, ssim = blurred_psnr_ssim(render, image, sigma=float(np.sqrt(image.size / n)))
    return ssim, psnr


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def crop_spectrum(points, x0, y0, size):
    """Points inside the square crop, rescaled to ``[0, 1)²`` (``(M, 2)``)."""
    p = (points - np.array([x0, y0])) / size
    return p[np.all((p >= 0) & (p < 1), axis=1)]


def low_frequency_power(pts):
    """Mean periodogram over the shells below half the principal frequency √M (white noise = 1)."""
    m = len(pts)
    fmax = max(1, int(0.5 * np.sqrt(m)))
    return float(analysis.radial_spectrum(pts, fmax=fmax)[1].mean())


def table(rows, headers):
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths))
    print(line)
    print("-" * len(line))
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    print()


def mark(ok):
    return "ok" if ok else "FAIL"


def save_png(fig, path, colours=None):
    """Save a matplotlib figure as a small PNG: 64 grey levels (``colours=None``) or a palette of
    ``colours`` colours."""
    from PIL import Image

    fig.canvas.draw()
    rgb = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
    img = rgb.convert("L").quantize(64) if colours is None else rgb.quantize(colours)
    img.save(path, optimize=True)


def plot_gallery(images, renders, n, path, panel=256):
    """Rows: images; columns: input, ours, Lloyd, each ``panel`` pixels wide and shown 1:1."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(images)
    dpi, gap, title = 100, 8, 18  # pixels
    heights = [images[k].shape[0] * panel / images[k].shape[1] for k in names]
    width, height = 3 * (panel + gap), sum(h + title + gap for h in heights)
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    top = 0.0
    for name, h in zip(names, heights):
        top += title + h
        panels = [(f"{name} (input)", images[name]), (f"ours, n = {n}", renders[name]["ours"]),
                  (f"Lloyd (Secord), n = {n}", renders[name]["lloyd"])]
        for col, (label, img) in enumerate(panels):
            ax = fig.add_axes([(col * (panel + gap) + gap / 2) / width, 1 - top / height, panel / width, h / height])
            ax.imshow(img, cmap="gray", vmin=0, vmax=1, interpolation="antialiased")
            ax.set_title(label, fontsize=8, pad=3)
            ax.set_axis_off()
        top += gap
    save_png(fig, path)
    plt.close(fig)


def plot_spectrum(crops, path):
    """Columns: methods; rows: the 2D periodogram of each constant-tone crop, then radial power."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(next(iter(crops.values())))
    fig, axes = plt.subplots(len(labels) + 1, len(crops), figsize=(2.6 * len(crops), 2.5 * (len(labels) + 1)), dpi=80,
                             squeeze=False)
    for col, (method, sets) in enumerate(crops.items()):
        for row, label in enumerate(labels):
            p = sets[label]
            fmax = int(1.5 * np.sqrt(len(p)))
            spec = analysis.spectrum_2d(p, fmax=fmax)
            axes[row, col].imshow(spec, cmap="magma", vmin=0, vmax=2, origin="lower", interpolation="nearest",
                                  extent=(-1.5, 1.5, -1.5, 1.5))
            axes[row, col].set_title(f"{method}: {label}, M = {len(p)}", fontsize=8)
            axes[row, col].set_xticks([])
            axes[row, col].set_yticks([])
            f, power = analysis.radial_spectrum(p, fmax=int(2 * np.sqrt(len(p))))
            axes[-1, col].plot(f / np.sqrt(len(p)), power, lw=0.8, label=label)
        axes[-1, col].axhline(1, color="gray", lw=0.5, ls="--")
        axes[-1, col].set_ylim(0, 2.5)
        axes[-1, col].set_xlabel("f / sqrt(M)  (principal frequency ~ 1)", fontsize=8)
        axes[-1, col].set_title(f"{method}: radial power (white = 1)", fontsize=8)
        axes[-1, col].legend(fontsize=7)
    fig.tight_layout()
    save_png(fig, path, colours=64)
    plt.close(fig)


def min_spacing(pts):
    """ρ_min of a crop without wrap-around: the smallest nearest-neighbour distance over the
    packing distance of ``M`` points in the unit square."""
    from scipy.spatial import cKDTree

    d = cKDTree(pts).query(pts, k=2)[0][:, 1]
    return float(d.min() / analysis.packing_distance(len(pts), 2))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--images", default=",".join(IMAGES), help="comma-separated scikit-image names")
    ap.add_argument("--sizes", default="5000,20000", help="comma-separated stipple counts")
    ap.add_argument("--lloyd-iterations", type=int, default=50)
    ap.add_argument("--cell-pixels", type=int, default=500, help="fine pixels per Voronoi cell for Lloyd")
    ap.add_argument("--speed-n", type=int, default=100000, help="stipples for the large-image timing (0: skip)")
    ap.add_argument("--speed-size", type=int, default=2048, help="side of the large image")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="docs", help="folder for the JSON and the PNGs")
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    names = [s for s in args.images.split(",") if s]
    sizes = [int(s) for s in args.sizes.split(",") if s]
    images = benchmark_images(names, np.float64)

    results, renders = [], {name: {} for name in names}
    gallery_n = min(sizes)
    for name, img in images.items():
        tone = darkness(img)
        for n in sizes:
            t_ours, (pts, _) = timed(lambda: stipple(img, n=n, seed=args.seed))
            t_lloyd, lloyd = timed(lambda: lloyd_stipple(tone, n, args.lloyd_iterations, args.seed, args.cell_pixels))
            t_white, white = timed(lambda: white_stipple(tone, n, args.seed))
            row = {"image": name, "n": n, "seconds": {"ours": t_ours, "lloyd": t_lloyd, "white": t_white}}
            for method, p in (("ours", pts), ("lloyd", lloyd), ("white", white)):
                ssim, psnr = score(p, img, n)
                row[method] = {"ssim": ssim, "psnr": psnr}
                if n == gallery_n:  # shown 256 pixels wide
                    scale = 256 / img.shape[1]
                    renders[name][method] = render_dots(p, tone_radii(p, tone, tone), img.shape, scale=scale)
            results.append(row)
            print(f"{name} n={n}: ssim ours {row['ours']['ssim']:.3f} lloyd {row['lloyd']['ssim']:.3f} "
                  f"white {row['white']['ssim']:.3f}; {t_ours:.1f}s vs {t_lloyd:.1f}s", flush=True)

    print(f"\nScore: tone-matched discs, render and image blurred at σ = √(HW/n); Lloyd = "
          f"{args.lloyd_iterations} iterations, ~{args.cell_pixels} px per cell\n")
    table([[r["image"], str(r["n"]), *(f"{r[m]['ssim']:.3f}" for m in ("ours", "lloyd", "white")),
            f"{r['ours']['ssim'] - r['lloyd']['ssim']:+.3f}",
            *(f"{r[m]['psnr']:.2f}" for m in ("ours", "lloyd", "white"))] for r in results],
          ["image", "n", "SSIM ours", "SSIM Lloyd", "SSIM white", "ours - Lloyd", "PSNR ours", "PSNR Lloyd",
           "PSNR white"])
    table([[r["image"], str(r["n"]), f"{r['seconds']['ours']:.2f}", f"{r['seconds']['lloyd']:.1f}",
            f"{r['seconds']['lloyd'] / args.lloyd_iterations:.2f}", f"{r['seconds']['white']:.3f}",
            f"{r['seconds']['lloyd'] / r['seconds']['ours']:.1f}x"] for r in results],
          ["image", "n", "ours s", "Lloyd s", "Lloyd s/iter", "white s", "Lloyd / ours"])

    big = None
    if args.speed_n:
        from skimage.transform import resize

        cam = resize(benchmark_images(["camera"], np.float64)["camera"], (args.speed_size, args.speed_size), order=1)
        t_big, _ = timed(lambda: stipple(cam, n=args.speed_n, seed=args.seed))
        big = {"n": args.speed_n, "size": args.speed_size, "seconds": t_big}
        print(f"{args.speed_n} stipples of a {args.speed_size}x{args.speed_size} image (camera, upsampled): "
              f"{t_big:.1f} s\n")

    # constant tone: a two-tone image, a crop from the inside of each half
    side, n_tone = 512, 8000
    two = np.full((side, side), 0.7)
    two[:, side // 2:] = 0.3
    tone2 = darkness(two)
    methods = {"ours": stipple(two, n=n_tone, seed=args.seed)[0],
               "lloyd": lloyd_stipple(tone2, n_tone, args.lloyd_iterations, args.seed, args.cell_pixels),
               "white": white_stipple(tone2, n_tone, args.seed)}
    crop, y0 = 192, (side - 192) // 2
    origins = {"light (t=0.3)": 32, "dark (t=0.7)": side // 2 + 32}
    constant, crops = [], {}
    for method, p in methods.items():
        sets = {}
        for label, x0 in origins.items():
            c = crop_spectrum(p, x0, y0, crop)
            sets[label] = c
            constant.append({"method": method, "crop": label, "points": len(c),
                             "low_frequency_power": low_frequency_power(c),
                             "rho_min": min_spacing(c)})
        crops[{"ours": "ours", "lloyd": "Lloyd (Secord)", "white": "white noise"}[method]] = sets
    table([[c["method"], c["crop"], str(c["points"]), f"{c['low_frequency_power']:.3f}", f"{c['rho_min']:.3f}"]
           for c in constant], ["method", "constant-tone crop", "points", "P(f < f0/2) (white = 1)", "rho_min (no wrap)"])

    bars = []
    for r in results:
        bars.append((f"{r['image']} n={r['n']}: SSIM ours >= Lloyd - {BARS['ssim_margin']}",
                     r["ours"]["ssim"] >= r["lloyd"]["ssim"] - BARS["ssim_margin"]))
        bars.append((f"{r['image']} n={r['n']}: SSIM ours > white + 0.1", r["ours"]["ssim"] > r["white"]["ssim"] + 0.1))
        bars.append((f"{r['image']} n={r['n']}: >= {BARS['speed_ratio']:.0f}x faster than Lloyd",
                     r["seconds"]["lloyd"] >= BARS["speed_ratio"] * r["seconds"]["ours"]))
    if big is not None:
        bars.append((f"{big['n']} stipples of {big['size']}^2 in <= {BARS['seconds_100k_2048']:.0f} s",
                     big["seconds"] <= BARS["seconds_100k_2048"]))
    ours_lf = max(c["low_frequency_power"] for c in constant if c["method"] == "ours")
    bars.append(("constant-tone crops of ours are blue noise (low-frequency power < 0.3 of white)", ours_lf < 0.3))
    for text, ok in bars:
        print(f"[{mark(ok)}] {text}")

    gallery_path = os.path.join(args.out, "stipple_gallery.png")
    spectrum_path = os.path.join(args.out, "stipple_spectrum.png")
    if all("lloyd" in renders[name] for name in names):
        plot_gallery(images, renders, gallery_n, gallery_path)
    plot_spectrum(crops, spectrum_path)
    with open(os.path.join(args.out, "bench_stipple.json"), "w") as fh:
        json.dump({"machine": f"{platform.machine()}, {platform.processor() or 'cpu'}",
                   "threads": os.environ.get("OMP_NUM_THREADS"), "lloyd_iterations": args.lloyd_iterations,
                   "cell_pixels": args.cell_pixels, "results": results, "large": big, "constant_tone": constant,
                   "bars": {text: ok for text, ok in bars}}, fh, indent=2)
    print(f"\nwrote {gallery_path}, {spectrum_path}, {os.path.join(args.out, 'bench_stipple.json')}")


if __name__ == "__main__":
    main()
