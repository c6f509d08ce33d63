"""``e2e-halftone``: halftone images (``e2e-mask``, which writes a dither mask, is :mod:`.mask`).

e2e-halftone IN... [-o OUT|DIR] [--levels K | --palette P] [--method ordered|nearest|KERNEL]
             [--mask NAME|FILE] [--mask-size N] [--seed S] [--serpentine/--no-serpentine]
             [--linear/--no-linear] [--icc/--no-icc] [--export-mask PATH] [--max-pixels N] [--force] [-q]
e2e-halftone --palette list | --method list

Inputs are image files or folders (a folder contributes its images, sorted, not recursing and
skipping earlier ``*_halftone.*`` outputs). Output naming and replacement:

- without ``-o``: ``IN_halftone.png`` beside each input (PNG whatever the input format: a halftone
  must be stored losslessly);
- ``-o FILE`` (one input only): that file; the extension picks the format (.png, .tif, .exr, .jpg);
- ``-o DIR`` (an existing folder, a path ending in ``/``, or whenever there are several inputs or a
  folder input): ``DIR/IN_halftone.png``; the folder is created if its parent exists.
- An input is never overwritten (refused even with ``--force``); an existing output is refused
  unless ``--force``; two inputs that would map to the same output are refused.
- All-or-nothing: every output goes to a temporary file first and is renamed into place only after
  every input succeeded; on any error nothing is written and the exit code is 2.

Methods: ``ordered`` (the dither mask; default), ``nearest`` (nearest palette colour, no dithering)
and the error-diffusion kernels of :mod:`e2e_apps.halftoning.diffusion` (``--method list``).
``--palette`` dithers to fixed colours (a built-in, ``--palette list``; a hex list
``'#000000,#ffffff,#ff0000'``; a ``.gpl``/``.hex``/``.act`` file) instead of ``--levels`` per channel.

PNG outputs are compact: a palette result is an indexed PNG (``PLTE`` in the palette's order, 1, 2,
4 or 8 bits); a 2-level grey halftone is a 1-bit PNG, 4 or 16 grey levels 2- or 4-bit, and a colour
result with at most 256 colours indexed. TIFF and EXR store the codes as before.

Colour handling (``--linear``, the default): 8/16-bit inputs are taken as sRGB, EXR/float inputs as
linear light (see :mod:`e2e_apps.io.colour`), and an embedded ICC profile (Display P3, Adobe RGB, …)
is honoured: the colour is converted to linear sRGB (``--no-icc`` ignores profiles; an unreadable one
is an error). The dither preserves linear light; the output holds K codes uniformly spaced in sRGB
or the palette's colours (tagged sRGB), or their linear values in an EXR. A 16-bit input keeps its
precision until quantisation. ``--no-linear``: the stored numbers are dithered as if they were
linear intensities and written as is (no profile is applied).
"""
import argparse
import os
import sys
import time

from ..errors import InputError
from ..io.images import DEFAULT_MAX_PIXELS, READ_EXTENSIONS, WRITE_FORMATS
from .common import add_common, check_shared, count, deprecated, entry, input_files, number, parser, pixels
from ..names import DEFAULT_MASK, DEFAULT_MASK_SIZE, DIFFUSION_KERNELS, MASK_EXPORTS, MASKS, PALETTES
from .mask import map_name

SUFFIX = "_halftone"
KERNELS = tuple(DIFFUSION_KERNELS)
METHODS = ("ordered", "nearest") + KERNELS

_int = number(int, "an integer")


def _build_halftone_parser():
    p = parser("e2e-halftone", "Halftone images with a blue-noise dither mask (or Bayer, white noise, "
                               "void-and-cluster, a mask file, or error diffusion), to levels or a palette.")
    p.add_argument("inputs", nargs="*", metavar="IN", help="image files or folders of images")
    p.add_argument("-o", "--output", default=None,
                   help="output file (one input) or folder; default IN_halftone.png beside each input")
    p.add_argument("--levels", type=_int, default=None, metavar="K", help="output levels per channel (default 2)")
    p.add_argument("--palette", default=None, metavar="P",
                   help="dither to fixed colours: a built-in (--palette list), '#000000,#ffffff,...' or a "
                        ".gpl/.hex/.act file")
    p.add_argument("--mask", default=None, metavar="NAME|FILE",
                   help=f"dither mask: {'|'.join(MASKS)}|bayerN|a mask file (.png/.exr/.npy); "
                        f"default {DEFAULT_MASK}")
    p.add_argument("--method", default="ordered", metavar="NAME",
                   help="ordered (the mask), nearest (palette colour, no dither) or an error-diffusion kernel: "
                        f"{', '.join(KERNELS)} (--method list)")
    p.add_argument("--serpentine", action=argparse.BooleanOptionalAction, default=True,
                   help="error diffusion: alternate the scan direction per row")
    p.add_argument("--linear", action=argparse.BooleanOptionalAction, default=True,
                   help="decode sRGB and dither in linear light (--no-linear: take values as linear)")
    p.add_argument("--icc", action=argparse.BooleanOptionalAction, default=True,
                   help="honour embedded ICC profiles (--no-icc: take the values as sRGB)")
    p.add_argument("--mask-size", type=count, default=None, metavar="N",
                   help=f"tile size of a generated mask (default {DEFAULT_MASK_SIZE})")
    deprecated(p, "--size", "--mask-size", type=count)
    p.add_argument("--export-mask", default=None, metavar="PATH",
                   help="also write the mask used: .png (16-bit), .tif, .exr, .npy or .xml (ImageMagick)")
    p.add_argument("--max-pixels", type=pixels, default=DEFAULT_MAX_PIXELS, metavar="N",
                   help="refuse larger images (decompression-bomb guard); 0 = no limit")
    add_common(p, n=None, filter_default=None, output=False, device=False)
    return p


def _expand_inputs(paths):
    """-> (list of files, whether a folder was given)."""
    files, folder_given = [], False
    for raw in paths:
        if os.path.isdir(raw):
            folder_given = True
            found = sorted(
                os.path.join(raw, n) for n in os.listdir(raw)
                if os.path.splitext(n)[1].lower() in READ_EXTENSIONS and not n.startswith(".")
                and not os.path.splitext(n)[0].endswith(SUFFIX) and os.path.isfile(os.path.join(raw, n)))
            if not found:
                raise InputError(f"{raw}: folder has no images ({', '.join(READ_EXTENSIONS[:6])}, …)")
            files.extend(found)
        else:
            files.append(raw)
    unique, seen = [], set()
    for f in files:
        key = os.path.realpath(f)
        if key not in seen:
            seen.add(key)
            unique.append(f)
    return unique, folder_given


def _outputs(inputs, output, folder_given):
    """Map inputs to output paths (see the module docstring)."""
    def name(src):
        return os.path.splitext(os.path.basename(src))[0] + SUFFIX + ".png"

    if output is None:
        return [os.path.join(os.path.dirname(src), name(src)) for src in inputs]
    as_dir = os.path.isdir(output) or output.endswith(("/", os.sep)) or len(inputs) > 1 or folder_given
    if not as_dir:
        return [output]
    folder = output.rstrip("/" + os.sep) or output
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise InputError(f"-o {output}: several inputs need an output folder, but this is a file")
    if not os.path.isdir(folder) and not output.endswith(("/", os.sep)) and \
            os.path.splitext(folder)[1].lower() in WRITE_FORMATS:
        raise InputError(f"-o {output}: {len(inputs)} inputs need an output folder, and this names a file; "
                         f"give a folder (e.g. -o halftones/)")
    return [os.path.join(folder, name(src)) for src in inputs]


def _mask_for(args):
    from ..halftoning.masks import load_mask

    name = args.mask or DEFAULT_MASK
    try:
        m = load_mask(name, size=args.mask_size, seed=args.seed)
    except NotImplementedError as exc:
        raise InputError(f"--mask {name}: the learned mask is not available in this build ({exc}); "
                         f"use --mask void-and-cluster") from None
    return name, m


def _bits_for(out_path, levels, info):
    ext = os.path.splitext(out_path)[1].lower()
    if ext == ".exr":
        return "half" if levels <= 2048 else "float"
    if ext in (".jpg", ".jpeg"):
        return 8
    return 16 if levels > 256 or (info.alpha is not None and info.bits > 8) else 8


def _process(src, args, mask, palette):
    """-> (codes float32 or None, palette indices (H, W) or None, info, notes). Indices (and no
    codes) for a palette result without alpha; codes otherwise."""
    import numpy as np

    from ..halftoning.dither import halftone, palette_indices
    from ..io.colour import linear_to_srgb, to_linear
    from ..io.images import read_image

    img, info = read_image(src, linear=False, max_pixels=args.max_pixels, icc=args.icc and args.linear)
    alpha = img[..., -1] if info.alpha is not None else None
    colour = img[..., :-1] if alpha is not None else img
    notes = list(info.notes)
    if args.linear and info.transfer != "srgb":
        lin = to_linear(colour, info.transfer, info.icc)
        over = float(((lin > 1) | (lin < 0)).mean())
        if over > 0:
            notes.append(f"{100 * over:.2f}% of samples outside [0, 1] clipped")
        colour = linear_to_srgb(np.clip(lin, 0, 1))
    method = args.method
    if palette is not None and alpha is None:
        ind, _ = palette_indices(colour, palette, method, mask=mask, linear=args.linear, serpentine=args.serpentine)
        return None, ind, info, notes
    if alpha is not None:
        colour = colour if colour.ndim == 3 else colour[..., None]
        work = np.concatenate([colour, alpha[..., None]], axis=-1)
    else:
        work = colour
    if palette is not None:
        notes.append("alpha kept: written as RGBA, not indexed")
    codes = halftone(work, mask=mask if method == "ordered" else None,
                     levels=None if palette is not None else args.levels,
                     linear=args.linear, palette=palette, method=method, serpentine=args.serpentine)
    return codes, None, info, notes


def _listing(args):
    """``--palette list`` / ``--method list``: the text to print, or None."""
    lines = []
    if args.palette == "list":
        lines += [f"{name:12s} {len(cols):3d} colours  {desc}" for name, (desc, cols) in PALETTES.items()]
    if args.method == "list":
        lines += ["ordered              the dither mask (--mask); to --levels or a --palette",
                  "nearest              nearest palette colour in OKLab, no dithering (--palette only)"]
        lines += [f"{k:20s} error diffusion" for k in KERNELS]
    return "\n".join(lines) if lines else None


def _halftone_cli(argv):
    """e2e-halftone: see the module docstring (``e2e-halftone --help``)."""
    args = _build_halftone_parser().parse_args(argv)
    say = (lambda *a: None) if args.quiet else (lambda msg: print(msg, file=sys.stdout))
    text = _listing(args)
    if text is not None:
        if args.inputs:
            raise InputError("--palette list / --method list print the choices; give no inputs with them")
        print(text)
        return
    if args.method not in METHODS:
        raise InputError(f"--method {args.method}: unknown; use ordered, nearest or one of {', '.join(KERNELS)} "
                         f"(--method list)")
    if args.levels is not None and args.palette is not None:
        raise InputError("--levels and --palette exclude each other: a palette fixes the output colours")
    if args.method == "nearest" and args.palette is None:
        raise InputError("--method nearest needs --palette (e.g. --palette pico8)")
    args.levels = 2 if args.levels is None else args.levels
    if args.levels < 2 or args.levels > 65536:
        raise InputError(f"--levels must be in 2..65536, got {args.levels} (e.g. --levels 2)")
    from ..halftoning.levels import parse_size
    from ..io.images import check_output_path, read_header

    if args.mask_size is not None:
        parse_size(args.mask_size, "--mask-size", "--mask-size 128")
    check_shared(args)
    if args.method != "ordered":
        for flag, value in (("--mask", args.mask), ("--mask-size", args.mask_size),
                            ("--export-mask", args.export_mask)):
            if value is not None:
                raise InputError(f"{flag} applies to --method ordered, not {args.method}")
    palette = None
    if args.palette is not None:
        from ..halftoning.palettes import load_palette

        palette = load_palette(args.palette)
    if not args.inputs and args.export_mask is None:
        raise InputError("give at least one input image (or only --export-mask PATH)")
    if args.export_mask is not None and os.path.splitext(args.export_mask)[1].lower() not in MASK_EXPORTS:
        raise InputError(f"--export-mask {args.export_mask}: use one of {', '.join(MASK_EXPORTS)}")

    inputs, folder_given = _expand_inputs(args.inputs)
    if args.output is not None and not args.inputs:
        raise InputError("-o needs input images")
    outputs = _outputs(inputs, args.output, folder_given) if inputs else []
    # cheap checks first: every header (bombs, non-images) and every output path
    for src in inputs:
        read_header(src, max_pixels=args.max_pixels, icc=args.icc and args.linear)
    protect = list(inputs) + input_files(args.mask, args.palette)
    if args.export_mask is not None:
        if any(os.path.realpath(args.export_mask) == os.path.realpath(o) for o in outputs):
            raise InputError(f"--export-mask {args.export_mask} is also an image output")
        check_output_path(args.export_mask, protect=protect, overwrite=args.force,
                          extensions=(os.path.splitext(args.export_mask)[1].lower(),))
    seen = {}
    for src, dst in zip(inputs, outputs):
        key = os.path.realpath(dst)
        if key in seen:
            raise InputError(f"{src} and {seen[key]} would both be written to {dst}; use -o DIR with distinct names")
        seen[key] = src
        if os.path.splitext(dst)[1].lower() not in WRITE_FORMATS:
            raise InputError(f"-o {dst}: use one of {', '.join(sorted(WRITE_FORMATS))}")
        if palette is None and args.levels > 256 and os.path.splitext(dst)[1].lower() in (".jpg", ".jpeg"):
            raise InputError(f"-o {dst}: JPEG holds 8 bits, too few for --levels {args.levels}; "
                             f"write .png or .tif (16 bits) or .exr")
        check_output_path(dst, protect=protect, overwrite=args.force)
    mask_name, mask, mask_time = None, None, 0.0
    if args.method == "ordered":
        t0 = time.perf_counter()
        mask_name, mask = _mask_for(args)
        mask_time = time.perf_counter() - t0
    report = []
    _write_all(args, inputs, outputs, protect, mask_name, mask, palette, report)
    for src, dst, info, notes, dt in report:
        what = args.method if args.method != "ordered" else f"mask {mask_name} {mask.shape[1]}x{mask.shape[0]}"
        target = f"palette {palette.name} ({len(palette)} colours)" if palette is not None else f"{args.levels} levels"
        extra = f"; {'; '.join(notes)}" if notes else ""
        say(f"{src} -> {dst} ({info.width}x{info.height}, {target}, {what}, "
            f"{'linear light' if args.linear else 'values as linear'}, {dt:.2f}s{extra})")
    if args.export_mask is not None:
        say(f"mask {mask_name} {mask.shape[1]}x{mask.shape[0]} -> {args.export_mask} "
            f"(made in {mask_time:.2f}s)")


def _write_all(args, inputs, outputs, protect, mask_name, mask, palette, report):
    """Halftone every input into a temporary file; rename them all only when all succeeded."""
    from ..halftoning.export import export_mask
    from ..io.colour import srgb_to_linear
    from ..io.images import BatchWriter

    colorspace = "sRGB" if args.linear else None
    with BatchWriter() as bw:
        for src, dst in zip(inputs, outputs):
            t0 = time.perf_counter()
            codes, ind, info, notes = _process(src, args, mask, palette)
            ext = os.path.splitext(dst)[1].lower()
            if ind is not None and ext == ".png":
                bw.add_indexed(dst, ind, palette.colours, protect=protect, overwrite=args.force,
                               colorspace=colorspace)
                report.append((src, dst, info, notes, time.perf_counter() - t0))
                continue
            if ind is not None:
                codes = palette.colours[ind].astype("float32") / 255
            levels = 256 if palette is not None else args.levels
            bits = _bits_for(dst, levels, info)
            if args.linear and bits in ("half", "float"):  # float files hold linear light
                arr = codes.copy()
                if arr.ndim == 2:
                    arr = srgb_to_linear(arr)
                else:
                    ncol = arr.shape[-1] - 1 if info.alpha is not None else arr.shape[-1]
                    arr[..., :ncol] = srgb_to_linear(arr[..., :ncol])
                bw.add(dst, arr, bits, linear=True, protect=protect, overwrite=args.force)
            else:
                bw.add(dst, codes, bits, protect=protect, overwrite=args.force, colorspace=colorspace, compact=True)
            report.append((src, dst, info, notes, time.perf_counter() - t0))
        if args.export_mask is not None:
            export_mask(mask, args.export_mask, protect=protect + list(outputs), overwrite=args.force, batch=bw,
                        name=map_name(mask_name, mask.shape))


# ``entry`` names the program in error messages after the function's module; pin it (``python -m``
# would say ``__main__``).
_halftone_cli.__module__ = "e2e_apps.cli.halftone"
main = entry(_halftone_cli)


if __name__ == "__main__":  # python -m e2e_apps.cli.halftone ...
    main()
