"""``e2e-train``: train a filter against a sample program; resumable from its checkpoint.

``--task envmap:PATH|DIR`` or ``--task font[:NAME|FILE]`` trains against a task-discrepancy
family instead (the program ``task(s, family=SPEC)``, see :mod:`e2e_apps.training.tasks`).

Files: the filter ``-o F.npz``, its checkpoint ``F.npz.ckpt`` (every 25 steps; removed when the
run ends) and its loss log ``F.npz.log.jsonl``. An existing ``F.npz`` is replaced only with
``--force``; a checkpoint left by an interrupted run is resumed (the log is cut back to the
checkpoint's step, so no step appears twice); an unreadable checkpoint is refused, and discarded
with ``--force``. ``--start`` may not be the output.
"""
from argparse import SUPPRESS
from pathlib import Path

from .common import add_common, check_shared, entry, input_files, number, parser, positive

# TrainConfig's defaults, repeated so that --help needs no torch (a test keeps them equal)
DEFAULTS = dict(dim=2, n=1024, target="bnot", steps=400, iterations=12, kernel="rbf", reach=3.0, init="jitter",
                batch=4, lr=3e-3, lr_final=3e-4)


def build_parser():
    p = parser("e2e-train", "Train a point-pattern filter against a sample program, e.g. \"bn(s) + proj(bn(s))\".")
    p.add_argument("program", nargs="?", help="sample program, e.g. 'bn(s)' (or give --task)")
    p.add_argument("--task", help="train for a task family instead of a program: envmap:PATH|DIR (EXR/HDR maps) "
                                  "or font[:NAME|FILE] (default DejaVu Sans)")
    p.add_argument("--start", default="", help="fine-tune this filter (shipped id or .npz); --iterations, --kernel, "
                                              "--reach and --init then default to its configuration")
    p.add_argument("--dim", type=number(int, "an integer in 1..10", 1, 10), default=DEFAULTS["dim"],
                   help="pattern dimension")
    p.add_argument("--target", default=DEFAULTS["target"],
                   help="bnot, jitter, step, stair, white or a table file 'f P(f)'")
    p.add_argument("--steps", type=number(int, "an integer >= 1", 1), default=DEFAULTS["steps"], help="optimiser steps")
    p.add_argument("--iterations", type=number(int, "an integer in 1..64", 1, 64), default=SUPPRESS,
                   help=f"filter iterations L (default {DEFAULTS['iterations']})")
    p.add_argument("--kernel", choices=["rbf", "radial"], default=SUPPRESS,
                   help=f"kernel family (default {DEFAULTS['kernel']})")
    p.add_argument("--reach", type=positive, nargs="+", default=SUPPRESS,
                   help=f"receptive field in mean spacings (one, or one per iteration; default {DEFAULTS['reach']})")
    p.add_argument("--init", default=SUPPRESS,
                   help="initial points: random, jitter, stratified, lhs, sobol, halton, owen "
                        f"(default {DEFAULTS['init']})")
    p.add_argument("--batch", type=number(int, "an integer >= 1", 1), default=DEFAULTS["batch"],
                   help="patterns per step")
    p.add_argument("--lr", type=positive, default=DEFAULTS["lr"], help="initial learning rate")
    p.add_argument("--lr-final", type=positive, default=DEFAULTS["lr_final"],
                   help="final learning rate (exponential decay)")
    p.add_argument("--checkpoint", help="checkpoint path (default: OUTPUT.ckpt); rerunning resumes")
    add_common(p, n=DEFAULTS["n"], filter_default=None, max_points=1_000_000)
    return p


@entry
def main(argv):
    args = build_parser().parse_args(argv)
    from ..errors import InputError

    if (args.program is None) == (args.task is None):
        raise InputError("give a sample program or --task, not both or neither "
                         "(e.g. e2e-train 'bn(s)' -o f.npz, or e2e-train --task envmap:assets/envmaps -n 64 -o f.npz)")
    check_shared(args)
    out = Path(args.output)
    if out.suffix != ".npz":
        raise InputError(f"-o must name a .npz filter file, got {str(out)!r} (e.g. -o my-filter.npz)")
    ckpt = Path(args.checkpoint) if args.checkpoint else out.with_name(out.name + ".ckpt")
    log = out.with_name(out.name + ".log.jsonl")
    from ..errors import Interrupted
    from ..io.outputs import check_output, make_folders, remove_folders, same_file

    task_path = (args.task or "").partition(":")[2]
    task_files = [str(f) for f in Path(task_path).iterdir()] if task_path and Path(task_path).is_dir() else [task_path]
    protect = input_files(args.start, args.target, *task_files)
    check_output(out, protect=protect, force=args.force, extensions=(".npz",))
    for side, flag in ((ckpt, "--checkpoint"), (log, "log")):
        if same_file(side, out) or any(same_file(side, q) for q in protect):
            raise InputError(f"{flag} {side} is the output or an input; choose another path")
        check_output(side, protect=protect, force=True, flag=flag)

    from ..core.files import load_filter, save_filter
    from ..training.train import evaluate, train

    if args.task is not None:
        args.program = f"task(s, family={args.task!r})"
    architecture = load_filter(args.start).config() if args.start else DEFAULTS
    for key in ("iterations", "kernel", "reach", "init"):
        if not hasattr(args, key):
            setattr(args, key, architecture[key])
    options = dict(dim=args.dim, n=args.n, target=args.target, steps=args.steps, iterations=args.iterations,
                   kernel=args.kernel, reach=args.reach, init=args.init, batch=args.batch, lr=args.lr,
                   lr_final=args.lr_final, seed=args.seed, start=args.start)
    if args.start:  # the start filter's global stage, if it has one
        options.update({k: v for k, v in architecture.items() if k.startswith("global_")})
    made = [f for side in (out, ckpt, log) for f in make_folders(side)]  # the log is written from step 1
    had_log = log.exists()
    try:
        filt, report = train(args.program, checkpoint=ckpt, device=args.device, progress=not args.quiet, log=log,
                             restart=args.force, **options)
        report["held_out_loss"] = evaluate(filt, args.program, n=args.n, init=args.init, target=args.target)
        save_filter(filt, out, overwrite=args.force)
    except BaseException as exc:
        if ckpt.exists():
            if isinstance(exc, KeyboardInterrupt):
                raise Interrupted(f"interrupted; no filter was written; the checkpoint {ckpt} and the log {log} "
                                  f"were kept: run the same command again to resume") from None
            raise
        if not had_log:
            log.unlink(missing_ok=True)
        remove_folders(made)
        raise
    ckpt.unlink(missing_ok=True)
    if not args.quiet:
        import json

        print(json.dumps(report, indent=2))
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
