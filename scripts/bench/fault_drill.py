#!/usr/bin/env python
"""Fault drill: interrupts, kills and concurrent writers against the CLIs, as a table.

For ``e2e-halftone``, ``e2e-stipple`` and ``e2e-train`` it sends SIGINT or SIGKILL at several
moments (during start-up imports, mid-work, near the end) and records the exit code, the lines on
stderr, whether a traceback appeared, the state of the output (absent, or complete and readable,
never partial), the temporary files left behind, and whether the next run cleans them. Then two
writers race for one output, without and with ``--force``. Last, where this machine lets it mount
a small tmpfs (root on Linux), every CLI writes into a full disk, in each output format.

    python scripts/bench/fault_drill.py [--json out/fault_drill.json]

A row passes when: SIGINT exits 130 with one line and no traceback; the output is absent or
complete; after SIGKILL the next run leaves no temporary file; of two racing writers without
``--force`` exactly one wins and the other exits 2; the input is byte-identical throughout; on a
full disk each command exits 2 with one line and no traceback and leaves no file.
"""
import argparse
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from e2e_apps.io.images import read_image, write_image

ROOT = Path(__file__).resolve().parents[2]


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def commands(work):
    """name -> (argv without -o, output path): each takes a few seconds on one core."""
    py = [sys.executable, "-m"]
    return {
        "halftone": (py + ["e2e_apps.cli.halftone", str(work / "big.png"), "--mask-size", "256", "-q"],
                     work / "ht.png"),
        "stipple": (py + ["e2e_apps.cli.stipple", str(work / "big.png"), "-n", "20000", "-q"], work / "st.svg"),
        "train": (py + ["e2e_apps.cli.train", "bn(s)", "-n", "256", "--steps", "60", "--iterations", "4", "-q"],
                  work / "tr.npz"),
    }


def complete(path):
    """'absent', 'ok' (complete and readable) or 'BROKEN'."""
    if not path.exists():
        return "absent"
    try:
        if path.suffix == ".png":
            read_image(path)
        elif path.suffix == ".svg":
            assert path.read_text().rstrip().endswith("</svg>")
        elif path.suffix == ".npz":
            from e2e_apps.core.files import read_filter

            read_filter(path)
        return "ok"
    except Exception:  # noqa: BLE001 - any failure to read is a broken file
        return "BROKEN"


def temporaries(work):
    return sorted(p.name for p in work.iterdir() if ".e2e-tmp" in p.name or p.name.endswith(".tmp"))


def run_until(argv, delay, sig, env):
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(delay)
    if proc.poll() is None:
        proc.send_signal(sig)
    out, err = proc.communicate(timeout=300)
    return proc.returncode, err


def drill(work, env):
    rows = []
    for name, (argv, out) in commands(work).items():
        t0 = time.perf_counter()
        subprocess.run(argv + ["-o", str(out)], check=True, env=env, capture_output=True)
        full = time.perf_counter() - t0
        out.unlink()
        for stray in work.glob(out.name + ".*"):  # train's log
            stray.unlink()
        for sig in (signal.SIGINT, signal.SIGKILL):
            for label, delay in (("start-up", 0.15), ("mid-run", 0.5 * full), ("near end", 0.9 * full)):
                before = sha(work / "big.png")
                rc, err = run_until(argv + ["-o", str(out)], delay, sig, env)
                state, left = complete(out), temporaries(work)
                # the next run: completes, and leaves no temporary file of a killed run
                nxt = subprocess.run(argv + ["-o", str(out), "--force"], env=env, capture_output=True, text=True)
                cleaned = nxt.returncode == 0 and not temporaries(work) and complete(out) == "ok"
                lines = err.strip().splitlines()
                ok = (state != "BROKEN" and cleaned and sha(work / "big.png") == before and
                      (sig == signal.SIGKILL or rc in (0, 130) and len(lines) <= 1 and "Traceback" not in err))
                rows.append(dict(command=name, signal=sig.name, at=f"{label} ({delay:.1f}s of {full:.1f}s)",
                                 rc=rc, stderr_lines=len(lines), traceback="Traceback" in err, output=state,
                                 temporaries=len(left), next_run_clean=cleaned, ok=ok))
                out.unlink(missing_ok=True)
                for stray in list(work.glob(out.name + ".*")):
                    stray.unlink()
    return rows


def race(work, env):
    rows = []
    argv, out = commands(work)["halftone"]
    for force in (False, True):
        out.unlink(missing_ok=True)
        extra = ["--force"] if force else []
        procs = [subprocess.Popen(argv + ["-o", str(out), "--seed", str(k)] + extra, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, env=env) for k in (1, 2)]
        results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
        codes = sorted(rc for rc, _ in results)
        winner = None
        if complete(out) == "ok":
            for k in (1, 2):  # which run's pixels are in the file
                ref = work / f"ref{k}.png"
                if not ref.exists():
                    subprocess.run(argv + ["-o", str(ref), "--seed", str(k)], check=True, env=env)
                if np.array_equal(read_image(out)[0], read_image(ref)[0]):
                    winner = k
        ok = complete(out) == "ok" and winner is not None and not temporaries(work) and \
            (codes == [0, 0] if force else codes == [0, 2])
        rows.append(dict(case=f"two writers, one new output{' , --force' if force else ''}", exit_codes=codes,
                         output=complete(out), file_is_one_run=winner is not None, temporaries=len(temporaries(work)),
                         ok=ok))
    return rows


def full_disk(work, env):
    """Every CLI writing into a full 256 kB tmpfs; None where mounting is not allowed."""
    disk = work / "full"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)], capture_output=True).returncode:
        return None
    py, img = [sys.executable, "-m"], str(work / "big.png")
    cases = {"halftone .png": ["e2e_apps.cli.halftone", img, "--levels", "4"],
             "halftone .tif": ["e2e_apps.cli.halftone", img], "halftone .exr": ["e2e_apps.cli.halftone", img],
             "halftone --palette": ["e2e_apps.cli.halftone", img, "--palette", "pico8"],
             "mask .png": ["e2e_apps.cli.mask", "512"], "mask .npy": ["e2e_apps.cli.mask", "512"],
             "sample .npy": ["e2e_apps.cli.sample", "-n", "100000"],
             "stipple .svg": ["e2e_apps.cli.stipple", img, "-n", "20000"],
             "place .glb": ["e2e_apps.cli.place", "-n", "5000"]}
    rows = []
    try:
        (disk / "filler").write_bytes(b"\0" * (240 << 10))
        for case, argv in cases.items():
            ext = case.split()[-1] if case.split()[-1].startswith(".") else ".png"
            r = subprocess.run(py + argv + ["-o", str(disk / f"out{ext}")], env=env, capture_output=True, text=True)
            lines = r.stderr.strip().splitlines()
            left = sorted(q.name for q in disk.iterdir() if q.name != "filler")
            rows.append(dict(case=case, rc=r.returncode, stderr_lines=len(lines), traceback="Traceback" in r.stderr,
                             left=left, message=lines[-1] if lines else "",
                             ok=r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr and not left))
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)
    return rows


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", default=str(ROOT / "out" / "fault_drill.json"))
    args = p.parse_args()
    env = dict(os.environ, OMP_NUM_THREADS="1")  # the children run the installed package (pip install -e .)
    work = Path(tempfile.mkdtemp(prefix="fault_drill_"))
    try:
        img, _ = read_image(ROOT / "assets" / "astronaut.png")
        write_image(work / "big.png", np.kron(img, np.ones((4, 4), np.float32)), bits=8, linear=True)  # 2048²
        rows, races, disk = drill(work, env), race(work, env), full_disk(work, env)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    head = (f"{'command':<9} {'signal':<8} {'at':<26} {'rc':>4} {'err':>4} {'tb':>3} {'output':<7} {'tmp':>4} "
            f"{'next run clean':>15} ok")
    print(head)
    for r in rows:
        print(f"{r['command']:<9} {r['signal']:<8} {r['at']:<26} {r['rc']:>4} {r['stderr_lines']:>4} "
              f"{'yes' if r['traceback'] else 'no':>3} {r['output']:<7} {r['temporaries']:>4} "
              f"{'yes' if r['next_run_clean'] else 'NO':>15} {'ok' if r['ok'] else 'FAIL'}")
    print()
    for r in races:
        print(f"{r['case']:<38} exit codes {r['exit_codes']}  output {r['output']}  one run's file "
              f"{'yes' if r['file_is_one_run'] else 'NO'}  temporaries {r['temporaries']}  "
              f"{'ok' if r['ok'] else 'FAIL'}")
    print()
    if disk is None:
        print("full disk: skipped (mounting a tmpfs needs root on Linux)")
    for r in disk or []:
        print(f"full disk, {r['case']:<20} rc {r['rc']}  lines {r['stderr_lines']}  files left {len(r['left'])}  "
              f"{'ok' if r['ok'] else 'FAIL'}  {r['message']}")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps({"interrupts": rows, "races": races, "full_disk": disk}, indent=2) + "\n")
    sys.exit(0 if all(r["ok"] for r in rows + races + (disk or [])) else 1)


if __name__ == "__main__":
    main()
