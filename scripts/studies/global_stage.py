"""Design study of the global stage (:mod:`e2e_apps.core.spectral`): the stage as a general solver,
beyond what shipped filters run (:func:`e2e_apps.core.spectral.descend`).

* :func:`mode_target`: ``T_k = N ρ̂(k)`` for an importance density ``ρ`` (an image, a 1-D profile
  or a callable), so the low modes follow a density instead of vanishing;
* :func:`global_stage`: diagonal steps with backtracking (halve ``s`` when the energy
  ``Σ_k |S_k - T_k|²`` grows), or with ``solve="gram"`` the exact minimum-norm Gauss–Newton step:
  where the coupling of the modes is not small (a strongly varying density, ``S_{q-k} ≈ N ρ̂(q-k)``)
  it also measures the modes ``q ± k`` and solves the ``2M × 2M`` real system (Newton-fast
  convergence, about 2.5× the cost per pass).

Used by ``proto_global_stage.py`` beside it; ``tests/test_global_stage_study.py`` checks it.
"""
import math

import numpy as np

from e2e_apps.core.spectral import K_MAX, _as_points, _coefficients, _run, measure, stage_modes
from e2e_apps.errors import InputError


def mode_energy(points, modes, target=None):
    """``Σ_k |S_k - T_k|²`` over the half-space modes (``Σ_k P(k) N`` for ``T = 0``)."""
    S = measure(points, modes)
    return float(np.sum(np.abs(S - (0.0 if target is None else target)) ** 2))


def _canonical(v):
    """Half-space representative of each row of ``v`` and whether it was negated."""
    nz = v != 0
    first = v[np.arange(len(v)), nz.argmax(1)]
    neg = first < 0
    return np.where(neg[:, None], -v, v), neg


def _gram_plan(modes):
    """For the exact Gauss–Newton step: ``ext`` ``(E, D)`` = the modes, then every other ``q ± k``
    (half-space, nonzero), and for ``S_{q-k}``, ``S_{q+k}`` ``(M, M)``: index into ``ext``, conjugate
    flag (and, for ``q - k``, where it is 0, i.e. ``S_0 = N``)."""
    m, dim = modes.shape
    diff, plus = (modes[:, None] - modes[None]).reshape(-1, dim), (modes[:, None] + modes[None]).reshape(-1, dim)
    zero = ~diff.any(1)
    diff[zero] = modes[0]  # placeholder, replaced by N
    cd, nd = _canonical(diff)
    cp, np_ = _canonical(plus)
    extra = np.unique(np.concatenate([cd, cp]), axis=0)
    known = {tuple(k) for k in modes}
    ext = np.concatenate([modes, np.array([k for k in extra if tuple(k) not in known], np.int64).reshape(-1, dim)])
    where = {tuple(k): i for i, k in enumerate(ext)}
    look = lambda c: np.array([where[tuple(k)] for k in c]).reshape(m, m)
    return ext, (look(cd), nd.reshape(m, m), zero.reshape(m, m)), (look(cp), np_.reshape(m, m))


def _gram_coefficients(S_ext, T, modes, plan, n, step):
    """Exact (minimum-norm) Gauss–Newton coefficients: solve ``dS_q = T_q - S_q`` with
    ``dS_q = -2πi Σ_k (q·k) [a_k S_{q-k} + conj(a_k) S_{q+k}]`` as a real ``2M × 2M`` system."""
    _, (im, cm, zm), (ip, cp) = plan
    m = len(modes)
    Sm = np.where(cm, np.conj(S_ext[im]), S_ext[im])
    Sm[zm] = n
    Sp = np.where(cp, np.conj(S_ext[ip]), S_ext[ip])
    G = -2j * math.pi * (modes @ modes.T).astype(np.float64)
    A, B = G * Sm, G * Sp
    J = np.block([[A.real + B.real, B.imag - A.imag], [A.imag + B.imag, A.real - B.real]])
    r = S_ext[:m] - T
    uv = np.linalg.solve(J, -np.concatenate([r.real, r.imag]))
    return step * (uv[:m] + 1j * uv[m:])


# ----------------------------------------------------------------------------- targets

def _box(k, size):
    """Fourier coefficient of the indicator of ``[0, 1/size)`` times ``size``: phase and sinc."""
    return np.exp(-1j * np.pi * k / size) * np.sinc(k / size)


def mode_target(modes, n, density=None):
    """``T_k = n ρ̂(k)``, ``ρ̂(k) = ∫ ρ(x) e^{-2πi k·x} dx`` with ``ρ`` normalised to integrate to 1.

    ``density``:

    * ``None``: uniform, ``T = 0``.
    * an image ``(H, W)`` (2-D points) or a profile ``(W,)`` (1-D points): non-negative, finite, not
      all zero; piecewise constant, pixel ``(i, j)`` is the cell ``x ∈ [j/W, (j+1)/W)``,
      ``y ∈ [i/H, (i+1)/H)`` (x = column, y = row, origin top-left). Exact coefficients of that
      step function (FFT times the cell's sinc and phase); ``|k|`` must stay below ``W/2``, ``H/2``.
    * a callable ``density(x)``, ``x`` ``(P, D)`` float64 → ``(P,)`` non-negative values, any ``D``:
      sampled at the midpoints of a regular grid (``G`` per axis, ``G >= 4 K + 4``) and transformed
      by FFT (spectrally accurate for smooth periodic densities).

    Returns ``(M,)`` complex128.
    """
    modes = np.asarray(modes, np.int64)
    m, dim = modes.shape
    if density is None or m == 0:
        return np.zeros(m, np.complex128)
    if callable(density):
        K = int(np.abs(modes).max())
        G = max(4 * K + 4, min(256, int(2e6 ** (1.0 / dim))))
        if G ** dim > 2e7:
            raise InputError(f"a density callable in {dim}D needs a {G}^{dim} grid; pass a smaller K or project")
        axis = (np.arange(G) + 0.5) / G
        grid = np.stack(np.meshgrid(*[axis] * dim, indexing="ij"), -1).reshape(-1, dim)
        vals = np.asarray(density(grid), dtype=np.float64).reshape((G,) * dim)  # axis d = coordinate d
        F = np.fft.fftn(_check_density(vals))
        idx = tuple(np.mod(modes[:, d], G) for d in range(dim))
        shift = np.exp(-1j * np.pi * modes.sum(1) / G)  # midpoints (i + 1/2)/G
        return n * F[idx] * shift / F.flat[0]
    rho = np.asarray(density, dtype=np.float64)
    if rho.ndim != dim or dim > 2:
        raise InputError(f"density must be a callable or, for {dim}D points, "
                         + ("an image (H, W)" if dim == 2 else "a profile (W,)" if dim == 1 else "a callable only")
                         + f"; got shape {rho.shape}")
    rho = _check_density(rho)
    if dim == 1:
        F, kx = np.fft.fft(rho), modes[:, 0]
        return n * F[np.mod(kx, len(rho))] * _box(kx, len(rho)) / F[0]
    H, W = rho.shape
    kx, ky = modes[:, 0], modes[:, 1]
    if np.abs(kx).max() >= W / 2 or np.abs(ky).max() >= H / 2:
        raise InputError(f"density image {rho.shape} is too small for modes up to |k| = {int(np.abs(modes).max())}")
    F = np.fft.fft2(rho)  # F[u, v] = Σ ρ_ij e^{-2πi (u i/H + v j/W)}: u = k_y, v = k_x
    return n * F[np.mod(ky, H), np.mod(kx, W)] * _box(kx, W) * _box(ky, H) / F[0, 0]


def _check_density(rho):
    if not np.all(np.isfinite(rho)) or rho.min() < 0 or rho.max() <= 0:
        raise InputError("density must be finite, non-negative and not all zero")
    return rho


# ----------------------------------------------------------------------------- steps and the stage


def global_stage(points, K=None, steps=2, step=1.0, density=None, axes_list=None, K_max=K_MAX, solve="auto",
                 periodic=True, backtrack=True, return_energy=False):
    """Drive the low modes of ``points`` to their target with ``steps`` Gauss–Newton steps.

    Parameters
    ----------
    points : ``(N, D)`` in ``[0, 1)`` (torus).
    K : int or None
        Mode radius; default :func:`default_K` per projection (``min(K_max, 0.25 N^(1/a))``).
        ``K = 0`` (or ``N < 2``, ``steps = 0``) is a no-op.
    steps : int
        Gauss–Newton steps (each one compiled pass that moves and re-measures, O(N M)).
    step : float
        Step factor ``s`` of every step (1: full step).
    density : None, image, profile or callable
        Importance density for the target ``T_k = N ρ̂(k)`` (:func:`mode_target`); None: uniform.
    axes_list : None or list of axis tuples
        Modes supported on each tuple (e.g. ``[(0, 1), (0, 2), (1, 2)]`` for the 2-D projections of
        a 3-D set), united; default: all axes (full-dimensional modes).
    K_max : int
        Cap of the default ``K``.
    solve : {"auto", "diag", "gram"}
        ``diag``: the Gram matrix replaced by its diagonal ``N |k|²`` (exact for a uniform set up to
        ``O(|S|/N)``); ``gram``: the exact minimum-norm Gauss–Newton step, which also measures the
        modes ``q ± k`` (``|k| <= 2K``, about 4× the cost per pass) and solves a ``2M × 2M`` system;
        needed when the density varies strongly (its coefficients couple the modes). ``auto``:
        ``gram`` with a density, ``diag`` without.
    periodic : bool
        True: the torus (moved points wrap). False: a bounded region such as an image, ``[0, 1)^D``
        with the same modes (a basis there too) and targets, moved points clamped to the box; the
        field is still periodic, so its normal component at the border is not 0 (the few points
        within a step of the border are held at it).
    backtrack : bool
        If a step raises ``Σ |S_k - T_k|²``, undo it and retry with half the step (up to 4 times).
    return_energy : bool
        Also return the energies ``(steps + 1,)`` before and after every step.

    Returns
    -------
    float64 ``(N, D)`` in ``[0, 1)`` (and the energies).
    """
    if solve not in ("auto", "diag", "gram"):
        raise InputError(f"solve must be 'auto', 'diag' or 'gram', got {solve!r}")
    x = _as_points(points)
    n, dim = x.shape
    modes = stage_modes(n, dim, K, axes_list, K_max)
    if len(modes) == 0 or n < 2 or steps < 1:
        return (x, np.zeros(1)) if return_energy else x
    m, T = len(modes), mode_target(modes, n, density)
    gram = solve == "gram" or (solve == "auto" and density is not None)
    plan = _gram_plan(modes) if gram else None
    measured = plan[0] if gram else modes
    S = _run(x, measured)[1]
    energy = [float(np.sum(np.abs(S[:m] - T) ** 2))]
    s = float(step)
    for _ in range(int(steps)):
        coef = _gram_coefficients(S, T, modes, plan, n, 1.0) if gram else _coefficients(S[:m], T, modes, n, 1.0)
        for _try in range(5 if backtrack else 1):
            new, S_new = _run(x, measured, s * coef, periodic)
            e_new = float(np.sum(np.abs(S_new[:m] - T) ** 2))
            if not backtrack or e_new <= energy[-1]:
                break
            s *= 0.5
        else:
            new, S_new, e_new = x, S, energy[-1]  # no step helped: keep the points
        x, S = new, S_new
        energy.append(e_new)
    return (x, np.array(energy)) if return_energy else x
