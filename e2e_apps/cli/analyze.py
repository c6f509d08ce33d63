"""``e2e-analyze POINTS... -o report.png [--json metrics.json] [-q]``

Reads one or more point files (``.npy``, ``.txt``, ``.csv``); several files are realisations of one
pattern and must have equal shapes. Writes the plot sheet (pattern, 2D spectrum, radial mean with
anisotropy, PCF) and prints the metrics of :func:`e2e_apps.analysis.report` as JSON on stdout
(unless ``-q``); ``--json`` also writes them to a file. Outputs are written atomically, together or
not at all; an existing one is replaced only with ``--force``, and an input never is.
"""
import sys

from .common import add_common, count, entry, parser

#: The analysis's peak memory per point, bytes (measured, peak RSS of the numpy analysis: 10^6
#: points 2.1 GB, 10^5 2.0 GB: one periodogram's tables, held under the spectra's 2 GiB budget,
#: dominate until N is large), and the default --max-points.
BYTES_PER_POINT, ANALYZE_MAX_POINTS = 2500, 4_000_000


def build_parser():
    p = parser("e2e-analyze", "Spectra, PCF, spacing, discrepancy and integration error of point sets.")
    p.add_argument("points", nargs="+", metavar="POINTS",
                   help="point files (.npy, .txt, .csv) in [0,1)^D; several files = realisations")
    p.add_argument("-o", "--output", required=True, help="plot sheet (.png)")
    p.add_argument("--json", default=None, metavar="FILE", help="also write the metrics to this JSON file")
    p.add_argument("--title", default=None, help="title of the plot sheet")
    p.add_argument("--max-points", type=count, default=ANALYZE_MAX_POINTS, metavar="N",
                   help="refuse point files of more points (memory guard)")
    add_common(p, n=None, filter_default=None, output=False, device=False)
    return p


@entry
def main(argv):
    args = build_parser().parse_args(argv)
    from ..errors import InputError
    from ..io.outputs import Batch, check_output, same_file

    outputs = [(args.output, "-o", ".png")] + ([(args.json, "--json", ".json")] if args.json else [])
    for path, flag, ext in outputs:
        check_output(path, protect=args.points, force=args.force, extensions=(ext,), flag=flag)
    if args.json and same_file(args.json, args.output):
        raise InputError("-o and --json name the same file; choose two paths")

    import numpy as np

    from .. import analysis
    from ..io.points import read_points

    from ..core.memory import check_memory
    from ..io.points import count_points

    total = sum(count_points(p) for p in args.points)
    check_memory(total, BYTES_PER_POINT, what=f"{total} points")
    sets = [read_points(p, max_points=args.max_points) for p in args.points]
    shapes = {s.shape for s in sets}
    if len(shapes) != 1:
        listing = ", ".join(f"{p}: {s.shape}" for p, s in zip(args.points, sets))
        raise InputError(f"realisations must have equal shapes (N, D), got {listing}")
    points = np.stack(sets)
    metrics = analysis.report(points, seed=args.seed)
    metrics["files"] = [str(p) for p in args.points]
    with Batch() as batch:
        analysis.plot_sheet(points, batch.reserve(args.output, force=args.force), title=args.title, seed=args.seed)
        if args.json:
            analysis.write_json(metrics, batch.reserve(args.json, force=args.force))
    if not args.quiet:
        import json

        from ..analysis.measures import default_fmax

        full = default_fmax(points.shape[1], points.shape[2])
        if metrics["fmax"] < full:
            print(f"note: N = {points.shape[1]} is large: spectra computed up to f = {metrics['fmax']} "
                  f"(of {full}) to fit memory", file=sys.stderr)
        print(json.dumps(metrics, indent=2))
        print(f"wrote {args.output}" + (f" and {args.json}" if args.json else ""), file=sys.stderr)


if __name__ == "__main__":  # python -m e2e_apps.cli.analyze: run the imported copy so errors say e2e-analyze
    from e2e_apps.cli.analyze import main as _main

    raise SystemExit(_main())
