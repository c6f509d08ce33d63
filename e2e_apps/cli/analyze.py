"""``e2e-analyze POINTS... -o report.png [--json metrics.json] [-q]``

Reads one or more point files (``.npy``, ``.txt``, ``.csv``); several files are realisations of one
pattern and must have equal shapes. Writes the plot sheet (pattern, 2D spectrum, radial mean with
anisotropy, PCF) and prints the metrics of :func:`e2e_apps.analysis.report` as JSON on stdout
(unless ``-q``); ``--json`` also writes them to a file. Outputs are written atomically and may not
be one of the inputs.
"""
import json
import sys
from pathlib import Path

import numpy as np

from ..errors import InputError
from .common import entry, parser


def build_parser():
    p = parser("e2e-analyze", "Spectra, PCF, spacing, discrepancy and integration error of point sets.")
    p.add_argument("points", nargs="+", metavar="POINTS",
                   help="point files (.npy, .txt, .csv) in [0,1)^D; several files = realisations")
    p.add_argument("-o", "--output", required=True, help="plot sheet (.png)")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the metrics to this JSON file")
    p.add_argument("--title", default=None, help="title of the plot sheet")
    p.add_argument("--seed", type=int, default=0, help="seed of the random integrands (same seed, same output)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing")
    p.add_argument("--traceback", action="store_true", help="show tracebacks instead of one-line errors")
    return p


def _same_file(a, b):
    a, b = Path(a), Path(b)
    try:
        return a.resolve() == b.resolve() or (b.exists() and a.exists() and a.samefile(b))
    except OSError:
        return False


@entry
def main(argv):
    args = build_parser().parse_args(argv)
    from .. import analysis
    from ..io.points import read_points

    if Path(args.output).suffix.lower() != ".png":
        raise InputError(f"-o must name a .png file, got {args.output!r} (e.g. -o report.png)")
    if args.json is not None and Path(args.json).suffix.lower() != ".json":
        raise InputError(f"--json must name a .json file, got {args.json!r} (e.g. --json metrics.json)")
    for out in filter(None, (args.output, args.json)):
        if any(_same_file(out, src) for src in args.points):
            raise InputError(f"output {out!r} is one of the inputs; choose another path")
    sets = [read_points(p) for p in args.points]
    shapes = {s.shape for s in sets}
    if len(shapes) != 1:
        listing = ", ".join(f"{p}: {s.shape}" for p, s in zip(args.points, sets))
        raise InputError(f"realisations must have equal shapes (N, D), got {listing}")
    points = np.stack(sets)
    metrics = analysis.report(points, seed=args.seed)
    metrics["files"] = [str(p) for p in args.points]
    analysis.plot_sheet(points, args.output, title=args.title, seed=args.seed)
    if args.json:
        analysis.write_json(metrics, args.json)
    if not args.quiet:
        from ..core.losses import default_fmax

        full = default_fmax(points.shape[1], points.shape[2])
        if metrics["fmax"] < full:
            print(f"note: N = {points.shape[1]} is large: spectra computed up to f = {metrics['fmax']} "
                  f"(of {full}) to fit memory", file=sys.stderr)
        print(json.dumps(metrics, indent=2))
        print(f"wrote {args.output}" + (f" and {args.json}" if args.json else ""), file=sys.stderr)


if __name__ == "__main__":  # python -m e2e_apps.cli.analyze: run the imported copy so errors say e2e-analyze
    from e2e_apps.cli.analyze import main as _main

    raise SystemExit(_main())
