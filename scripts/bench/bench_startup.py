#!/usr/bin/env python
"""Start-up benchmark: the commands' first and second runs right after a fresh install.

Clones the repository at HEAD (committed work only) into a temporary folder, makes a fresh venv
there and runs the first shell line of the README's "Quick start" block in it: its ``pip install``
steps are timed as the install, what follows as the ``quick start`` row. Then each command below
runs twice (the second run is the minimum of ``--repeat`` runs), wall clock, one thread
(``OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1``). Before each command's first run the tree is put back
as the install left it (files written into its ``__pycache__`` folders since, numba's caches
included, and matplotlib's font cache are removed), so every first run is a first run. The
environment's ``PYTHONDONTWRITEBYTECODE`` and ``PYTHONPATH`` are dropped, as on a user's machine.

    python scripts/bench/bench_startup.py [--repo .] [--repeat 3] [--json docs/bench_startup.json]
                                          [--baseline old.json] [--keep]

Prints a markdown table with the bars (first run <= 3 s, goal 1.5 s; second runs as in BARS) and
pass/fail marks; ``--baseline`` (an earlier JSON) adds the install time's growth (<= 60 s).
"""
import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FIRST_BAR, FIRST_GOAL, INSTALL_GROWTH = 3.0, 1.5, 60.0
COMMANDS = [  # (name, shell command run in the clone, {out}: this run's output folder; second-run bar or None)
    ("e2e-sample", "e2e-sample -n 1000 -o {out}/s.npy", 0.6),
    ("e2e-halftone", "e2e-halftone assets/astronaut.png -o {out}/h.png", None),
    ("e2e-halftone pico8", "e2e-halftone assets/astronaut_colour.png --palette pico8 -o {out}/p.png", 0.8),
    ("e2e-mask", "e2e-mask 64 -o {out}/m.npy --blur box:3", None),
    ("e2e-stipple", "e2e-stipple assets/astronaut.png -n 5000 -o {out}/st.svg", 1.2),
    ("e2e-place", "e2e-place --noise pink -n 500 -o {out}/scene.glb", 1.0),
    ("e2e-analyze", "e2e-analyze {points} -o {out}/sheet.png", None),  # {points}: e2e-sample's first output
    ("import numpy", "python -c 'import numpy'", None),
    ("library sample", "python -c 'import e2e_apps; e2e_apps.sample(1000)'", 0.6),
]


def quick_start(readme):
    """The first shell line of the README's "Quick start" code block."""
    text = readme.read_text().split("## Quick start", 1)[1]
    block = text.split("```", 2)[1]
    return next(line.strip() for line in block.splitlines()[1:] if line.strip())


def run(cmd, cwd, env):
    subprocess.run(["git", "clean", "-fq"], cwd=cwd, check=True)  # untracked outputs (the quick start's)
    t = time.perf_counter()
    res = subprocess.run(cmd, shell=True, cwd=cwd, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t
    if res.returncode:
        print(f"  failed ({res.returncode}): {cmd}\n{(res.stdout + res.stderr)[-2000:]}", file=sys.stderr)
    return dt, res.returncode == 0


def caches(clone):
    return set(clone.rglob("__pycache__/*"))


def restore(clone, installed, mpl):
    """Back to the state the install left: drops the cache files written since, and the font cache."""
    for p in caches(clone) - installed:
        p.unlink()
    shutil.rmtree(mpl, ignore_errors=True)


def mark(value, bar):
    if bar is None or value is None:
        return ""
    return "✓" if value <= bar else "✗"


def table(result, baseline):
    lines = [f"install ({' && '.join(result['install_steps'])}): **{result['install_s']:.1f} s**"]
    if baseline:
        growth = result["install_s"] - baseline["install_s"]
        lines[0] += f", {growth:+.1f} s vs the baseline (bar +{INSTALL_GROWTH:.0f} s) {mark(growth, INSTALL_GROWTH)}"
    lines += ["", f"| command | first run (s) | bar ≤ {FIRST_BAR:.0f} s (goal {FIRST_GOAL}) | second run (s) | bar |",
              "|---|---:|:---:|---:|:---:|"]
    for r in result["rows"]:
        first = "failed" if r["first_s"] is None else f"{r['first_s']:.2f}"
        second = "failed" if r["second_s"] is None else f"{r['second_s']:.2f}"
        goal = " (goal ✓)" if r["first_s"] is not None and r["first_s"] <= FIRST_GOAL else ""
        bar = "—" if r["second_bar"] is None else f"≤ {r['second_bar']} {mark(r['second_s'], r['second_bar'])}"
        first_mark = mark(r["first_s"], FIRST_BAR) or "✗"
        lines.append(f"| `{r['command']}` | {first} | {first_mark}{goal} | {second} | {bar} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repo", type=Path, default=Path(__file__).resolve().parents[2], help="repository to clone")
    ap.add_argument("--repeat", type=int, default=3, help="second runs per command (the minimum counts)")
    ap.add_argument("--json", type=Path, default=None, help="result file (default: REPO/docs/bench_startup.json)")
    ap.add_argument("--baseline", type=Path, help="an earlier result file: the install time's growth is checked")
    ap.add_argument("--python", default=sys.executable, help="interpreter the venv is made from")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = ap.parse_args()
    out_json = args.json or args.repo / "docs" / "bench_startup.json"
    tmp = Path(tempfile.mkdtemp(prefix="bench_startup_"))
    clone, venv, mpl = tmp / "repo", tmp / "venv", tmp / "mpl"
    try:
        print(f"cloning {args.repo} into {clone}", file=sys.stderr)
        subprocess.run(["git", "clone", "--quiet", str(args.repo), str(clone)], check=True)
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=clone, capture_output=True, text=True).stdout.strip()
        subprocess.run([args.python, "-m", "venv", str(venv)], check=True)
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPATH", "PYTHONHOME")}
        env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", VIRTUAL_ENV=str(venv),
                   MPLCONFIGDIR=str(mpl), OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1", MKL_NUM_THREADS="1",
                   OPENBLAS_NUM_THREADS="1")
        line = quick_start(clone / "README.md")
        steps = [s.strip() for s in line.split("&&")]
        install = [s for s in steps if s.startswith(("pip ", "python -m pip "))]
        rest = [s for s in steps if s not in install]
        install_s = 0.0
        for step in install:
            print(f"install: {step}", file=sys.stderr)
            dt, ok = run(step, clone, env)
            if not ok:
                sys.exit(f"install failed: {step}")
            install_s += dt
        installed = caches(clone)
        versions = subprocess.run([str(venv / "bin" / "python"), "-c", "import numba, numpy; print(numba.__version__, "
                                   "numpy.__version__)"], capture_output=True, text=True, env=env).stdout.split()
        commands = [(f"quick start: {s.split()[0]}", s, None) for s in rest] + COMMANDS
        points = tmp / "out" / "first" / str(len(rest)) / "s.npy"  # e2e-sample's first output
        rows = []
        for i, (name, cmd, bar) in enumerate(commands):
            out = tmp / "out" / "first" / str(i)
            out.mkdir(parents=True)
            restore(clone, installed, mpl)
            print(f"first run: {name}", file=sys.stderr)
            dt, ok = run(cmd.format(out=out, points=points), clone, env)
            rows.append({"name": name, "command": cmd.format(out="out", points="out/s.npy"),
                         "first_s": dt if ok else None, "second_s": None, "first_bar": FIRST_BAR, "second_bar": bar})
        for k in range(args.repeat):
            for i, (name, cmd, _) in enumerate(commands):
                out = tmp / "out" / f"second{k}" / str(i)
                out.mkdir(parents=True)
                print(f"second run {k + 1}/{args.repeat}: {name}", file=sys.stderr)
                dt, ok = run(cmd.format(out=out, points=points), clone, env)
                if ok and (rows[i]["second_s"] is None or dt < rows[i]["second_s"]):
                    rows[i]["second_s"] = dt
        result = {"head": head, "date": time.strftime("%Y-%m-%d %H:%M:%S"), "machine": platform.platform(),
                  "cpus": os.cpu_count(), "python": platform.python_version(), "numba_numpy": versions,
                  "threads": 1, "repeat": args.repeat, "install_steps": install, "install_s": install_s, "rows": rows}
        baseline = json.loads(args.baseline.read_text()) if args.baseline else None
        print(table(result, baseline))
        out_json.parent.mkdir(parents=True, exist_ok=True)
        out_json.write_text(json.dumps(result, indent=1) + "\n")
        print(f"wrote {out_json}", file=sys.stderr)
    finally:
        if args.keep:
            print(f"kept {tmp}", file=sys.stderr)
        else:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
