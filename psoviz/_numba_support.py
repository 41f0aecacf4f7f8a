"""What psoviz's compiled kernels share: one set of numba options and numpy's four minima and maxima.

Imported only by the kernel modules (which are imported on first use), so nothing else loads numba.
"""

from __future__ import annotations

import warnings

from numba import njit

__all__ = ["CACHED", "JIT", "fmax", "fmin", "maximum", "minimum"]


def _probe() -> None:
    """A function for numba to find a cache directory for (this package's files share one)."""


def _cache_found() -> bool:
    """Whether numba can cache psoviz's kernels: beside them in ``__pycache__``, else in the user's
    cache directory (``~/.cache/numba``, ``NUMBA_CACHE_DIR``). With neither writable (a read-only
    install and home, measured) ``cache=True`` raises at import, so the kernels go uncached."""
    try:
        njit(cache=True)(_probe)
    except RuntimeError as exc:  # numba: "cannot cache function ...: no locator available"
        warnings.warn(f"psoviz: numba cannot cache its kernels, they compile in every process ({exc}); "
                      "set NUMBA_CACHE_DIR to a writable directory", RuntimeWarning, stacklevel=2)
        return False
    return True


CACHED = _cache_found()
# cache: compiled once per machine; error_model "numpy": 1/0 is inf, as in numpy.
JIT = dict(cache=CACHED, nogil=True, error_model="numpy")


@njit(**JIT)
def fmin(a, b):
    """np.fmin: the other operand when one is NaN."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a <= b else b


@njit(**JIT)
def fmax(a, b):
    """np.fmax: the other operand when one is NaN."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a >= b else b


@njit(**JIT)
def minimum(a, b):
    """np.minimum: NaN propagates. As selects rather than branches (measured 15-20 % off the move)."""
    smaller = a if a <= b else b
    return a + b if (a != a) | (b != b) else smaller


@njit(**JIT)
def maximum(a, b):
    """np.maximum: NaN propagates, the same way."""
    larger = a if a >= b else b
    return a + b if (a != a) | (b != b) else larger
