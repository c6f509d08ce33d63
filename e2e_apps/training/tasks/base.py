"""The pieces every task family shares: padded images, bilinear fetches, integrand batches and
the family base class with the task loss (see :mod:`e2e_apps.training.tasks`)."""
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from ...core.points import wrap
from ...errors import InputError

__all__ = ["Integrands", "TaskFamily", "pad_image", "bilinear"]


def pad_image(images, wrap_x, wrap_y):
    """Pad ``images`` ``(T, H, W)`` by one texel on each side — periodically along wrapped axes,
    by repeating the edge otherwise — for :func:`bilinear`. Returns ``(T, H + 2, W + 2)``."""
    x = torch.as_tensor(images)[:, None]
    x = F.pad(x, (1, 1, 0, 0), mode="circular" if wrap_x else "replicate")
    x = F.pad(x, (0, 0, 1, 1), mode="circular" if wrap_y else "replicate")
    return x[:, 0]


def bilinear(padded, u):
    """Bilinear fetch: ``padded`` ``(T, H + 2, W + 2)`` from :func:`pad_image`, ``u`` ``(T, M, 2)``
    in ``[0, 1)²`` (``x`` = column, ``y`` = row; texel ``(i, j)`` centred at ``((j + ½)/W,
    (i + ½)/H)``) → ``(T, M)``. Differentiable in ``u``."""
    h, w = padded.shape[-2] - 2, padded.shape[-1] - 2
    col = u[..., 0] * w + 0.5  # padded texel index: centre of texel j sits at j + 1
    row = u[..., 1] * h + 0.5
    grid = torch.stack([2 * col / (w + 1) - 1, 2 * row / (h + 1) - 1], -1)[:, None]
    out = F.grid_sample(padded[:, None].to(device=u.device, dtype=u.dtype), grid, mode="bilinear",
                        padding_mode="border", align_corners=True)
    return out[:, 0, 0]


@dataclass
class Integrands:
    """A batch of ``T`` integrands on ``[0, 1)²``.

    ``fetch(u)`` maps ``(T, M, 2)`` points to ``(T, M)`` values (integrand ``t`` at row ``t``);
    ``reference`` ``(T,)`` are the integrals and ``variance`` ``(T,)`` the variances of the
    integrands over ``[0, 1)²`` (white noise's squared error with N samples is ``variance / N``).
    """

    fetch: object
    reference: torch.Tensor
    variance: torch.Tensor

    def __len__(self):
        return len(self.reference)


class TaskFamily:
    """Base class of integrand families: subclasses implement ``draw(count, rng) -> Integrands``
    and set ``spec`` (the string that names the family in a sample program)."""

    dim = 2
    spec = ""

    def draw(self, count, rng):
        raise NotImplementedError

    def errors(self, x, integrands=32, seed=0):
        """Monte Carlo errors of the point sets ``x`` ``(B, N, 2)`` (torch or numpy) on
        ``integrands`` integrands drawn with ``seed``, each estimate with a fresh random toroidal
        shift. Returns ``(errors (T, B), integrands)``; errors in the integrand's units."""
        x = torch.as_tensor(x)
        if x.ndim != 3 or x.shape[-1] != self.dim:
            raise InputError(f"task family {self.spec!r} needs point sets of shape (B, N, {self.dim}), "
                             f"got {tuple(x.shape)}")
        rng = np.random.default_rng(seed)
        batch = self.draw(int(integrands), rng)
        t, (b, n, _) = len(batch), x.shape
        shift = torch.as_tensor(rng.random((t, b, 1, self.dim)), dtype=x.dtype, device=x.device)
        u = wrap(x[None] + shift).reshape(t, b * n, self.dim)
        estimate = batch.fetch(u).reshape(t, b, n).mean(-1)
        return estimate - batch.reference.to(x)[:, None], batch

    def loss(self, x, seed, integrands=32):
        """The task loss of ``x`` ``(B, N, 2)``: mean squared error over white noise's expected mean
        squared error on the same integrands (white noise scores 1); a differentiable scalar."""
        err, batch = self.errors(x, integrands, seed)
        white = batch.variance.to(err).mean().clamp(min=1e-300) / x.shape[1]
        return (err**2).mean() / white
