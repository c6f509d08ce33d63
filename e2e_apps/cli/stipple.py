"""``e2e-stipple``: stipple an image with blue-noise dots whose density follows its tone.

e2e-stipple IN [-o OUT] [-n N] [--gamma G] [--density MAP] [--invert] [--dot-size tone|D]
            [--refine STEPS] [--linear/--no-linear] [--points PTS] [--order none|tsp] [--preview [PNG]]
            [--render-scale S]
            [--seed S] [--filter F] [--device D] [--max-pixels N] [--force] [-q]

- The output type follows the extension of ``-o`` (default ``IN_stipple.svg`` beside the input):
  ``.svg`` (one ``<circle>`` per dot) and ``.pdf`` are vector graphics with one unit per input
  pixel; ``.png``, ``.tif``, ``.jpg`` and ``.exr`` are renders of anti-aliased discs,
  ``--render-scale`` times the input's size.
- ``--points PTS`` (``.npy``, ``.txt`` or ``.csv``) also saves the dot centres ``(n, 2)`` in input
  pixels (x = column, y = row), in pen order. ``--preview PNG`` also writes a preview there (bare
  ``--preview``: ``OUT_preview.png``): the
  dots at the input's size, with the pen path in red after ``--order tsp``.
- ``--refine STEPS`` (default 20): after the filter, gradient steps on the blurred error between
  the dots and the image (:func:`e2e_apps.stippling.refine_dots`); they line dots up along edges
  and even out flat tones. ``--refine 0`` keeps the filter's dots (fastest, softer edges).
- ``--order tsp`` sorts the dots along a short pen path (greedy nearest neighbour, then 2-opt).
- ``--dot-size tone`` (default) makes each dot's disc cover its share of the image's darkness;
  ``--dot-size D`` gives every dot the diameter ``D`` input pixels.
- Colour (``--linear``, the default): 8/16-bit inputs are decoded from sRGB, EXR is linear; dots
  follow the darkness ``1 - L`` of the linear luminance (alpha = paper). Raster outputs are written
  in sRGB. ``--no-linear`` takes the stored values as linear and writes render values as they are.
- ``--density MAP``: the density follows the map's luminance (stored values, bright = many dots)
  instead of the image's darkness; the dot sizes still follow the image, and dots that land where
  the image is paper white (zero size) are dropped. ``--invert``: white dots on black; the density
  and dot sizes follow brightness (a density map is used as given).
- An input is never overwritten; an existing output only with ``--force``. All outputs are
  written to temporary files and renamed into place together, only once everything succeeded.
"""
import argparse
import os
import sys
import time

import numpy as np

from ..errors import InputError
from ..io.images import (DEFAULT_MAX_PIXELS, WRITE_FORMATS, BatchWriter, check_output_path, read_header,
                         read_image)
from ..io.points import FORMATS as POINT_FORMATS
from ..io.points import write_points
from ..io.vector import VECTOR_FORMATS, pdf_bytes, svg_bytes
from .common import add_common, check_shared, deprecated, entry, input_files, number, parser, pixels

SUFFIX = "_stipple"
AUTO_PREVIEW = "\0auto"  # a bare --preview (the old flag): OUT_preview.png
REFINE_STEPS = 20  # the default of e2e_apps.stippling.stipple (not imported here: --help stays light)
OUTPUTS = VECTOR_FORMATS + tuple(WRITE_FORMATS)


def _dot_size(text):
    if text == "tone":
        return text
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected 'tone' or a diameter > 0 in pixels, got {text!r}")
    return v


def _build_parser():
    p = parser("e2e-stipple", "Stipple an image: blue-noise dots (learned filter, adaptive density) that follow "
                              "its tone; SVG, PDF or a raster render.")
    p.add_argument("input", metavar="IN", help="image file (PNG, JPEG, TIFF, EXR, ...)")
    p.add_argument("-o", "--output", default=None,
                   help=f"output file: {', '.join(OUTPUTS)} (default IN{SUFFIX}.svg beside the input)")
    p.add_argument("--gamma", type=number(float, "a number"), default=1.0,
                   help="density = tone^gamma (> 0; above 1 gathers dots in the dark parts)")
    p.add_argument("--density", default=None, metavar="MAP",
                   help="a density map instead of the image's tone (bright = many dots), same size as IN")
    deprecated(p, "--importance", "--density")
    p.add_argument("--invert", action="store_true",
                   help="white dots on black: density and dot size follow brightness (not --density)")
    p.add_argument("--dot-size", type=_dot_size, default="tone", metavar="tone|D",
                   help="'tone': tone-matched dot sizes; D: every dot has diameter D input pixels")
    p.add_argument("--refine", type=number(int, "an integer in 0..1000", minimum=0, maximum=1000),
                   default=REFINE_STEPS, metavar="STEPS",
                   help="steps of the edge-sharpening refinement after the filter (0: the filter's dots)")
    p.add_argument("--linear", action=argparse.BooleanOptionalAction, default=True,
                   help="decode sRGB and stipple in linear light (--no-linear: take values as linear)")
    p.add_argument("--points", default=None, metavar="PTS",
                   help=f"also save the dot centres (n, 2) in pixels: {', '.join(POINT_FORMATS)}")
    p.add_argument("--order", choices=("none", "tsp"), default="none",
                   help="tsp: order the dots along a short pen path (for plotters)")
    p.add_argument("--preview", nargs="?", const=AUTO_PREVIEW, default=None, metavar="PNG",
                   help="also write a preview there (the dots and the pen path; bare --preview: OUT_preview.png)")
    p.add_argument("--render-scale", type=number(float, "a number"), default=2.0, metavar="S",
                   help="raster outputs: output pixels per input pixel")
    deprecated(p, "--scale", "--render-scale", type=number(float, "a number"))
    p.add_argument("--max-pixels", type=pixels, default=DEFAULT_MAX_PIXELS, metavar="N",
                   help="refuse larger images and renders (decompression-bomb guard); 0 = no limit")
    add_common(p, n=20000, output=False)
    return p


def _check_args(args):
    if not (np.isfinite(args.gamma) and args.gamma > 0):
        raise InputError(f"--gamma must be a number > 0, got {args.gamma:g} (e.g. --gamma 1.0)")
    if not (np.isfinite(args.render_scale) and args.render_scale > 0):
        raise InputError(f"--render-scale must be a number > 0, got {args.render_scale:g} (e.g. --render-scale 2)")
    check_shared(args)


def _plan_outputs(args):
    """Validate every output path before any work; returns (output, points, preview)."""
    src = args.input
    out = args.output or os.path.splitext(src)[0] + SUFFIX + ".svg"
    protect = [src] + input_files(args.density, args.filter)
    check_output_path(out, protect=protect, overwrite=args.force, extensions=OUTPUTS)
    planned = [out]
    if args.points is not None:
        check_output_path(args.points, protect=protect, overwrite=args.force, extensions=POINT_FORMATS,
                          flag="--points")
        planned.append(args.points)
    preview = args.preview
    if preview == AUTO_PREVIEW:
        preview = os.path.splitext(out)[0] + "_preview.png"
        print(f"e2e-stipple: --preview without a path is deprecated and will need one in the next release; "
              f"use --preview {preview}", file=sys.stderr)
    if preview is not None:
        check_output_path(preview, protect=protect, overwrite=args.force, flag="--preview")
        planned.append(preview)
    real = [os.path.realpath(p) for p in planned]
    if len(set(real)) < len(real):
        raise InputError(f"outputs {', '.join(planned)} name the same file twice; choose distinct paths")
    return out, args.points, preview


def _density(path, shape, max_pixels):
    """The density map's luminance (stored values, alpha multiplied in), ``(H, W)``."""
    from ..stippling import darkness

    img, info = read_image(path, linear=False, max_pixels=max_pixels)
    imp = darkness(img, invert=True)
    if imp.shape != shape:
        raise InputError(f"--density {path}: the map is {info.width}x{info.height} but the image is "
                         f"{shape[1]}x{shape[0]}; give a map of the same size")
    return imp


def _preview(points, radii, shape, ordered, invert):
    """RGB preview ``(H, W, 3)`` in linear light: the dots over the pen path (red)."""
    from ..stippling import render_dots

    render = render_dots(points, radii, shape, invert=invert)
    rgb = np.repeat(render[..., None], 3, axis=-1)
    if ordered and len(points) > 1:
        from skimage.draw import line_aa

        h, w = shape
        ink = np.zeros(shape, dtype=np.float32)
        q = np.clip(np.rint(points), 0, [w - 1, h - 1]).astype(np.int64)
        for (x0, y0), (x1, y1) in zip(q[:-1], q[1:]):
            rr, cc, val = line_aa(y0, x0, y1, x1)
            np.maximum.at(ink, (rr, cc), val.astype(np.float32))
        red = np.array([0.8, 0.05, 0.05], dtype=np.float32)
        rgb = rgb * (1 - ink[..., None] * (1 - red))  # ink multiplies: black dots stay black
    return rgb


def _cli(argv):
    """e2e-stipple: see the module docstring (``e2e-stipple --help``)."""
    args = _build_parser().parse_args(argv)
    say = (lambda *a: None) if args.quiet else (lambda msg: print(msg, file=sys.stdout))
    _check_args(args)
    if os.path.isdir(args.input):
        raise InputError(f"{args.input}: is a folder; give one image file")
    out, points_path, preview_path = _plan_outputs(args)
    header = read_header(args.input, max_pixels=args.max_pixels)
    if args.density is not None:
        read_header(args.density, max_pixels=args.max_pixels)
    ext = os.path.splitext(out)[1].lower()
    if ext not in VECTOR_FORMATS:
        rh, rw = int(round(header.height * args.render_scale)), int(round(header.width * args.render_scale))
        if min(rh, rw) < 1 or (args.max_pixels and rh * rw > args.max_pixels):
            raise InputError(f"--render-scale {args.render_scale:g}: the render would be {rw}x{rh} pixels; "
                             f"keep it between 1 pixel and the pixel limit ({args.max_pixels}, --max-pixels)")

    from ..core.files import load_filter
    from ..stippling import order_path, path_length, render_dots, stipple

    filt = load_filter(args.filter)
    protect = [args.input] + input_files(args.density, args.filter)
    t0 = time.perf_counter()
    img, info = read_image(args.input, linear=args.linear, max_pixels=args.max_pixels)
    shape = img.shape[:2]
    density = None if args.density is None else _density(args.density, shape, args.max_pixels)
    pts, radii = stipple(img, n=args.n, gamma=args.gamma, seed=args.seed, density=density,
                         invert=args.invert, dot_size=args.dot_size, filter=filt, device=args.device,
                         quiet=args.quiet, refine=args.refine)
    if args.order == "tsp":
        order = order_path(pts, quiet=args.quiet)
        pts, radii = pts[order], radii[order]

    with BatchWriter() as bw:
        if ext in VECTOR_FORMATS:
            data = (svg_bytes if ext == ".svg" else pdf_bytes)(pts, radii, shape, invert=args.invert)
            with open(bw.reserve(out, force=args.force), "wb") as fh:
                fh.write(data)
        else:
            render = render_dots(pts, radii, shape, scale=args.render_scale, invert=args.invert)
            if ext == ".exr":
                bw.add(out, render, "half", linear=True, protect=protect, overwrite=args.force)
            else:
                bw.add(out, render, 8, linear=args.linear, protect=protect, overwrite=args.force)
        if points_path is not None:
            write_points(bw.reserve(points_path, force=args.force), pts)
        if preview_path is not None:
            bw.add(preview_path, _preview(pts, radii, shape, args.order == "tsp", args.invert), 8,
                   linear=True, protect=protect, overwrite=args.force)
    extra = [f"pen path {path_length(pts):.0f} px"] if args.order == "tsp" else []
    if len(pts) < args.n:
        extra.append(f"{args.n - len(pts)} dots of zero size (paper white) dropped")
    extra += [p for p in (points_path, preview_path) if p]
    say(f"{args.input} -> {out} ({info.width}x{info.height}, {len(pts)} dots, radius "
        f"{radii.min():.2f}-{radii.max():.2f} px, {'linear light' if args.linear else 'values as linear'}, "
        f"{time.perf_counter() - t0:.2f}s{'; ' + ', '.join(extra) if extra else ''})")


_cli.__module__ = "e2e_apps.cli.stipple"  # names the command in error messages, also under python -m
main = entry(_cli)

if __name__ == "__main__":
    sys.exit(main())
