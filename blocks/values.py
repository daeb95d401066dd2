"""Helpers for kernels that accept a port value that is either a float (width 1) or an array."""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload


def as_array(u, tmp):
    """Return ``u`` as a 1-D array: an array unchanged, a float written into ``tmp[0]``."""
    if isinstance(u, np.ndarray):
        return u
    tmp[0] = u
    return tmp


@overload(as_array, inline="always")
def _as_array_overload(u, tmp):
    if isinstance(u, types.Array):
        return lambda u, tmp: u

    def impl(u, tmp):
        tmp[0] = u
        return tmp

    return impl


def put(buf, i, u):
    """Write ``u`` (float or array) into ``buf`` at ``i``; return the index after it."""
    if isinstance(u, np.ndarray):
        buf[i : i + u.shape[0]] = u
        return i + u.shape[0]
    buf[i] = u
    return i + 1


@overload(put, inline="always")
def _put_overload(buf, i, u):
    if isinstance(u, types.Array):

        def impl_a(buf, i, u):
            for j in range(u.shape[0]):
                buf[i + j] = u[j]
            return i + u.shape[0]

        return impl_a

    def impl_s(buf, i, u):
        buf[i] = u
        return i + 1

    return impl_s
