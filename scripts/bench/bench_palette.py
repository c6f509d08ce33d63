#!/usr/bin/env python
"""Benchmark colour halftoning to fixed palettes, side by side in one run.

    python scripts/bench/bench_palette.py                 # everything (about 10 minutes on 2 busy cores)
    python scripts/bench/bench_palette.py --quick         # smaller speed image, one seed, no figures

Quality: mean CIEDE2000 between the Gaussian-blurred (σ 1.5 px, in linear light) halftone and the
blurred image (:func:`e2e_apps.halftoning.colour.blurred_ciede2000`) for ``pico8``, ``epaper-7``
and ``bw``, comparing blue-noise ordered dithering (the default mask, seeds 0..S-1), nearest-colour
mapping (OKLab) and Floyd–Steinberg (serpentine, the same palette). Three image sets, reported
apart: "benchmark", scikit-image's six benchmark photos in colour (camera, moon and brick are grey);
"dev", colour images that are in neither other set (retina, hubble_deep_field, colorwheel, the
left stereo motorcycle, a synthetic smooth colour field), on which the mixing was developed; and
"held_out", rocket and immunohistochemistry, not used to choose any setting. Bars: ordered ≤ 0.8×
nearest and ≤ 1.3× Floyd–Steinberg, on the benchmark and held-out sets.

Banding: a colour ramp (grey, saturated hues, pastels, dark hues) dithered by each method; the
score is the largest change of the blurred output's CIELAB error over 8 px along the ramp, i.e. a
tone step the input does not have (nearest-colour mapping shows what banding scores).

Speed: a 4096² RGB image to the 16-colour ``pico8``: ordered and every error-diffusion kernel (all
single-threaded), after a warm-up that compiles; bars ≤ 2 s and ≤ 4 s.

Compact output: PNG bytes of the 2-level grey halftones of the six photos and
of the ``pico8`` results, compact (1-bit / indexed) against 8-bit grey / 24-bit RGB.

Writes ``OUT/bench_palette.json``, ``OUT/ramp.png`` and ``OUT/palettes.png`` (the README figure:
scikit-image's colour astronaut in three palettes, ordered and diffused, made by the
``e2e-halftone`` commands that the JSON and docs/palettes.md list).

``--only figure`` (or ``quality``, ``ramp``, ``speed``, ``sizes``, comma-separated) runs parts.
"""
import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

import docpages  # scripts/bench/docpages.py: rewrites the docs tables from this benchmark's JSON

from e2e_apps.halftoning import DEFAULT_MASK, load_mask, palette_indices
from e2e_apps.halftoning.colour import blurred_ciede2000
from e2e_apps.halftoning.diffusion import KERNELS
from e2e_apps.io.outputs import atomic_write

ROOT = Path(__file__).resolve().parents[2]

IMAGES = ("camera", "astronaut", "coffee", "moon", "chelsea", "brick")
HELD_OUT = ("rocket", "immunohistochemistry")
#: colour photos (and a synthetic colour field) that are neither benchmark nor held out: the set on
#: which the mixing was developed (the six are mostly grey and say little about colour)
DEV = ("retina", "hubble_deep_field", "colorwheel", "motorcycle", "colour_field")
PALETTES = ("pico8", "epaper-7", "bw")
FIGURE_PALETTES = ("pico8", "epaper-7", "gameboy")
BARS = {"ordered_vs_nearest": 0.8, "ordered_vs_fs": 1.3, "ordered_4096_s": 2.0, "diffusion_4096_s": 4.0}


def colour_image(name):
    from skimage import data

    if name == "colour_field":  # smooth random colour (Gaussian-filtered noise per channel), seed 0
        from scipy.ndimage import gaussian_filter

        rng = np.random.default_rng(0)
        f = np.stack([gaussian_filter(rng.standard_normal((384, 384)), 24, mode="wrap") for _ in range(3)], -1)
        return np.clip((f - f.mean()) / f.std() * 0.28 + 0.5, 0, 1).astype(np.float32)
    if name == "motorcycle":
        a = data.stereo_motorcycle()[0]
    else:
        a = getattr(data, name)()
    a = a.astype(np.float32) / 255
    if name == "retina":  # 1411² -> 706², area-filtered, to keep the run short
        from skimage.transform import resize

        a = resize(a, (706, 706), anti_aliasing=True).astype(np.float32)
    return np.repeat(a[..., None], 3, axis=-1) if a.ndim == 2 else a[..., :3]


PREFILTER = True  # --no-prefilter: ordered dithering mixes each pixel's own colour (the mixing before the filter)


def render(img, pal, method, mask=None, prefilter=None):
    """``img`` dithered to ``pal`` by ``method``, as palette colours; ``prefilter`` (ordered only):
    the mixing's 3x3 pre-filter, default :data:`PREFILTER`."""
    if method == "ordered" and not (PREFILTER if prefilter is None else prefilter):
        from e2e_apps.halftoning.dither import _decode_table, _mixer
        from e2e_apps.halftoning.palettes import load_palette

        p = load_palette(pal)
        return p.rgb[_mixer(p, True)[0].dither(img, mask, _decode_table(True), prefilter=False)]
    ind, p = palette_indices(img, pal, method, mask=mask)
    return p.rgb[ind]


def quality(images, seeds, masks):
    from tqdm import tqdm

    rows = {}
    jobs = [(n, p) for n in images for p in PALETTES]
    for name, pal in tqdm(jobs, desc="quality", unit="image"):
        img = images[name]
        r = {"nearest": blurred_ciede2000(render(img, pal, "nearest"), img),
             "floyd-steinberg": blurred_ciede2000(render(img, pal, "floyd-steinberg"), img),
             "ordered": [blurred_ciede2000(render(img, pal, "ordered", masks[s]), img) for s in seeds]}
        rows[f"{name}/{pal}"] = r
    return rows


def summarise(rows, names, seeds):
    out = {}
    for pal in PALETTES:
        per = [rows[f"{n}/{pal}"] for n in names]
        near = float(np.mean([r["nearest"] for r in per]))
        fs = float(np.mean([r["floyd-steinberg"] for r in per]))
        by_seed = [float(np.mean([r["ordered"][i] for r in per])) for i in range(len(seeds))]
        ordered = float(np.mean(by_seed))
        out[pal] = {"ordered": ordered, "ordered_seed_min": min(by_seed), "ordered_seed_max": max(by_seed),
                    "nearest": near, "floyd-steinberg": fs, "ordered_vs_nearest": ordered / near,
                    "ordered_vs_fs": ordered / fs,
                    "worst_image_ordered_vs_fs": max(float(np.mean(r["ordered"])) / r["floyd-steinberg"]
                                                     for r in per)}
    return out


def ramp_image(width=512, band=32):
    """Four bands: grey, saturated hues, pastel hues, dark hues (sRGB-encoded, float32)."""
    from skimage.color import hsv2rgb

    x = (np.arange(width) + 0.5) / width
    grey = np.repeat(x[:, None], 3, axis=1)
    bands = [grey] + [hsv2rgb(np.stack([x, np.full_like(x, s), np.full_like(x, v)], axis=1)[None])[0]
                      for s, v in ((1.0, 1.0), (0.4, 1.0), (1.0, 0.35))]
    return np.concatenate([np.repeat(b[None], band, axis=0) for b in bands]).astype(np.float32)


def banding(out, img, band=32, step=8, sigma=1.5):
    """The largest change over ``step`` px of the column-mean CIELAB error of the blurred output."""
    from scipy.ndimage import gaussian_filter
    from skimage.color import rgb2lab

    from e2e_apps.io.colour import linear_to_srgb, srgb_to_linear

    def lab(a):
        lin = srgb_to_linear(np.clip(a.astype(np.float64), 0, 1))
        b = np.stack([gaussian_filter(lin[..., c], sigma, mode="reflect") for c in range(3)], axis=-1)
        return rgb2lab(linear_to_srgb(np.clip(b, 0, 1)))

    err = lab(out) - lab(img)
    worst = 0.0
    for k in range(img.shape[0] // band):
        r = err[k * band + 4:(k + 1) * band - 4, 8:-8].mean(axis=0)  # column means, away from edges
        worst = max(worst, float(np.linalg.norm(r[step:] - r[:-step], axis=1).max()))
    return worst


def ramps(mask, out_dir, figures):
    img = ramp_image()
    res, panels = {}, [("input", img)]
    for pal in PALETTES:
        for method in ("ordered", "floyd-steinberg", "nearest"):
            o = render(img, pal, method, mask if method == "ordered" else None)
            res[f"{pal}/{method}"] = {"banding": banding(o, img), "mean_de": blurred_ciede2000(o, img)}
            panels.append((f"{pal} {method}", o))
    if figures:
        save_sheet(panels, out_dir / "ramp.png", columns=1)
    return res


def save_sheet(panels, path, columns, scale=1):
    """Panels (label, float RGB) in a grid with a caption strip under each (Pillow)."""
    from PIL import Image, ImageDraw

    h, w = panels[0][1].shape[:2]
    cap = 14
    rows = -(-len(panels) // columns)
    sheet = Image.new("RGB", (columns * w * scale, rows * (h * scale + cap)), "white")
    draw = ImageDraw.Draw(sheet)
    for i, (label, a) in enumerate(panels):
        im = Image.fromarray(np.rint(np.clip(a, 0, 1) * 255).astype(np.uint8))
        if scale != 1:
            im = im.resize((w * scale, h * scale), Image.NEAREST)
        x, y = (i % columns) * w * scale, (i // columns) * (h * scale + cap)
        sheet.paste(im, (x, y))
        draw.text((x + 3, y + h * scale + 1), label, fill="black")
    atomic_write(path, lambda tmp: sheet.save(tmp, format="PNG", optimize=True))


FIGURE_SOURCE = ("python -c \"from skimage import data; from e2e_apps.io.images import write_image; "
                 "write_image('astronaut_rgb.png', data.astronaut())\"")
CROP = (slice(20, 276), slice(60, 316))


def figure(out_dir):
    """The README figure, from the CLI commands it lists (run on scikit-image's colour astronaut)."""
    from e2e_apps.cli.halftone import main
    from e2e_apps.io.images import read_image, write_image
    from skimage import data

    commands, panels = [FIGURE_SOURCE], []
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "astronaut_rgb.png")
        write_image(src, data.astronaut())
        for method in ("ordered", "floyd-steinberg"):
            for pal in FIGURE_PALETTES:
                name = f"astronaut_{pal}_{method}.png"
                flags = ["--palette", pal] + ([] if method == "ordered" else ["--method", method])
                main([src, *flags, "-o", os.path.join(tmp, name), "-q"])
                commands.append(" ".join(["e2e-halftone", "astronaut_rgb.png", *flags, "-o", name]))
                a, _ = read_image(os.path.join(tmp, name), linear=False)
                panels.append((f"{pal}, {method}", a[CROP]))
        orig, _ = read_image(src, linear=False)
    grid = [("input", orig[CROP])] + panels[:3] + [("input", orig[CROP])] + panels[3:]
    save_sheet(grid, out_dir / "palettes.png", columns=4)
    return commands


def speed(size, repeat):
    from skimage.transform import resize

    img = resize(colour_image("astronaut"), (size, size), order=1).astype(np.float32)
    mask = load_mask(DEFAULT_MASK)
    palette_indices(img[:64, :64], "pico8", "ordered", mask=mask)  # compile / load the caches
    for k in KERNELS:
        palette_indices(img[:64, :64], "pico8", k)

    def timed(fn):
        best = None
        for _ in range(repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            t = (time.perf_counter() - t0, time.process_time() - c0)
            best = t if best is None or t[0] < best[0] else best
        return {"wall_s": best[0], "cpu_s": best[1]}

    res = {"size": size, "ordered": timed(lambda: palette_indices(img, "pico8", mask=mask))}
    for k in KERNELS:
        res[k] = timed(lambda k=k: palette_indices(img, "pico8", k))
    return res


def sizes(mask):
    from e2e_apps.halftoning import halftone
    from e2e_apps.io.images import write_image, write_indexed

    out = {"grey_2_level": [0, 0], "pico8": [0, 0]}
    with tempfile.TemporaryDirectory() as tmp:
        f = os.path.join(tmp, "x.png")
        for name in IMAGES:
            img = colour_image(name)
            two = halftone(img[..., 0] if name in ("camera", "moon", "brick") else img.mean(axis=-1), mask=mask)
            for i, compact in enumerate((False, True)):
                write_image(f, two, compact=compact, colorspace="sRGB")
                out["grey_2_level"][i] += os.path.getsize(f)
            ind, pal = palette_indices(img, "pico8", mask=mask)
            write_image(f, pal.rgb[ind], colorspace="sRGB")
            out["pico8"][0] += os.path.getsize(f)
            write_indexed(f, ind, pal.colours)
            out["pico8"][1] += os.path.getsize(f)
    return {k: {"plain_bytes": v[0], "compact_bytes": v[1], "ratio": v[0] / v[1]} for k, v in out.items()}


PARTS = ("quality", "ramp", "figure", "speed", "sizes")


def report(res, seeds, repeat):
    """Print the tables; returns the bars that the parts run can decide."""
    bars = {}
    if "summary" in res:
        print(f"\nblurred CIEDE2000 (σ 1.5, linear light), mask {DEFAULT_MASK} seeds {seeds}; lower is better")
        print(f"{'set':10s} {'palette':9s} {'ordered':>8s} {'(seeds)':>13s} {'nearest':>8s} {'F-S':>7s} "
              f"{'ord/near':>8s} {'ord/F-S':>8s} {'worst img':>9s}")
        for set_name, s in res["summary"].items():
            for pal, r in s.items():
                print(f"{set_name:10s} {pal:9s} {r['ordered']:8.3f} {r['ordered_seed_min']:6.3f}-"
                      f"{r['ordered_seed_max']:<6.3f} {r['nearest']:8.3f} {r['floyd-steinberg']:7.3f} "
                      f"{r['ordered_vs_nearest']:8.3f} {r['ordered_vs_fs']:8.3f} {r['worst_image_ordered_vs_fs']:9.3f}")
                if set_name == "dev":
                    continue  # the development set carries no bar
                bars[f"{set_name}/{pal}/ordered<=0.8*nearest"] = r["ordered_vs_nearest"] <= BARS["ordered_vs_nearest"]
                bars[f"{set_name}/{pal}/ordered<=1.3*fs"] = r["ordered_vs_fs"] <= BARS["ordered_vs_fs"]
    if "ramp" in res:
        print("\nramp banding (largest CIELAB error step over 8 px; nearest-colour shows what banding scores)")
        for pal in PALETTES:
            print(f"  {pal:9s} " + "  ".join(f"{m} {res['ramp'][f'{pal}/{m}']['banding']:6.2f}"
                                             for m in ("ordered", "floyd-steinberg", "nearest")))
    if "speed" in res:
        sp = res["speed"]
        print(f"\nspeed, {sp['size']}² RGB to pico8 (16 colours), one thread, best of {repeat}")
        for k, v in sp.items():
            if isinstance(v, dict):
                print(f"  {k:20s} wall {v['wall_s']:6.2f} s  cpu {v['cpu_s']:6.2f} s")
        if sp["size"] == 4096:
            bars["ordered_4096<=2s"] = sp["ordered"]["wall_s"] <= BARS["ordered_4096_s"]
            bars["diffusion_4096<=4s(every kernel)"] = max(sp[k]["wall_s"] for k in KERNELS) <= BARS["diffusion_4096_s"]
    if "compact_png" in res:
        print("\ncompact PNG (six photos): " + "; ".join(
            f"{k}: {v['plain_bytes']} -> {v['compact_bytes']} bytes ({v['ratio']:.2f}x smaller)"
            for k, v in res["compact_png"].items()))
    if bars:
        print("\nbars: " + ", ".join(f"{k} {'ok' if v else 'FAIL'}" for k, v in bars.items()))
    return bars


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3, help="mask seeds for ordered dithering")
    ap.add_argument("--speed-size", type=int, default=4096)
    ap.add_argument("--repeat", type=int, default=2, help="timing repeats (best wall time kept)")
    ap.add_argument("--quick", action="store_true", help="1 seed, 1024² speed image, no figures")
    ap.add_argument("--only", default=",".join(PARTS), help=f"parts to run, of {','.join(PARTS)} "
                    "(the JSON is written only when all run)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "palette"))
    ap.add_argument("--no-prefilter", action="store_true", help="ordered dithering without the 3x3 "
                    "pre-filter (the mixing before it), for comparison; quality and ramp only, no JSON")
    args = ap.parse_args(argv)
    global PREFILTER
    PREFILTER = not args.no_prefilter
    parts = [p.strip() for p in args.only.split(",") if p.strip()]
    if any(p not in PARTS for p in parts):
        ap.error(f"--only: choose from {', '.join(PARTS)}")
    if args.quick:
        args.seeds, args.speed_size, args.repeat = 1, 1024, 1
        parts = [p for p in parts if p != "figure"]
    if not PREFILTER:
        parts = [p for p in parts if p in ("quality", "ramp")]
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.seeds))
    t_start = time.time()
    masks = {s: load_mask(DEFAULT_MASK, seed=s) for s in seeds}
    res = {}
    if "quality" in parts:
        images = {n: colour_image(n) for n in IMAGES + DEV + HELD_OUT}
        res["per_image"] = quality(images, seeds, masks)
        res["summary"] = {"benchmark": summarise(res["per_image"], IMAGES, seeds),
                          "dev": summarise(res["per_image"], DEV, seeds),
                          "held_out": summarise(res["per_image"], HELD_OUT, seeds)}
    if "ramp" in parts:
        res["ramp"] = ramps(masks[0], out_dir, not args.quick and PREFILTER)
    if "figure" in parts:
        res["figure_commands"] = figure(out_dir)
    if "speed" in parts:
        res["speed"] = speed(args.speed_size, args.repeat)
    if "sizes" in parts:
        res["compact_png"] = sizes(masks[0])
    bars = report(res, seeds, args.repeat)
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; {time.time() - t_start:.0f} s")
    if len(parts) < len(PARTS) or args.quick or not PREFILTER:
        print("a partial run: bench_palette.json not written")
        return
    res.update(config={"mask": DEFAULT_MASK, "seeds": seeds, "images": IMAGES, "dev": DEV, "held_out": HELD_OUT,
                       "palettes": PALETTES, "sigma": 1.5, "machine": platform.machine(), "cpus": os.cpu_count(),
                       "load_average": load}, bars=bars)
    text = json.dumps(res, indent=1)
    atomic_write(out_dir / "bench_palette.json", lambda tmp: Path(tmp).write_text(text))
    print(f"wrote {out_dir / 'bench_palette.json'}")
    docpages.after_benchmark(out_dir / "bench_palette.json")


if __name__ == "__main__":
    main()
