"""Training a filter against a sample program (Adam, exponential decay, unrolled iterations)."""
import json
import pickle
import time
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from ..core.memory import check_memory
from ..core.points import initial_points, parse_init
from ..errors import FilterFileError, InputError, check_count
from ..io.outputs import atomic_write
from .filter import MAX_DIM, Filter
from .program import Program


@dataclass
class TrainConfig:
    """Everything that determines a training run (stored in checkpoints and manifests)."""

    program: str = "bn(s)"
    target: str = "bnot"
    dim: int = 2
    n: int = 1024
    iterations: int = 12
    rbfs: int = 20
    reach: list = field(default_factory=lambda: [3.0])
    width: float = 0.35
    kernel: str = "rbf"
    init: str = "jitter"
    steps: int = 400
    batch: int = 4
    lr: float = 3e-3
    lr_final: float = 3e-4
    seed: int = 0
    global_steps: int = 0  # Gauss–Newton steps of the filter's global stage (Filter docstring)
    global_K: int = 7
    global_fraction: float = 0.25
    global_at: int = None  # local iterations before the stage (None: all)
    global_step_size: float = 1.0
    global_K_low: int = 0  # the stage's K is at least min(global_K_low, 0.45 √N) (spectral.default_K)
    global_separation: float = 0.0  # the stage's repair: pairs closer than this many mean spacings pushed apart
    start: str = ""  # warm start: weights of this filter (shipped id or .npz path); "" = zeros
    dtype: str = "float64"  # float32 training is not bitwise reproducible across runs with threads

    def check(self):
        check_count("dim", self.dim, example=2)
        if self.dim > MAX_DIM:
            raise InputError(f"dim must be an integer in 1..{MAX_DIM}, got {self.dim} (e.g. dim=2)")
        check_count("n", self.n, minimum=2)
        check_count("steps", self.steps)
        check_count("batch", self.batch, example=4)
        check_count("iterations", self.iterations, example=12)
        parse_init(self.init)  # raises InputError listing the accepted forms
        if not (self.lr > 0 and self.lr_final > 0):
            raise InputError(f"learning rates must be > 0, got lr={self.lr}, lr_final={self.lr_final}")
        # autograd keeps every iteration's pair terms: about 4 kB per point, set and iteration
        check_memory(self.n * self.batch * self.iterations, 4000, what=f"n={self.n}, batch={self.batch}")


def make_filter(cfg, fixed=()):
    return Filter(cfg.dim, cfg.iterations, cfg.rbfs, cfg.reach if len(cfg.reach) > 1 else cfg.reach[0],
                  cfg.width, cfg.kernel, fixed, cfg.init, global_steps=cfg.global_steps, global_K=cfg.global_K,
                  global_fraction=cfg.global_fraction, global_at=cfg.global_at,
                  global_step_size=cfg.global_step_size, global_K_low=cfg.global_K_low,
                  global_separation=cfg.global_separation)


def _batch(cfg, step, dtype, device):
    x = initial_points(cfg.n, cfg.dim, cfg.init, seed=[cfg.seed, step], batch=cfg.batch)
    return torch.as_tensor(x, dtype=dtype, device=device)


def train(program, *, checkpoint=None, device="cpu", progress=True, log=None, restart=False, **options):
    """Train a filter so that filtered initial point sets minimise ``program``.

    Parameters
    ----------
    program : str
        A sample program, e.g. ``"bn(s)"`` (see :mod:`e2e_apps.training.program`).
    checkpoint : path or None
        Written every 25 steps (weights, optimiser, step, config); an existing checkpoint with the
        same config is resumed.
    device : str
        ``"cpu"`` or ``"cuda"``.
    log : path or None
        JSON-lines loss log, one record per step: started afresh with the run, or, on resume, cut
        back to the steps before the checkpoint and continued (no duplicate steps).
    restart : bool
        Discard an unreadable (truncated, corrupt) checkpoint and start over; without it such a
        checkpoint raises :class:`FilterFileError`.
    **options
        Fields of :class:`TrainConfig` (``dim``, ``n``, ``target``, ``steps``, ``iterations``,
        ``reach``, ``kernel``, ``init``, ``batch``, ``lr``, ``lr_final``, ``seed``, ``start`` — a
        filter to fine-tune, …).

    Returns
    -------
    (Filter, dict)
        The trained filter (on the CPU, float64) and a report: config, seconds, final loss.

    Each step draws a fresh batch of ``batch`` initial sets (seeded by ``(seed, step)``), filters
    them with all iterations unrolled and takes one Adam step; the learning rate decays
    exponentially from ``lr`` to ``lr_final``.
    """
    unknown = set(options) - set(TrainConfig.__dataclass_fields__)
    if unknown:
        raise InputError(f"unknown training options {sorted(unknown)}; "
                         f"known: {sorted(TrainConfig.__dataclass_fields__)}")
    if "reach" in options:
        options["reach"] = [float(r) for r in np.atleast_1d(options["reach"])]
    cfg = TrainConfig(program=program, **options)
    cfg.check()
    loss_fn = Program(cfg.program, cfg.target)
    if cfg.dim <= loss_fn.max_axis:
        raise InputError(f"program {cfg.program!r} names axis {loss_fn.max_axis} but dim={cfg.dim}")
    dtype = getattr(torch, cfg.dtype)
    filt = make_filter(cfg, loss_fn.fixed)
    if cfg.start:
        from ..core.files import load_filter

        begin = Filter.from_record(load_filter(cfg.start).to_record())
        local = lambda c: {k: v for k, v in c.items() if k not in ("global_steps", "global_K")}  # noqa: E731
        if local(begin.config()) != local(filt.config()):  # a global stage may be added or dropped
            raise InputError(f"start filter {cfg.start!r} has another configuration: "
                             f"{begin.config()} vs {filt.config()}")
        filt.load_state_dict(begin.state_dict())
    filt = filt.to(device=device, dtype=dtype)
    opt = torch.optim.Adam(filt.parameters(), lr=cfg.lr)
    gamma = (cfg.lr_final / cfg.lr) ** (1.0 / max(1, cfg.steps))
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma)
    ckpt = Path(checkpoint) if checkpoint else None
    start, elapsed = resume_checkpoint(ckpt, filt, opt, sched, cfg, restart=restart)
    t0 = time.perf_counter() - elapsed
    logf = _open_log(log, start) if log else None
    bar = tqdm(range(start, cfg.steps), initial=start, total=cfg.steps, disable=not progress, desc="train", unit="step")
    loss = torch.tensor(float("nan"))
    try:
        for step in bar:
            x = _batch(cfg, step, dtype, device)
            loss_fn.calls = step  # stochastic terms (threshold, task) draw from (seed, step): same on resume
            loss = loss_fn(filt(x))
            if not torch.isfinite(loss):
                raise InputError(f"training diverged at step {step} (loss {loss.item()}); lower lr (now {cfg.lr})")
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            bar.set_postfix(loss=f"{loss.item():.4f}")
            if logf:
                logf.write(json.dumps({"step": step, "loss": loss.item(), "lr": sched.get_last_lr()[0]}) + "\n")
            if ckpt and ((step + 1) % 25 == 0 or step + 1 == cfg.steps):
                save_checkpoint(ckpt, filt, opt, sched, step + 1, time.perf_counter() - t0, cfg)
    finally:
        bar.close()
        if logf:
            empty = logf.tell() == 0
            logf.close()
            if empty:  # a run that failed before its first step leaves no log
                Path(log).unlink(missing_ok=True)
    seconds = time.perf_counter() - t0
    return filt.exact_copy(), {"config": asdict(cfg), "seconds": round(seconds, 1), "final_loss": float(loss.item())}


def _open_log(path, start):
    """The loss log for a run starting at ``start``: a fresh file at 0, else the records of steps
    before ``start`` kept and appended to. Line-buffered, so it survives an interruption."""
    path = Path(path)
    kept = []
    if start > 0 and path.is_file():
        for line in path.read_text(errors="replace").splitlines():
            try:
                if json.loads(line)["step"] < start:
                    kept.append(line + "\n")
            except (ValueError, KeyError, TypeError):
                continue
    fh = open(path, "w", buffering=1)
    fh.writelines(kept)
    return fh


def save_checkpoint(path, filt, opt, sched, step, seconds, cfg):
    """Write the filter's weights, optimiser and scheduler state, step, seconds and the config (a
    dataclass) atomically to ``path``."""
    state = {"filter": {"weights": filt.weights.detach()}, "optimizer": opt.state_dict(),
             "scheduler": sched.state_dict(), "step": step, "seconds": seconds,
             "config": json.dumps(asdict(cfg), sort_keys=True)}
    atomic_write(path, lambda tmp: torch.save(state, tmp))


def resume_checkpoint(path, filt, opt, sched, cfg, restart=False):
    """Load ``path`` (if it exists) into ``filt``, ``opt`` and ``sched``; returns ``(step, seconds)``
    to continue from, ``(0, 0.0)`` without a checkpoint. A checkpoint made with another config is
    refused; an unreadable one too, unless ``restart`` (then it is deleted)."""
    if not path or not Path(path).exists():
        return 0, 0.0
    try:
        state = torch.load(path, weights_only=True)
        state["config"], state["filter"]["weights"], state["step"], state["seconds"]  # noqa: B018
    except (RuntimeError, EOFError, OSError, ValueError, KeyError, TypeError, IndexError, pickle.UnpicklingError,
            zipfile.BadZipFile) as exc:
        if restart:
            Path(path).unlink(missing_ok=True)
            return 0, 0.0
        raise FilterFileError(f"checkpoint {str(path)!r} is unreadable (truncated or corrupt: {type(exc).__name__}); "
                              f"pass --force (library: restart=True) to discard it and start over") from None
    if state["config"] != json.dumps(asdict(cfg), sort_keys=True):
        raise InputError(f"checkpoint {str(path)!r} was made with another configuration; delete it or change the path")
    with torch.no_grad():  # the weights only: buffers (RBF means, table basis) are rebuilt from the config
        filt.weights.copy_(state["filter"]["weights"])
    opt.load_state_dict(state["optimizer"])
    sched.load_state_dict(state["scheduler"])
    return int(state["step"]), float(state["seconds"])


def evaluate(filt, program, n=1024, realisations=10, init="jitter", seed=10_000, target="bnot"):
    """Loss of ``program`` on held-out realisations (seeds never used in training)."""
    x = torch.as_tensor(initial_points(n, filt.dim, init, seed=seed, batch=realisations))
    with torch.no_grad():
        return float(Program(program, target)(filt(x)))
