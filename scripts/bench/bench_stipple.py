#!/usr/bin/env python
"""Benchmark stippling side by side: ours (blue-d2 + refinement) vs weighted Voronoi (Lloyd) and white noise.

    python scripts/bench/bench_stipple.py                  # camera, astronaut, coffee + held-out chelsea; n = 5k, 20k
    python scripts/bench/bench_stipple.py --jobs 8         # Lloyd baselines in 8 processes (a many-core machine)
    python scripts/bench/bench_stipple.py --images camera --held-out "" --sizes 5000 --lloyd-iterations 10 --out /tmp/b

Methods, all following the same density (the darkness of the image, gamma 1):

- ``ours``: :func:`e2e_apps.stipple` as shipped (stratified points warped through the inverse CDF,
  the ``blue-d2`` filter with the adaptive receptive field, then ``REFINE_STEPS`` steps of
  :func:`e2e_apps.stippling.refine_dots`), over ``--seeds``;
- ``filter``: the same with ``refine=0`` (the filter's dots as they are);
- ``lloyd``: weighted Voronoi stippling (Secord 2002): white-noise sites, then ``--lloyd-iterations``
  Lloyd steps on the density upsampled (bilinear) to about ``--cell-pixels`` pixels per Voronoi
  cell; nearest-site assignment with ``scipy.spatial.cKDTree``, weighted centroids with
  ``np.bincount``;
- ``white``: plain importance sampling (i.i.d. pixels drawn by density, uniform inside the pixel).

Score: the dots are rendered as tone-matched discs (:func:`e2e_apps.stippling.tone_radii`,
:func:`e2e_apps.stippling.render_dots`) at the image's resolution; render and image are blurred
with σ = h/2 ("edges") and σ = h ("tone"), h = √(HW/n) the mean dot spacing, and compared with SSIM
(Wang et al.'s Gaussian window) and PSNR. The SSIM map at σ = h/2 is also averaged over edge
pixels (blurred tone changing by more than 0.1 per spacing) and flat pixels (less than 0.02).
Images are scikit-image's, in grey, taken as linear intensities; ``--held-out`` images were not
used to choose the refinement's settings (camera, astronaut and coffee at 5k were).

Speed: the full CLI (``e2e-stipple IN -n N -o OUT.svg --no-linear -q``, start-up included, in a
subprocess, after one untimed warm-up run that leaves the compiled kernels cached) against
Lloyd's time in this run; ``e2e-stipple --help``; ``--speed-n`` dots on a ``--speed-size``² image
(camera, upsampled) through :func:`e2e_apps.stipple`. Wall seconds and CPU seconds are both
reported.

Constant tone: a two-tone test image (darkness 0.3 | 0.7) is stippled and a square crop from the
interior of each half is analysed: the mean periodogram power below half the principal frequency
(white noise = 1) and the relative radius ρ_min (ours and filter: mean over ``--seeds``).

``--lloyd-cache DIR`` keeps Lloyd's point sets and times in DIR and reuses them (rows so marked;
their times are not from this run and do not enter the speed bar).

Prints the tables and the bars (docs/benchmarks.md), and writes ``OUT/bench_stipple.json``,
``OUT/stipple_gallery.png`` (input, ours, Lloyd, and zoomed crops at the strongest edges) and
``OUT/stipple_spectrum.png``.
"""
import argparse
import json
import os
import platform
import sys
import time

import numpy as np

import docpages  # scripts/bench/docpages.py: rewrites the docs tables from this benchmark's JSON
from e2e_apps import analysis
from e2e_apps.halftoning.metrics import benchmark_images, blurred_psnr_ssim
from e2e_apps.stippling import darkness, render_dots, stipple, tone_radii

IMAGES = ("camera", "astronaut", "coffee")
HELD_OUT = ("chelsea",)
BARS = {"edge_margin": 0.0, "edge_goal": 0.02, "tone_margin": 0.01, "speed_ratio": 10.0, "seconds_100k_2048": 20.0,
        "help_seconds": 1.5}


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
    """Scores of the tone-matched disc render against the image: SSIM and PSNR after a blur of
    σ = h/2 and σ = h (h = √(HW/n)), and the SSIM map at h/2 averaged over edge and flat pixels."""
    from scipy.ndimage import gaussian_filter, sobel
    from skimage.metrics import structural_similarity

    tone = darkness(image)
    render = render_dots(points, tone_radii(points, tone, tone), image.shape)
    h = float(np.sqrt(image.size / n))
    out = {}
    for key, sigma in (("half", h / 2), ("full", h)):
        psnr, ssim = blurred_psnr_ssim(render, image, sigma=sigma)
        out[f"ssim_{key}"], out[f"psnr_{key}"] = ssim, psnr
    a, b = (gaussian_filter(np.asarray(x, np.float64), h / 2, mode="reflect") for x in (render, image))
    ssim_map = structural_similarity(a, b, data_range=1.0, gaussian_weights=True, sigma=1.5,
                                     use_sample_covariance=False, full=True)[1]
    change = np.hypot(sobel(b, 0), sobel(b, 1)) / 8 * h  # tone change per spacing
    out["ssim_half_edges"] = float(ssim_map[change > 0.1].mean())
    out["ssim_half_flat"] = float(ssim_map[change < 0.02].mean())
    return out


def timed(fn):
    """``(wall seconds, CPU seconds, fn())``."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t0, time.process_time() - c0, out


def run_cli(argv):
    """Run ``e2e-stipple argv`` in a subprocess: ``(wall seconds, CPU seconds of the child)``."""
    import resource
    import shutil
    import subprocess

    exe = shutil.which("e2e-stipple")
    cmd = [exe] if exe else [sys.executable, "-m", "e2e_apps.cli.stipple"]
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1"),
           "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "1")}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd + [str(a) for a in argv], check=True, stdout=subprocess.DEVNULL, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def lloyd_job(args):
    """One Lloyd baseline ``(name, n, iterations, seed, cell_pixels)`` → ``(points, wall s, CPU s)``."""
    name, n, iterations, seed, cell_pixels = args
    tone = darkness(benchmark_images([name], np.float64)[name])
    wall, cpu, pts = timed(lambda: lloyd_stipple(tone, n, iterations, seed, cell_pixels, quiet=True))
    return pts, wall, cpu


def lloyd_baselines(jobs, cache, workers):
    """Lloyd point sets and times for each job (see :func:`lloyd_job`): ``{job: dict}``, from
    ``cache`` (a folder or None) where present, else computed in ``workers`` processes."""
    out, todo = {}, []
    for job in jobs:
        name, n, iterations, seed, cell_pixels = job
        path = cache and os.path.join(cache, f"lloyd_{name}_n{n}_it{iterations}_cp{cell_pixels}_seed{seed}.npz")
        if path and os.path.exists(path):
            with np.load(path) as z:
                out[job] = {"points": z["points"], "seconds": float(z["seconds"]),
                            "cpu_seconds": float(z["cpu_seconds"]),
                            "cached": True}
        else:
            todo.append((job, path))
    if todo:
        from tqdm import tqdm

        if workers > 1:
            from multiprocessing import Pool

            with Pool(min(workers, len(todo))) as pool:
                results = list(tqdm(pool.imap(lloyd_job, [j for j, _ in todo]), total=len(todo), desc="lloyd"))
        else:
            results = [lloyd_job(j) for j, _ in tqdm(todo, desc="lloyd")]
        for (job, path), (pts, wall, cpu) in zip(todo, results):
            out[job] = {"points": pts, "seconds": wall, "cpu_seconds": cpu, "cached": False}
            if path:
                os.makedirs(cache, exist_ok=True)
                np.savez(path, points=pts, seconds=wall, cpu_seconds=cpu)
    return out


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


def edge_window(image, size):
    """Top-left corner ``(x0, y0)`` of the ``size`` × ``size`` window with the most gradient energy
    of the image (blurred by 2 px): where edges are densest."""
    from scipy.ndimage import gaussian_filter, sobel, uniform_filter

    b = gaussian_filter(np.asarray(image, np.float64), 2.0)
    energy = uniform_filter(np.hypot(sobel(b, 0), sobel(b, 1)), size, mode="constant")
    half = size // 2
    inner = energy[half:image.shape[0] - size + half + 1, half:image.shape[1] - size + half + 1]
    y, x = np.unravel_index(int(np.argmax(inner)), inner.shape)
    return int(x), int(y)


def plot_gallery(images, points, n, path, panel=256, crop=128, zoom=2):
    """Rows: images; columns: input (the crop outlined), ours, Lloyd, each ``panel`` pixels wide,
    then ours and Lloyd in a ``crop``-pixel window at the strongest edges, ``zoom``× enlarged.
    ``points[name][method]``: dot centres ``(n, 2)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    names = list(images)
    dpi, gap, title = 100, 8, 18  # pixels
    cw = crop * zoom
    heights = [max(images[k].shape[0] * panel / images[k].shape[1], cw) for k in names]
    width, height = 3 * (panel + gap) + 2 * (cw + gap), sum(h + title + gap for h in heights)
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    top = 0.0
    for name, h in zip(names, heights):
        img = images[name]
        tone = darkness(img)
        scale = panel / img.shape[1]
        ph = img.shape[0] * scale
        x0, y0 = edge_window(img, crop)
        top += title + h
        cells = [(f"{name} (input)", img, panel, ph)]
        for method, label in (("ours", "ours"), ("lloyd", "Lloyd (Secord)")):
            p = points[name][method]
            cells.append((f"{label}, n = {n}", render_dots(p, tone_radii(p, tone, tone), img.shape, scale=scale),
                          panel, ph))
        for method, label in (("ours", "ours"), ("lloyd", "Lloyd")):
            p = points[name][method]
            r = tone_radii(p, tone, tone)
            cells.append((f"{label}, edge crop {zoom}x", render_dots(p - [x0, y0], r, (crop, crop), scale=zoom),
                          cw, cw))
        left = 0.0
        for col, (label, im, pw, hh) in enumerate(cells):
            ax = fig.add_axes([(left + gap / 2) / width, 1 - (top - h + hh) / height, pw / width, hh / height])
            ax.imshow(im, cmap="gray", vmin=0, vmax=1, interpolation="antialiased" if col < 3 else "nearest")
            ax.set_title(label, fontsize=8, pad=3)
            ax.set_axis_off()
            if col == 0:
                ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), crop, crop, fill=False, ec="red", lw=1))
            left += pw + gap
        top += gap
    save_png(fig, path, colours=64)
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
    ap.add_argument("--held-out", default=",".join(HELD_OUT), help="images not used to choose settings")
    ap.add_argument("--sizes", default="5000,20000", help="comma-separated stipple counts")
    ap.add_argument("--seeds", default="0,1,2", help="seeds for ours (spread); Lloyd and white use the first")
    ap.add_argument("--lloyd-iterations", type=int, default=50)
    ap.add_argument("--cell-pixels", type=int, default=500, help="fine pixels per Voronoi cell for Lloyd")
    ap.add_argument("--jobs", type=int, default=1, help="processes for the Lloyd baselines")
    ap.add_argument("--lloyd-cache", default=None, metavar="DIR", help="reuse/keep Lloyd's results here")
    ap.add_argument("--speed-n", type=int, default=100000, help="stipples for the large-image timing (0: skip)")
    ap.add_argument("--speed-size", type=int, default=2048, help="side of the large image")
    ap.add_argument("--no-cli", action="store_true", help="skip the CLI timings")
    ap.add_argument("--out", default="docs", help="folder for the JSON and the PNGs")
    args = ap.parse_args(argv)
    import tempfile

    from PIL import Image

    from e2e_apps.stippling import REFINE_STEPS

    os.makedirs(args.out, exist_ok=True)
    tuned = [s for s in args.images.split(",") if s]
    held = [s for s in args.held_out.split(",") if s]
    names = tuned + held
    sizes = [int(s) for s in args.sizes.split(",") if s]
    seeds = [int(s) for s in args.seeds.split(",") if s]
    seed = seeds[0]
    images = benchmark_images(names, np.float64)
    gallery_n = min(sizes)
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; "
          f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}",
          flush=True)

    jobs = [(name, n, args.lloyd_iterations, seed, args.cell_pixels) for name in names for n in sizes]
    lloyd = lloyd_baselines(jobs, args.lloyd_cache, args.jobs)

    tmp = tempfile.mkdtemp(prefix="bench_stipple_")
    results, points = [], {name: {} for name in names}
    cli_help = None
    if not args.no_cli:
        cli_help = sorted(run_cli(["--help"]) for _ in range(3))[1]  # the median of three
        warm = os.path.join(tmp, "warm.png")  # one untimed run: compiled kernels cached on disk
        Image.fromarray(np.full((32, 32), 128, np.uint8)).save(warm)
        run_cli([warm, "-n", 100, "-o", os.path.join(tmp, "warm.svg"), "-q"])
    for name, img in images.items():
        tone = darkness(img)
        src = os.path.join(tmp, f"{name}.png")
        Image.fromarray(np.round(img * 255).astype(np.uint8)).save(src)
        for n in sizes:
            base = lloyd[(name, n, args.lloyd_iterations, seed, args.cell_pixels)]
            row = {"image": name, "held_out": name in held, "n": n, "seeds": seeds, "lloyd_cached": base["cached"]}
            runs = [timed(lambda s=s, img=img, n=n: stipple(img, n=n, seed=s)) for s in seeds]
            scores = [score(pts, img, n) for _, _, (pts, _) in runs]
            row["ours"] = {k: float(np.mean([sc[k] for sc in scores])) for k in scores[0]}
            row["ours"]["spread"] = {k: [float(min(sc[k] for sc in scores)), float(max(sc[k] for sc in scores))]
                                     for k in ("ssim_half", "ssim_full")}
            w_filter, c_filter, (filt_pts, _) = timed(lambda img=img, n=n: stipple(img, n=n, seed=seed, refine=0))
            white = white_stipple(tone, n, seed)
            row["filter"], row["lloyd"], row["white"] = score(filt_pts, img, n), score(base["points"], img, n), \
                score(white, img, n)
            row["seconds"] = {"ours": runs[0][0], "filter": w_filter, "lloyd": base["seconds"]}
            row["cpu_seconds"] = {"ours": runs[0][1], "filter": c_filter, "lloyd": base["cpu_seconds"]}
            if not args.no_cli:
                row["seconds"]["cli"], row["cpu_seconds"]["cli"] = run_cli(
                    [src, "-n", n, "-o", os.path.join(tmp, "out.svg"), "--seed", seed, "--no-linear", "--force", "-q"])
            if n == gallery_n:
                points[name] = {"ours": runs[0][2][0], "lloyd": base["points"]}
            results.append(row)
            print(f"{name} n={n}: SSIM h/2 ours {row['ours']['ssim_half']:.3f} filter {row['filter']['ssim_half']:.3f} "
                  f"lloyd {row['lloyd']['ssim_half']:.3f}; SSIM h ours {row['ours']['ssim_full']:.3f} lloyd "
                  f"{row['lloyd']['ssim_full']:.3f}; cli {row['seconds'].get('cli', float('nan')):.1f}s vs lloyd "
                  f"{base['seconds']:.1f}s{' (cached)' if base['cached'] else ''}", flush=True)

    print(f"\nScore: tone-matched discs; render and image blurred at σ = h/2 and σ = h, h = √(HW/n); ours = filter + "
          f"{REFINE_STEPS} refinement steps, mean over seeds {seeds} [min, max]; Lloyd = {args.lloyd_iterations} "
          f"iterations, ~{args.cell_pixels} px per cell; * = held out\n")
    tag = {r["image"]: r["image"] + ("*" if r["held_out"] else "") for r in results}
    table([[tag[r["image"]], str(r["n"]),
            f"{r['ours']['ssim_half']:.3f} [{r['ours']['spread']['ssim_half'][0]:.3f}, "
            f"{r['ours']['spread']['ssim_half'][1]:.3f}]",
            f"{r['filter']['ssim_half']:.3f}", f"{r['lloyd']['ssim_half']:.3f}", f"{r['white']['ssim_half']:.3f}",
            f"{r['ours']['ssim_half'] - r['lloyd']['ssim_half']:+.3f}"] for r in results],
          ["image", "n", "SSIM h/2 ours", "filter", "Lloyd", "white", "ours - Lloyd"])
    table([[tag[r["image"]], str(r["n"]),
            f"{r['ours']['ssim_full']:.3f} [{r['ours']['spread']['ssim_full'][0]:.3f}, "
            f"{r['ours']['spread']['ssim_full'][1]:.3f}]",
            f"{r['filter']['ssim_full']:.3f}", f"{r['lloyd']['ssim_full']:.3f}", f"{r['white']['ssim_full']:.3f}",
            f"{r['ours']['ssim_full'] - r['lloyd']['ssim_full']:+.3f}", f"{r['ours']['psnr_full']:.2f}",
            f"{r['lloyd']['psnr_full']:.2f}"] for r in results],
          ["image", "n", "SSIM h ours", "filter", "Lloyd", "white", "ours - Lloyd", "PSNR h ours", "PSNR h Lloyd"])
    table([[tag[r["image"]], str(r["n"]), *(f"{r[m]['ssim_half_edges']:.3f}" for m in ("ours", "filter", "lloyd")),
            *(f"{r[m]['ssim_half_flat']:.3f}" for m in ("ours", "filter", "lloyd"))] for r in results],
          ["image", "n", "edges: ours", "filter", "Lloyd", "flat: ours", "filter", "Lloyd"])
    if not args.no_cli:
        print(f"e2e-stipple --help: {cli_help[0]:.2f} s wall, {cli_help[1]:.2f} s CPU\n")
    table([[tag[r["image"]], str(r["n"]), f"{r['seconds']['ours']:.2f} / {r['cpu_seconds']['ours']:.2f}",
            f"{r['seconds']['filter']:.2f}",
            f"{r['seconds'].get('cli', float('nan')):.2f} / {r['cpu_seconds'].get('cli', float('nan')):.2f}",
            f"{r['seconds']['lloyd']:.1f}{' (cached)' if r['lloyd_cached'] else ''}",
            f"{r['seconds']['lloyd'] / r['seconds'].get('cli', float('nan')):.1f}x",
            f"{r['cpu_seconds']['lloyd'] / r['cpu_seconds'].get('cli', float('nan')):.1f}x"] for r in results],
          ["image", "n", "ours s (wall / CPU)", "filter s", "CLI s, start-up incl. (wall / CPU)", "Lloyd s",
           "Lloyd / CLI", "in CPU s"])

    big = None
    if args.speed_n:
        from skimage.transform import resize

        cam = resize(benchmark_images(["camera"], np.float64)["camera"], (args.speed_size, args.speed_size), order=1)
        wall, cpu, _ = timed(lambda: stipple(cam, n=args.speed_n, seed=seed))
        big = {"n": args.speed_n, "size": args.speed_size, "seconds": wall, "cpu_seconds": cpu}
        print(f"{args.speed_n} stipples of a {args.speed_size}x{args.speed_size} image (camera, upsampled): "
              f"{wall:.1f} s wall, {cpu:.1f} s CPU\n")

    # constant tone: a two-tone image, a crop from the inside of each half
    side, n_tone = 512, 8000
    two = np.full((side, side), 0.7)
    two[:, side // 2:] = 0.3
    tone2 = darkness(two)
    methods = {"ours": [stipple(two, n=n_tone, seed=s)[0] for s in seeds],
               "filter": [stipple(two, n=n_tone, seed=s, refine=0)[0] for s in seeds],
               "lloyd": [lloyd_stipple(tone2, n_tone, args.lloyd_iterations, seed, args.cell_pixels, quiet=True)],
               "white": [white_stipple(tone2, n_tone, seed)]}
    crop, y0 = 192, (side - 192) // 2
    origins = {"light (t=0.3)": 32, "dark (t=0.7)": side // 2 + 32}
    constant, crops = [], {}
    labels = {"ours": "ours", "filter": "filter only", "lloyd": "Lloyd (Secord)", "white": "white noise"}
    for method, sets in methods.items():
        shown = {}
        for label, x0 in origins.items():
            cs = [crop_spectrum(p, x0, y0, crop) for p in sets]
            shown[label] = cs[0]
            constant.append({"method": method, "crop": label, "points": len(cs[0]), "sets": len(cs),
                             "low_frequency_power": float(np.mean([low_frequency_power(c) for c in cs])),
                             "rho_min": float(np.mean([min_spacing(c) for c in cs]))})
        crops[labels[method]] = shown
    table([[c["method"], c["crop"], str(c["points"]), f"{c['low_frequency_power']:.4f}", f"{c['rho_min']:.3f}"]
           for c in constant],
          ["method", "constant-tone crop", "points", "P(f < f0/2) (white = 1)", "rho_min (no wrap)"])

    bars = []
    for r in results:
        where = f"{tag[r['image']]} n={r['n']}"
        d_half = r["ours"]["ssim_half"] - r["lloyd"]["ssim_half"]
        bars.append((f"{where}: edges, SSIM(h/2) ours >= Lloyd + {BARS['edge_margin']:.2f} ({d_half:+.3f})",
                     d_half >= BARS["edge_margin"]))
        bars.append((f"{where}: edges goal, SSIM(h/2) ours >= Lloyd + {BARS['edge_goal']:.2f} ({d_half:+.3f})",
                     d_half >= BARS["edge_goal"]))
        d_full = r["ours"]["ssim_full"] - r["lloyd"]["ssim_full"]
        bars.append((f"{where}: tone, SSIM(h) ours >= Lloyd + {BARS['tone_margin']:.2f} ({d_full:+.3f})",
                     d_full >= BARS["tone_margin"]))
        if "cli" in r["seconds"] and not r["lloyd_cached"]:
            ratio = r["seconds"]["lloyd"] / r["seconds"]["cli"]
            bars.append((f"{where}: the CLI (start-up included) >= {BARS['speed_ratio']:.0f}x faster than Lloyd "
                         f"({ratio:.1f}x)", ratio >= BARS["speed_ratio"]))
    if cli_help is not None:
        bars.append((f"e2e-stipple --help in <= {BARS['help_seconds']} s ({cli_help[0]:.2f} s)",
                     cli_help[0] <= BARS["help_seconds"]))
    if big is not None:
        bars.append((f"{big['n']} stipples of {big['size']}^2 in <= {BARS['seconds_100k_2048']:.0f} s "
                     f"({big['seconds']:.1f} s)", big["seconds"] <= BARS["seconds_100k_2048"]))
    for label in origins:
        lf = {c["method"]: c["low_frequency_power"] for c in constant if c["crop"] == label}
        bars.append((f"constant tone {label}: low-frequency power of ours <= the filter's ({lf['ours']:.4f} vs "
                     f"{lf['filter']:.4f})", lf["ours"] <= lf["filter"]))
    for text, ok in bars:
        print(f"[{mark(ok)}] {text}")

    gallery_path = os.path.join(args.out, "stipple_gallery.png")
    spectrum_path = os.path.join(args.out, "stipple_spectrum.png")
    plot_gallery(images, points, gallery_n, gallery_path)
    plot_spectrum(crops, spectrum_path)
    with open(os.path.join(args.out, "bench_stipple.json"), "w") as fh:
        json.dump({"machine": f"{platform.machine()}, {platform.processor() or 'cpu'}, {os.cpu_count()} cores",
                   "load_average_at_start": load, "threads": os.environ.get("OMP_NUM_THREADS"),
                   "refine_steps": REFINE_STEPS, "lloyd_iterations": args.lloyd_iterations,
                   "cell_pixels": args.cell_pixels, "held_out": held, "cli_help": cli_help, "results": results,
                   "large": big, "constant_tone": constant, "bars": {text: ok for text, ok in bars}}, fh, indent=2)
    print(f"\nwrote {gallery_path}, {spectrum_path}, {os.path.join(args.out, 'bench_stipple.json')}")
    docpages.after_benchmark(os.path.join(args.out, "bench_stipple.json"))


if __name__ == "__main__":
    main()
