"""Compile the package's numba kernels into numba's on-disk cache, ahead of their first use.

``python -m e2e_apps.precompile [a|b] [-v]`` compiles the signatures of ``kernel_signatures.json``
(recorded by ``scripts/record_kernel_signatures.py``), all of them or one of two groups of about
equal compile time, which the build backend (``_build/backend.py``) runs side by side at install.
The cache lands beside each module (``__pycache__/*.nbi``, ``*.nbc``) and loads in milliseconds
later on. Numba does not lock its index files, so a group holds whole modules, and modules whose
kernels call each other's (core.fastpath and core.cells) share one. A kernel that fails to compile
is reported and skipped (it compiles on first use instead); the exit status is then 1. Group b (or
no group) then saves the tables of the built-in palettes' mixers, with the mixing kernels it has
compiled, and the built-in placement meshes (:mod:`e2e_apps.io.tables`).
"""
import argparse
import functools
import importlib
import json
import sys
import time
from pathlib import Path

SIGNATURES = Path(__file__).with_name("kernel_signatures.json")
# about half the compile time (measured on one thread each, side by side: cells + fastpath 25 s,
# vac + viewer 7 s; group b, every other module: spectral 13 s, mixing 13 s, diffusion 2.5 s,
# levels 2 s, grid 1.7 s)
GROUP_A = ("e2e_apps.core.cells", "e2e_apps.core.fastpath", "e2e_apps.halftoning.vac", "e2e_apps.halftoning.viewer")
GROUPS = ("a", "b")


def kernels(group=None):
    """The entries of ``kernel_signatures.json`` (``module``, ``qualname``, ``signatures``), those
    of ``group`` (``"a"`` or ``"b"``) only when given."""
    entries = json.loads(SIGNATURES.read_text())
    return [k for k in entries if group is None or (k["module"] in GROUP_A) == (group == "a")]


def signature(text):
    """A signature string of the JSON (``"(float64, Array(int64, 1, 'C', False, aligned=True))"``,
    the ``repr`` of the argument types) as the tuple of numba types it names."""
    from numba.core import types

    return eval(text, {"__builtins__": {}, **vars(types), "omitted": lambda default: types.Omitted(default)})


def precompile(group=None, verbose=False, out=sys.stderr):
    """Compile (or load from the cache) every signature of ``group``; failures are reported on
    ``out`` and skipped. Returns the number of failures."""
    failed, modules, start = 0, {}, time.perf_counter()
    entries = kernels(group)
    for k in entries:
        name = f"{k['module']}.{k['qualname']}"
        if k["module"] not in modules:
            try:
                modules[k["module"]] = importlib.import_module(k["module"])
            except Exception as e:
                modules[k["module"]] = None
                failed += 1
                print(f"precompile: cannot import {k['module']}: {type(e).__name__}: {e}", file=out)
        if modules[k["module"]] is None:
            continue
        try:
            dispatcher = functools.reduce(getattr, k["qualname"].split("."), modules[k["module"]])
        except AttributeError:
            failed += 1
            print(f"precompile: {name}: no such kernel", file=out)
            continue
        for text in k["signatures"]:
            t = time.perf_counter()
            try:
                dispatcher.compile(signature(text))
            except Exception as e:
                failed += 1
                message = (str(e).strip().splitlines() or [""])[0]
                print(f"precompile: {name}{text}: {type(e).__name__}: {message}", file=out)
            else:
                if verbose:
                    print(f"{time.perf_counter() - t:7.2f}s {name}", file=out)
    signatures = sum(len(k["signatures"]) for k in entries)
    print(f"precompile{' ' + group if group else ''}: {signatures} signatures of {len(entries)} kernels, "
          f"{failed} failed, {time.perf_counter() - start:.1f}s", file=out)
    if group != "a":
        tables = (("palette tables", "halftoning.dither", "save_builtin_tables"),
                  ("built-in meshes", "placement.assets", "save_builtin_meshes"))
        for what, module, function in tables:
            t = time.perf_counter()
            try:
                count = getattr(importlib.import_module(f"e2e_apps.{module}"), function)()
            except Exception as e:
                failed += 1
                print(f"precompile: {what}: {type(e).__name__}: {e}", file=out)
            else:
                print(f"precompile: {what}: {count} saved, {time.perf_counter() - t:.1f}s", file=out)
    return failed


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m e2e_apps.precompile", description=__doc__.splitlines()[0])
    p.add_argument("group", nargs="?", choices=GROUPS, help="compile only this half (default: all)")
    p.add_argument("-v", "--verbose", action="store_true", help="print each kernel's compile time")
    a = p.parse_args(argv)
    return 1 if precompile(a.group, a.verbose) else 0


if __name__ == "__main__":
    sys.exit(main())
