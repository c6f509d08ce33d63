"""``e2e-place``: scatter objects on coloured-noise points and export the scene.

e2e-place --noise white|blue|green|pink|red|violet -n 500
          [--region W H | --region-mask MASK.png | --density MAP.png | --mesh TERRAIN.obj|.glb]
          [--objects flower tree:0.5 rock.glb sprite.png:2 ...] [-o scene.glb] [--gpu-instancing]
          [--csv T.csv] [--json T.json] [--ply T.ply] [--preview preview.png] [--preview-size PX]
          [--scale LO HI] [--rotation LO HI] [--footprint D] [--min-distance D] [--periodic]
          [--seed S] [--force] [-q]

At least one output is needed. ``-o`` writes a glTF binary with one mesh per object type, one
node per instance (``--gpu-instancing``: one ``EXT_mesh_gpu_instancing`` node per type). ``--csv``
has the columns ``x,y,z,rotation,scale,object`` (degrees; object by name), ``--json`` the same as
records, ``--ply`` a point cloud with those properties. ``--preview`` draws the sprites from above.

All outputs are written together or not at all; an existing file is replaced only with ``--force``
and an input never is. Bad input prints one line on stderr and exits with 2.
"""
import os
import sys
import time

from ..errors import InputError
from ..io.images import WRITE_FORMATS
from ..names import NOISES
from .common import add_common, check_shared, deprecated, entry, parser

OUTPUTS = (("output", (".glb",)), ("csv", (".csv",)), ("json", (".json",)), ("ply", (".ply",)),
           ("preview", tuple(WRITE_FORMATS)))


def _build_parser():
    p = parser("e2e-place", "Scatter objects (sprites, meshes) on coloured-noise points in a rectangle, a mask, "
                            "a density map or on a terrain mesh; export glTF, CSV, JSON, PLY and a preview.")
    p.add_argument("--noise", default="pink", metavar="COLOUR", help=f"noise colour: {'|'.join(NOISES)}")
    where = p.add_argument_group("where (default: the unit square)")
    where.add_argument("--region", type=float, nargs=2, metavar=("W", "H"), default=None,
                       help="rectangle [0,W]x[0,H] (default 1 1, or the image size in pixels "
                            "with --region-mask/--density)")
    where.add_argument("--region-mask", default=None, metavar="MASK", help="image: objects where it is white (>= 0.5)")
    deprecated(where, "--mask", "--region-mask")
    where.add_argument("--density", default=None, metavar="MAP", help="image: relative density (white = most)")
    where.add_argument("--mesh", default=None, metavar="TERRAIN", help="+y-up heightfield mesh (.obj, .glb, ...)")
    where.add_argument("--periodic", action="store_true", help="tileable square region (the torus pattern as is)")
    what = p.add_argument_group("what")
    what.add_argument("--objects", nargs="+", default=["flower"], metavar="NAME[:WEIGHT]",
                      help="flower, tree, rock, sprite images with alpha or mesh files, mixed by weight")
    what.add_argument("--scale", type=float, nargs=2, default=(0.8, 1.2), metavar=("LO", "HI"),
                      help="random size factor per instance")
    what.add_argument("--rotation", type=float, nargs=2, default=(0.0, 360.0), metavar=("LO", "HI"),
                      help="random rotation about the up axis, degrees")
    what.add_argument("--footprint", type=float, default=None, metavar="D",
                      help="base footprint diameter (default: the mean spacing)")
    deprecated(what, "--size", "--footprint", type=float)
    what.add_argument("--min-distance", type=float, default=None, metavar="D",
                      help="blue noise only: no two instances closer than D")
    out = p.add_argument_group("outputs")
    out.add_argument("-o", "--output", default=None, metavar="SCENE.glb", help="glTF binary scene")
    out.add_argument("--gpu-instancing", action="store_true", help="write EXT_mesh_gpu_instancing nodes")
    out.add_argument("--csv", default=None, help="transforms as CSV (x,y,z,rotation,scale,object)")
    out.add_argument("--json", default=None, help="transforms as JSON")
    out.add_argument("--ply", default=None, help="transforms as a PLY point cloud")
    out.add_argument("--preview", default=None, metavar="PNG", help="top-down sprite composite")
    out.add_argument("--preview-size", type=int, default=1024, metavar="PX", help="preview's longer side")
    add_common(p, n=500, filter_default=None, output=False, max_points=1_000_000)
    return p


def _check_outputs(args, inputs):
    from ..io.images import check_output_path

    paths = [(flag, getattr(args, flag), exts) for flag, exts in OUTPUTS if getattr(args, flag) is not None]
    if not paths:
        raise InputError("no output: give -o scene.glb and/or --csv, --json, --ply, --preview")
    for flag, path, exts in paths:  # the extensions differ, so no two outputs can be the same file
        name = "-o" if flag == "output" else f"--{flag}"
        if os.path.splitext(path)[1].lower() not in exts:
            raise InputError(f"{name} {path}: use a {' or '.join(exts)} file name")
        check_output_path(path, protect=inputs, overwrite=args.force, extensions=exts, flag=name)
    return paths


def _place_cli(argv):
    args = _build_parser().parse_args(argv)
    from ..placement.objects import parse_spec

    say = (lambda *a: None) if args.quiet else (lambda msg: print(msg, file=sys.stdout))
    check_shared(args)
    if args.mesh is not None and (args.region is not None or args.periodic):
        raise InputError("--mesh sets the region (its footprint); do not combine it with --region or --periodic")
    if not 16 <= args.preview_size <= 16384:
        raise InputError(f"--preview-size must be in 16..16384 pixels, got {args.preview_size}")
    inputs = [p for p in (args.region_mask, args.density, args.mesh) if p is not None]
    inputs += [name for name, _ in map(parse_spec, args.objects) if os.path.exists(name)]
    outputs = _check_outputs(args, inputs)
    from ..placement.points import check_noise, check_region

    check_noise(args.noise)
    if args.region is not None:
        check_region(args.region)
    t0 = time.perf_counter()
    from tqdm import tqdm

    from ..io.images import BatchWriter
    from ..placement import place

    with tqdm(total=1 + len(outputs), desc="e2e-place", unit="step", file=sys.stderr, leave=False,
              disable=True if args.quiet else None) as bar:
        scene = place(args.n, noise=args.noise, region=args.region, density=args.density, region_mask=args.region_mask,
                      mesh=args.mesh, objects=args.objects, seed=args.seed, min_distance=args.min_distance,
                      scale=args.scale, rotation=args.rotation, footprint=args.footprint, periodic=args.periodic,
                      device=args.device)
        bar.update()
        with BatchWriter() as bw:
            for flag, path, _ in outputs:
                if flag == "preview":
                    bw.add(path, scene.render(size=args.preview_size), linear=True, protect=inputs,
                           overwrite=args.force)
                else:
                    data = {"output": lambda: scene.to_gltf(gpu_instancing=args.gpu_instancing),
                            "csv": scene.to_csv, "json": scene.to_json, "ply": scene.to_ply}[flag]()
                    tmp = bw.reserve(path, force=args.force)
                    with open(tmp, "wb") as fh:
                        fh.write(data.encode() if isinstance(data, str) else data)
                bar.update()
    x0, y0, x1, y1 = scene.bounds
    mix = ", ".join(f"{o.name} {int((scene.object_ids == k).sum())}" for k, o in enumerate(scene.objects))
    say(f"placed {len(scene)} instances on {scene.noise} noise over {x1 - x0:g} x {y1 - y0:g} ({mix}) -> "
        f"{', '.join(p for _, p, _ in outputs)} ({time.perf_counter() - t0:.2f}s)")


_place_cli.__module__ = "e2e_apps.cli.place"  # error messages say e2e-place, also under python -m
main = entry(_place_cli)

if __name__ == "__main__":  # python -m e2e_apps.cli.place ...
    main()
