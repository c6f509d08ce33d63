"""Spatiotemporal dither masks: ``(T, H, W)`` stacks of exact 2-D masks, blue in space and in time.

The closed form of the level-averaged filtered error (:mod:`.viewer`) extends to time. For a blur
``g`` with autocorrelation ``A_s = g ⋆ g`` and a temporal filter ``h`` (the exponential moving
average of a renderer's history, a box, a Gaussian) with periodic autocorrelation ``c``, the mean over
grey levels of ``‖(g ⊗ h) ∗ (b_t − t)‖²`` of the space-time halftones ``b_t`` falls as

    E(m) = Σ_{i,j} A_s(x_i − x_j) · c(k_i − k_j) · |m_i − m_j|          (voxel pairs, periodic)

rises. The generator (:func:`spacetime_mask`) works in the family of *golden-ratio rotations*:
slice ``k`` holds the ranks of one 2-D base mask rotated by ``k j N / T`` (``j`` prime to ``T``,
``j / T`` nearest the golden ratio; :func:`golden_start`), so every slice has exact uniform levels
``(rank + 1/2)/(H W)``, every pixel visits all ``T`` value strata once per period and the stack tiles
in x, y and t. Averaged over the starting frame, the pair term of two slices ``d`` frames apart
becomes a function of the *circular* difference ``δ`` of the base values,
``½ ∫ 1 − max(·,·) = ½ − frac(δ + d j / T)(1 − frac(δ + d j / T)) / 2``, so ``E`` turns into a
2-D energy of the base mask,

    E_b(r) = Σ_x Σ_o A_s(o) [K((r_{x+o} − r_x) mod N) + μ |r_{x+o} − r_x|],
    K(δ) = Σ_d c(d) D(δ/N + d j / T),  D(f) = frac(f) (1 − frac(f)),

a table of ``N`` entries (:func:`circular_table`): a swap of two base ranks costs two window sums of
table look-ups. The ``μ`` term is the plain 2-D closed form, for the first frame (slice 0 alone).
Simulated annealing of swaps (:func:`anneal_base`) maximises ``E_b``.

Temporal specs (:func:`parse_temporal`): ``ema:ALPHA`` (``c(d) ∝ (1 − α)^|d|``), ``box:K``
(``c(d) ∝ max(K − |d|, 0)``), ``gaussian:S`` (``c`` a Gaussian of ``S√2`` frames), all periodised on
``T`` frames, and ``none``: the frames are independent 2-D masks, each made as a 2-D mask is
(void-and-cluster with the kernel matched to the blur, then swap-refined).
"""
import math

import numba
import numpy as np

from ..errors import InputError
from ..names import MASK_VALUES
from .blur import fold_kernel, parse_blur
from .levels import _check_seed, parse_size
from .vac import gaussian_kernel, torus_window, void_and_cluster
from .viewer import autocorrelation

__all__ = ["TEMPORAL_HELP", "VALUE_KINDS", "parse_temporal", "temporal_weights", "spatial_window", "golden_start",
           "circular_table", "base_energy", "anneal_base", "spacetime_mask"]

TEMPORAL_HELP = "ema:ALPHA (0 < ALPHA <= 1), box:K (K >= 1 frames), gaussian:S (S frames) or none"
VALUE_KINDS = MASK_VALUES  #: the value kinds spacetime_mask makes
_PHI = (math.sqrt(5.0) - 1.0) / 2.0
SWEEPS = 2400  #: annealing sweeps over the base mask (each tries one swap per pixel)
MOVE_RADIUS = 5  #: swaps are between pixels at most this far apart (px)
LINEAR = 0.005  #: μ N / Σ c: the weight of the first frame's plain 2-D term
TEMPERATURE = 5e-4  #: the starting temperature / Σ c (cubic cooling to 0, then greedy sweeps)


def parse_temporal(spec):
    """A temporal filter spec -> ``(kind, parameter)``: ``("ema", α)``, ``("box", K)``,
    ``("gaussian", S)`` or ``("none", None)``; InputError with an example otherwise."""
    if not isinstance(spec, str) or not spec.strip():
        raise InputError(f"temporal must be {TEMPORAL_HELP}, got {spec!r} (e.g. temporal='ema:0.1')")
    text = spec.strip().lower()
    if text == "none":
        return "none", None
    kind, sep, arg = text.partition(":")
    try:
        value = float(arg) if sep else float("nan")
    except ValueError:
        value = float("nan")
    if kind == "ema" and 0.0 < value <= 1.0:
        return "ema", value
    if kind == "box" and math.isfinite(value) and value.is_integer() and 1 <= value <= 4096:
        return "box", int(value)
    if kind == "gaussian" and 0.2 <= value <= 1024:
        return "gaussian", value
    raise InputError(f"temporal must be {TEMPORAL_HELP}, got {spec!r} (e.g. temporal='ema:0.1')")


def temporal_weights(spec, frames):
    """The temporal autocorrelation ``c`` of ``spec`` periodised on ``frames`` frames, ``c(0) = 1``:
    int offsets ``d`` in ``-(T//2) .. T - T//2 - 1`` and their float64 weights ``(T,)``."""
    kind, p = parse_temporal(spec)
    t = int(frames)
    d = np.arange(t) - t // 2
    reps = max(8, int(math.ceil(8 * (p if kind in ("box", "gaussian") else 1.0 / p if kind == "ema" else 1) / t)))
    n = np.arange(-reps, reps + 1)[:, None] * t + d[None, :]  # the periodic images
    if kind == "none" or t == 1 or (kind == "ema" and p == 1.0):
        c = (d == 0).astype(np.float64)
    elif kind == "ema":
        c = ((1.0 - p) ** np.abs(n)).sum(axis=0)
    elif kind == "box":
        c = np.maximum(p - np.abs(n), 0).sum(axis=0).astype(np.float64)
    else:
        c = np.exp(-(n ** 2) / (4.0 * p * p)).sum(axis=0)
    return d.astype(np.int64), c / c[d == 0][0]


def spatial_window(blur, hw, rel=0.01):
    """``(oy, ox, a)``: the torus offsets and weights (peak 1, weights ``<= rel`` dropped) of
    ``A_s = g ⋆ g`` for the blur ``blur`` on ``(H, W)``."""
    a = autocorrelation(fold_kernel(parse_blur(blur), hw))
    oy, ox, w = torus_window(a / a.max(), hw, rel=rel)
    return oy, ox, w / w.max()


def golden_step(frames):
    """``j`` prime to ``T`` with ``j / T`` nearest the golden ratio 0.618… (1 for ``T <= 2``)."""
    return min((j for j in range(1, frames + 1) if math.gcd(j, frames) == 1), key=lambda j: abs(j / frames - _PHI))


def golden_start(mask2d, frames, step=None):
    """The golden-ratio rotation of a 2-D mask of exact levels, exactly periodic in ``T``: slice
    ``k`` has the ranks ``(r + round(k j N / T)) mod N``, ``j`` = ``step`` or :func:`golden_step`.
    float64 ``(T, H, W)``."""
    n = mask2d.size
    ranks = np.rint(np.asarray(mask2d) * n - 0.5).astype(np.int64)
    j = golden_step(frames) if step is None else step
    shift = np.rint(np.arange(frames) * j * n / frames).astype(np.int64)
    return ((ranks[None] + shift[:, None, None]) % n + 0.5) / n


def circular_table(n, frames, temporal, step=None):
    """``K`` (module docstring) for base masks of ``n`` pixels: float64 ``(n,)`` indexed by the
    rank difference mod ``n``."""
    dt, c = temporal_weights(temporal, frames)
    j = golden_step(frames) if step is None else step
    shift = np.rint(dt * j * n / frames).astype(np.int64)
    delta = np.arange(n)
    table = np.zeros(n)
    for s, w in zip(shift, c):
        f = ((delta + s) % n) / n
        table += w * f * (1.0 - f)
    return table


def base_energy(ranks, oy, ox, a, table, lin):
    """``E_b`` (module docstring) of int base ranks ``(H, W)`` (numpy; for tests and reports)."""
    r = np.asarray(ranks, dtype=np.int64)
    n = r.size
    total = 0.0
    for dy, dx, w in zip(oy, ox, a):
        u = np.roll(r, (-dy, -dx), axis=(0, 1))  # r_{x+o}
        total += w * float(np.sum(table[(u - r) % n] + lin * np.abs(u - r)))
    return total


@numba.njit(cache=True)
def _circ_sweeps(r, nb, a, table, lin, mv, sweeps, seed, temp):  # pragma: no cover (compiled)
    """Swap moves on the flat base ranks ``r`` (N,), int64, in place: every pixel, in a random order
    per sweep, tries a swap with a random one of its move neighbours ``mv`` (N, M); kept if ``E_b``
    rises or, with ``temp > 0``, with probability ``exp(Δ / temp)``. ``nb`` (N, K): the pixels at the
    window offsets of the weights ``a`` (K,). Returns the swaps kept."""
    np.random.seed(seed)
    n = r.size
    kept = 0
    for _ in range(sweeps):
        order = np.random.permutation(n)
        for s in range(n):
            p = order[s]
            q = mv[p, np.random.randint(mv.shape[1])]
            vp, vq = r[p], r[q]
            d = 0.0
            for k in range(a.size):
                j = nb[p, k]
                if j != q and j != p:
                    u = r[j]
                    e1, e2 = u - vq, u - vp
                    d += a[k] * (table[e1 + n if e1 < 0 else e1] - table[e2 + n if e2 < 0 else e2]
                                 + lin * (abs(e1) - abs(e2)))
                j = nb[q, k]
                if j != q and j != p:
                    u = r[j]
                    e1, e2 = u - vp, u - vq
                    d += a[k] * (table[e1 + n if e1 < 0 else e1] - table[e2 + n if e2 < 0 else e2]
                                 + lin * (abs(e1) - abs(e2)))
            if d > 1e-12 or (temp > 0 and np.random.random() < np.exp(d / temp)):
                r[p], r[q] = vq, vp
                kept += 1
    return kept


def _neighbours(hw, oy, ox):
    """Flat pixel index at each offset ``(oy, ox)`` of every pixel of the ``(H, W)`` torus: ``(N, K)``."""
    yy, xx = np.indices(hw)
    return np.ascontiguousarray(((yy.ravel()[:, None] + oy[None]) % hw[0]) * hw[1]
                                + (xx.ravel()[:, None] + ox[None]) % hw[1]).astype(np.int64)


def _moves(radius):
    r = np.arange(-radius, radius + 1)
    yy, xx = np.meshgrid(r, r, indexing="ij")
    keep = (yy ** 2 + xx ** 2 <= radius * radius) & ((yy != 0) | (xx != 0))
    return yy[keep].astype(np.int64), xx[keep].astype(np.int64)


def anneal_base(mask2d, frames, blur, temporal, seed=0, sweeps=SWEEPS, progress=False):
    """Maximise ``E_b`` (module docstring) over the base ``mask2d`` (exact levels, ``(H, W)``) by
    ``sweeps`` annealing sweeps (cubic cooling) and 5 greedy ones. Returns ``(base, info)``: the
    base as exact levels and a dict with ``E_b`` before and after and the swaps kept."""
    hw = mask2d.shape
    n = mask2d.size
    ranks = np.ascontiguousarray(np.rint(mask2d * n - 0.5).astype(np.int64))
    oy, ox, a = spatial_window(blur, hw)
    table = circular_table(n, frames, temporal)
    total_c = float(temporal_weights(temporal, frames)[1].sum())
    lin = LINEAR * total_c / n
    temp0 = TEMPERATURE * total_c
    moy, mox = _moves(MOVE_RADIUS)
    nb, mv = _neighbours(hw, oy, ox), _neighbours(hw, moy, mox)
    flat = ranks.ravel()
    before = base_energy(ranks, oy, ox, a, table, lin)
    kept = 0
    from tqdm import tqdm

    for it in tqdm(range(sweeps + 1), desc="space-time mask", unit="sweep", disable=not progress, leave=False):
        if it < sweeps:
            temp = temp0 * (1.0 - it / sweeps) ** 3
            kept += _circ_sweeps(flat, nb, a, table, lin, mv, 1, seed * 1_000_003 + it, temp)
        else:
            kept += _circ_sweeps(flat, nb, a, table, lin, mv, 5, seed * 1_000_003 + it, 0.0)
    info = {"energy_start": before, "energy": base_energy(ranks, oy, ox, a, table, lin), "swaps_kept": kept}
    return (ranks + 0.5) / n, info


def _independent(hw, frames, blur, seed, progress):
    """``T`` independent 2-D masks: void-and-cluster with the kernel :func:`.viewer.matched_mask`
    chooses for ``blur`` (probed once), each refined by 8 greedy swap sweeps."""
    from tqdm import tqdm

    from .viewer import matched_mask, refine_swaps

    g = fold_kernel(parse_blur(blur), hw)
    _, info = matched_mask(hw, g, seed=seed, sweeps=0, return_info=True)
    if info["kernel"] == "autocorrelation":
        a = autocorrelation(g)
        kernel = a / a.max()
    else:
        kernel = gaussian_kernel(float(info["kernel"].split(":", 1)[1]))
    out = np.empty((frames,) + hw)
    for k in tqdm(range(frames), desc="space-time mask", unit="frame", disable=not progress, leave=False):
        m = void_and_cluster(hw, seed=seed * frames + k, kernel=kernel)
        out[k] = refine_swaps(m, g, sweeps=8, seed=seed * frames + k)[0]
    return out


def spacetime_mask(size, frames, blur="gaussian:1.3435", temporal="ema:0.1", values="scalar", seed=0,
                   progress=False, return_info=False):
    """A spatiotemporal dither mask: ``frames`` slices of exact uniform levels, tileable in x, y and t,
    made for the spatial ``blur`` (a :mod:`.blur` spec or kernel) times the ``temporal`` filter
    (:func:`parse_temporal`). The method is in the module docstring. Same seed, same mask.

    Parameters
    ----------
    size : int or (H, W)
    frames : int >= 1, the period ``T`` in frames
    blur, temporal : the filters the mask is made for (defaults: FAST's Gaussian of 1.3435 px and the
        moving average with α = 0.1)
    values : ``"scalar"`` (vector kinds: :func:`.vectors.vector_stack`)
    seed : int >= 0
    progress : a tqdm bar on stderr

    Returns float64 ``(T, H, W)`` in ``(0, 1)`` (with ``return_info``: and a dict of the run). About
    40 s at 128×128×64 on one thread, independent of ``T`` (the base mask is 2-D).
    """
    hw = parse_size(size)
    seed = _check_seed(seed)
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or not 1 <= frames <= 4096:
        raise InputError(f"frames must be an integer in 1..4096, got {frames!r} (e.g. frames=64)")
    frames = int(frames)
    if values not in VALUE_KINDS:
        raise InputError(f"values must be one of {', '.join(VALUE_KINDS)}, got {values!r} (e.g. values='scalar')")
    if values != "scalar":
        raise InputError(f"spacetime_mask makes scalar masks; values={values!r} masks come from "
                         f"e2e_apps.halftoning.vectors.vector_stack (or dither_mask(..., values={values!r}))")
    kind, _ = parse_temporal(temporal)
    parse_blur(blur)
    if hw[0] * hw[1] < 2:
        raise InputError(f"a space-time mask needs at least 2 pixels per slice, got size {size!r} (e.g. size=64)")
    if kind == "none" or frames == 1:
        out = _independent(hw, frames, blur, seed, progress)
        info = {"method": "independent 2-D masks"}
    else:
        base = void_and_cluster(hw, seed=seed)
        base, info = anneal_base(base, frames, blur, temporal, seed=seed, progress=progress)
        out = golden_start(base, frames)
        info = {"method": "golden-ratio rotation of an annealed base", "step": golden_step(frames), **info}
    return (out, info) if return_info else out
