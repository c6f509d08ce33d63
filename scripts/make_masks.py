#!/usr/bin/env python
"""Make the shipped void-and-cluster masks: sigma 1.5, seed 0, 64², 128², 256² and 512².

    python scripts/make_masks.py            # writes filters/masks-vac-s1.5.v1.npz and its manifest entry

The file holds one array of ranks per size (``r64`` .. ``r512``; uint16 up to 256², uint32 above),
exactly what :func:`e2e_apps.halftoning.vac.void_and_cluster` makes for seed 0, so a shipped mask
and a freshly made one are the same array. The manifest's ``masks`` list records the file's
sha256 (checked on load), how it was made and its mask measures.
"""
import argparse
import json
import time
from pathlib import Path

import numpy as np

from e2e_apps import __version__
from e2e_apps.core.files import sha256
from e2e_apps.halftoning.masks import SHIPPED_FILE, SHIPPED_SIGMA, SHIPPED_SIZES
from e2e_apps.halftoning.metrics import mask_metrics
from e2e_apps.halftoning.vac import void_and_cluster
from e2e_apps.halftoning.viewer import viewer_psnr
from e2e_apps.io.outputs import atomic_write
from e2e_apps.names import filters_dir


def main(argv=None):
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args(argv)  # no options; --help
    arrays, info = {}, {}
    void_and_cluster(16)  # compile
    for size in SHIPPED_SIZES:
        t0 = time.perf_counter()
        m = void_and_cluster(size, seed=0, sigma=SHIPPED_SIGMA)
        dt = time.perf_counter() - t0
        ranks = np.rint(m * m.size - 0.5).astype(np.uint16 if m.size <= 65536 else np.uint32)
        arrays[f"r{size}"] = ranks
        d = mask_metrics(m)
        info[str(size)] = {"seconds": round(dt, 3), "leakage_mean": round(d["leakage_mean"], 4),
                           "peak": round(d["peak"], 3), "exact_uniform": d["exact_uniform"],
                           "viewer_psnr_gaussian1.5_db": round(viewer_psnr(m), 3)}
        print(size, info[str(size)])
    path = filters_dir() / SHIPPED_FILE

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)  # uncompressed: a 512² mask loads in a few ms

    atomic_write(path, write, force=True)
    entry = {"id": SHIPPED_FILE.rsplit(".npz", 1)[0], "file": SHIPPED_FILE, "sha256": sha256(path),
             "method": "void-and-cluster (e2e_apps.halftoning.vac.void_and_cluster)", "sigma": SHIPPED_SIGMA,
             "seed": 0, "sizes": list(SHIPPED_SIZES), "script": "scripts/make_masks.py",
             "bytes": path.stat().st_size, "evaluation": info, "package_version": __version__}
    mpath = filters_dir() / "manifest.json"
    data = json.loads(mpath.read_text())  # read-modify-write right before writing
    data["masks"] = [e for e in data.get("masks", []) if e["file"] != SHIPPED_FILE] + [entry]
    atomic_write(mpath, lambda tmp: Path(tmp).write_text(json.dumps(data, indent=2) + "\n"), force=True)
    print(f"wrote {path} ({entry['bytes']} bytes) and its manifest entry")


if __name__ == "__main__":
    main()
