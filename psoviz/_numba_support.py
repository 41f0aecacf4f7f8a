"""What psoviz's compiled kernels share: one set of numba options and numpy's four minima and maxima.

Imported only by the kernel modules (which are imported on first use), so nothing else loads numba.
"""

from __future__ import annotations

from numba import njit

__all__ = ["JIT", "fmax", "fmin", "maximum", "minimum"]

# cache: compiled once per machine (in __pycache__); error_model "numpy": 1/0 is inf, as in numpy.
JIT = dict(cache=True, nogil=True, error_model="numpy")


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
    """np.minimum: NaN propagates."""
    if a != a or b != b:
        return a + b
    return a if a <= b else b


@njit(**JIT)
def maximum(a, b):
    """np.maximum: NaN propagates."""
    if a != a or b != b:
        return a + b
    return a if a >= b else b
