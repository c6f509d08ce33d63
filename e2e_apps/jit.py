"""numba's first kernel load, without one slow import: :func:`skip_blas_probe`."""
import sys


def skip_blas_probe():
    """Import ``numba.np.arraymath`` (numba imports it to fill its registries on the first kernel
    load) with its BLAS probe answered instead of run. The probe imports scipy.linalg, 0.15 s of a
    0.7 s ``e2e-sample``, only to learn whether ``np.correlate`` in a kernel may call BLAS (none of
    this package's do). The flag is set to the probe's answer (scipy is installed: scikit-image
    needs it), and ``np.dot`` still imports scipy.linalg when a kernel using it compiles. Modules
    whose kernels run whenever they are imported call this at import; it does nothing once
    arraymath or scipy.linalg is imported."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    sys.modules["scipy.linalg.cython_blas"] = None  # the probe's import fails at once
    try:
        import numba.np.arraymath as arraymath
    finally:
        del sys.modules["scipy.linalg.cython_blas"]
    if getattr(arraymath, "_HAVE_BLAS", None) is False:
        arraymath._HAVE_BLAS = True
