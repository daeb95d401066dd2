""":func:`as_model`: python-control / scipy systems, ``(b, a)`` tuples and SOS arrays as models.

python-control objects are recognised by their module name, so python-control is imported only
by the caller that made them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.signal

from .discrete import DiscreteLTI, DiscreteSOS, DiscreteStateSpace, DiscreteTF
from .errors import LTIError
from .matrices import _same_fs

__all__ = ["as_model"]

_ACCEPTED = (
    "a freqsep.library.lti model (DiscreteTF, DiscreteSOS, DiscreteStateSpace), a discrete "
    "python-control TransferFunction/StateSpace, a discrete scipy.signal dlti "
    "(TransferFunction/StateSpace/ZerosPolesGain with dt), a (b, a) tuple of lfilter "
    "coefficients, or an SOS array of shape (n, 6)"
)


def _descending_to_ascending(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``num(z)/den(z)`` (descending powers of z) -> lfilter coefficients in ``z^-1``."""
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if den.size == 0:
        raise LTIError("as_model: the denominator is zero")
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise LTIError("as_model: improper transfer function (numerator degree > denominator)")
    b = np.concatenate([np.zeros(den.size - num.size), num])
    return b, den


def _check_dt(dt: Any, fs: float | None, who: str) -> float:
    if dt is None or dt is False or (not isinstance(dt, bool) and float(dt) == 0.0):
        raise LTIError(f"as_model: {who} is continuous-time (dt={dt!r}); need a discrete system")
    if dt is True:
        if fs is None:
            raise LTIError(f"as_model: {who} has an unspecified sample time (dt=True); pass fs=...")
        return fs
    sys_fs = 1.0 / float(dt)
    if fs is not None and not _same_fs(sys_fs, float(fs)):
        raise LTIError(
            f"as_model: {who} has dt={float(dt):.12g} s (fs={sys_fs:.12g} Hz) but "
            f"fs={float(fs):.12g} Hz was requested"
        )
    return sys_fs


def as_model(obj: Any, fs: float | None = None) -> DiscreteLTI:
    """Convert ``obj`` to a :class:`DiscreteLTI` at sample rate ``fs``.

    Accepted: a model of this package (its ``fs`` must equal ``fs`` if given), a discrete
    python-control ``TransferFunction``/``StateSpace`` (``dt`` must equal ``1/fs`` if given), a
    discrete :class:`scipy.signal.dlti`, a ``(b, a)`` tuple (ascending powers of ``z^-1``, needs
    ``fs``), or an SOS array of shape ``(n, 6)`` (needs ``fs``).
    """
    if isinstance(obj, DiscreteLTI):
        if fs is not None and not _same_fs(obj.fs, float(fs)):
            raise LTIError(
                f"as_model: model has fs={obj.fs:.12g} Hz but fs={float(fs):.12g} Hz was requested"
            )
        return obj
    mod = type(obj).__module__ or ""
    name = type(obj).__name__
    if mod.startswith("control"):
        if (
            not (getattr(obj, "ninputs", 1) == 1 and getattr(obj, "noutputs", 1) == 1)
            and name != "StateSpace"
        ):
            raise LTIError("as_model: only SISO python-control transfer functions are accepted")
        sys_fs = _check_dt(getattr(obj, "dt", None), fs, f"python-control {name}")
        if name == "TransferFunction":
            b, a = _descending_to_ascending(obj.num[0][0], obj.den[0][0])
            return DiscreteTF(b, a, sys_fs)
        if name == "StateSpace":
            return DiscreteStateSpace(obj.A, obj.B, obj.C, obj.D, sys_fs)
        raise LTIError(f"as_model: unsupported python-control object {name}; accepted: {_ACCEPTED}")
    if isinstance(obj, scipy.signal.dlti):
        sys_fs = _check_dt(obj.dt, fs, f"scipy {name}")
        if isinstance(obj, scipy.signal.StateSpace):
            return DiscreteStateSpace(obj.A, obj.B, obj.C, obj.D, sys_fs)
        tf = obj.to_tf() if not isinstance(obj, scipy.signal.TransferFunction) else obj
        b, a = _descending_to_ascending(tf.num, tf.den)
        return DiscreteTF(b, a, sys_fs)
    if isinstance(obj, tuple) and len(obj) == 2:
        if fs is None:
            raise LTIError("as_model: a (b, a) tuple needs fs=... (sample rate in Hz)")
        return DiscreteTF(obj[0], obj[1], fs)
    if isinstance(obj, np.ndarray | list) and np.ndim(obj) == 2 and np.shape(obj)[1] == 6:
        if fs is None:
            raise LTIError("as_model: an SOS array needs fs=... (sample rate in Hz)")
        return DiscreteSOS(obj, fs)
    raise LTIError(f"as_model: cannot use {name}; accepted: {_ACCEPTED}")
