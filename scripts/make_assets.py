"""Generate the small bundled inputs in ``assets/`` (nothing is downloaded).

- ``assets/astronaut.png``: scikit-image's ``astronaut`` (NASA, public domain), grey, 512².
- ``assets/ramp.png``: a 16-bit horizontal tone ramp (black → white, linear in stored value).

    python scripts/make_assets.py
"""
import sys
from pathlib import Path

import numpy as np
from skimage import color, data

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from e2e_apps.io.images import write_image  # noqa: E402


def main():
    assets = ROOT / "assets"
    assets.mkdir(exist_ok=True)
    write_image(assets / "astronaut.png", color.rgb2gray(data.astronaut()).astype(np.float32), bits=8)
    ramp = np.tile(np.linspace(0.0, 1.0, 1024, dtype=np.float32), (128, 1))
    write_image(assets / "ramp.png", ramp, bits=16)
    print("wrote", ", ".join(p.name for p in sorted(assets.glob("*.png"))))


if __name__ == "__main__":
    main()
