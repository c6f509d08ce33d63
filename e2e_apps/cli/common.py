"""What every CLI shares: the flag vocabulary, the guards that run before any work, and turning
errors into one line on stderr and exit code 2.

Shared flags (:data:`FLAGS`): every command that has the concept uses these names, types and
meanings, and no two commands give one name two meanings (``tests/test_cli_guards.py`` walks every
parser and checks it).

====================  ===============  ===============================================================
flag                  type             meaning
====================  ===============  ===============================================================
``-n``                int >= 1         number of points, dots or instances
``--max-points``      int >= 1         refuse a larger ``-n`` (memory guard); the default suits this machine
``--seed``            int >= 0         random seed: same seed, same output
``--filter``          id or ``.npz``   the point filter: a shipped filter id or a filter file
``--noise``           colour           a colour of noise: ``white`` or the shipped ``COLOUR-d2`` filter
``--device``          str              torch device, ``cpu`` or ``cuda[:k]``
``--density``         image            where points go: relative density, white = most
``--mask``            name or file     the dither mask: a built-in name or a mask file
``--mask-size``       int >= 1         tile size of a generated dither mask, pixels
``--method``          name             the algorithm (``e2e-halftone``: ordered or an error-diffusion kernel)
``--linear``          flag             decode sRGB and work in linear light (``--no-linear``: stored values)
``--max-pixels``      int >= 0         refuse larger images (decompression-bomb guard); 0 = no limit
``--preview``         path             also write a preview image there
``--json``            path             also write the numbers (metrics, transforms) as JSON there
``-o/--output``       path             the output; an existing file is replaced only with ``--force``
``--force``           flag             replace existing outputs (never an input)
``-q/--quiet``        flag             no progress bars or messages
``--traceback``       flag             show Python tracebacks instead of one-line errors (for bug reports)
====================  ===============  ===============================================================

Old spellings still work for one release, with a message on stderr saying the new one
(:func:`deprecated`): ``e2e-mask --method`` (now ``--mask``), ``e2e-halftone --size`` (``--mask-size``),
``e2e-place --mask`` (``--region-mask``) and ``--size`` (``--footprint``), ``e2e-stipple --importance``
(``--density``), ``--scale`` (``--render-scale``) and ``--preview`` without a path.

Every command imports its heavy modules (torch, numba, OpenImageIO, matplotlib, trimesh) inside
its ``main``, so ``--help`` is fast and Ctrl-C during start-up prints one line.
"""
import argparse
import contextlib
import errno
import functools
import logging
import os
import sys
import warnings

from ..errors import E2EError, InputError, quote

DEFAULT_MAX_POINTS = 10_000_000

#: The shared flags of the table above: ``{flag: kind}``, where kind is the argparse ``type``
#: name, ``flag`` for switches or ``str`` (checked by the tests against every parser).
FLAGS = {"-n": "count", "--max-points": "count", "--seed": "seed", "--filter": "str", "--noise": "str",
         "--device": "str", "--density": "str", "--mask": "str", "--mask-size": "count", "--method": "str",
         "--linear": "flag", "--max-pixels": "pixels", "--preview": "str", "--json": "str", "--output": "str",
         "--force": "flag", "--quiet": "flag", "--traceback": "flag"}


class Parser(argparse.ArgumentParser):
    """argparse that exits with 2 and a one-line message on bad usage."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


class Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Show defaults, except the unset ones (None/False), whose help text says what happens."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def number(kind, expected, minimum=None, maximum=None, exclusive=False):
    """An argparse ``type``: ``kind(text)`` within ``[minimum, maximum]`` (finite; ``exclusive``:
    above ``minimum``, not at it), or a usage error "expected EXPECTED, got 'text'"."""

    def convert(text):
        try:
            value = (kind(float(text)) if kind is int and "e" in text.lower() and float(text).is_integer()
                     else kind(text))
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {quote(text)}") from None
        if value != value or value in (float("inf"), float("-inf")) or \
                (minimum is not None and (value <= minimum if exclusive else value < minimum)) or \
                (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {quote(text)}")
        return value

    return convert


count = number(int, "an integer >= 1", minimum=1)
seed = number(int, "an integer >= 0", minimum=0)
positive = number(float, "a number > 0", minimum=0, exclusive=True)


pixels = number(int, "an integer >= 0 (0 = no limit)", minimum=0)


def deprecated(p, old, new, **kwargs):
    """Accept the old spelling ``old`` of flag ``new`` (same destination, hidden from ``--help``),
    with a one-line message on stderr when it is used."""

    class Warn(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            print(f"{parser.prog}: {option_string} is deprecated and will be removed in the next release; "
                  f"use {new}", file=sys.stderr)
            setattr(namespace, self.dest, self.const if values is None and self.const is not None else values)

    dest = kwargs.pop("dest", new.lstrip("-").replace("-", "_"))
    p.add_argument(old, dest=dest, action=Warn, help=argparse.SUPPRESS, default=argparse.SUPPRESS, **kwargs)


def parser(prog, description):
    return Parser(prog=prog, description=description, formatter_class=Formatter)


def add_common(p, n=4096, filter_default="blue-d2", output=True, max_points=DEFAULT_MAX_POINTS, device=True):
    """The shared flags (module docstring). ``n=None``: no ``-n``/``--max-points``; ``output``:
    add a required ``-o``; ``filter_default=None``: no ``--filter``; ``device=False``: no ``--device``."""
    if n is not None:
        p.add_argument("-n", type=count, default=n, help="number of points")
        p.add_argument("--max-points", type=count, default=max_points, metavar="N",
                       help="refuse a larger -n (memory guard)")
    p.add_argument("--seed", type=seed, default=0, help="random seed (same seed, same output)")
    if filter_default is not None:
        p.add_argument("--filter", default=filter_default, help="shipped filter id or .npz file")
    if device:
        p.add_argument("--device", default="cpu", help="torch device: cpu or cuda[:k]")
    if output:
        p.add_argument("-o", "--output", required=True, help="output file")
    p.add_argument("--force", action="store_true", help="replace existing output files (never an input)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars or messages")
    p.add_argument("--traceback", action="store_true", help="show tracebacks instead of one-line errors")
    return p


#: What sets the size of each command's job, for the out-of-memory message.
JOB_SIZE = {"e2e-sample": "-n", "e2e-train": "-n, --batch", "e2e-analyze": "fewer or smaller point files",
            "e2e-halftone": "a smaller image", "e2e-mask": "WIDTH HEIGHT", "e2e-stipple": "-n, a smaller image",
            "e2e-place": "-n, --preview-size"}


@contextlib.contextmanager
def _libraries_quiet():
    """Keep the libraries' own warnings (numpy's floating-point RuntimeWarnings, trimesh's log)
    off stderr: a failure is the one error line, and a run that succeeds succeeded (the inputs that
    made them are refused or handled; ``--traceback`` shows them)."""
    root = logging.getLogger()
    silent = logging.NullHandler()  # a handler, so logging's last resort (stderr) stays unused
    root.addHandler(silent)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        root.removeHandler(silent)


def entry(fn):
    """Decorate ``main(argv)``: E2EErrors and OS errors become one line on stderr and exit 2, Ctrl-C
    one line and exit 130. ``E2E_TRACEBACK=1`` or ``--traceback`` shows the traceback instead."""

    @functools.wraps(fn)
    def main(argv=None):
        argv = sys.argv[1:] if argv is None else list(argv)
        debug = "--traceback" in argv or os.environ.get("E2E_TRACEBACK") == "1"
        module = getattr(fn, "__module__", "e2e")
        if module == "__main__":  # python -m e2e_apps.cli.NAME
            module = getattr(sys.modules["__main__"].__spec__, "name", "e2e")
        prog = "e2e-" + module.rsplit(".", 1)[-1]
        quiet = contextlib.nullcontext() if debug else _libraries_quiet()
        try:
            with quiet:
                fn(argv)
        except (E2EError, OSError, MemoryError) as exc:
            if debug:
                raise
            if isinstance(exc, MemoryError):
                exc = f"out of memory; lower the size of the job ({JOB_SIZE.get(prog, 'its inputs')})"
            elif isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT) and not exc.filename:
                exc = f"{exc.strerror} while writing the output; nothing was written"
            print(f"{prog}: error: {exc}", file=sys.stderr)
            raise SystemExit(2) from None
        except KeyboardInterrupt as exc:
            if debug:
                raise
            print(f"{prog}: {str(exc) or 'interrupted; no output was written'}", file=sys.stderr)
            raise SystemExit(130) from None
        return 0

    return main


def input_files(*values):
    """The values that name existing files (a ``--filter``, ``--mask``, ``--palette``, ``--blur`` …
    may be a name or a file): the inputs an output must never replace."""
    return [v for v in values if isinstance(v, (str, os.PathLike)) and str(v) and os.path.isfile(v)]


def device(name):
    """Validate a torch device string (``cpu``, ``cuda``, ``cuda:1``); torch is imported only for CUDA."""
    if name == "cpu":
        return name
    if name.startswith("cuda") and (name == "cuda" or (name[4:5] == ":" and name[5:].isdigit())):
        import torch

        if not torch.cuda.is_available():
            raise InputError(f"--device {name}: CUDA is not available on this machine; use --device cpu")
        return name
    raise InputError(f"--device must be cpu or cuda[:k], got {name!r}")


def check_shared(args):
    """Validate the shared flags present on ``args`` that argparse cannot: ``--device``, and ``-n``
    against ``--max-points`` and this machine's memory."""
    if hasattr(args, "device"):
        device(args.device)
    if hasattr(args, "max_points"):
        check_points(args.n, args.max_points)


def check_points(n, max_points, bytes_per_point=None, what="points"):
    """Refuse ``n`` above ``max_points`` (``--max-points``) or above what this machine's memory
    holds at ``bytes_per_point`` (default :data:`e2e_apps.core.memory.BYTES_PER_POINT`)."""
    from ..core.memory import check_memory

    if n > max_points:
        raise InputError(f"-n {n}: more {what} than the limit of {max_points} (--max-points); "
                         f"raise --max-points for a larger run")
    check_memory(n, bytes_per_point, what=f"-n {n}")
