"""Record the numba signatures the package compiles into e2e_apps/kernel_signatures.json.

Runs the CLI commands below (each in its own process, from the repository root) and the test suite
with a ``sitecustomize`` hook on ``numba.core.dispatcher.Dispatcher.compile`` that logs each
package kernel's module, qualname and argument types (a string that evaluates over
``numba.core.types``). Numba's cache points at an empty temporary folder, so that every kernel,
callees included, compiles and is seen. Rerun it when kernels or their argument types change::

    python scripts/record_kernel_signatures.py            # the commands and the test suite
    python scripts/record_kernel_signatures.py --no-tests # the commands only (merged into the file)
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "e2e_apps" / "kernel_signatures.json"
COMMANDS = [
    "e2e-sample -n 1000 -o /tmp/s.npy --force",
    "e2e-halftone assets/astronaut_colour.png --palette pico8 -o /tmp/p.png --force",
    "e2e-halftone assets/astronaut.png -o /tmp/h.png --force",
    "e2e-stipple assets/astronaut.png -n 5000 -o /tmp/st.svg --force",
    "e2e-place --noise pink -n 500 -o /tmp/scene.glb --force",
    "e2e-mask 64 -o /tmp/m.npy --blur box:3 --force",
    "e2e-mask 16 --frames 4 -o /tmp/st.npy --force",
    "e2e-mask 16 --frames 1 --values sphere -o /tmp/sv.npy --force",
    "e2e-analyze /tmp/s.npy -o /tmp/sheet.png --force",
]
TESTS = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--ignore=tests/test_precompile.py"]

# Patches Dispatcher.compile once numba.core.dispatcher is imported (importing numba up front would
# change what the processes import, which the tests check).
HOOK = r'''
import importlib.abc, importlib.util, json, os, sys

def _patch(module):
    from numba.core import sigutils, types
    from e2e_apps.precompile import signature
    original = module.Dispatcher.compile
    def compile(self, sig):
        f = self.py_func
        if f.__module__.startswith("e2e_apps."):
            args = sigutils.normalize_signature(sig)[0]
            text = repr(tuple(args))
            literal = any(isinstance(t, types.Literal) for t in args)
            try:
                ok = signature(text) == tuple(args)
            except Exception:
                ok = False
            line = json.dumps({"module": f.__module__, "qualname": f.__qualname__, "signature": text,
                               "ok": ok, "literal": literal})
            with open(os.environ["E2E_RECORD_TO"], "a") as out:
                out.write(line + "\n")
        return original(self, sig)
    module.Dispatcher.compile = compile

class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name != "numba.core.dispatcher":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        exec_module = spec.loader.exec_module
        def run(module):
            exec_module(module)
            _patch(module)
        spec.loader.exec_module = run
        return spec

sys.meta_path.insert(0, _Finder())
'''


def command_line(command, scripts):
    """``python -c`` that runs a console script's ``main`` with ``sys.argv`` set."""
    name, *args = command.split()
    module, func = scripts[name].split(":")
    return [sys.executable, "-c", f"import sys; sys.argv = {[name, *args]!r}; "
            f"from {module} import {func}; sys.exit({func}())"]


def record(runs):
    """Run each command line with the hook: the compiles seen (dicts) and the runs that failed."""
    failed = []
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "sitecustomize.py").write_text(HOOK)
        log = Path(tmp) / "log.jsonl"
        env = {**os.environ, "E2E_RECORD_TO": str(log), "NUMBA_CACHE_DIR": str(Path(tmp) / "cache"),
               "PYTHONPATH": os.pathsep.join([tmp, str(ROOT), os.environ.get("PYTHONPATH", "")])}
        for run in runs:
            shown = run[-1] if run[1] == "-c" else " ".join(run)
            print("+", shown, file=sys.stderr, flush=True)
            if subprocess.run(run, cwd=ROOT, env=env).returncode:
                failed.append(shown)
        lines = [json.loads(line) for line in log.read_text().splitlines()] if log.exists() else []
    # literal argument types come from typing a call inside another kernel, which compiles them again
    return [r for r in lines if not r["literal"]], failed


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--no-tests", action="store_true", help="run the commands only, keep the file's other entries")
    a = p.parse_args()
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    lines, failed = record([command_line(c, scripts) for c in COMMANDS] + ([] if a.no_tests else [TESTS]))
    bad = sorted({f"{r['module']}.{r['qualname']}{r['signature']}" for r in lines if not r["ok"]})
    seen = {(r["module"], r["qualname"], r["signature"]) for r in lines if r["ok"]}
    if a.no_tests and OUT.exists():
        seen |= {(k["module"], k["qualname"], s) for k in json.loads(OUT.read_text()) for s in k["signatures"]}
    kernels = {}
    for module, qualname, sig in sorted(seen):
        kernels.setdefault((module, qualname), []).append(sig)
    data = [{"module": m, "qualname": q, "signatures": s} for (m, q), s in kernels.items()]
    OUT.write_text(json.dumps(data, indent=1) + "\n")
    print(f"{OUT.relative_to(ROOT)}: {len(data)} kernels, {len(seen)} signatures", file=sys.stderr)
    for text in bad:
        print(f"left out, does not evaluate back over numba.core.types: {text}", file=sys.stderr)
    for shown in failed:
        print(f"failed (the record may miss what it compiles after): {shown}", file=sys.stderr)
    return 1 if bad or failed else 0

if __name__ == "__main__":
    sys.exit(main())
