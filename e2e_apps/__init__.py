"""e2e-apps: learned sampling patterns for image work.

Implements "End-to-end Sampling Patterns" (Leimkühler, Singh, Myszkowski, Seidel, Ritschel; published
as "Deep Point Correlation Design", SIGGRAPH Asia 2019): a small filter of iterated RBF convolutions,
trained by back-propagation against a *sample program* such as ``bn(s) + proj(bn(s))``, turns random
points into a pattern with the programmed properties, in O(N) for any N.

Library calls take and return numpy arrays; see the README for the conventions. Names are loaded on
first use (torch, numba, matplotlib and trimesh only when a call needs them), so importing the
package, and starting a command, is fast.
"""
import importlib

from .errors import E2EError, FilterFileError, ImageError, InputError, OutputError, ProgramError

__version__ = "0.1.0"

_LAZY = {  # public name -> module that defines it
    "sample": ".core.sampling", "load_filter": ".core.files", "known_filters": ".names",
    "FilterRecord": ".core.record",
    "Filter": ".training.filter", "parse": ".training.program", "train": ".training.train",
    "halftone": ".halftoning", "dither_mask": ".halftoning",
    "apply_filter": ".core.apply", "adaptive_sample": ".core.adaptive", "stipple": ".stippling",
    "place": ".placement", "Placement": ".placement",
}
__all__ = sorted(_LAZY) + ["analysis", "E2EError", "InputError", "ProgramError", "FilterFileError", "ImageError",
                           "OutputError"]


def __getattr__(name):
    if name == "analysis":
        return importlib.import_module(".analysis", __name__)
    if name not in _LAZY:
        raise AttributeError(f"module 'e2e_apps' has no attribute {name!r}")
    value = getattr(importlib.import_module(_LAZY[name], __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
