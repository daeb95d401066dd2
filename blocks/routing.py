"""Routing blocks: Delay (z^-k), TappedDelay (regressor), Mux, Demux."""

from __future__ import annotations

import numpy as np
from numba import literal_unroll, njit

from .base import Block, Port, fail, finite_float, kernel, whole
from .lines import line_push
from .values import put


@kernel
def _delay_output_scalar(k, p, s):
    return (s.ring[s.head[0], 0],)


@kernel
def _delay_output_vector(k, p, s):
    ring = s.ring
    y = s.out
    h = s.head[0]
    for i in range(y.shape[0]):
        y[i] = ring[h, i]
    return (y,)


@kernel
def _delay_update(k, p, s, u):
    ring = s.ring
    h = s.head[0]
    put(s.scratch, 0, u)
    for i in range(ring.shape[1]):
        ring[h, i] = s.scratch[i]
    s.head[0] = (h + 1) % ring.shape[0]


@kernel
def _identity_output(k, p, s, u):
    return (u,)


class Delay(Block):
    """Pure delay ``y(k) = u(k - n)`` (z^-n), initial output ``initial`` for the first n samples.

    Ports: input ``in`` (feedthrough only when n = 0), output ``out`` (``width``).
    A Delay with n >= 1 breaks an algebraic loop.
    """

    def __init__(self, n: int = 1, *, width: int = 1, initial: float = 0.0, fs=None) -> None:
        self.n = whole(self, "n", n, 0)
        w = whole(self, "width", width, 1)
        initial = finite_float(self, "initial", initial)
        if self.n == 0:
            self.output_kernel, self.update_kernel = _identity_output, None
            state = {}
        else:
            self.output_kernel = _delay_output_scalar if w == 1 else _delay_output_vector
            self.update_kernel = _delay_update
            state = {
                "ring": np.full((self.n, w), float(initial)),
                "head": np.zeros(1, dtype=np.int64),
                "out": np.zeros(w),
                "scratch": np.zeros(w),
            }
        super().__init__(
            inputs=[Port("in", w, feedthrough=self.n == 0)],
            outputs=[Port("out", w)],
            state=state,
            fs=fs,
        )


@kernel
def _taps_output(k, p, s, u):
    line = s.line
    h = s.head[0]
    y = s.out
    y[0] = u
    for j in range(1, y.shape[0]):
        y[j] = line[h + j - 1]
    return (y,)


@kernel
def _taps_update(k, p, s, u):
    line_push(s.line, s.head, u)


class TappedDelay(Block):
    """Regressor of the last n samples ``y(k) = [u(k), u(k-1), ..., u(k-n+1)]``.

    With ``include_current=False`` it is ``[u(k-1), ..., u(k-n)]`` (no feedthrough).
    Ports: input ``in`` (width 1), output ``out`` (width n).
    """

    update_kernel = _taps_update

    def __init__(self, n: int, *, include_current: bool = True, fs=None) -> None:
        self.n = whole(self, "n", n, 2 if include_current else 1)
        self.include_current = bool(include_current)
        if include_current:
            self.output_kernel = _taps_output
        else:
            # a width-1 port carries a float, not a 1-element array
            self.output_kernel = _taps_output_delayed if self.n > 1 else _taps_output_delayed1
        m = self.n - 1 if include_current else self.n
        super().__init__(
            inputs=[Port("in", 1, feedthrough=self.include_current)],
            outputs=[Port("out", self.n)],
            state={
                "line": np.zeros(2 * max(m, 1)),
                "head": np.zeros(1, dtype=np.int64),
                "out": np.zeros(self.n),
            },
            fs=fs,
        )


@kernel
def _taps_output_delayed(k, p, s):
    line = s.line
    h = s.head[0]
    y = s.out
    for j in range(y.shape[0]):
        y[j] = line[h + j]
    return (y,)


@kernel
def _taps_output_delayed1(k, p, s):
    return (s.line[s.head[0]],)


# Not @kernel: literal_unroll fails inside Numba's untyped inliner ("Invalid use of
# literal_unroll with a function argument"), so this kernel is a plain (non-inlined) cached njit.
@njit(cache=True, _nrt=False)
def _mux_output(k, p, s, u):
    y = s.out
    i = 0
    for x in literal_unroll(u):
        i = put(y, i, x)
    return (y,)


class Mux(Block):
    """Concatenate inputs into one vector ``y = [u_0; u_1; ...]``.

    Ports: inputs ``in0``.. (widths ``widths``, feedthrough), output ``out`` (sum of widths).
    """

    output_kernel = _mux_output
    update_kernel = None
    packed_inputs = True

    def __init__(self, widths=(1, 1), *, fs=None) -> None:
        ws = _widths(self, widths)
        if sum(ws) < 2:
            raise fail(self, "widths", "widths adding up to at least 2", widths)
        super().__init__(
            inputs=[Port(f"in{j}", w) for j, w in enumerate(ws)],
            outputs=[Port("out", sum(ws))],
            state={"out": np.zeros(sum(ws))},
            fs=fs,
        )


@kernel
def _demux_output(k, p, s, u):
    return (u,)


class Demux(Block):
    """Split a vector into consecutive parts of ``widths``: ``y_j = u[o_j : o_j + w_j]``.

    Ports: input ``in`` (sum of widths, feedthrough), outputs ``out0``, ``out1``, ...
    """

    output_kernel = _demux_output
    update_kernel = None
    packed_outputs = True

    def __init__(self, widths=(1, 1), *, fs=None) -> None:
        ws = _widths(self, widths)
        if sum(ws) < 2:
            raise fail(self, "widths", "widths adding up to at least 2", widths)
        super().__init__(
            inputs=[Port("in", sum(ws))],
            outputs=[Port(f"out{j}", w) for j, w in enumerate(ws)],
            fs=fs,
        )


def _widths(block, widths) -> list[int]:
    try:
        ws = [whole(block, "widths", w, 1) for w in widths]
    except TypeError:
        raise fail(block, "widths", "a sequence of whole numbers >= 1", widths) from None
    if not ws:
        raise fail(block, "widths", "a non-empty sequence", widths)
    return ws
