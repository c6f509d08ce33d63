"""A filter as plain data: the configuration and numpy weights that a filter file holds, what
applying a filter needs (the math is in :mod:`e2e_apps.training.filter`'s docstring). No torch:
the trainable module (``e2e_apps.training.filter.Filter``) is built from a record for training.

:func:`check_config` is the one validation of a filter's hyper-parameters, shared by the record
and the module.
"""
import itertools

import numpy as np

from ..errors import InputError
from .points import hammersley
from .spectral import stage_modes

KERNELS = ("rbf", "radial")
MAX_DIM = 10  # dimensions a filter supports (its RBF means are a Hammersley set)
TABLE_SIZE = {1: 257, 2: 129, 3: 49}  # grid points per axis of the tabulated RBF kernel


def check_config(dim, iterations=12, rbfs=20, reach=3.0, width=0.35, kernel="rbf", fixed=(), init="jitter",
                 unit=False, global_steps=0, global_K=7, global_fraction=0.25, global_at=None, global_step_size=1.0,
                 global_K_low=0, global_separation=0.0):
    """The hyper-parameters (``Filter``'s parameters) checked and normalised: a dict of
    plain values (``reach`` an ``(L,)`` array, ``fixed`` a sorted tuple); InputError otherwise."""
    if not (isinstance(dim, (int, np.integer)) and 1 <= dim <= MAX_DIM):
        raise InputError(f"dim must be an integer in 1..{MAX_DIM}, got {dim!r} (e.g. dim=2)")
    if kernel not in KERNELS:
        raise InputError(f"kernel must be one of {KERNELS}, got {kernel!r} (e.g. kernel='rbf')")
    if unit and kernel != "rbf":
        raise InputError(f"the unit channel needs kernel='rbf', got kernel={kernel!r}")
    reach = np.broadcast_to(np.asarray(reach, dtype=np.float64), (iterations,)).copy()
    if not np.all(reach > 0):
        raise InputError(f"reach must be > 0 mean spacings, got {reach.tolist()} (e.g. reach=3.0)")
    fixed = tuple(sorted({int(f) for f in fixed}))
    if any(f < 0 or f >= dim for f in fixed) or len(fixed) >= dim:
        raise InputError(f"fixed dims must be distinct axes in 0..{dim - 1} leaving one free, got {fixed}")
    if not (int(global_steps) == global_steps >= 0 and int(global_K) == global_K >= 1):
        raise InputError("global_steps must be an integer >= 0 and global_K >= 1, "
                         f"got {global_steps!r}, {global_K!r}")
    if global_steps and fixed:
        raise InputError("the global stage is for free patterns; a gridded filter (fixed axes) cannot have one")
    global_at = iterations if global_at is None else global_at
    if not (int(global_at) == global_at and 0 <= global_at <= iterations and 0 < global_fraction <= 1):
        raise InputError(f"global_at must be in 0..{iterations} and global_fraction in (0, 1], got "
                         f"{global_at!r}, {global_fraction!r}")
    if not (int(global_K_low) == global_K_low >= 0 and 0 <= global_separation < 1):
        raise InputError(f"global_K_low must be an integer >= 0 and global_separation in [0, 1) mean spacings, "
                         f"got {global_K_low!r}, {global_separation!r}")
    return dict(dim=int(dim), iterations=int(iterations), rbfs=int(rbfs), reach=reach, width=float(width),
                kernel=kernel, fixed=fixed, init=str(init), unit=bool(unit), global_steps=int(global_steps),
                global_K=int(global_K), global_fraction=float(global_fraction), global_at=int(global_at),
                global_step_size=float(global_step_size), global_K_low=int(global_K_low),
                global_separation=float(global_separation))


class FilterRecord:
    """A filter's configuration (:func:`check_config`'s keywords) and weights ``(L, m)`` float64
    (``(L, 2m)`` with the unit channel), plus ``settings``: how an application uses it (a dict).
    Immutable in use: :func:`~e2e_apps.core.apply.apply_filter` only reads it."""

    def __init__(self, weights=None, settings=None, **config):
        for key, value in check_config(**config).items():
            setattr(self, key, value)
        shape = (self.iterations, self.rbfs * (2 if self.unit else 1))
        w = np.zeros(shape) if weights is None else np.array(weights, dtype=np.float64)
        if w.shape != shape or not np.all(np.isfinite(w)):
            raise InputError(f"weights must be finite with shape {shape}, got {w.shape}")
        self.weights, self.settings = w, dict(settings or {})

    def config(self):
        """Hyper-parameters as plain values (what a filter file stores besides the weights)."""
        cfg = dict(dim=self.dim, iterations=self.iterations, rbfs=self.rbfs, reach=self.reach.tolist(),
                   width=self.width, kernel=self.kernel, fixed=list(self.fixed), init=self.init, unit=self.unit)
        if self.global_steps:  # only then: files and manifests of filters without a stage stay as they were
            cfg.update(global_steps=self.global_steps, global_K=self.global_K, global_fraction=self.global_fraction,
                       global_at=self.global_at, global_step_size=self.global_step_size)
            cfg.update({k: getattr(self, k) for k in ("global_K_low", "global_separation") if getattr(self, k)})
        return cfg

    def to_record(self):
        return self

    def stage_modes(self, n):
        """The global stage's integer modes ``(M, D)`` for ``n`` points (empty without a stage)."""
        if not self.global_steps or n < 2:
            return np.zeros((0, self.dim), np.int64)
        pairs = None if self.dim <= 2 else list(itertools.combinations(range(self.dim), 2))
        return stage_modes(n, self.dim, axes_list=pairs, K_max=self.global_K, fraction=self.global_fraction,
                           K_low=self.global_K_low)

    def part(self, lo, hi):
        """Iterations ``lo..hi-1`` as a record of their own, without the global stage."""
        cfg = {k: v for k, v in self.config().items() if not k.startswith("global_")}
        return FilterRecord(self.weights[lo:hi], **{**cfg, "iterations": hi - lo, "reach": cfg["reach"][lo:hi]})

    def numpy_weights(self):
        return self.weights.copy()

    def numpy_tables(self):
        """Every iteration's tabulated RBF kernels ``(L, C, S^D)`` float64 (``C`` channels), the
        table grid over ``[-1, 1]^D`` with axis 0 slowest (``rbf``, ``D <= 3``)."""
        size, m = TABLE_SIZE[self.dim], self.rbfs
        means = 2.0 * hammersley(m, self.dim) - 1.0
        axis = np.linspace(-1.0, 1.0, size)
        factors = np.exp(-((axis[:, None] - means.T[:, None, :]) ** 2) / (2.0 * self.width ** 2))  # (D, S, m)
        basis = factors[0]
        for f in factors[1:]:
            basis = (basis[:, None, :] * f[None, :, :]).reshape(-1, m)
        grid = np.stack(np.meshgrid(*[axis] * self.dim, indexing="ij"), -1).reshape(-1, self.dim)
        basis = basis * (np.clip(1.0 - (grid * grid).sum(-1), 0.0, None) ** 2)[:, None]
        w = self.weights.reshape(-1, m)  # (L·C, m)
        return np.ascontiguousarray((basis @ w.T).T.reshape(self.iterations, -1, size ** self.dim))
