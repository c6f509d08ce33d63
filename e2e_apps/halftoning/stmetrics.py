"""FAST's error measure of spatiotemporal and vector dither masks (Donnelly et al. 2024, the
measure of its ``scripts/temporal.py``), reimplemented.

For each of ``strata`` (256) threshold strata ``s`` and each frame ``k`` of a mask ``(T, H, W)``:

1. draw ``t = (s + u) / strata`` with ``u`` uniform, redrawn for every frame;
2. binarise frame ``k``: ``b = [value < t]``;
3. filter ``b`` spatially on the torus (``gaussian:S``: scipy's ``gaussian_filter``, truncated at
   ``int(4 S + 0.5)`` px, ``mode="wrap"``; ``box:K`` its ``uniform_filter``; any other blur spec
   of :mod:`.blur` as its kernel);
4. run the exponential moving average over the frames: ``r_0 = f_0``, ``r_k = α f_k + (1 − α) r_{k−1}``.

The error at frame ``k`` is ``sqrt(mean over strata of the variance of r_k over pixels)``.
:func:`temporal_error` returns it for every frame (index 0 is "frame 1"). The filtering is linear,
so the moving average runs on the Fourier coefficients of the binary frames and the variance is
their energy off DC (Parseval): one FFT per stratum and frame.

Vector values (one frame, FAST's other measures, values mapped to ``[−1, 1]``) binarise by a random
Heaviside function per stratum (:func:`vector_error`): ``vec2``, a half-plane of uniform direction
and offset uniform in ``±√2``; ``circle``, the angle as a value in ``[−1, 1)``, on where
``(t + value) mod 2 < 1`` with ``t`` stratified over ``[0, 2)``; ``sphere``, a plane through the
origin with its normal uniform on the sphere.
"""
import math

import numpy as np

from ..errors import InputError
from .blur import fold_kernel, parse_blur

__all__ = ["temporal_error", "vector_error", "measure_kernel", "STRATA"]

STRATA = 256  #: FAST's number of threshold strata


def measure_kernel(blur):
    """The spatial filter of the measure as a centred 2-D kernel summing to 1: ``gaussian:S`` with
    scipy's truncation (radius ``int(4 S + 0.5)``), ``box:K``, else :func:`.blur.parse_blur`."""
    if isinstance(blur, str) and blur.strip().lower().startswith("gaussian:"):
        parse_blur(blur)  # the same checks and messages
        s = float(blur.split(":", 1)[1])
        r = int(4.0 * s + 0.5)
        g = np.exp(-0.5 * (np.arange(-r, r + 1) / s) ** 2)
        g /= g.sum()
        return np.outer(g, g)
    return parse_blur(blur)


def _transfer(blur, hw):
    """The rfft2 of the periodised kernel on the ``(H, W)`` torus, ``(H, W//2 + 1)`` complex."""
    k = fold_kernel(measure_kernel(blur), hw)
    full = np.zeros(hw)
    ry, rx = k.shape[0] // 2, k.shape[1] // 2
    np.add.at(full, np.ix_(np.arange(-ry, ry + 1) % hw[0], np.arange(-rx, rx + 1) % hw[1]), k)
    return np.fft.rfft2(full)


def _parseval_weights(hw):
    """Weights of the rfft2 coefficients so that ``Σ w |X|² / N²`` is the variance over pixels
    (DC dropped; the half-spectrum columns that stand for two counted twice)."""
    w = np.full((hw[0], hw[1] // 2 + 1), 2.0)
    w[:, 0] = 1.0
    if hw[1] % 2 == 0:
        w[:, -1] = 1.0
    w[0, 0] = 0.0
    return w / float(hw[0] * hw[1]) ** 2


def _check_alpha(alpha):
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0.0 < alpha <= 1.0:
        raise InputError(f"alpha must be in (0, 1], got {alpha!r} (e.g. alpha=0.1)")
    return float(alpha)


def temporal_error(mask, blur="gaussian:1.3435", alpha=0.1, strata=STRATA, seed=0):
    """FAST's spatiotemporal error (module docstring) of a scalar mask.

    Parameters
    ----------
    mask : array ``(T, H, W)`` (or ``(H, W)``: one frame) of values in ``[0, 1]``
    blur : the spatial filter (:func:`measure_kernel`), default FAST's ``gaussian:1.3435``
    alpha : the moving average's weight of the new frame, in ``(0, 1]``
    strata : number of threshold strata (256 in FAST)
    seed : the draws of ``u``

    Returns float64 ``(T,)``: the error after frames ``1 .. T``.
    """
    m = np.asarray(mask, dtype=np.float64)
    if m.ndim == 2:
        m = m[None]
    if m.ndim != 3 or m.size == 0 or not np.isfinite(m).all():
        raise InputError(f"mask must be a finite (T, H, W) or (H, W) array, got shape {np.shape(mask)}")
    alpha = _check_alpha(alpha)
    strata = int(strata)
    hw = m.shape[1:]
    gain = np.abs(_transfer(blur, hw)) ** 2 * _parseval_weights(hw)
    u = np.random.default_rng(seed).random((m.shape[0], strata))
    out = np.empty(m.shape[0])
    r = None
    for k in range(m.shape[0]):
        t = (np.arange(strata) + u[k]) / strata
        f = np.fft.rfft2((m[k][None] < t[:, None, None]).astype(np.float32))
        r = f if r is None else alpha * f + (1.0 - alpha) * r
        out[k] = math.sqrt(float(np.mean(np.sum(np.abs(r) ** 2 * gain, axis=(1, 2)))))
    return out


def vector_error(values, kind, blur="gaussian:1.0", strata=STRATA, seed=0):
    """FAST's error of one frame of vector values (module docstring).

    ``values``: ``(H, W, C)`` in ``[−1, 1]``: ``C = 2`` for ``vec2``; ``C = 1`` (or ``(H, W)``) for
    ``circle``, the angle divided by π; ``C = 3`` for ``sphere``. Returns the error (float)."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 2:
        v = v[..., None]
    need = {"vec2": 2, "circle": 1, "sphere": 3}
    if kind not in need:
        raise InputError(f"vector kind must be one of {', '.join(need)}, got {kind!r}")
    if v.ndim != 3 or v.shape[-1] < need[kind] or not np.isfinite(v).all():
        raise InputError(f"{kind} values must be a finite (H, W, {need[kind]}) array, got shape {np.shape(values)}")
    hw = v.shape[:2]
    gain = np.abs(_transfer(blur, hw)) ** 2 * _parseval_weights(hw)
    rng = np.random.default_rng(seed)
    total = 0.0
    for s in range(int(strata)):
        if kind == "circle":
            t = 2.0 * (s + rng.random()) / strata
            b = (t + v[..., 0]) % 2.0 < 1.0
        elif kind == "vec2":
            phi, off = 2 * np.pi * rng.random(), math.sqrt(2) * (2 * rng.random() - 1)
            b = v[..., 0] * math.cos(phi) + v[..., 1] * math.sin(phi) < off
        else:
            phi, z = 2 * np.pi * rng.random(), 2 * rng.random() - 1
            n = np.array([math.sqrt(1 - z * z) * math.cos(phi), math.sqrt(1 - z * z) * math.sin(phi), z])
            b = v[..., :3] @ n < 0.0
        total += float(np.sum(np.abs(np.fft.rfft2(b.astype(np.float64))) ** 2 * gain))
    return math.sqrt(total / strata)
