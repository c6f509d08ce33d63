"""``e2e-sample``: draw points with a learned filter and write them (.npy, .txt, .csv)."""
from .common import add_common, check_shared, entry, input_files, parser

FORMATS = (".npy", ".txt", ".csv")


@entry
def main(argv):
    p = parser("e2e-sample", "Draw N points in [0,1)^D with a learned filter.")
    add_common(p)
    args = p.parse_args(argv)
    check_shared(args)
    from ..io.outputs import check_output

    check_output(args.output, force=args.force, extensions=FORMATS,
                 protect=input_files(args.filter))
    from ..core.sampling import sample
    from ..io.points import write_points

    points = sample(args.n, filter=args.filter, seed=args.seed, device=args.device)
    write_points(args.output, points, overwrite=args.force)
    if not args.quiet:
        print(f"wrote {len(points)} points ({points.shape[1]}D, filter {args.filter}) to {args.output}")


if __name__ == "__main__":
    main()
