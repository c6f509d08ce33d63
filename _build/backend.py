"""PEP 517 build backend: setuptools' own, with the numba kernels compiled before a wheel or an
editable install is made, so that no command compiles on its first use.

``build_wheel`` and ``build_editable`` delete the stale ``*.nbi``/``*.nbc`` files and saved tables
(``__pycache__/*.npz``) under ``e2e_apps/``, then run ``python -m e2e_apps.precompile a`` and
``... b`` side by side (one numba thread each). Group b also saves the built-in palettes' mixer
tables and the built-in placement meshes (:mod:`e2e_apps.io.tables`). An editable install then finds the cache in the source
tree; a wheel carries it as package data (numba 0.68 stamps a cache with the source file's sha256, so the installed copy
matches; it serves the same numba, Python and CPU, in a writable site-packages). If precompiling
fails the build goes on with a warning (the kernels compile on first use). ``E2E_NO_PRECOMPILE=1``
skips it.
"""
import os
import subprocess
import sys
from pathlib import Path

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F401,F403 (every hook, the two below wrapped)

ROOT = Path(__file__).resolve().parents[1]


def _precompile():
    if os.environ.get("E2E_NO_PRECOMPILE") == "1":
        return
    for f in [*ROOT.glob("e2e_apps/**/*.nbi"), *ROOT.glob("e2e_apps/**/*.nbc"), *ROOT.glob("e2e_apps/**/__pycache__/*.npz")]:
        f.unlink()
    env = {**os.environ, "NUMBA_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    try:
        runs = [subprocess.Popen([sys.executable, "-m", "e2e_apps.precompile", group], cwd=ROOT, env=env)
                for group in ("a", "b")]
        ok = [run.wait() for run in runs] == [0, 0]
    except OSError as e:
        print(f"precompile: {e}", file=sys.stderr)
        ok = False
    if not ok:
        print("warning: precompiling the numba kernels failed (see above); they will compile on first use",
              file=sys.stderr)


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    _precompile()
    return _setuptools.build_wheel(wheel_directory, config_settings, metadata_directory)


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    _precompile()
    return _setuptools.build_editable(wheel_directory, config_settings, metadata_directory)
