"""Generate the small bundled inputs in ``assets/`` (nothing is downloaded).

- ``assets/astronaut.png``: scikit-image's ``astronaut`` (NASA, public domain), grey, 512².
- ``assets/astronaut_colour.png``: the same photograph in colour, 256² (for palettes).
- ``assets/ramp.png``: a 16-bit horizontal tone ramp (black → white, linear in stored value).
- ``assets/envmaps/sky-{0..3}.exr``: procedural equirectangular skies, 256×128 half float
  (:func:`e2e_apps.training.tasks.envmap.procedural_sky`), the training maps of ``task-envmap-d2``.
- ``assets/place/``: flower, tree and rock sprites (RGBA PNG) and meshes (GLB), and ``terrain.obj``
  (:func:`e2e_apps.placement.write_assets`), for ``e2e-place``.

    python scripts/make_assets.py
"""
import argparse
from pathlib import Path

import numpy as np
from skimage import color, data, transform

from e2e_apps.io.images import write_image
from e2e_apps.placement import write_assets as write_placement_assets
from e2e_apps.training.tasks.envmap import procedural_sky

ROOT = Path(__file__).resolve().parents[1]


def write_procedural_maps(folder, seeds=(0, 1, 2, 3), width=256):
    """Write ``procedural_sky(width, seed)`` as ``folder/sky-{seed}.exr`` (half float) for each seed;
    returns the paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed in seeds:
        path = folder / f"sky-{seed}.exr"
        write_image(path, procedural_sky(width, seed), bits="half", linear=True)
        paths.append(path)
    return paths


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args(argv)  # no options; --help
    assets = ROOT / "assets"
    assets.mkdir(exist_ok=True)
    write_image(assets / "astronaut.png", color.rgb2gray(data.astronaut()).astype(np.float32), bits=8)
    small = transform.resize(data.astronaut(), (256, 256), anti_aliasing=True).astype(np.float32)
    write_image(assets / "astronaut_colour.png", small, bits=8)
    ramp = np.tile(np.linspace(0.0, 1.0, 1024, dtype=np.float32), (128, 1))
    write_image(assets / "ramp.png", ramp, bits=16)
    write_procedural_maps(assets / "envmaps", seeds=(0, 1, 2, 3), width=256)
    write_placement_assets(assets / "place")  # sprites, meshes and a terrain for e2e-place
    print("wrote", ", ".join(p.name for p in sorted(assets.glob("*.png"))))


if __name__ == "__main__":
    main()
