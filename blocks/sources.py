"""Source blocks: ArraySource, WhiteNoise, Sine, Constant.

All sources have no inputs and one output port ``out``; time is the integer sample index ``k``.
"""

from __future__ import annotations

import numpy as np

from .base import (
    Block,
    BlockError,
    Port,
    fail,
    finite_float,
    float_array,
    kernel,
    non_finite_where,
    whole,
)


def _finite_samples(label: str, name: str, a: np.ndarray, k0: int) -> None:
    """Raise naming the sample (``k0`` + row) and the port of the first NaN or Inf of ``a``."""
    if a.size and not np.all(np.isfinite(a)):
        row = int(np.argwhere(~np.isfinite(a))[0][0])
        column = "" if a.ndim == 1 else f", element {int(np.argwhere(~np.isfinite(a))[0][1])}"
        raise BlockError(
            f"ArraySource: {label} holds NaN or Inf at sample {k0 + row}{column} of output 'out' "
            f"({non_finite_where(a, name)}); sources must be finite"
        )


@kernel
def _table_output(k, p, s):
    return (p.data[k - p.start[0]],)


class ArraySource(Block):
    """Play back an array: ``y(k) = x[k]`` (``x`` of shape (n,) or (n, width)).

    Ports: output ``out`` (width 1 for 1-D ``x``, else ``x.shape[1]``).
    Data can be streamed: ``Simulation.run(n, inputs={name: chunk})`` replaces the data by
    ``chunk`` and plays it from its first sample; without new data, playback continues where the
    last run stopped, and asking for more samples than remain is an error.
    """

    output_kernel = _table_output
    update_kernel = None

    def __init__(self, x=None, *, width: int | None = None, fs: float | None = None) -> None:
        if x is not None and np.size(x) == 0:
            shape = np.shape(x)
            width = width if width is not None or len(shape) < 2 else shape[1]
            x = None
        if x is None:
            w = whole(self, "width", 1 if width is None else width, 1)
            data = np.zeros((0,) if w == 1 else (0, w))
        else:
            try:
                raw = np.asarray(x, dtype=np.float64)
            except (TypeError, ValueError):
                raw = None  # float_array says what is wrong
            if raw is not None:
                _finite_samples("parameter 'x'", "x", raw, 0)
            data = float_array(self, "x", x)
            if data.ndim > 2:
                raise fail(self, "x", "a 1-D (n,) or 2-D (n, width) array", data.shape)
            w = 1 if data.ndim == 1 else data.shape[1]
            if width is not None and whole(self, "width", width, 1) != w:
                raise fail(self, "width", f"{w} (the width of x)", width)
        super().__init__(
            outputs=[Port("out", w)],
            params={"data": data, "start": np.zeros(1, dtype=np.int64)},
            fs=fs,
        )

    def _check(self, data: np.ndarray, k0: int = 0) -> np.ndarray:
        if np.size(data):
            chunk = np.asarray(data, dtype=np.float64)
            _finite_samples("the streamed data", "data", chunk, k0)
        a = float_array(self, "inputs", data) if np.size(data) else np.asarray(data, float)
        w = self.outputs[0].width
        if (w == 1 and a.ndim != 1) or (w > 1 and (a.ndim != 2 or a.shape[1] != w)):
            want = "(n,)" if w == 1 else f"(n, {w})"
            raise BlockError(f"ArraySource: streamed data must have shape {want}, got {a.shape}")
        return np.ascontiguousarray(a)

    def feed(self, data, k0, params, state) -> None:
        params["data"] = self._check(data, k0)
        params["start"] = np.array([k0], dtype=np.int64)

    def prepare(self, n, k0, params, state, runtime) -> None:
        left = params["data"].shape[0] - (k0 - int(params["start"][0]))
        if left < n:
            raise BlockError(
                f"ArraySource has {left} samples left but the run asks for {n}; "
                "pass more data with run(n, inputs={name: array})"
            )


class WhiteNoise(Block):
    """Gaussian white noise ``y(k) = mean + std * w(k)``, ``w ~ N(0, 1)`` i.i.d.

    The draws are NumPy's ``default_rng(seed).standard_normal``, made before each run, so a run
    in chunks equals one run and ``np.random.default_rng(seed).standard_normal(n) * std + mean``
    reproduces the signal. Ports: output ``out`` (``width``).
    """

    output_kernel = _table_output
    update_kernel = None

    def __init__(
        self, std: float = 1.0, *, seed: int = 0, mean: float = 0.0, width: int = 1, fs=None
    ) -> None:
        self.std = finite_float(self, "std", std)
        if self.std < 0:
            raise fail(self, "std", "a number >= 0", std)
        self.mean = finite_float(self, "mean", mean)
        self.seed = whole(self, "seed", seed, 0)
        w = whole(self, "width", width, 1)
        super().__init__(
            outputs=[Port("out", w)],
            params={
                "data": np.zeros((1,) if w == 1 else (1, w)),
                "start": np.zeros(1, dtype=np.int64),
            },
            fs=fs,
        )

    def prepare(self, n, k0, params, state, runtime) -> None:
        rng = runtime.setdefault("rng", np.random.default_rng(self.seed))
        w = self.outputs[0].width
        shape = (n,) if w == 1 else (n, w)
        params["data"] = rng.standard_normal(shape) * self.std + self.mean
        params["start"] = np.array([k0], dtype=np.int64)


@kernel
def _sine_output(k, p, s):
    return (p.amplitude[0] * np.sin(p.omega[0] * k + p.phase[0]) + p.offset[0],)


class Sine(Block):
    """Sinusoid ``y(k) = A sin(2 pi f k / fs + phi) + offset`` (``fs`` of the graph).

    Ports: output ``out`` (width 1).
    """

    output_kernel = _sine_output
    update_kernel = None

    def __init__(
        self, amplitude: float, freq_hz: float, *, phase: float = 0.0, offset: float = 0.0, fs=None
    ) -> None:
        self.amplitude = finite_float(self, "amplitude", amplitude)
        self.freq_hz = finite_float(self, "freq_hz", freq_hz)
        self.phase = finite_float(self, "phase", phase)
        self.offset = finite_float(self, "offset", offset)
        super().__init__(
            outputs=[Port("out", 1)],
            params={
                "amplitude": np.array([self.amplitude]),
                "omega": np.zeros(1),
                "phase": np.array([self.phase]),
                "offset": np.array([self.offset]),
            },
            fs=fs,
        )
        if fs is not None:
            self.bind(self.fs)

    def bind(self, fs: float) -> None:
        """Set the sample rate (the graph calls this at compile time)."""
        w = 2.0 * np.pi * self.freq_hz / fs
        self.params["omega"] = np.array([w])


@kernel
def _const_output(k, p, s):
    return (p.value[0],)


@kernel
def _const_vec_output(k, p, s):
    return (p.value,)


class Constant(Block):
    """Constant ``y(k) = c`` (scalar or vector). Ports: output ``out`` (``len(c)``)."""

    update_kernel = None

    def __init__(self, value, *, fs=None) -> None:
        c = np.atleast_1d(float_array(self, "value", value))
        if c.ndim != 1:
            raise fail(self, "value", "a scalar or 1-D array", value)
        self.output_kernel = _const_output if c.size == 1 else _const_vec_output
        super().__init__(outputs=[Port("out", c.size)], params={"value": c}, fs=fs)
