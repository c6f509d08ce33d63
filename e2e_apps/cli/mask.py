"""``e2e-mask``: write a tileable dither mask.

e2e-mask WIDTH [HEIGHT] -o mask.png|.tif|.exr|.npy|.xml [--mask NAME] [--seed S] [--sigma S]
         [--blur gaussian:S|binomial:K|box:K|FILE.npy] [--name NAME] [--force] [-q]
e2e-mask WIDTH [HEIGHT] --frames T [--temporal ema:A|box:K|gaussian:S|none] [--values scalar]
         [--blur SPEC] -o stack.npy|atlas.png|atlas.exr|FOLDER/ [--seed S] [--force] [-q]
"""
import os
import sys
import time

from ..errors import InputError
from ..names import DEFAULT_MASK, MASK_EXPORTS, MASK_TEMPORAL, MASK_VALUES, MASKS, mask_name
from .common import add_common, check_shared, count, deprecated, entry, input_files, number, parser, positive

_int = number(int, "an integer")
#: Peak bytes per mask pixel of making and writing a mask (measured: Bayer and white to PNG/EXR
#: 23-30, void-and-cluster 40); .xml maps are text with every entry, so they are capped in size.
BYTES_PER_PIXEL, MAX_XML_PIXELS = 48, 1 << 20


def map_name(mask_name, shape):
    """The ImageMagick map name of a mask, e.g. ``vac64x64``."""
    short = {"learned": "bn", "void-and-cluster": "vac", "white": "white"}.get(mask_name or "", None)
    if short is None:
        if mask_name and mask_name.lower().startswith("bayer"):
            short = "bayer"
        else:
            short = "mask"
    return f"{short}{shape[1]}x{shape[0]}"


def _build_mask_parser():
    p = parser("e2e-mask", "Write a tileable dither mask (exact uniform levels) as a 16-bit PNG/TIFF, "
                           "EXR, .npy or ImageMagick threshold map (.xml).")
    p.add_argument("width", type=_int, metavar="WIDTH", help="mask width in pixels")
    p.add_argument("height", type=_int, nargs="?", default=None, metavar="HEIGHT",
                   help="mask height (default: WIDTH)")
    p.add_argument("-o", "--output", required=True, help="mask.png|.tif|.exr|.npy|.xml")
    p.add_argument("--mask", default=DEFAULT_MASK, metavar="NAME",
                   help=f"which mask: {'|'.join(MASKS)}|bayerN (N a power of two)")
    deprecated(p, "--method", "--mask")
    p.add_argument("--sigma", type=positive, default=None, help="void-and-cluster Gaussian std, px (default 1.5)")
    p.add_argument("--blur", default=None, metavar="SPEC",
                   help="make the void-and-cluster mask matched to this blur (the eye at a viewing distance, "
                        "a printer's dot spread): gaussian:S (px), binomial:K, box:K (K odd) or a kernel FILE.npy")
    p.add_argument("--name", default=None, help="ImageMagick map name for .xml (default e.g. vac64x64)")
    p.add_argument("--frames", type=count, default=None, metavar="T",
                   help="a spatiotemporal mask of T slices (tileable in x, y and t), made for --blur "
                        "(default gaussian:1.3435) times --temporal; -o .npy (T, H, W), a vertical atlas "
                        ".png/.exr, or FOLDER/ of 16-bit PNG slices NAME_000.png ...")
    p.add_argument("--temporal", default=None, metavar="SPEC",
                   help=f"with --frames: the temporal filter, {'|'.join(MASK_TEMPORAL)} (default ema:0.1; "
                        f"K and S in frames; none: independent 2-D masks)")
    p.add_argument("--values", default=None, metavar="KIND",
                   help=f"with --frames: the value kind, {'|'.join(MASK_VALUES)}")
    add_common(p, n=None, filter_default=None, output=False, device=False)
    return p


def _mask_cli(argv):
    args = _build_mask_parser().parse_args(argv)
    from ..halftoning.export import export_mask
    from ..halftoning.levels import parse_size
    from ..halftoning.masks import load_mask
    from ..io.images import check_output_path

    say = (lambda *a: None) if args.quiet else (lambda msg: print(msg, file=sys.stdout))
    hw = parse_size((args.width if args.height is None else args.height, args.width), "WIDTH HEIGHT",
                    "e2e-mask 256 -o mask.png")
    check_shared(args)
    if args.frames is not None:
        return _stack_cli(args, hw, say)
    if args.temporal is not None or args.values is not None:
        raise InputError("--temporal and --values apply to spatiotemporal masks only; add --frames T "
                         "(e.g. e2e-mask 128 --frames 64 --temporal ema:0.1 -o stbn.npy)")
    method, _ = mask_name(args.mask)
    if method is None:
        raise InputError(f"--mask must be one of {', '.join(MASKS)} or bayerN, got {args.mask!r}")
    if args.sigma is not None and method != "void-and-cluster":
        raise InputError("--sigma applies to --mask void-and-cluster only")
    if args.blur is not None and method != "void-and-cluster":
        raise InputError("--blur applies to --mask void-and-cluster only")
    if args.blur is not None and args.sigma is not None:
        raise InputError("give --sigma or --blur, not both (--blur chooses the kernel for that blur)")
    inputs = []
    if args.blur is not None:
        from ..halftoning.blur import parse_blur

        parse_blur(args.blur)  # a bad spec fails before any work
        inputs = input_files(args.blur)
    if args.name is not None and not args.output.lower().endswith(".xml"):
        raise InputError("--name applies to .xml (ImageMagick) outputs only")
    ext = os.path.splitext(args.output)[1].lower()
    if ext not in MASK_EXPORTS:
        raise InputError(f"-o {args.output}: use one of {', '.join(MASK_EXPORTS)}")
    check_output_path(args.output, protect=inputs, overwrite=args.force, extensions=(ext,))
    if ext == ".xml" and hw[0] * hw[1] > MAX_XML_PIXELS:
        raise InputError(f"-o {args.output}: an ImageMagick map (.xml) holds at most {MAX_XML_PIXELS} entries "
                         f"(1024x1024), got {hw[1]}x{hw[0]}; write .png, .exr or .npy for larger masks")
    from ..core.memory import check_memory

    check_memory(hw[0] * hw[1], BYTES_PER_PIXEL, what=f"a {hw[1]}x{hw[0]} mask")
    t0 = time.perf_counter()
    if method == "void-and-cluster":
        params = {"blur": args.blur} if args.blur is not None else (
            {"sigma": args.sigma} if args.sigma is not None else {})
        mask = load_mask("void-and-cluster", size=hw, seed=args.seed, **params)
    else:
        try:
            mask = load_mask(args.mask, size=hw, seed=args.seed)
        except NotImplementedError as exc:
            raise InputError(f"--mask {method}: the learned mask is not available in this build ({exc}); "
                             f"use --mask void-and-cluster") from None
    dt = time.perf_counter() - t0
    export_mask(mask, args.output, name=args.name or map_name(method, hw), protect=inputs, overwrite=args.force)
    say(f"{args.mask.strip().lower()} mask {hw[1]}x{hw[0]} -> {args.output} ({dt:.2f}s)")


def _stack_cli(args, hw, say):
    """``--frames T``: a spatiotemporal mask (:func:`e2e_apps.halftoning.spacetime.spacetime_mask`)."""
    from ..core.memory import check_memory
    from ..halftoning.export import export_stack, stack_outputs
    from ..halftoning.spacetime import VALUE_KINDS, parse_temporal, spacetime_mask

    if mask_name(args.mask)[0] != "void-and-cluster" or args.sigma is not None or args.name is not None:
        raise InputError("--frames makes its own kind of mask: --mask, --sigma and --name do not apply")
    temporal = "ema:0.1" if args.temporal is None else args.temporal
    parse_temporal(temporal)
    values = "scalar" if args.values is None else args.values.strip().lower()
    if values not in VALUE_KINDS:
        raise InputError(f"--values must be one of {', '.join(VALUE_KINDS)}, got {args.values!r}")
    if values != "scalar" and args.frames > 1 and parse_temporal(temporal)[0] != "none":
        raise InputError(f"--values {values} masks are made frame by frame so far: add --temporal none "
                         f"(independent frames) or give --frames 1")
    blur = "gaussian:1.3435" if args.blur is None else args.blur
    from ..halftoning.blur import parse_blur

    parse_blur(blur)
    inputs = input_files(blur)
    outputs = stack_outputs(args.output, args.frames)
    from ..halftoning.export import STACK_EXPORTS
    from ..io.images import check_output_path

    for p in outputs:
        check_output_path(p, protect=inputs, overwrite=args.force, extensions=STACK_EXPORTS)
    check_memory(hw[0] * hw[1] * args.frames, BYTES_PER_PIXEL, what=f"a {hw[1]}x{hw[0]}x{args.frames} mask")
    t0 = time.perf_counter()
    if values == "scalar":
        stack = spacetime_mask(hw, args.frames, blur=blur, temporal=temporal, seed=args.seed, progress=not args.quiet)
    else:
        from ..halftoning.vectors import vector_stack

        stack = vector_stack(hw, args.frames, values, blur=blur, temporal=temporal, seed=args.seed,
                             progress=not args.quiet)
    dt = time.perf_counter() - t0
    export_stack(stack, args.output, protect=inputs, overwrite=args.force)
    where = args.output if len(outputs) == 1 else f"{len(outputs)} slices in {os.path.dirname(outputs[0])}"
    say(f"space-time mask {hw[1]}x{hw[0]}x{args.frames} ({blur} x {temporal}) -> {where} ({dt:.2f}s)")


_mask_cli.__module__ = "e2e_apps.cli.mask"
main = entry(_mask_cli)


if __name__ == "__main__":  # python -m e2e_apps.cli.mask ...
    main()
