#!/usr/bin/env python
"""Spatiotemporal dither masks side by side under FAST's error measure (its ``scripts/temporal.py``,
:mod:`e2e_apps.halftoning.stmetrics`): ours, white noise, the static 2-D void-and-cluster mask, its
golden-ratio shift, independent 2-D masks (``--temporal none``), STBN and FAST, at frames 1 and 64.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python scripts/bench/bench_stmask.py \\
        --fast FAST_DIR --stbn STBN_DIR --out docs

``--fast DIR``: a folder holding FAST's texture made for this filter,
``real_uniform_gauss_1.3435_exponential_0.1_0.1_product.png`` (from its repository,
``analysis/temporal/real-128x128x64/``), and, for ``--vectors``, its 128² ``vector2_*``, ``circle_*``
and ``sphere_*`` textures (``analysis/<kind>/``). ``--stbn DIR``: a folder holding STBN's 128×128×64
scalar atlas, ``real_stbn.png`` (the copy in FAST's repository) or ``stbn_scalar_2Dx1Dx1D_128x128x64x1_*.png``
slices. Either may be absent: the table then says so. Textures are read, never copied.

8-bit textures are read as ``(v + 1/2) / 256``, the values FAST's measure binarises (it maps
``v/255`` to ``[-1, 1]`` scaled by 255/256 and thresholds at ``2 t − 1``). Vertical atlases are
split into square slices. Times are wall seconds on this machine, one thread, with the load
average printed beside (the machine may be shared). The bars of issue 28 get a PASS/FAIL line each.
"""
import argparse
import glob
import json
import os
import time

import numpy as np

from e2e_apps.halftoning import dither_mask
from e2e_apps.halftoning.spacetime import golden_start, spacetime_mask
from e2e_apps.halftoning.stmetrics import temporal_error, vector_error

FAST_SCALAR = "real_uniform_gauss_1.3435_exponential_0.1_0.1_product.png"
PUBLISHED = {"STBN": (0.0286, 0.00508), "FAST": (0.0270, 0.00380)}  # issue 28, FAST's CSVs
FAST_VECTOR_ROWS = [("vec2", "box:3", "vector2_uniform_box_3.png", 0.0661),
                    ("vec2", "gaussian:1.0", "vector2_uniform_gauss_1.0.png", 0.0470),
                    ("circle", "box:3", "circle_uniform_box_3.png", 0.0714),
                    ("circle", "gaussian:1.0", "circle_uniform_gauss_1.0.png", 0.0426),
                    ("sphere", "box:3", "sphere_uniform_box_3.png", 0.0893),
                    ("sphere", "gaussian:1.0", "sphere_uniform_gauss_1.0.png", 0.0654)]


def loadavg():
    try:
        with open("/proc/loadavg") as fh:
            return " ".join(fh.read().split()[:3])
    except OSError:
        return "?"


def read_png(path):
    """An 8-bit (or 16-bit) image as float64 ``(H, W, C)`` of ``(v + 1/2) / 2^bits``."""
    import OpenImageIO as oiio

    img = oiio.ImageInput.open(path)
    if img is None:
        raise SystemExit(f"cannot read {path}: {oiio.geterror()}")
    bits = 16 if img.spec().format == oiio.UINT16 else 8
    a = img.read_image(format="uint16" if bits == 16 else "uint8")
    img.close()
    return (a.astype(np.float64) + 0.5) / (1 << bits)


def read_stack(paths):
    """A ``(T, W, W)`` scalar stack from a vertical atlas or from slices (first channel)."""
    if len(paths) == 1:
        a = read_png(paths[0])[..., 0]
        return a.reshape(-1, a.shape[1], a.shape[1])
    return np.stack([read_png(p)[..., 0] for p in paths])


def competitor(folder, names):
    """The files of the first pattern in ``names`` that match in ``folder``, or None."""
    if folder is None:
        return None
    for pattern in names:
        found = sorted(glob.glob(os.path.join(folder, pattern)))
        if found:
            return found
    return None


def scalar_table(args):
    size, frames = args.size, args.frames
    rows, curves = [], {}

    def add(name, make, note=""):
        t0 = time.perf_counter()
        m = make()
        dt = time.perf_counter() - t0
        if m is None:
            rows.append({"mask": name, "frame1": None, "frame64": None, "time_s": None, "note": note})
            print(f"{name:<34} absent: {note}")
            return
        e = temporal_error(m, seed=args.measure_seed)
        k = min(63, len(e) - 1)
        single = float(np.mean([temporal_error(m[i], seed=args.measure_seed)[0] for i in range(0, len(m), 8)]))
        curves[name] = e.tolist()
        rows.append({"mask": name, "frame1": float(e[0]), "frame64": float(e[k]), "single_slice_mean": single,
                     "time_s": dt, "note": note})
        print(f"{name:<34} {e[0]:.5f}  {e[k]:.6f}  {single:.5f}  {dt:8.2f}  {note}")

    print(f"load before: {loadavg()} ({os.cpu_count()} CPUs); {size}x{size}x{frames}, gaussian:1.3435 x EMA 0.1, "
          f"256 strata, measure seed {args.measure_seed}")
    print(f"{'mask':<34} {'frame 1':>7}  {'frame 64':>8}  {'slices':>7}  {'time s':>8}")
    vac = dither_mask(size)
    spacetime_mask(8, 4, seed=0)  # load the compiled functions before timing
    add("ours (gaussian:1.3435 x ema:0.1)", lambda: spacetime_mask(size, frames, seed=args.seed, progress=False))
    add("ours --temporal none", lambda: spacetime_mask(size, frames, temporal="none", seed=args.seed))
    add("white noise", lambda: np.random.default_rng(args.seed).random((frames, size, size)))
    add("static 2-D void-and-cluster", lambda: np.repeat(vac[None], frames, 0), "the shipped sigma 1.5 mask")
    add("golden-ratio shift of it", lambda: (vac[None] + np.arange(frames)[:, None, None] * (5 ** 0.5 - 1) / 2) % 1,
        "value + k phi mod 1")
    add("golden rotation, exact period", lambda: golden_start(vac, frames), "ranks + round(k j N / T), j/T ~ phi")
    stbn = competitor(args.stbn, ["real_stbn.png", "stbn_scalar_2Dx1Dx1D_128x128x64x1_*.png"])
    add("STBN", (lambda: read_stack(stbn)) if stbn else (lambda: None),
        f"published {PUBLISHED['STBN'][0]} / {PUBLISHED['STBN'][1]}" if stbn else "no --stbn folder with its textures")
    fast = competitor(args.fast, [FAST_SCALAR])
    add("FAST (gaussian 1.3435 x EMA 0.1)", (lambda: read_stack(fast)) if fast else (lambda: None),
        f"published {PUBLISHED['FAST'][0]} / {PUBLISHED['FAST'][1]}" if fast else "no --fast folder with its texture")
    print(f"load after: {loadavg()}")
    return rows, curves


def ratios_and_bars(rows):
    by = {r["mask"]: r for r in rows if r["frame1"] is not None}
    ours = by["ours (gaussian:1.3435 x ema:0.1)"]
    print("\nratios, ours / other (frame 1, frame 64):")
    for name, r in by.items():
        if r is not ours:
            print(f"  {name:<34} {ours['frame1'] / r['frame1']:.3f}  {ours['frame64'] / r['frame64']:.3f}")
    bars = [("frame 64 <= 0.0036", ours["frame64"] <= 0.0036), ("frame 1 <= 0.0270", ours["frame1"] <= 0.0270),
            ("goal: frame 64 <= 0.0030", ours["frame64"] <= 0.0030),
            ("goal: frame 1 <= 0.0205", ours["frame1"] <= 0.0205),
            ("scalar <= 60 s on one thread", ours["time_s"] <= 60)]
    vac = by["static 2-D void-and-cluster"]["frame1"]
    bars.append(("--temporal none: frame 1 within 2 % of the 2-D V&C mask",
                 abs(by["ours --temporal none"]["frame1"] / vac - 1) <= 0.02))
    print()
    for text, ok in bars:
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    return [{"bar": t, "pass": bool(ok)} for t, ok in bars]


def white_vectors(kind, size, seed):
    """White-noise values of ``kind`` in the measure's convention (independent uniform levels)."""
    rng = np.random.default_rng(seed)
    u, w = rng.random((2, size, size))
    if kind == "vec2":
        return np.stack([2 * u - 1, 2 * w - 1], -1)
    if kind == "circle":
        return (2 * u - 1)[..., None]
    z, phi = 1 - 2 * u, 2 * np.pi * w
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def vector_table(args):
    """Ours, the naive masks (independent blur-matched scalar masks through the area-preserving maps:
    our start, no swaps), white noise and FAST's shipped 128² textures under FAST's one-frame measures."""
    from e2e_apps.halftoning.vectors import to_measure, vector_mask

    rows = []
    print("\nvector kinds (one 128^2 frame), FAST's measures:")
    print(f"  {'kind':<7} {'filter':<13} {'ours':>7} {'naive':>7} {'white':>7} {'FAST':>7}  ours/FAST  time s")
    for kind, blur, name, published in FAST_VECTOR_ROWS:
        found = competitor(args.fast, [name])
        fast = None
        if found:
            v = read_png(found[0]) * 2.0 - 1.0
            fast = vector_error(v[..., :1] if kind == "circle" else v, kind, blur=blur, seed=args.measure_seed)
        t0 = time.perf_counter()
        ours = vector_mask(args.size, kind, blur=blur, seed=args.seed)
        dt = time.perf_counter() - t0
        naive = vector_mask(args.size, kind, blur=blur, seed=args.seed, sweeps=0)
        e = {n: vector_error(to_measure(m, kind), kind, blur=blur, seed=args.measure_seed)
             for n, m in (("ours", ours), ("naive", naive))}
        e["white"] = vector_error(white_vectors(kind, args.size, args.seed), kind, blur=blur, seed=args.measure_seed)
        rows.append({"kind": kind, "blur": blur, "ours": e["ours"], "naive": e["naive"], "white": e["white"],
                     "fast": fast, "published": published, "time_s": dt})
        ratio = f"{e['ours'] / fast:.3f}" if fast else "—"
        print(f"  {kind:<7} {blur:<13} {e['ours']:.4f}  {e['naive']:.4f}  {e['white']:.4f}  "
              f"{fast if fast is None else round(fast, 4)}  {ratio}  {dt:.1f}  (FAST published {published})")
    return rows


def sphere_checks(args):
    """``sphere`` and ``hemisphere-cosine`` (gaussian:1.0): unit length, per-component KS test against
    the target distribution, and each component's low-frequency power against white noise's."""
    from scipy import stats

    from e2e_apps.halftoning.vectors import vector_mask

    target = {"sphere": [stats.uniform(-1, 2).cdf] * 3,  # every component of a uniform unit vector (Archimedes)
              "hemisphere-cosine": [None, None, lambda z: np.clip(z, 0, 1) ** 2]}  # P(z <= s) = s^2
    out = []
    print("\nsphere kinds (gaussian:1.0, 128^2): unit length, KS p per component, low-frequency power / white")
    for kind in ("sphere", "hemisphere-cosine"):
        v = vector_mask(args.size, kind, blur="gaussian:1.0", seed=args.seed)
        unit = float(np.abs(np.linalg.norm(v, axis=-1) - 1).max())
        ks = []
        for c, cdf in enumerate(target[kind]):
            if cdf is None:  # x, y of the cosine lobe (radius sqrt(u), uniform angle): two-sample KS test
                r = np.sqrt(np.random.default_rng(7).random(200_000))
                phi = 2 * np.pi * np.random.default_rng(8).random(200_000)
                sample = (r * (np.cos(phi) if c == 0 else np.sin(phi)))
                ks.append(float(stats.ks_2samp(v[..., c].ravel(), sample).pvalue))
            else:
                ks.append(float(stats.kstest(v[..., c].ravel(), cdf).pvalue))
        low = []
        for c in range(3):
            x = v[..., c] - v[..., c].mean()
            p = np.abs(np.fft.fft2(x)) ** 2 / x.size / x.var()
            f = np.hypot(*np.meshgrid(np.fft.fftfreq(args.size), np.fft.fftfreq(args.size), indexing="ij"))
            low.append(float(p[(f > 0) & (f < 0.125)].mean()))
        ok = unit < 1e-6 and min(ks) > 0.01 and max(low) <= 0.1
        out.append({"kind": kind, "unit_error": unit, "ks_p": ks, "low_power": low, "pass": ok})
        print(f"  {kind:<18} |v|-1 {unit:.1e}  KS p {', '.join(f'{p:.3f}' for p in ks)}  "
              f"low {', '.join(f'{x:.3f}' for x in low)}  {'PASS' if ok else 'FAIL'}")
    return out


def plot(curves, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    for name, e in curves.items():
        ax.plot(np.arange(1, len(e) + 1), e, label=name, lw=2.2 if name.startswith("ours (") else 1.2)
    ax.set_yscale("log")
    ax.set_xlabel("frame")
    ax.set_ylabel("error (FAST's measure)")
    ax.set_title("Gaussian 1.3435 px x EMA 0.1, 128x128x64")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--fast", default=None, help="folder with FAST's textures")
    p.add_argument("--stbn", default=None, help="folder with STBN's scalar texture")
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--frames", type=int, default=64)
    p.add_argument("--seed", type=int, default=0, help="seed of our masks and white noise")
    p.add_argument("--measure-seed", type=int, default=0, help="seed of the measure's threshold draws")
    p.add_argument("--vectors", action="store_true", help="also measure FAST's vector textures")
    p.add_argument("--out", default=None, help="folder for bench_stmask.json and bench_stmask.png")
    args = p.parse_args()
    rows, curves = scalar_table(args)
    bars = ratios_and_bars(rows)
    vec = vector_table(args) if args.vectors else []
    sph = sphere_checks(args) if args.vectors else []
    for r in vec:
        if r["fast"] is not None:
            ok = r["ours"] <= r["fast"]
            bars.append({"bar": f"{r['kind']} {r['blur']}: ours <= FAST's texture", "pass": bool(ok)})
            print(f"{'PASS' if ok else 'FAIL'}  {r['kind']} {r['blur']}: ours {r['ours']:.4f} <= FAST {r['fast']:.4f}")
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        with open(os.path.join(args.out, "bench_stmask.json"), "w") as fh:
            json.dump({"load": loadavg(), "rows": rows, "bars": bars, "vectors": vec, "spheres": sph,
                       "published": PUBLISHED}, fh,
                      indent=1)
        plot(curves, os.path.join(args.out, "bench_stmask.png"))
        print(f"wrote {args.out}/bench_stmask.json and bench_stmask.png")
        from docpages import after_benchmark

        after_benchmark(os.path.join(args.out, "bench_stmask.json"))


if __name__ == "__main__":
    main()
