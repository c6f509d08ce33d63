"""``e2e-train``: train a filter against a sample program; resumable from its checkpoint."""
import json
from pathlib import Path

from ..core.files import save_filter
from ..core.train import TrainConfig, evaluate, train
from ..errors import InputError
from .common import add_common, device, entry, parser

DEFAULTS = TrainConfig()


@entry
def main(argv):
    p = parser("e2e-train", "Train a point-pattern filter against a sample program, e.g. \"bn(s) + proj(bn(s))\".")
    p.add_argument("program", help="sample program, e.g. 'bn(s)'")
    p.add_argument("--dim", type=int, default=DEFAULTS.dim, help="pattern dimension")
    p.add_argument("--target", default=DEFAULTS.target, help="bnot, jitter, step, stair, white or a table file 'f P(f)'")
    p.add_argument("--steps", type=int, default=DEFAULTS.steps, help="optimiser steps")
    p.add_argument("--iterations", type=int, default=DEFAULTS.iterations, help="filter iterations L")
    p.add_argument("--kernel", default=DEFAULTS.kernel, choices=["rbf", "radial"], help="kernel family")
    p.add_argument("--reach", type=float, nargs="+", default=DEFAULTS.reach, help="receptive field in mean spacings (one, or one per iteration)")
    p.add_argument("--init", default=DEFAULTS.init, help="initial points: random, jitter, stratified, lhs, sobol, halton")
    p.add_argument("--batch", type=int, default=DEFAULTS.batch, help="patterns per step")
    p.add_argument("--lr", type=float, default=DEFAULTS.lr, help="initial learning rate")
    p.add_argument("--lr-final", type=float, default=DEFAULTS.lr_final, help="final learning rate (exponential decay)")
    p.add_argument("--checkpoint", help="checkpoint path (default: OUTPUT.ckpt); rerunning resumes")
    add_common(p, filter_default=None)
    p.set_defaults(n=DEFAULTS.n)
    args = p.parse_args(argv)
    out = Path(args.output)
    if out.suffix != ".npz":
        raise InputError(f"-o must name a .npz filter file, got {str(out)!r} (e.g. -o my-filter.npz)")
    ckpt = Path(args.checkpoint) if args.checkpoint else out.with_name(out.name + ".ckpt")
    options = dict(dim=args.dim, n=args.n, target=args.target, steps=args.steps, iterations=args.iterations,
                   kernel=args.kernel, reach=args.reach, init=args.init, batch=args.batch, lr=args.lr,
                   lr_final=args.lr_final, seed=args.seed)
    filt, report = train(args.program, checkpoint=ckpt, device=device(args.device), progress=not args.quiet,
                         log=out.with_name(out.name + ".log.jsonl"), **options)
    report["held_out_loss"] = evaluate(filt, args.program, n=args.n, target=args.target)
    save_filter(filt, out)
    ckpt.unlink(missing_ok=True)
    if not args.quiet:
        print(json.dumps(report, indent=2))
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
