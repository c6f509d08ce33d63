"""Operators on point sets and the sample-program language.

A sample program is a Python *expression* such as ``bn(s) + proj(bn(s))`` or
``0.5*pcf(s, target="bnot") + anisotropy(s)``. It is parsed with :mod:`ast` against a whitelist —
never evaluated — into a loss ``x (B, N, D) -> scalar``.

Grammar
-------
* ``s`` is the pattern being trained.
* Losses take one point-set argument and keywords: ``bn`` / ``spectrum`` (``target=``, ``fmax=``,
  ``norm="l1"|"l2"``), ``pcf`` / ``histogram`` (``target=``, ``rmax=``), ``anisotropy``,
  ``discrepancy`` (``sigma_min=``, ``sigma_max=``), ``separation`` (``radius=``: a hinge on pairs
  closer than ``radius`` times the packing distance).
* Operators map point sets to point sets:
  ``proj(s, 1)`` all 1D projections, ``proj(s)`` or ``proj(s, 2)`` all 2D projections,
  ``proj(s, xz)`` one projection by axis letters (x y z w v = axes 0..4);
  ``prog(s)`` the prefixes ``N/4, N/2, N`` (or ``prog(s, 0.1, 0.5, 1)``);
  ``grid(s, xy)`` declares the named axes gridded (fixed during filtering);
  ``radial(s)`` the first two axes mapped onto the disk of radius 1/2 (Shirley–Chiu);
  ``threshold(grid(s, xy))`` the soft threshold slices of a gridded pattern on a full pixel grid
  (a dither mask: x, y pixel centres in raster order, the free axis the value; 32 fresh levels per
  evaluation, half of them in the shadows and highlights, or the fraction given as
  ``threshold(grid(s, xy), 0.25)`` — 0.25 weights the levels about as the benchmark does), for ``bn`` /
  ``spectrum`` (the blue-noise slice loss of :func:`.slices.threshold_loss`, ``target="step"`` by
  default; ``fmax`` and ``norm`` do not apply) and ``discrepancy`` (the Gaussian low-pass power of
  the slices, :func:`.slices.lowpass_loss`; ``sigma_min`` / ``sigma_max`` in pixels, default 1 and 3).
* ``task(s, family="envmap:assets/envmaps", integrands=32)`` is the task discrepancy: the mean
  squared Monte Carlo error of ``s`` over a family of integrands, each estimate with a fresh random
  toroidal shift, relative to white noise (white noise scores 1). The families (``envmap``, ``font``;
  :mod:`.tasks`) are named in :data:`e2e_apps.names.TASK_FAMILIES`.
* ``uniform(s)`` is 0 when every free (non-gridded) coordinate has an exactly uniform histogram
  (:func:`.grid.uniformity_loss`).
* An operator may also wrap a loss: ``proj(bn(s))`` means ``bn(proj(s))``.
* ``+ - * /`` with numbers combine losses: ``bn(s) + 0.1*anisotropy(s)``.

A loss applied to several point sets (a projection or prefix family) is their mean.
"""
import ast
import itertools
import math

import numpy as np
import torch

from .. import names
from ..errors import ProgramError, quote
from . import grid, losses, slices

AXES = "xyzwv"
LOSS_KEYWORDS = {
    "bn": {"target", "fmax", "norm"},
    "spectrum": {"target", "fmax", "norm"},
    "pcf": {"target", "rmax"},
    "histogram": {"target", "rmax"},
    "anisotropy": {"fmax"},
    "discrepancy": {"sigma_min", "sigma_max"},
    "separation": {"radius"},
    "uniform": set(),
    "task": {"family", "integrands"},
}
MAX_LENGTH = 2000  # characters of a program
MAX_DEPTH = 100  # nesting the parser is sure to handle
OPERATORS = ("proj", "prog", "grid", "radial", "threshold")
SLICE_LOSSES = ("bn", "spectrum", "discrepancy")  # the losses defined on threshold slices
KNOWN = sorted(set(LOSS_KEYWORDS) | set(OPERATORS) | {"s"})


# ----------------------------------------------------------------------------- operators

def projections(x, k=2, axes=None):
    """``x`` ``(B, N, D)`` → list of Cartesian projections: all ``k``-dimensional ones, or the one
    given by ``axes``."""
    dim = x.shape[-1]
    combos = [tuple(axes)] if axes is not None else list(itertools.combinations(range(dim), k))
    return [x[..., list(c)] for c in combos]


def prefixes(x, fractions=(0.25, 0.5, 1.0)):
    """Progressive subsets: the first ``ceil(f N)`` points for each fraction ``f``."""
    n = x.shape[1]
    return [x[:, : max(2, int(math.ceil(f * n)))] for f in fractions]


def concentric_disk(x):
    """Shirley–Chiu concentric map of axes 0, 1 of ``x`` ``(B, N, D)`` onto the disk of radius 1/2
    centred at (1/2, 1/2); area-preserving, other axes unchanged."""
    a, b = 2.0 * x[..., 0] - 1.0, 2.0 * x[..., 1] - 1.0
    first = a.abs() > b.abs()
    r = torch.where(first, a, b)
    safe = torch.where(first, a, b).abs().clamp(min=1e-12)
    phi = torch.where(first, (math.pi / 4) * b / safe * torch.sign(a),
                      math.pi / 2 - (math.pi / 4) * a / safe * torch.sign(b))
    phi = torch.where(first, phi, torch.where(b < 0, phi + math.pi, phi))
    phi = torch.where(first & (a < 0), phi + math.pi, phi)
    r = r.abs()
    disk = torch.stack([0.5 + 0.5 * r * torch.cos(phi), 0.5 + 0.5 * r * torch.sin(phi)], -1)
    return torch.cat([disk, x[..., 2:]], -1)


# ----------------------------------------------------------------------------- task families

def task_family(spec):
    """The family named by ``spec`` (``"KIND"`` or ``"KIND:ARG"``), built by its factory
    (:data:`e2e_apps.names.TASK_FAMILIES`): an object with ``loss(x (B, N, D), seed, integrands)``."""
    if not isinstance(spec, str) or not spec.strip():
        raise ProgramError(f"task family must be a string such as 'envmap:assets/envmaps', got {spec!r}")
    kind, _, arg = spec.strip().partition(":")
    if kind not in names.TASK_FAMILIES:
        known = ", ".join(sorted(names.TASK_FAMILIES))
        raise ProgramError(f"unknown task family {kind!r} in {spec!r}; known: {known} (e.g. 'envmap:assets/envmaps')")
    return names.resolve(names.TASK_FAMILIES[kind])(arg)


# ----------------------------------------------------------------------------- parser

class Program:
    """A parsed sample program.

    Parameters
    ----------
    text : str
        The program, e.g. ``"bn(s) + proj(bn(s))"``.
    target : str or Target
        Default spectral target for ``bn``/``spectrum`` (and PCF target for ``pcf``) when a call
        gives none.

    Attributes
    ----------
    fixed : tuple of int
        Axes declared gridded with ``grid(...)``.
    max_axis : int
        Highest axis index the program names (the pattern needs more dimensions than this).
    calls : int
        Evaluations so far; ``threshold()`` draws the levels of evaluation ``k`` from the seed
        ``(20190, k)`` (set it to the training step to make resumed runs reproducible).

    Calling the program on ``x`` ``(B, N, D)`` returns a scalar loss tensor.
    """

    def __init__(self, text, target="bnot"):
        if not isinstance(text, str) or not text.strip():
            raise ProgramError(f"program must be a non-empty string, got {text!r} (e.g. 'bn(s) + proj(bn(s))')")
        if len(text) > MAX_LENGTH:
            raise ProgramError(f"program is {len(text)} characters long; at most {MAX_LENGTH} are accepted "
                               f"(e.g. 'bn(s) + proj(bn(s))')")
        self.text, self.default_target = text.strip(), target
        self.calls = 0  # evaluations so far: threshold() draws the levels of call k from seed (20190, k)
        self.fixed, self.max_axis, self._cache = set(), -1, {}
        try:
            tree = ast.parse(self.text, mode="eval")
            kind, built = self._build(tree.body)
        except SyntaxError as exc:
            col = exc.offset or len(self.text)  # unexpected end of input has no offset
            raise ProgramError(f"program {quote(self.text)}: syntax error at col {col}: {exc.msg}") from None
        except (RecursionError, MemoryError):
            raise ProgramError(f"program nests too deeply (at most about {MAX_DEPTH} levels of calls, brackets or "
                               f"operators are accepted); write it flatter, e.g. 'bn(s) + proj(bn(s))'") from None
        if kind != "loss":
            raise ProgramError(f"program {quote(self.text)} must be a loss such as bn(s), got a {kind} expression")
        self._fn, self.weight = built
        if not 0 < self.weight < math.inf:  # 0*bn(s), 1e-400*bn(s), bn(s) - bn(s): nothing (or ascent) to train
            raise ProgramError(f"program {quote(self.text)}: its loss weights sum to {self.weight:g}; a program "
                               f"needs a positive, finite total weight (e.g. 'bn(s) + 0.5*pcf(s)')")
        self.fixed = tuple(sorted(self.fixed))

    def __call__(self, x):
        if x.shape[-1] <= self.max_axis:
            raise ProgramError(f"program {quote(self.text)} names axis {AXES[self.max_axis]} "
                               f"but the pattern is {x.shape[-1]}D")
        return self._fn(x)

    def __repr__(self):
        return f"Program({quote(self.text)})"

    # each builder returns (kind, value): kind in loss | set | number | string | axes
    def _error(self, node, message):
        raise ProgramError(f"program {quote(self.text)}, col {node.col_offset + 1}: {message}")

    def _build(self, node):
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return "number", float(node.value)
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            return "string", node.value
        if isinstance(node, ast.Name):
            if node.id == "s":
                return "set", lambda x: [x]
            if node.id and all(c in AXES for c in node.id) and len(set(node.id)) == len(node.id):
                return "axes", tuple(AXES.index(c) for c in node.id)
            self._error(node, f"unknown name {node.id!r}; known names: {', '.join(KNOWN)} and axis letters {AXES}")
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            kind, val = self._build(node.operand)
            sign = -1.0 if isinstance(node.op, ast.USub) else 1.0
            if kind == "number":
                return "number", sign * val
            if kind == "loss":
                fn, w = val
                return "loss", (lambda x: sign * fn(x), sign * w)
            self._error(node, f"cannot negate a {kind}")
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div)):
            return self._binop(node)
        if isinstance(node, ast.Call):
            return self._call(node)
        self._error(node, f"{type(node).__name__} is not allowed; use calls like bn(s), numbers and + - * /")

    def _binop(self, node):
        (lk, lv), (rk, rv) = self._build(node.left), self._build(node.right)
        op = type(node.op)
        if lk == rk == "number":
            if op is ast.Div and rv == 0:
                self._error(node, "division by zero")
            return "number", {ast.Add: lv + rv, ast.Sub: lv - rv, ast.Mult: lv * rv, ast.Div: lv / rv if rv else 0}[op]
        if op in (ast.Add, ast.Sub) and lk == rk == "loss":
            sign = 1.0 if op is ast.Add else -1.0
            (lf, lw), (rf, rw) = lv, rv
            return "loss", (lambda x: lf(x) + sign * rf(x), lw + sign * rw)
        if op is ast.Mult and {lk, rk} == {"loss", "number"}:
            (fn, fw), w = (lv, rv) if lk == "loss" else (rv, lv)
            return "loss", (lambda x: w * fn(x), w * fw)
        if op is ast.Div and lk == "loss" and rk == "number" and rv != 0:
            fn, fw = lv
            return "loss", (lambda x: fn(x) / rv, fw / rv)
        self._error(node, f"cannot combine {lk} and {rk} with {type(node.op).__name__}; losses add, numbers scale them")

    def _call(self, node):
        if not isinstance(node.func, ast.Name):
            self._error(node, "only plain calls such as bn(s) are allowed (no attributes or subscripts)")
        name = node.func.id
        if name in LOSS_KEYWORDS:
            return self._loss(node, name)
        if name in OPERATORS:
            return self._operator(node, name)
        self._error(node, f"unknown function {name!r}; known: {', '.join(sorted(set(LOSS_KEYWORDS) | set(OPERATORS)))}")

    def _keywords(self, node, allowed):
        out = {}
        for kw in node.keywords:
            if kw.arg is None or kw.arg not in allowed:
                self._error(node, f"{node.func.id}() takes keywords {sorted(allowed) or 'none'}, got {kw.arg!r}")
            kind, val = self._build(kw.value)
            if kind not in ("number", "string"):
                self._error(kw.value, f"keyword {kw.arg}= takes a number or a string, got a {kind}")
            out[kw.arg] = val
        return out

    def _loss(self, node, name):
        if len(node.args) != 1:
            self._error(node, f"{name}() takes exactly one point set, e.g. {name}(s); got {len(node.args)} arguments")
        kind, sets = self._build(node.args[0])
        if kind == "slices" and name not in SLICE_LOSSES:
            self._error(node.args[0], f"{name}() is not defined on threshold slices; use bn(threshold(...))")
        if kind not in ("set", "slices"):
            self._error(node.args[0], f"{name}() takes a point set such as s or proj(s), got a {kind}")
        kw = self._keywords(node, LOSS_KEYWORDS[name])
        if kind == "slices":
            if name == "discrepancy":
                lo, hi = float(kw.get("sigma_min", 1.0)), float(kw.get("sigma_max", 3.0))
                if not 0 < lo <= hi:
                    self._error(node, f"discrepancy needs 0 < sigma_min <= sigma_max (pixels), got {lo}, {hi}")
                return "loss", (self._slice_loss(None, sets, sigmas=(lo, hi)), 1.0)
            if set(kw) - {"target"}:
                self._error(node, f"{name}() on threshold slices takes only target=, got {sorted(kw)}")
            return "loss", (self._slice_loss(kw.get("target", "step"), sets), 1.0)
        one = self._make_loss(node, name, kw)
        return "loss", (lambda x: torch.stack([one(p) for p in sets(x)]).mean(), 1.0)

    def _make_loss(self, node, name, kw):
        if name in ("bn", "spectrum"):
            norm = kw.get("norm", "l1")
            if norm not in ("l1", "l2"):
                self._error(node, f"norm must be 'l1' or 'l2', got {norm!r}")
            fmax = kw.get("fmax")
            return lambda p: losses.spectrum_loss(p, self._target(kw.get("target"), p),
                                                  int(fmax) if fmax else None, norm)
        if name in ("pcf", "histogram"):
            rmax = float(kw.get("rmax", 2.5))
            return lambda p: losses.pcf_loss(p, self._pcf_target(kw.get("target"), p, rmax), rmax)
        if name == "anisotropy":
            fmax = kw.get("fmax")
            return lambda p: losses.anisotropy(p, int(fmax) if fmax else None)
        if name == "separation":
            radius = float(kw.get("radius", 0.8))
            if not 0 < radius <= 1:
                self._error(node, "separation radius must be in (0, 1] (relative to the packing distance), "
                                  f"got {radius}")
            return lambda p: losses.separation(p, radius)
        if name == "task":
            return self._task_loss(node, kw)
        if name == "uniform":
            return lambda p: torch.stack([grid.uniformity_loss(p[..., a]) for a in range(p.shape[-1])
                                          if a not in self.fixed]).mean()
        lo, hi = float(kw.get("sigma_min", 0.02)), float(kw.get("sigma_max", 0.2))
        if not 0 < lo < hi:
            self._error(node, f"discrepancy needs 0 < sigma_min < sigma_max, got {lo}, {hi}")
        return lambda p: losses.discrepancy(p, (lo, hi))

    def _task_loss(self, node, kw):
        """Task discrepancy; the integrands and shifts of evaluation ``k`` come from the seed
        ``(20191, k)`` (see ``calls``)."""
        if "family" not in kw:
            self._error(node, "task() needs family=, e.g. task(s, family='envmap:assets/envmaps')")
        count = kw.get("integrands", 32.0)
        if not (isinstance(count, float) and count == int(count) and count >= 1):
            self._error(node, f"task integrands= must be a whole number >= 1, got {count!r}")
        fam = task_family(kw["family"])

        def loss(p):
            self.calls += 1
            return fam.loss(p, [20191, self.calls], int(count))
        return loss

    def _slice_loss(self, target, slicing, sigmas=None):
        """Loss on the soft threshold slices of gridded patterns: each set ``(B, H·W, D)`` in raster
        order (two gridded axes, one free value axis) becomes value images ``(B, H, W)``; 32 levels
        are drawn fresh on every call (stratified, the operator's fraction of them in the shadows
        and highlights, t <= 1/8 or >= 7/8) from a generator seeded by the call count, so training is
        reproducible."""
        sets, extremes = slicing

        def loss(x):
            self.calls += 1
            rng = np.random.default_rng([20190, self.calls])
            out = []
            for p in sets(x):
                free = [a for a in range(p.shape[-1]) if a not in self.fixed]
                if len(free) != 1:
                    raise ProgramError(f"program {quote(self.text)}: threshold() needs exactly one free axis, "
                                       f"the pattern has {len(free)}")
                gx, gy = sorted(self.fixed)
                n = p.shape[1]
                xs = p[0, : min(n, 2), gx].detach()
                w = int(round(0.5 / float(xs[0])))
                if w < 1 or n % w or (n > 1 and abs(float(xs[-1] - xs[0]) * w - (1 if w > 1 else 0)) > 1e-6):
                    raise ProgramError(f"program {quote(self.text)}: threshold() needs the pixel grid in raster order "
                                       f"(e2e_apps.training.grid.grid_points)")
                values = p[..., free[0]].reshape(p.shape[0], n // w, w)
                levels = slices.slice_levels(32, rng, extremes)
                if sigmas is None:
                    out.append(slices.threshold_loss(values, levels, 8.0 / n, target=target))
                else:
                    out.append(slices.lowpass_loss(values, slices.quantile_levels(values, levels), 8.0 / n, sigmas))
            return torch.stack(out).mean()
        return loss

    def _target(self, spec, p):
        spec = self.default_target if spec is None else spec
        key = ("spectrum", str(spec), p.shape[-1])
        if key not in self._cache:
            self._cache[key] = losses.resolve_target(spec, p.shape[-1], p.shape[1])
        return self._cache[key]

    def _pcf_target(self, spec, p, rmax):
        spec = self.default_target if spec is None else spec
        key = ("pcf", str(spec), p.shape[-1], rmax)
        if key not in self._cache:
            self._cache[key] = losses.resolve_pcf_target(spec, p.shape[-1], rmax)
        return self._cache[key]

    def _operator(self, node, name):
        if not node.args:
            self._error(node, f"{name}() needs a point set or a loss as its first argument, e.g. {name}(s)")
        if node.keywords:
            self._error(node, f"{name}() takes no keywords")
        first = node.args[0]
        if isinstance(first, ast.Call) and isinstance(first.func, ast.Name) and first.func.id in LOSS_KEYWORDS:
            if len(first.args) != 1:  # op(loss(S, kw), extra) is rewritten as loss(op(S, extra), kw)
                self._error(first, f"{first.func.id}() takes exactly one point set, e.g. {first.func.id}(s)")
            moved = ast.copy_location(ast.Call(func=node.func, args=[first.args[0], *node.args[1:]], keywords=[]), node)
            return self._build(ast.copy_location(ast.Call(func=first.func, args=[moved], keywords=first.keywords),
                                                 first))
        kind, sets = self._build(first)
        if kind != "set":
            self._error(first, f"{name}() takes a point set such as s, got a {kind}")
        extra = [self._build(a) for a in node.args[1:]]
        if name == "threshold":
            if len(extra) > 1 or any(k != "number" or not 0 <= v <= 1 for k, v in extra):
                self._error(node, "threshold() takes a gridded point set and optionally the fraction of levels in "
                                  "the shadows and highlights (0..1), e.g. threshold(grid(s, xy)) or "
                                  "threshold(grid(s, xy), 0.25)")
            if len(self.fixed) != 2:
                self._error(node, "threshold() needs a pattern with two gridded axes (the pixel grid), "
                                  "e.g. threshold(grid(s, xy))")
            extremes = float(extra[0][1]) if extra else 0.5
            return "slices", (sets, extremes)
        if name == "proj":
            return "set", self._proj(node, sets, extra)
        if name == "prog":
            if any(k != "number" or not 0 < v <= 1 for k, v in extra):
                self._error(node, "prog() takes fractions in (0, 1], e.g. prog(s, 0.25, 0.5, 1)")
            fractions = tuple(v for _, v in extra) or (0.25, 0.5, 1.0)
            return "set", lambda x: [q for p in sets(x) for q in prefixes(p, fractions)]
        if name == "grid":
            if len(extra) != 1 or extra[0][0] != "axes":
                self._error(node, "grid() takes the gridded axes as letters, e.g. grid(s, x) or grid(s, xy)")
            self.fixed |= set(extra[0][1])
            self.max_axis = max(self.max_axis, *extra[0][1])
            return "set", sets
        if extra:
            self._error(node, "radial() takes only a point set, e.g. radial(s)")
        return "set", lambda x: [concentric_disk(p) for p in sets(x)]

    def _proj(self, node, sets, extra):
        if not extra:
            return lambda x: [q for p in sets(x) for q in projections(p, 2)]
        if len(extra) == 1 and extra[0][0] == "number" and extra[0][1] in (1, 2, 3):
            k = int(extra[0][1])
            return lambda x: [q for p in sets(x) for q in projections(p, k)]
        if len(extra) == 1 and extra[0][0] == "axes":
            axes = extra[0][1]
            self.max_axis = max(self.max_axis, *axes)
            return lambda x: [q for p in sets(x) for q in projections(p, axes=axes)]
        self._error(node, "proj() takes a dimension 1, 2 or 3 or axis letters: proj(s, 1), proj(s), proj(s, xz)")


def parse(text, target="bnot"):
    """Parse a sample program into a :class:`Program` (a callable loss)."""
    return Program(text, target)
