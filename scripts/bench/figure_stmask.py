#!/usr/bin/env python
"""The figures of docs/stmask.md: a slice of our 128×128×64 space-time mask, the spectrum of a slice
and the spectrum along the time axis, beside white noise and independent 2-D masks per frame.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python scripts/bench/figure_stmask.py --out docs

Spectra are of the mask values minus their mean, white noise = 1: the slice's 2-D periodogram
(mean over the 64 slices, DC at the centre, log scale) and its radial mean; along time, the
periodogram of each pixel's 64 values, averaged over the pixels. Writes ``<out>/stmask/spectra.png``.
"""
import argparse
import os

import numpy as np

from e2e_apps.halftoning.spacetime import spacetime_mask


def slice_spectrum(m):
    """Mean 2-D periodogram of the slices ``(T, H, W)``, DC centred, white = 1."""
    x = m - m.mean(axis=(1, 2), keepdims=True)
    p = (np.abs(np.fft.fft2(x)) ** 2).mean(axis=0) / (x[0].size / 12.0)
    return np.fft.fftshift(p)


def radial(p):
    h, w = p.shape
    yy, xx = np.indices(p.shape)
    r = np.hypot((yy - h // 2) / h, (xx - w // 2) / w)
    bins = np.linspace(0, 0.5, 33)
    idx = np.digitize(r.ravel(), bins)
    f = 0.5 * (bins[1:] + bins[:-1])
    return f, np.array([p.ravel()[idx == i + 1].mean() for i in range(len(f))])


def time_spectrum(m):
    """Mean over pixels of the periodogram of each pixel's values along t, white = 1."""
    x = m - m.mean(axis=0, keepdims=True)
    p = (np.abs(np.fft.rfft(x, axis=0)) ** 2).mean(axis=(1, 2)) / (m.shape[0] / 12.0)
    return np.fft.rfftfreq(m.shape[0]), p


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="docs")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--frames", type=int, default=64)
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    masks = {"ours (gaussian:1.3435 x ema:0.1)": spacetime_mask(args.size, args.frames),
             "independent 2-D masks (--temporal none)": spacetime_mask(args.size, args.frames, temporal="none"),
             "white noise": np.random.default_rng(0).random((args.frames, args.size, args.size))}
    ours = masks["ours (gaussian:1.3435 x ema:0.1)"]
    fig, ax = plt.subplots(1, 4, figsize=(15, 3.6), dpi=100)
    ax[0].imshow(ours[0], cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    ax[0].set_title("slice 0 of ours")
    ax[1].imshow(np.log10(slice_spectrum(ours) + 1e-3), cmap="magma", vmin=-2, vmax=0.5)
    ax[1].set_title("slice periodogram (log10), ours")
    for name, m in masks.items():
        f, r = radial(slice_spectrum(m))
        ax[2].plot(f, r, label=name)
        ft, pt = time_spectrum(m)
        ax[3].plot(ft[1:], pt[1:], label=name)
    ax[2].set_title("slice spectrum, radial mean")
    ax[2].set_xlabel("frequency (cycles/px)")
    ax[3].set_title("spectrum along time, mean over pixels")
    ax[3].set_xlabel("frequency (cycles/frame)")
    for a in ax[2:]:
        a.set_yscale("log")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    for a in ax[:2]:
        a.set_xticks([])
        a.set_yticks([])
    fig.tight_layout()
    os.makedirs(os.path.join(args.out, "stmask"), exist_ok=True)
    path = os.path.join(args.out, "stmask", "spectra.png")
    fig.savefig(path)
    print(f"wrote {path}")
    ft, pt = time_spectrum(ours)
    low = pt[1:4].mean()
    print(f"ours: mean temporal power at the 3 lowest frequencies {low:.4f} (white = 1)")


if __name__ == "__main__":
    main()
