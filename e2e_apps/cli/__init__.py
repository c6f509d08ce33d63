"""Thin command-line entry points: parse, call the public function, write output.

Importing this package installs a Ctrl-C handler for the start-up imports (nothing is written
yet, so it prints one line and exits with 130); :func:`.common.entry` restores Python's own
handler when a command's ``main`` starts, so that an interrupted run cleans up after itself.
"""
import os
import signal
import sys


def _interrupted_at_start_up(signum, frame):  # pragma: no cover - exercised by scripts/fault_drill.py
    prog = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else "e2e"
    if prog.startswith("__main__") or prog.endswith(".py"):
        prog = "e2e"
    sys.stderr.write(f"{prog}: interrupted during start-up; no output was written\n")
    os._exit(130)


if signal.getsignal(signal.SIGINT) is signal.default_int_handler:  # not when embedded with a handler of its own
    signal.signal(signal.SIGINT, _interrupted_at_start_up)
