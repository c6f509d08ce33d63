"""The filter: iterated unstructured convolutions of a point set with learned kernels.

For points ``x_i`` on the torus ``T^D`` with mean spacing ``h`` (per point for adaptive density, per
axis for gridded patterns), iteration ``l`` computes, over the neighbours ``j`` with ``|u_ij| < 1``::

    d_ij = wrap(x_j - x_i)                         toroidal offset
    u_ij = d_ij / r_ij,   r_ij = reach_l * h       kernel coordinates
    k_l(u) = ω(|u|) Σ_k w_lk φ_k(u)                m basis functions, window ω(ρ) = (1 - ρ²)²
    x_i ← wrap(x_i + Σ_j k_l(u_ij) d_ij / (1 + Σ_j |k_l(u_ij)|))

Unit channel (``unit=True``, ``rbf`` only): a second kernel ``k'_l`` (its own ``m`` weights) whose
pairs move along the unit direction of the free axes, ``r d̂`` with ``d̂ = u_free/|u_free|`` (for one
free axis ``r sign(d)``)::

    x_i ← wrap(x_i + (Σ_j k_l(u_ij) d_ij + Σ_j k'_l(u_ij) r_ij d̂_ij) / (1 + Σ_j |k_l| + Σ_j |k'_l|))

An offset move ``k d`` vanishes as ``d → 0``, so values that nearly coincide are barely told apart;
a unit move is a step at ``d = 0``, which is what ordering them needs (a local *rank*: the gridded
mask filter counts the neighbours below and above a pixel's value). ``k' = 0`` is the plain filter.

Basis families: ``"rbf"`` (reference): Gaussians ``exp(-|u - μ_k|² / 2s²)`` with means ``μ_k`` on a
Hammersley set in ``[-1, 1]^D`` and a shared width ``s``; ``"radial"``: hat functions over ``|u|``
(a piecewise-linear table over distance, isotropic by construction), which — like the 2019 code —
moves along unit directions: ``d_ij`` is replaced by ``r_ij d_ij / |d_ij|``, so even coincident
points repel.

Denominator guard: the seed writes ``|1 + Σ_j k|``, which vanishes when the kernel sums to -1 and
then diverges. We use ``1 + Σ_j |k|`` (≥ 1): every step is shorter than the radius ``r``, and
``w = 0`` is still the identity.

Evaluation: for ``D <= 3`` the RBF kernel is tabulated on a regular grid over ``[-1, 1]^D`` (the
table is ``Φ @ w_l``, so it stays differentiable in the weights) and read with multilinear
interpolation; this makes the cost per neighbour pair independent of ``m``. The error against
the direct sum is below 2e-3 of the kernel's peak in 1D/2D and 1e-2 in 3D (see the tests).
``D > 3`` evaluates the sum directly.

Global stage (``global_steps > 0``): after local iteration ``global_at`` (default: after the last),
that many Gauss–Newton steps drive the lowest Fourier modes ``0 < |k| <= K`` of the set to zero
(:mod:`e2e_apps.core.spectral`): what no local move can reach, the density fluctuations at wavelengths beyond
the reach. ``K = min(global_K, global_fraction √N)`` per 2-D projection; a set of ``D > 2``
dimensions is driven in every 2-D projection (its axis pairs), so projective filters get blue
projections at low frequencies too. The stage is exact and needs no weights; it runs only on the
torus with uniform density (``density=None``).

Gridded patterns: dimensions in ``fixed`` enter ``u`` but are never moved (e.g. pixel centres of a
dither mask). Adaptive density: pass ``density`` (a function of positions) and the local spacing
becomes ``h_i = (N ρ(x_i))^(-1/D)`` with the symmetric radius ``r_ij = reach (h_i + h_j) / 2``.
"""

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..core.neighbours import pairs_adaptive, pairs_within
from ..core.points import hammersley, torus_offset, wrap
from ..core.record import KERNELS, MAX_DIM, TABLE_SIZE, FilterRecord, check_config  # noqa: F401
from ..core.spectral import BELOW_ONE, separate
from ..errors import InputError

SKIN = 0.3  # Verlet-list margin, as a fraction of the reach
CHUNK = 1 << 18  # neighbour pairs per chunk of an iteration


def _window(rho2):
    return torch.clamp(1.0 - rho2, min=0.0) ** 2


def _per_axis(inv_r, dim):
    """Inverse radius per axis as ``dim`` broadcastable pieces: ``(D,)`` → scalars, ``(E, 1)`` →
    the same ``(E,)`` column for every axis (adaptive radius per pair)."""
    return [inv_r[:, 0]] * dim if inv_r.dim() == 2 else [inv_r[c] for c in range(dim)]


def _max_move(pts, ref, scale):
    """Largest toroidal displacement between two position arrays, in kernel-space units."""
    d = pts - ref
    return float(np.sqrt((((d - np.round(d)) * scale) ** 2).sum(-1)).max())


class Filter(nn.Module):
    """A trainable point-pattern filter.

    Parameters
    ----------
    dim : int
        Dimension ``D`` of the points.
    iterations : int
        Number of convolution iterations ``L``, each with its own weights.
    rbfs : int
        Basis functions per iteration ``m``.
    reach : float or sequence of ``L`` floats
        Receptive-field radius in mean spacings (``c`` in the design notes), per iteration.
    width : float
        Shared RBF width ``s`` in kernel coordinates (``rbf`` family only).
    kernel : {"rbf", "radial"}
    fixed : sequence of int
        Gridded dimensions: they enter the kernel but are never updated.
    init : str
        The initialisation the filter was trained on (what :func:`sample` feeds it).
    unit : bool
        Add the unit channel (module docstring): ``weights`` is then ``(L, 2m)``, the offset
        kernel's ``m`` weights first (``rbf`` only).
    global_steps : int
        Gauss–Newton steps of the global stage after the local iterations (0: none; module
        docstring). Free patterns only.
    global_K : int
        Highest mode radius of the global stage.
    global_fraction : float
        The stage's mode radius is at most ``global_fraction √N`` (2-D modes).
    global_at : int or None
        Local iterations before the stage (default: all of them).
    global_step_size : float
        Factor of every Gauss–Newton step (1: the full step; smaller for many coupled modes, as in
        the projections of a high-dimensional set).
    global_K_low : int
        The mode radius is at least ``min(global_K_low, 0.45 √N)`` (:func:`~e2e_apps.core.spectral.default_K`).
    global_separation : float
        After the stage, pairs closer than this many mean spacings are pushed apart
        (:func:`~e2e_apps.core.spectral.separate`, no gradient); 0: not.
    """

    def __init__(self, dim, iterations=12, rbfs=20, reach=3.0, width=0.35, kernel="rbf", fixed=(), init="jitter",
                 unit=False, global_steps=0, global_K=7, global_fraction=0.25, global_at=None,
                 global_step_size=1.0, global_K_low=0, global_separation=0.0):
        super().__init__()
        cfg = check_config(dim, iterations, rbfs, reach, width, kernel, fixed, init, unit, global_steps, global_K,
                           global_fraction, global_at, global_step_size, global_K_low, global_separation)
        self.global_K_low, self.global_separation = cfg["global_K_low"], cfg["global_separation"]
        self.global_steps, self.global_K, self.global_at = cfg["global_steps"], cfg["global_K"], cfg["global_at"]
        self.global_fraction, self.global_step_size = cfg["global_fraction"], cfg["global_step_size"]
        self.dim, self.kernel, self.width, self.fixed = cfg["dim"], kernel, cfg["width"], cfg["fixed"]
        self.reach, self.rbfs, self.unit, self.init = cfg["reach"], cfg["rbfs"], cfg["unit"], cfg["init"]
        dim, fixed = self.dim, self.fixed
        self.weights = nn.Parameter(torch.zeros(iterations, rbfs * (2 if unit else 1), dtype=torch.float64))
        means = 2.0 * hammersley(rbfs, dim) - 1.0 if kernel == "rbf" else np.zeros((rbfs, dim))
        self.register_buffer("means", torch.as_tensor(means, dtype=torch.float64))
        free = torch.ones(dim, dtype=torch.float64)
        free[list(fixed)] = 0.0
        self.register_buffer("free", free)
        if kernel == "rbf" and dim in TABLE_SIZE:
            size = TABLE_SIZE[dim]
            axis = torch.linspace(-1.0, 1.0, size, dtype=torch.float64)
            # Gaussians factor over axes: one (size, m) factor per axis, multiplied on the grid
            # (axis 0 slowest), instead of size^D * m exponentials.
            factors = torch.exp(-((axis[:, None] - self.means.T[:, None, :]) ** 2)
                                / (2.0 * self.width**2))  # (D, size, m)
            basis = factors[0]
            for f in factors[1:]:
                basis = (basis[:, None, :] * f[None, :, :]).reshape(-1, rbfs)
            grid = torch.cartesian_prod(*[axis] * dim).reshape(-1, dim)
            self.register_buffer("table_basis", basis * _window((grid * grid).sum(-1))[:, None])

    @property
    def iterations(self):
        return self.weights.shape[0]

    config = FilterRecord.config  # the same plain values and the same stage as the record's
    stage_modes = FilterRecord.stage_modes

    @classmethod
    def from_record(cls, record):
        """The trainable module of a :class:`~e2e_apps.core.record.FilterRecord` (float64, its weights)."""
        out = cls(**record.config())
        with torch.no_grad():
            out.weights.copy_(torch.as_tensor(record.weights))
        out.settings = dict(getattr(record, "settings", {}))
        return out

    def to_record(self):
        """This filter as plain data (:class:`~e2e_apps.core.record.FilterRecord`), its weights in float64."""
        return FilterRecord(self.numpy_weights(), getattr(self, "settings", None), **self.config())

    def numpy_weights(self):
        return self.weights.detach().double().cpu().numpy().copy()

    def numpy_tables(self):
        """:meth:`kernel_tables` as numpy float64 ``(L, C, S^D)``, without gradients."""
        with torch.no_grad():
            size = TABLE_SIZE[self.dim]
            return np.ascontiguousarray(self.kernel_tables(torch.float64).cpu().numpy().reshape(
                self.iterations, -1, size ** self.dim))

    def part(self, lo, hi):
        """Iterations ``lo..hi-1`` as a filter of their own, without the global stage (a copy)."""
        cfg = {k: v for k, v in self.config().items() if not k.startswith("global_")}
        out = Filter(**{**cfg, "iterations": hi - lo, "reach": cfg["reach"][lo:hi]})
        with torch.no_grad():
            out.weights.copy_(self.weights.detach()[lo:hi].to(out.weights))
        return out

    def exact_copy(self):
        """A float64 CPU copy rebuilt from the config and the weights: the filter exactly as it loads
        from its file (a float32 round trip of the module would also round its basis buffers)."""
        out = Filter(**self.config())
        with torch.no_grad():
            out.weights.copy_(self.weights.detach().cpu().double())
        return out

    def channel_weights(self, level, channel=0):
        """The ``m`` weights of iteration ``level``'s offset kernel (channel 0) or unit kernel (1)."""
        return self.weights[level, channel * self.rbfs:(channel + 1) * self.rbfs]

    def _basis(self, u):
        """Basis functions ``φ_k(u)`` for ``u`` ``(E, D)``; returns ``(E, m)`` (no window)."""
        m = self.rbfs
        if self.kernel == "radial":
            rho = torch.sqrt((u * u).sum(-1, keepdim=True) + 1e-18)
            return torch.clamp(1.0 - torch.abs(rho * (m - 1) - torch.arange(m, dtype=u.dtype, device=u.device)),
                               min=0.0)
        mu = self.means.to(u.dtype)  # |u - μ|² expanded: a matmul, no (E, m, D) temporary
        sq = (u * u).sum(-1, keepdim=True) - 2.0 * (u @ mu.T) + (mu * mu).sum(-1)
        return torch.exp(sq * (-0.5 / self.width**2))

    def kernel_direct(self, u, level, channel=0):
        """Reference evaluation of ``k_l(u)`` (``channel`` 1: ``k'_l``): ``u`` ``(E, D)`` → ``(E,)``."""
        w = self.channel_weights(level, channel).to(u.dtype)
        return _window((u * u).sum(-1)) * (self._basis(u) @ w)

    def _radial_values(self, rho2, level):
        """Radial family from squared distances ``rho2`` ``(E,)``: hat functions are a linear
        interpolation in the weight table."""
        m = self.rbfs
        pos = torch.sqrt(rho2 + 1e-18).clamp(max=1.0) * (m - 1)
        lo = pos.detach().to(torch.int64).clamp(max=m - 2)  # floor, as pos >= 0
        t = pos - lo
        w = self.channel_weights(level).to(rho2.dtype)
        w_lo, w_hi = w.index_select(0, lo), w.index_select(0, lo + 1)
        return _window(rho2) * (w_lo + (w_hi - w_lo) * t)

    def kernel_table(self, level, dtype=None, channel=0):
        """The tabulated kernel of iteration ``level`` (``channel`` 1: the unit kernel): ``(S,) * D``
        values on the regular grid over ``[-1, 1]^D`` (axis 0 = ``u_0``), differentiable in the
        weights (``rbf``, ``D <= 3`` only)."""
        size = TABLE_SIZE[self.dim]
        w = self.channel_weights(level, channel).to(self.table_basis.dtype)
        table = (self.table_basis @ w).reshape((size,) * self.dim)
        return table if dtype is None else table.to(dtype)

    def kernel_tables(self, dtype=None):
        """Every iteration's tabulated kernels in one product: ``(L, C, S, …, S)`` with ``C`` the
        channels (2 with the unit channel, else 1); ``[l, c]`` equals ``kernel_table(l, channel=c)``."""
        size, chans = TABLE_SIZE[self.dim], 2 if self.unit else 1
        w = self.weights.reshape(-1, self.rbfs).to(self.table_basis.dtype)  # (L·C, m)
        tables = (self.table_basis @ w.T).T.reshape((self.iterations, chans) + (size,) * self.dim)
        return tables if dtype is None else tables.to(dtype)

    def kernel_values(self, u, level, table=None, channel=0):
        """``k_l(u)`` (``channel`` 1: ``k'_l``) for kernel coordinates ``u`` ``(E, D)`` → ``(E,)``
        (tabulated where available; pass ``table = kernel_table(level, channel=…)`` to reuse one)."""
        if self.kernel == "radial":
            return self._radial_values(sum(u[:, c] * u[:, c] for c in range(u.shape[1])), level)
        if not hasattr(self, "table_basis"):
            return self.kernel_direct(u, level, channel)
        dim = self.dim
        table = self.kernel_table(level, u.dtype, channel) if table is None else table.to(u.dtype)
        table = table.permute(*reversed(range(dim)))  # grid_sample reads the last axis as u_0
        if dim == 1:
            table, u = table[None], torch.cat([u, torch.zeros_like(u)], -1)
        grid = u.reshape((1,) * max(dim, 2) + (-1, max(dim, 2)))
        out = F.grid_sample(table[None, None], grid, mode="bilinear", padding_mode="zeros", align_corners=True)
        return out.reshape(-1)

    def _flatten(self, lists, n, device):
        """Per-set pair lists → indices into the flattened batch."""
        if len(lists) == 1:
            return tuple(torch.from_numpy(a).to(device) for a in lists[0])
        I = torch.as_tensor(np.concatenate([i + b * n for b, (i, _) in enumerate(lists)]), device=device)
        J = torch.as_tensor(np.concatenate([j + b * n for b, (_, j) in enumerate(lists)]), device=device)
        return I, J

    def _accumulate(self, cols, I, J, inv_r, level, den, num):
        """Add the pairs ``I < J`` of one chunk to the denominators ``den`` ``(BN,)`` and the
        numerators ``num`` (per free column ``(BN,)``, None for fixed ones), in place. Column by
        column: 1D gathers and scatters are several times faster than ``(E, D)`` ones."""
        d = [c.index_select(0, J) - c.index_select(0, I) for c in cols]
        d = [dc - torch.round(dc) for dc in d]  # toroidal offsets i → j, each pair once
        u = [dc * ir for dc, ir in zip(d, _per_axis(inv_r, len(cols)))]
        rho2 = sum(uc * uc for uc in u)
        if self.kernel == "radial":  # even kernel; moves along unit directions, scaled by the radius
            k_ij = k_ji = self._radial_values(rho2, level)
            inv_rho = torch.rsqrt(rho2 + 1e-12)
            d = [dc * inv_rho for dc in d]
        else:
            uu = torch.stack(u, -1)
            k_ij, k_ji = self.kernel_values(uu, level), self.kernel_values(-uu, level)
        den.index_add_(0, I, k_ij.abs()).index_add_(0, J, k_ji.abs())
        for nm, dc in zip(num, d):
            if nm is not None:
                nm.index_add_(0, I, k_ij * dc).index_add_(0, J, -k_ji * dc)
        if self.unit:  # moves r d̂ along the unit direction of the free axes: d / |u_free|
            q_ij, q_ji = self.kernel_values(uu, level, channel=1), self.kernel_values(-uu, level, channel=1)
            inv_free = torch.rsqrt(sum(uc * uc for uc, nm in zip(u, num) if nm is not None) + 1e-30)
            den.index_add_(0, I, q_ij.abs()).index_add_(0, J, q_ji.abs())
            for nm, dc in zip(num, d):
                if nm is not None:
                    nm.index_add_(0, I, q_ij * dc * inv_free).index_add_(0, J, -q_ji * dc * inv_free)

    def forward(self, x, spacing=None, density=None):
        """Apply all iterations.

        Parameters
        ----------
        x : Tensor ``(B, N, D)`` in ``[0, 1)``.
        spacing : None, float or sequence of ``D`` floats
            Mean spacing per axis; default ``N^(-1/D)`` on every axis.
        density : callable or None
            ``density(x) -> (B, N)`` tensor of importance values (mean 1 over the torus); enables
            adaptive spacing ``h_i = (N ρ(x_i))^(-1/D)``.

        Returns
        -------
        Tensor ``(B, N, D)`` in ``[0, 1)``, differentiable in the weights (and in ``x``).
        """
        if x.dim() != 3 or x.shape[-1] != self.dim:
            raise InputError(f"points must have shape (B, N, {self.dim}), got {tuple(x.shape)}")
        bsz, n, dim = x.shape
        if n < 2:
            return x
        spacing = np.broadcast_to(np.asarray(n ** (-1.0 / dim) if spacing is None else spacing, dtype=np.float64),
                                  (dim,))
        scale = 1.0 / spacing  # kernel-space metric: distances in mean spacings
        ref, list_reach = None, 0.0
        modes = self.stage_modes(n) if density is None else np.zeros((0, dim))
        for level in range(self.iterations + 1):
            if level == self.global_at and len(modes):
                for _ in range(self.global_steps):
                    x = global_step_torch(x, modes, self.global_step_size)
                if self.global_separation:  # a constant shift of the few points it moves
                    pts = x.detach().cpu().double().numpy()
                    moved = np.stack([separate(p, self.global_separation * n ** (-1.0 / dim)) for p in pts])
                    x = wrap(x + torch.as_tensor(torus_offset(pts, moved), dtype=x.dtype, device=x.device))
                ref = None  # points moved: rebuild the pair list
            if level == self.iterations:
                break
            reach = float(self.reach[level])
            pts = x.detach().cpu().numpy()
            if density is None:
                # Verlet list: pairs within reach * (1 + SKIN), rebuilt only once some point has moved
                # far enough that a pair now inside the reach could be missing from it.
                if ref is None or 2.0 * _max_move(pts, ref, scale) > list_reach - reach:
                    list_reach, ref = reach * (1.0 + SKIN), pts
                    I, J = self._flatten([pairs_within(p, list_reach, scale) for p in pts], n, x.device)
                inv_r = torch.as_tensor(scale / reach, dtype=x.dtype, device=x.device)
            else:
                h = (n * torch.clamp(density(x), min=1e-6)) ** (-1.0 / dim)  # (B, N)
                hn = h.detach().cpu().numpy()
                I, J = self._flatten([pairs_adaptive(p, reach * hp) for p, hp in zip(pts, hn)], n, x.device)
                hf = h.reshape(-1)
                inv_r = (1.0 / (0.5 * reach * (hf[I] + hf[J])))[:, None]
            cols = [x.reshape(-1, dim)[:, c] for c in range(dim)]
            den = torch.ones_like(cols[0])
            num = [torch.zeros_like(c) if f else None for c, f in zip(cols, self.free.tolist())]
            for lo in range(0, len(I), CHUNK):  # pair chunks: temporaries stay in cache
                sl = slice(lo, lo + CHUNK)
                Ic, Jc = I[sl], J[sl]
                ir = inv_r if inv_r.dim() < 2 else inv_r[sl]
                self._accumulate(cols, Ic, Jc, ir, level, den, num)
            new = [c if nm is None else c + nm / den for c, nm in zip(cols, num)]
            x = wrap(torch.stack(new, -1)).reshape(bsz, n, dim)
        return x


# ----------------------------------------------------------------------------- the global stage, differentiable

def global_step_torch(x, modes, step, target=None, periodic=True):
    """Differentiable :func:`e2e_apps.core.spectral.global_step` for batches: ``x`` ``(B, N, D)``
    tensor, ``modes`` ``(M, D)`` integers, ``step`` a tensor broadcastable to ``(B, M)`` (a scalar,
    or one factor per mode, e.g. per shell; learnable), ``target`` ``(M,)`` or ``(B, M)`` complex ``T_k`` or None.

    Returns ``wrap(x + δ)`` ``(B, N, D)`` (not ``periodic``: clamped to ``[0, 1)``), differentiable in
    ``x`` and ``step``. Memory O(B N M)."""
    bsz, n, dim = x.shape
    k = torch.as_tensor(np.asarray(modes), dtype=x.dtype, device=x.device)  # (M, D)
    phase = (-2.0 * math.pi) * (x @ k.T)  # (B, N, M): e = cos + i sin = exp(-2πi k·x)
    c, s = torch.cos(phase), torch.sin(phase)
    Sr, Si = c.sum(1), s.sum(1)  # (B, M)
    if target is not None:
        T = torch.as_tensor(np.asarray(target) if not torch.is_tensor(target) else target, device=x.device)
        T = T.to(torch.complex128 if x.dtype == torch.float64 else torch.complex64)
        Sr, Si = Sr - T.real.to(x.dtype), Si - T.imag.to(x.dtype)
    scale = step / (2.0 * math.pi * n * (k * k).sum(1))  # (M,) · step
    ar, ai = scale * Si, -scale * Sr  # a = s (S - T) / (2πi N |k|²)
    t = 2.0 * (ar[:, None, :] * c + ai[:, None, :] * s)  # 2 Re(a conj(e)), (B, N, M)
    y = x + t @ k
    return wrap(y) if periodic else y.clamp(0.0, BELOW_ONE)


# ----------------------------------------------------------------------------- applying with torch

def apply_torch(filt, x, spacing=None, density=None, device="cpu", local_only=False):
    """The torch forward of filter ``filt`` (record or module) on a copy of points ``x`` ``(N, D)`` in
    ``[0, 1)``, no gradients: float64 on the CPU (``rbf`` with ``D > 3``, which has no compiled path),
    float32 on an accelerator. ``density``: numpy ``(N, D) -> (N,)``; ``local_only`` skips the global
    stage. Returns float64 ``(N, D)`` in ``[0, 1)``, fixed axes exactly the input's."""
    dtype = torch.float64 if str(device) == "cpu" else torch.float32
    module = Filter.from_record(filt.to_record()).to(device=device, dtype=dtype)
    if local_only:
        module.global_steps = 0

    def dens(t):
        values = np.asarray(density(t[0].detach().cpu().double().numpy()), dtype=np.float64)
        return torch.as_tensor(values, dtype=t.dtype, device=t.device)[None]

    with torch.no_grad():
        out = module(torch.as_tensor(x[None], dtype=dtype, device=device), spacing=spacing,
                     density=None if density is None else dens)[0]
    res = np.asarray(wrap(out.cpu().double().numpy()))
    res[:, list(filt.fixed)] = x[:, list(filt.fixed)]
    return res


def numpy_density(torch_density):
    """Adapt a forward-style density (torch ``(B, N, D)`` → ``(B, N)``) to the numpy callable
    ``(N, D)`` → ``(N,)`` that :func:`e2e_apps.core.apply.apply_filter` takes."""
    def density(points):
        with torch.no_grad():
            return torch_density(torch.from_numpy(points)[None])[0].double().cpu().numpy()
    return density
