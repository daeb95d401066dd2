"""IIR filters in second-order sections (cascade or parallel) or in direct form.

Constructors: :meth:`IIR.from_tf`, :meth:`IIR.from_sos`, :meth:`IIR.from_zpk`,
:meth:`IIR.from_control`, :meth:`IIR.from_modes`.
"""

from __future__ import annotations

import warnings

import numpy as np

from .base import (
    Block,
    BlockError,
    Port,
    fail,
    finite_float,
    float_array,
    kernel,
    positive_float,
)

_DELAY_SECTION = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 0.0])

UNSTABLE_RADIUS = 1.0 + 1e-6
"""Poles farther than this from the origin make :class:`IIR` warn (poles on the unit circle,
integrators, are marginally stable and do not; the margin absorbs root-finding rounding)."""


class UnstableFilterWarning(UserWarning):
    """An :class:`IIR` whose denominator has a pole outside the unit circle."""


def _warn_if_unstable(denominators: list[np.ndarray]) -> None:
    radius = 0.0
    for a in denominators:
        a = np.trim_zeros(np.asarray(a, dtype=float), "b")
        if a.size > 1:
            radius = max(radius, float(np.max(np.abs(np.roots(a)))))
    if radius > UNSTABLE_RADIUS:
        warnings.warn(
            f"IIR: unstable denominator: the largest pole radius is {radius:.6g} (> 1), so the "
            "output grows without bound; check the coefficients (ascending powers of z^-1, "
            "as scipy.signal.lfilter takes them)",
            UnstableFilterWarning,
            stacklevel=4,
        )


@kernel
def _cascade_output(k, p, s, u):
    sos = p.sos
    z = s.z
    x = u
    for i in range(sos.shape[0]):
        x = sos[i, 0] * x + z[i, 0] if sos[i, 0] != 0.0 else z[i, 0]
    return (x,)


@kernel
def _cascade_output_delayed(k, p, s):
    # Some section has b0 = 0, so the output does not depend on u: evaluate with u = 0.
    sos = p.sos
    z = s.z
    x = 0.0
    for i in range(sos.shape[0]):
        x = sos[i, 0] * x + z[i, 0] if sos[i, 0] != 0.0 else z[i, 0]
    return (x,)


@kernel
def _cascade_update(k, p, s, u):
    sos = p.sos
    z = s.z
    x = u
    for i in range(sos.shape[0]):
        y = sos[i, 0] * x + z[i, 0] if sos[i, 0] != 0.0 else z[i, 0]
        z[i, 0] = sos[i, 1] * x - sos[i, 4] * y + z[i, 1]
        z[i, 1] = sos[i, 2] * x - sos[i, 5] * y
        x = y


@kernel
def _biquad_output(k, p, s, u):
    c = p.sos
    return (c[0, 0] * u + s.z[0, 0],)


@kernel
def _biquad_output_delayed(k, p, s):
    return (s.z[0, 0],)


@kernel
def _biquad_update(k, p, s, u):
    c = p.sos
    z = s.z
    y = c[0, 0] * u + z[0, 0] if c[0, 0] != 0.0 else z[0, 0]
    z[0, 0] = c[0, 1] * u - c[0, 4] * y + z[0, 1]
    z[0, 1] = c[0, 2] * u - c[0, 5] * y


@kernel
def _parallel_output(k, p, s, u):
    sos = p.sos
    z = s.z
    y = p.direct[0] * u
    for i in range(sos.shape[0]):
        y += sos[i, 0] * u + z[i, 0]
    return (y,)


@kernel
def _parallel_output_delayed(k, p, s):
    sos = p.sos
    z = s.z
    y = 0.0
    for i in range(sos.shape[0]):
        y += z[i, 0]
    return (y,)


@kernel
def _parallel_update(k, p, s, u):
    sos = p.sos
    z = s.z
    for i in range(sos.shape[0]):
        y = sos[i, 0] * u + z[i, 0]
        z[i, 0] = sos[i, 1] * u - sos[i, 4] * y + z[i, 1]
        z[i, 1] = sos[i, 2] * u - sos[i, 5] * y


@kernel
def _direct_output(k, p, s, u):
    return (p.b[0] * u + s.z[0],)


@kernel
def _direct_output_delayed(k, p, s):
    return (s.z[0],)


@kernel
def _direct_update(k, p, s, u):
    b = p.b
    a = p.a
    z = s.z
    n = z.shape[0]
    y = b[0] * u + z[0]
    for i in range(n - 1):
        z[i] = b[i + 1] * u - a[i + 1] * y + z[i + 1]
    z[n - 1] = b[n] * u - a[n] * y


class IIR(Block):
    """Linear IIR filter, SISO, in one of three forms.

    * cascade SOS (direct form II transposed sections):
      ``H(z) = prod_i (b0_i + b1_i z^-1 + b2_i z^-2) / (1 + a1_i z^-1 + a2_i z^-2)``;
    * parallel SOS (modal): ``H(z) = d + sum_i (b0_i + b1_i z^-1 + b2_i z^-2) / (1 + a1_i ...)``;
    * direct form II transposed of ``B(z^-1) / A(z^-1)``: the same recursion as
      ``scipy.signal.lfilter(b, a, u)``.

    Ports: input ``in`` (feedthrough iff the leading coefficient is non-zero), output ``out``.
    Use the ``from_*`` constructors.
    """

    def __init__(
        self, *, sos=None, b=None, a=None, form: str = "cascade", direct: float = 0.0, fs=None
    ) -> None:
        self.form = form
        if form in ("cascade", "parallel"):
            sos = _check_sos(sos)
            self.sos = sos
            if form == "cascade":
                ft = bool(np.all(sos[:, 0] != 0.0))
                kernels = (_cascade_output, _cascade_output_delayed, _cascade_update)
                if sos.shape[0] == 1:  # one biquad: no section loop
                    kernels = (_biquad_output, _biquad_output_delayed, _biquad_update)
                params = {"sos": sos}
            else:
                direct = finite_float(self, "direct", direct)
                ft = bool(direct != 0.0 or np.any(sos[:, 0] != 0.0))
                kernels = (_parallel_output, _parallel_output_delayed, _parallel_update)
                params = {"sos": sos, "direct": np.array([float(direct)])}
            state = {"z": np.zeros((sos.shape[0], 2))}
        elif form == "direct":
            b, a = _check_ba(b, a)
            ft = bool(b[0] != 0.0)
            kernels = (_direct_output, _direct_output_delayed, _direct_update)
            params = {"b": b, "a": a}
            state = {"z": np.zeros(b.size - 1)}
            self.b, self.a = b, a
        else:
            raise fail(self, "form", "'cascade', 'parallel' or 'direct'", form)
        _warn_if_unstable([a] if form == "direct" else [row[3:] for row in params["sos"]])
        self.output_kernel = kernels[0] if ft else kernels[1]
        self.update_kernel = kernels[2]
        super().__init__(
            inputs=[Port("in", 1, feedthrough=ft)],
            outputs=[Port("out", 1)],
            params=params,
            state=state,
            fs=fs,
        )

    # -- constructors ------------------------------------------------------------------
    @classmethod
    def from_sos(cls, sos, *, fs: float | None = None) -> IIR:
        """Cascade of second-order sections ``sos`` (n, 6) as in ``scipy.signal.sosfilt``."""
        return cls(sos=sos, form="cascade", fs=fs)

    @classmethod
    def from_tf(cls, b, a, *, fs: float | None = None, form: str = "sos") -> IIR:
        """``B(z^-1)/A(z^-1)`` with ``b``, ``a`` in ascending powers of z^-1 (``lfilter``).

        ``form="sos"`` factors it into second-order sections, keeping leading zeros of ``b`` as
        exact delay sections (scipy's ``tf2sos`` would drop them); ``form="direct"`` runs the
        same recursion as ``lfilter`` (exact for any order, but high orders amplify rounding).
        """
        b, a = _check_ba(b, a)
        if form == "direct":
            return cls(b=b, a=a, form="direct", fs=fs)
        if form != "sos":
            raise fail(cls.__name__, "form", "'sos' or 'direct'", form)
        return cls(sos=_tf_to_sos(b, a), form="cascade", fs=fs)

    @classmethod
    def from_zpk(cls, z, p, k, *, fs: float | None = None) -> IIR:
        """``k prod(z - z_i) / prod(z - p_i)``; a relative degree r becomes r exact delays."""
        z = _roots(cls.__name__, "z", z)
        p = _roots(cls.__name__, "p", p)
        k = finite_float(cls.__name__, "k", np.real(k))
        if z.size > p.size:
            raise fail(cls.__name__, "z", f"at most {p.size} zeros (a causal filter)", z.size)
        r = p.size - z.size
        return cls(sos=_zpk_to_sos(z, p, k, r), form="cascade", fs=fs)

    @classmethod
    def from_control(cls, sys, *, fs: float | None = None, form: str = "sos") -> IIR:
        """A discrete SISO python-control ``TransferFunction``/``StateSpace`` or scipy ``dlti``."""
        b, a, dt = _control_to_ba(sys)
        sys_fs = None if dt in (None, True, 0) else 1.0 / float(dt)
        if fs is not None and sys_fs is not None and not np.isclose(fs, sys_fs, rtol=1e-9):
            raise BlockError(
                f"IIR.from_control: the system's sample time dt={dt} (fs={sys_fs:g} Hz) "
                f"differs from fs={fs:g} Hz"
            )
        return cls.from_tf(b, a, fs=fs if fs is not None else sys_fs, form=form)

    @classmethod
    def from_modes(cls, modes, *, fs: float, direct: float = 0.0) -> IIR:
        """Sum of second-order modes, built mode by mode (parallel form).

        Each mode is either ``(f_hz, zeta, gain)`` for the continuous mode
        ``gain / (s^2 + 2 zeta w s + w^2)``, ``w = 2 pi f_hz`` (``f_hz = 0``: ``gain / s^2``),
        discretised with a zero-order hold at ``fs``, or a discrete SOS row ``[b0, b1, b2, 1, a1,
        a2]``. ``H(z) = direct + sum_i H_i(z)``.
        """
        fs = positive_float(cls.__name__, "fs", fs)
        rows = []
        for i, m in enumerate(modes):
            m = float_array(cls.__name__, f"modes[{i}]", m).ravel()
            if m.size == 3:
                rows.append(_zoh_mode(*m, fs=fs))
            elif m.size == 6:
                rows.append(m)
            else:
                raise fail(cls.__name__, f"modes[{i}]", "(f_hz, zeta, gain) or an SOS row", m)
        if not rows:
            raise fail(cls.__name__, "modes", "a non-empty sequence of modes", modes)
        return cls(sos=np.array(rows), form="parallel", direct=direct, fs=fs)

    def sos_array(self) -> np.ndarray:
        """The model as a cascade SOS array (for ``scipy.signal.sosfilt`` / ``sosfreqz``)."""
        if self.form == "cascade":
            return self.sos.copy()
        if self.form == "direct":
            return _tf_to_sos(self.b, self.a)
        raise BlockError("IIR.sos_array: a parallel IIR has no exact cascade form; use freqresp")

    def freqresp(self, f_hz, fs: float | None = None) -> np.ndarray:
        """Complex frequency response at ``f_hz`` (needs ``fs`` here or on the block)."""
        from scipy import signal

        fs = fs or self.fs
        if fs is None:
            raise BlockError("IIR.freqresp: give fs (the block has none)")
        fs = positive_float("IIR.freqresp", "fs", fs)
        w = 2 * np.pi * np.asarray(f_hz, dtype=float) / fs
        if self.form == "direct":
            return signal.freqz(self.b, self.a, worN=w)[1]
        h = (
            np.ones_like(w, dtype=complex)
            if self.form == "cascade"
            else 0j + self.params["direct"][0] * np.ones_like(w)
        )
        for row in self.sos:
            hi = signal.freqz(row[:3], row[3:], worN=w)[1]
            h = h * hi if self.form == "cascade" else h + hi
        return h


def _roots(kind: str, name: str, value) -> np.ndarray:
    try:
        r = np.atleast_1d(np.asarray(value, dtype=complex))
    except (TypeError, ValueError):
        raise fail(kind, name, "an array of complex numbers", value) from None
    if r.ndim != 1 or not np.all(np.isfinite(r)):
        raise fail(kind, name, "a 1-D array of finite complex numbers", value)
    return r


def _check_sos(sos) -> np.ndarray:
    s = float_array("IIR", "sos", sos)
    if s.ndim == 1 and s.size == 6:
        s = s.reshape(1, 6)
    if s.ndim != 2 or s.shape[1] != 6:
        raise fail("IIR", "sos", "an array of shape (n_sections, 6)", s.shape)
    if np.any(s[:, 3] == 0):
        raise fail("IIR", "sos", "sections with a0 != 0", s[:, 3])
    return np.ascontiguousarray(s / s[:, 3:4])


def _check_ba(b, a) -> tuple[np.ndarray, np.ndarray]:
    b = np.atleast_1d(float_array("IIR", "b", b))
    a = np.atleast_1d(float_array("IIR", "a", a))
    if b.ndim != 1 or a.ndim != 1:
        raise fail("IIR", "b, a", "1-D coefficient arrays", (b.shape, a.shape))
    if a[0] == 0:
        raise fail("IIR", "a", "a[0] != 0", a[:3])
    n = max(a.size, b.size, 2)
    b = np.concatenate([b, np.zeros(n - b.size)]) / a[0]
    a = np.concatenate([a, np.zeros(n - a.size)]) / a[0]
    return b, a


def _tf_to_sos(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    if b.size <= 3 and a.size <= 3:  # already one section (b0 = 0 included), no factoring
        return np.concatenate([np.pad(b, (0, 3 - b.size)), np.pad(a, (0, 3 - a.size))])[None]
    from scipy import signal

    nz = np.flatnonzero(b)
    if nz.size == 0:
        return np.array([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    d = int(nz[0])
    bt = np.concatenate([b[d:], np.zeros(d)])
    z, p, k = signal.tf2zpk(bt, a)
    return _zpk_to_sos(z, p, k, d, pad=len(a) - 1 - len(z))


def _zpk_to_sos(z, p, k: float, delays: int, pad: int | None = None) -> np.ndarray:
    from scipy import signal

    # Equal zero and pole counts make each section's b0 the true leading coefficient;
    # the relative degree is then restored by exact z^-1 sections.
    pad = p.size - z.size if pad is None else pad
    z = np.concatenate([z, np.zeros(max(pad, 0))])
    p = np.concatenate([p, np.zeros(max(z.size - p.size, 0))])
    if p.size == 0:
        sos = np.array([[k, 0.0, 0.0, 1.0, 0.0, 0.0]])
    else:
        sos = signal.zpk2sos(z, p, k)
    if delays:
        sos = np.vstack([np.tile(_DELAY_SECTION, (delays, 1)), sos])
    return sos


def _zoh_mode(f_hz: float, zeta: float, gain: float, *, fs: float) -> np.ndarray:
    from scipy import signal

    w = 2 * np.pi * f_hz
    # num = [gain], not [0, 0, gain]: leading zeros make scipy warn BadCoefficients (same result)
    num, den = [gain], [1.0, 2 * zeta * w, w * w]
    bd, ad, _ = signal.cont2discrete((num, den), 1.0 / fs, method="zoh")
    bd = np.atleast_1d(np.squeeze(bd))
    bd = np.concatenate([np.zeros(3 - bd.size), bd]) if bd.size < 3 else bd[-3:]
    return np.concatenate([bd, ad]) / ad[0]


def _control_to_ba(sys):
    from scipy import signal

    try:
        import control
    except ImportError:  # pragma: no cover
        control = None
    if control is not None and isinstance(sys, (control.TransferFunction, control.StateSpace)):
        if sys.ninputs != 1 or sys.noutputs != 1:
            raise BlockError("IIR.from_control: the system must be SISO; use StateSpace for MIMO")
        if not sys.isdtime():
            raise BlockError("IIR.from_control: the system must be discrete-time (dt > 0)")
        tf = control.tf(sys) if isinstance(sys, control.StateSpace) else sys
        num = np.atleast_1d(np.squeeze(np.asarray(tf.num[0][0], dtype=float)))
        den = np.atleast_1d(np.squeeze(np.asarray(tf.den[0][0], dtype=float)))
        return _descending_to_ascending(num, den) + (sys.dt,)
    if isinstance(sys, signal.dlti):
        tf = sys.to_tf()
        num = np.atleast_1d(np.squeeze(tf.num))
        return _descending_to_ascending(num, np.atleast_1d(tf.den)) + (sys.dt,)
    raise BlockError(
        "IIR.from_control: expected a discrete python-control TransferFunction/StateSpace or a "
        f"scipy dlti, got {type(sys).__name__}"
    )


def _descending_to_ascending(num: np.ndarray, den: np.ndarray):
    # Descending powers of z -> ascending powers of z^-1: pad the numerator on the left.
    num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
    den = np.trim_zeros(den, "f")
    if num.size > den.size:
        raise BlockError("IIR.from_control: the system is improper (more zeros than poles)")
    return np.concatenate([np.zeros(den.size - num.size), num]), den
