#!/usr/bin/env python
"""The flowers figure: the same flowers placed on blue, green and pink noise, each panel with its
spectrum as an inset (the 2D periodogram, averaged over 10 realisations, and its radial mean).

Each panel is ``e2e_apps.place(N, colour, periodic=True, seed=0)`` rendered with flower sprites in
the panel's colour; the insets are measured with :mod:`e2e_apps.analysis` on seeds 0..9.

    python scripts/bench/figure_flowers.py                        # -> docs/place_flowers.png
    python scripts/bench/figure_flowers.py --colours blue pink white -o out/flowers.png
"""
import argparse
import io
import math
import sys
from pathlib import Path

import numpy as np

from e2e_apps import analysis
from e2e_apps.io.outputs import atomic_write
from e2e_apps.io.colour import linear_to_srgb
from e2e_apps.placement import ObjectType, assets, available_noises, place

ROOT = Path(__file__).resolve().parents[2]

PETALS = {"blue": (84, 128, 230), "green": (120, 200, 90), "pink": (236, 112, 170), "white": (240, 240, 235),
          "red": (220, 60, 50), "violet": (150, 90, 210)}
GROUND = (0.05, 0.07, 0.03)


def panel(colour, n, pixels, realisations):
    sprite = assets.flower_sprite(petal=PETALS[colour], seed=1)
    flower = ObjectType(f"{colour} flower", sprite=sprite)
    scene = place(n, colour, periodic=True, objects=[flower], scale=(0.9, 1.25), seed=0)
    image = linear_to_srgb(np.clip(scene.render(size=pixels, background=GROUND), 0, 1))
    pts = np.stack([place(n, colour, periodic=True, seed=s).positions[:, :2] for s in range(realisations)])
    fmax = int(round(math.sqrt(n)))
    f, p = analysis.radial_spectrum(pts, fmax=2 * fmax)
    return image, analysis.spectrum_2d(pts, fmax=fmax), (f / math.sqrt(n), p)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--colours", nargs="+", default=["blue", "green", "pink"])
    ap.add_argument("-n", type=int, default=400, help="flowers per panel")
    ap.add_argument("--pixels", type=int, default=440, help="panel size")
    ap.add_argument("--realisations", type=int, default=10)
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "place_flowers.png"))
    args = ap.parse_args(argv)
    missing = [c for c in args.colours if c not in available_noises()]
    if missing:
        sys.exit(f"figure_flowers: no shipped filter for {', '.join(missing)}; available: "
                 f"{', '.join(available_noises())}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    k = len(args.colours)
    fig, axes = plt.subplots(1, k, figsize=(3.2 * k, 3.45), dpi=args.pixels / 3.2)
    for ax, colour in zip(np.atleast_1d(axes), args.colours):
        image, spec, (f, p) = panel(colour, args.n, args.pixels, args.realisations)
        ax.imshow(image, interpolation="lanczos")
        ax.set_axis_off()
        ax.set_title(f"{colour} noise", fontsize=10)
        inset = ax.inset_axes([0.66, 0.66, 0.33, 0.33])
        inset.imshow(np.clip(spec, 0, 3), cmap="gray", origin="lower", vmin=0, vmax=3)
        inset.set_xticks([]), inset.set_yticks([])
        curve = ax.inset_axes([0.01, 0.01, 0.36, 0.2])
        curve.patch.set_alpha(0.75)
        curve.plot(f, p, color="k", lw=0.8)
        curve.axhline(1, color="0.4", lw=0.5, ls=":")
        curve.set_xlim(0, f.max()), curve.set_ylim(0, max(3.0, float(p.max()) * 1.05))
        curve.set_xticks([]), curve.set_yticks([])
    fig.subplots_adjust(left=0.005, right=0.995, bottom=0.005, top=0.92, wspace=0.02)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    small = Image.open(buf).convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=0)
    atomic_write(args.output, lambda tmp: small.save(tmp, format="PNG", optimize=True))
    print(f"wrote {args.output} ({Path(args.output).stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
