#!/usr/bin/env python
"""Design study behind "What was tried" in docs/palettes.md: variants of ordered dithering to a
palette, scored side by side with the shipped mixing and Floyd–Steinberg, and the flat-tone table
that shows the mask's own share of the gap.

Variants (ordered / F–S, the ratio of set means of :func:`e2e_apps.halftoning.colour.blurred_ciede2000`):

- ``shipped``: :func:`e2e_apps.halftoning.palette_indices` (barycentric mixing of the 3×3
  binomial pre-filter of the light);
- ``own-colour``: the same mixing of each pixel's own colour (no pre-filter);
- ``chroma-only``: the pixel's own luminance with the filtered chroma (the pre-filter of the
  previous release);
- ``matched-mask``: the same with the void-and-cluster mask matched to the measure's own blur
  (``load_mask(..., blur="gaussian:1.5")``: kernel search and greedy swaps against that blur);
- ``luminance-shift``: the mix of that filtered colour, with the mask value shifted per pixel so that
  the expected luminance of the pick is the pixel's own (the staircase of light-first picks slides);
- ``feedback``: two passes; the second dithers the input plus the σ 1 px low-passed error of the first;
- ``knoll-16`` / ``knoll-64``: Knoll's pattern dithering (the alternative the issue names): per
  pixel, N candidates by nearest-colour search (opponent metric, linear light) with accumulated
  error, sorted light first; the mask value picks candidate ``floor(t N)``.

Flat tones: uniform greys to ``bw``, ordered with void-and-cluster, the matched mask and Bayer,
against Floyd–Steinberg.

Viewing distances: ``shipped`` and ``own-colour`` against Floyd–Steinberg with the measure's blur at
σ = 0.5 … 2.5 px, on the dev and benchmark sets: does the pre-filter cost detail that a closer
viewer would see?

    python scripts/studies/proto_palette_mixing.py                      # dev set, 2 seeds (about 8 minutes)
    python scripts/studies/proto_palette_mixing.py --sets dev,held_out  # also the held-out pair (no choice on it)

Writes ``docs/palette/proto_palette_mixing.json``.
"""
import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

from e2e_apps.halftoning import DEFAULT_MASK, load_mask, palette_indices
from e2e_apps.halftoning.colour import blurred_ciede2000, opponent_matrix
from e2e_apps.halftoning.dither import _decode_table, _mixer, tile_mask
from e2e_apps.halftoning.mixing import _bary, _search, _walk
from e2e_apps.halftoning.palettes import load_palette
from e2e_apps.io.colour import linear_to_srgb, srgb_to_linear
from e2e_apps.io.outputs import atomic_write

ROOT = Path(__file__).resolve().parents[2]
DOCPAGES = ROOT / "scripts" / "bench" / "docpages.py"  # run after writing into docs/ (never imported)

# The image sets, the loader and the renderer of scripts/bench/bench_palette.py, the same definitions
# (tests/test_scripts.py checks they agree): a study imports nothing from the benchmarks' folder.
IMAGES = ("camera", "astronaut", "coffee", "moon", "chelsea", "brick")
HELD_OUT = ("rocket", "immunohistochemistry")
DEV = ("retina", "hubble_deep_field", "colorwheel", "motorcycle", "colour_field")
PALETTES = ("pico8", "epaper-7", "bw")
PREFILTER = True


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


Y = np.array([0.2126, 0.7152, 0.0722])
SETS = {"dev": DEV, "benchmark": IMAGES, "held_out": HELD_OUT}
SIGMAS = (0.5, 0.75, 1.0, 1.5, 2.5)  # px: the measure's blur, a closer to a farther viewer
TONES = (0.05, 0.1, 0.2, 0.3, 0.4, 0.6, 0.7, 0.8, 0.9)  # linear light; 0.5 is F–S's exact checkerboard


@numba.njit(cache=True)
def _expected_luminance(lam, lv, n, shift):
    """Mean luminance of the light-first pick at ``clamp(t - shift)`` over ``t`` in [0, 1)."""
    a, b, e = -shift, 1.0 - shift, 0.0
    if a < 0.0:
        e += -a * lv[0]
        a = 0.0
    if b > 1.0:
        e += (b - 1.0) * lv[n - 1]
        b = 1.0
    acc = 0.0
    for i in range(n):
        ov = min(acc + lam[i], b) - max(acc, a)
        acc += lam[i]
        if ov > 0.0:
            e += ov * lv[i]
    return e


@numba.njit(cache=True)
def _filtered_mix(Zf, Lp, M, origin, inv, neighbours, simplices, Lv, d, shift_luminance, out):
    """Palette rows ``(H, W)``: the mix of the hull coordinates ``Zf`` picked by mask values ``M``,
    light first; with ``shift_luminance`` the pick slides so the mean luminance is ``Lp``."""
    h, w = Lp.shape
    lam, lv = np.empty(4), np.empty(4)
    z = np.empty(3)
    s = 0
    for y in range(h):
        for x in range(w):
            z[:] = Zf[y, x]
            mn = _bary(z, s, origin, inv, d, lam)
            if mn < -1e-9:
                s, mn = _walk(z, s, d, origin, inv, neighbours, lam)
                if mn < -1e-6:
                    s, mn = _search(z, d, origin, inv, lam)
            lam[:d + 1] = np.maximum(lam[:d + 1], 0.0)
            lam[:d + 1] /= lam[:d + 1].sum()
            t = M[y, x]
            if shift_luminance:
                for i in range(d + 1):
                    lv[i] = Lv[simplices[s, i]]
                lo, hi = -1.0, 1.0
                for _ in range(40):  # bisection: the expected luminance rises with the shift
                    mid = 0.5 * (lo + hi)
                    if _expected_luminance(lam, lv, d + 1, mid) < Lp[y, x]:
                        lo = mid
                    else:
                        hi = mid
                t = min(max(t - 0.5 * (lo + hi), 0.0), 1.0 - 1e-9)
            pick, acc = d, 0.0
            for i in range(d + 1):
                acc += lam[i]
                if t < acc:
                    pick = i
                    break
            out[y, x] = simplices[s, pick]


@numba.njit(cache=True)
def _knoll(X, M, P, PL, ncand, out):
    """Knoll's pattern dithering: palette rows ``(H, W)`` for colours ``X`` (opponent coordinates)."""
    h, w = M.shape
    cand = np.empty(ncand, np.int64)
    keys = np.empty(ncand)
    err = np.empty(3)
    for y in range(h):
        for x in range(w):
            err[:] = 0.0
            for n in range(ncand):
                best, bd = 0, 1e300
                for k in range(P.shape[0]):
                    dd = 0.0
                    for c in range(3):
                        dd += (P[k, c] - X[y, x, c] - err[c]) ** 2
                    if dd < bd:
                        bd, best = dd, k
                cand[n], keys[n] = best, -PL[best]
                for c in range(3):
                    err[c] += X[y, x, c] - P[best, c]
            j = min(int(M[y, x] * ncand), ncand - 1)
            out[y, x] = cand[np.argsort(keys, kind="mergesort")[j]]


def _prepared(img, pal):
    p = load_palette(pal)
    mixer, lin, index = _mixer(p, True)
    hull = mixer.project(img.astype(np.float32), _decode_table(True)).astype(np.float64)  # gamut-mapped, linear
    return p, mixer, lin, index, hull


def filtered_mix(img, pal, mask, shift_luminance=False, chroma_only=False):
    """The mix of the 3×3 binomial filter of the gamut-mapped light; ``chroma_only``: with each
    pixel's own luminance; ``shift_luminance``: the pick slid to the pixel's luminance."""
    from scipy.ndimage import convolve

    p, mixer, lin, index, hull = _prepared(img, pal)
    k = np.outer([1, 2, 1], [1, 2, 1]) / 16.0
    xf = np.stack([convolve(hull[..., c], k, mode="nearest") for c in range(3)], -1)
    if chroma_only:  # move the filtered colour along luminance back to the pixel's own
        W = opponent_matrix()
        o = xf @ W.T
        o[..., 0] = hull @ Y
        xf = o @ np.linalg.inv(W).T
    Zf = np.zeros(img.shape[:2] + (3,))
    Zf[..., :mixer.d] = xf @ mixer.A[:mixer.d].T - mixer.a0[:mixer.d]
    out = np.empty(img.shape[:2], np.int64)
    _filtered_mix(Zf, hull @ Y, tile_mask(mask, img.shape[:2]), mixer.origin, mixer.inv, mixer.neighbours,
                  mixer.simplices, lin @ Y, mixer.d, shift_luminance, out)
    return p.rgb[index[out]]


def knoll(img, pal, mask, ncand):
    p, _, lin, index, hull = _prepared(img, pal)
    W = opponent_matrix()
    out = np.empty(img.shape[:2], np.int64)
    _knoll(hull @ W.T, tile_mask(mask, img.shape[:2]), lin @ W.T, lin @ Y, ncand, out)
    return p.rgb[index[out]]


def own_colour(img, pal, mask):
    return render(img, pal, "ordered", mask, prefilter=False)


def feedback(img, pal, mask, sigma=1.0):
    from scipy.ndimage import gaussian_filter

    lin = srgb_to_linear(img.astype(np.float64))
    first = render(img, pal, "ordered", mask)
    err = lin - srgb_to_linear(np.asarray(first, np.float64))
    corr = np.stack([gaussian_filter(err[..., c], sigma, mode="reflect") for c in range(3)], -1)
    return render(linear_to_srgb(np.clip(lin + corr, 0, 1)).astype(np.float32), pal, "ordered", mask)


def variants(seeds):
    masks = {s: load_mask(DEFAULT_MASK, seed=s) for s in seeds}
    matched = {s: load_mask(DEFAULT_MASK, seed=s, blur="gaussian:1.5") for s in seeds}
    return {
        "shipped": lambda img, pal, s: render(img, pal, "ordered", masks[s]),
        "own-colour": lambda img, pal, s: own_colour(img, pal, masks[s]),
        "chroma-only": lambda img, pal, s: filtered_mix(img, pal, masks[s], chroma_only=True),
        "matched-mask": lambda img, pal, s: render(img, pal, "ordered", matched[s]),
        "luminance-shift": lambda img, pal, s: filtered_mix(img, pal, masks[s], shift_luminance=True),
        "feedback": lambda img, pal, s: feedback(img, pal, masks[s]),
        "knoll-16": lambda img, pal, s: knoll(img, pal, masks[s], 16),
        "knoll-64": lambda img, pal, s: knoll(img, pal, masks[s], 64),
    }


def image_sets(set_names, seeds):
    from tqdm import tqdm

    fns = variants(seeds)
    res = {}
    for set_name in set_names:
        names = SETS[set_name]
        images = {n: colour_image(n) for n in names}
        per = {}
        for name, pal in tqdm([(n, p) for n in names for p in PALETTES], desc=set_name, unit="image"):
            img = images[name]
            r = {"floyd-steinberg": blurred_ciede2000(render(img, pal, "floyd-steinberg"), img)}
            for v, fn in fns.items():
                r[v] = float(np.mean([blurred_ciede2000(fn(img, pal, s), img) for s in seeds]))
            per[f"{name}/{pal}"] = r
        summary = {}
        for pal in PALETTES:
            rows = [per[f"{n}/{pal}"] for n in names]
            fs = np.mean([r["floyd-steinberg"] for r in rows])
            summary[pal] = {v: float(np.mean([r[v] for r in rows]) / fs) for v in fns}
        res[set_name] = {"per_image": per, "ordered_vs_fs": summary}
    return res


def flat_tones(seeds, size=192):
    masks = {"void-and-cluster": [load_mask(DEFAULT_MASK, seed=s) for s in seeds],
             "matched-mask": [load_mask(DEFAULT_MASK, seed=s, blur="gaussian:1.5") for s in seeds],
             "bayer": [load_mask("bayer")]}
    res = {}
    for lin in TONES:
        img = np.full((size, size, 3), float(linear_to_srgb(np.float64(lin))), np.float32)
        fs = blurred_ciede2000(render(img, "bw", "floyd-steinberg"), img)
        res[f"{lin:g}"] = {"floyd-steinberg": fs, **{
            k: float(np.mean([blurred_ciede2000(render(img, "bw", "ordered", m), img) for m in ms])) / fs
            for k, ms in masks.items()}}
    return res


def viewing_distances(seeds, sigmas=SIGMAS):
    from tqdm import tqdm

    masks = [load_mask(DEFAULT_MASK, seed=s) for s in seeds]
    names = DEV + IMAGES
    images = {n: colour_image(n) for n in names}
    errors = {}  # (palette, method, sigma) -> [per image]
    for name, pal in tqdm([(n, p) for n in names for p in PALETTES], desc="viewing distances", unit="image"):
        img = images[name]
        outs = {"floyd-steinberg": [render(img, pal, "floyd-steinberg")],
                "shipped": [render(img, pal, "ordered", m) for m in masks],
                "own-colour": [own_colour(img, pal, m) for m in masks]}
        for method, os_ in outs.items():
            for sigma in sigmas:
                errors.setdefault((pal, method, sigma), []).append(
                    np.mean([blurred_ciede2000(o, img, sigma=sigma) for o in os_]))

    def ratio(pal, method, sigma):
        return float(np.mean(errors[(pal, method, sigma)]) / np.mean(errors[(pal, "floyd-steinberg", sigma)]))
    return {pal: {f"{sg:g}": {m: ratio(pal, m, sg) for m in ("shipped", "own-colour")} for sg in sigmas}
            for pal in PALETTES}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", default="dev", help=f"comma-separated, of {','.join(SETS)}")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "docs" / "palette"))
    args = ap.parse_args(argv)
    set_names = [s.strip() for s in args.sets.split(",") if s.strip()]
    if any(s not in SETS for s in set_names):
        ap.error(f"--sets: choose from {', '.join(SETS)}")
    seeds = list(range(args.seeds))
    t0 = time.time()
    res = {"sets": image_sets(set_names, seeds), "flat_bw": flat_tones(seeds), "viewing": viewing_distances(seeds)}
    for set_name, r in res["sets"].items():
        print(f"\n{set_name}: ordered / F–S (ratio of set means), seeds {seeds}")
        print(f"{'variant':16s} " + " ".join(f"{p:>9s}" for p in PALETTES))
        for v in next(iter(r["ordered_vs_fs"].values())):
            print(f"{v:16s} " + " ".join(f"{r['ordered_vs_fs'][p][v]:9.3f}" for p in PALETTES))
    print("\nflat greys to bw: ordered / F–S (F–S's own blurred CIEDE2000 in the first column)")
    for tone, r in res["flat_bw"].items():
        print(f"  linear {tone:>5s}  F–S {r['floyd-steinberg']:5.2f}  " +
              "  ".join(f"{k} {v:5.2f}" for k, v in r.items() if k != "floyd-steinberg"))
    print("\nviewing distances (dev and benchmark sets): ordered / F–S with the measure's blur at σ px")
    for pal, r in res["viewing"].items():
        print(f"  {pal:9s} " + "  ".join(f"σ {sg}: {v['shipped']:.3f} (own colour {v['own-colour']:.3f})"
                                         for sg, v in r.items()))
    load = os.getloadavg()
    res["config"] = {"seeds": seeds, "mask": DEFAULT_MASK, "sigma": 1.5, "load_average": load,
                     "seconds": time.time() - t0}
    print(f"load average {load[0]:.2f}; {time.time() - t0:.0f} s")
    out = Path(args.out) / "proto_palette_mixing.json"
    text = json.dumps(res, indent=1)
    atomic_write(out, lambda tmp: Path(tmp).write_text(text))
    print(f"wrote {out}")
    if (ROOT / "docs") in out.resolve().parents:  # refresh the pages whose tables come from this JSON
        subprocess.run([sys.executable, str(DOCPAGES)], check=True)


if __name__ == "__main__":
    main()
