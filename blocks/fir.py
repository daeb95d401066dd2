"""FIR blocks: FIR (one filter) and FIRBank (one input, one output per band)."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, float_array, kernel


@kernel
def _fir_output(k, p, s, u):
    b = p[0]
    line = s[0]
    h = s[1][0]
    acc = b[0] * u
    for j in range(1, b.shape[0]):
        acc += b[j] * line[h + j - 1]
    return (acc,)


@kernel
def _fir_output_delayed(k, p, s):
    b = p[0]
    line = s[0]
    h = s[1][0]
    acc = 0.0
    for j in range(1, b.shape[0]):
        acc += b[j] * line[h + j - 1]
    return (acc,)


@kernel
def _line_update(k, p, s, u):
    line = s[0]
    n = line.shape[0] // 2
    h = s[1][0] - 1
    if h < 0:
        h += n
    line[h] = u
    line[h + n] = u
    s[1][0] = h


def _line_state(n_taps: int) -> dict[str, np.ndarray]:
    # x(k-1-j) sits at line[head + j]; stored twice so that every window is contiguous.
    return {"line": np.zeros(2 * max(n_taps - 1, 1)), "head": np.zeros(1, dtype=np.int64)}


class FIR(Block):
    """FIR filter ``y(k) = sum_{j=0}^{L-1} b_j u(k - j)`` (= ``scipy.signal.lfilter(b, 1, u)``).

    Ports: input ``in`` (feedthrough iff ``b_0 != 0``), output ``out`` (width 1).
    """

    update_kernel = _line_update

    def __init__(self, taps, *, fs=None) -> None:
        b = float_array(self, "taps", taps, ndim=1)
        ft = b[0] != 0.0
        self.output_kernel = _fir_output if ft else _fir_output_delayed
        super().__init__(
            inputs=[Port("in", 1, feedthrough=bool(ft))],
            outputs=[Port("out", 1)],
            params={"taps": b},
            state=_line_state(b.size),
            fs=fs,
        )


@kernel
def _bank_output(k, p, s, u):
    H = p[0]
    line = s[0]
    h = s[1][0]
    y = s[2]
    for m in range(H.shape[0]):
        acc = H[m, 0] * u
        for j in range(1, H.shape[1]):
            acc += H[m, j] * line[h + j - 1]
        y[m] = acc
    return (y,)


@kernel
def _bank_output_delayed(k, p, s):
    H = p[0]
    line = s[0]
    h = s[1][0]
    y = s[2]
    for m in range(H.shape[0]):
        acc = 0.0
        for j in range(1, H.shape[1]):
            acc += H[m, j] * line[h + j - 1]
        y[m] = acc
    return (y,)


class FIRBank(Block):
    """Bank of FIR filters on one input: ``y_m(k) = sum_j H[m, j] u(k - j)``, m = 0..B-1.

    ``taps`` has shape (bands, length), e.g. from
    :func:`freqsep.library.filterbank.cosine_modulated_bank`. Ports: input ``in`` (feedthrough iff
    any ``H[m, 0] != 0``); outputs ``out0`` .. ``out{B-1}`` (width 1 each), or with
    ``vector=True`` one output ``out`` of width B.
    """

    def __init__(self, taps, *, vector: bool = False, fs=None) -> None:
        H = float_array(self, "taps", taps, ndim=2)
        if H.shape[0] < 1 or H.shape[1] < 1:
            raise fail(self, "taps", "an array of shape (bands, length)", H.shape)
        ft = bool(np.any(H[:, 0] != 0.0))
        self.output_kernel = _bank_output if ft else _bank_output_delayed
        self.update_kernel = _line_update
        self.packed_outputs = not vector
        B = H.shape[0]
        outputs = [Port("out", B)] if vector else [Port(f"out{m}", 1) for m in range(B)]
        state = _line_state(H.shape[1])
        state["out"] = np.zeros(B)
        super().__init__(
            inputs=[Port("in", 1, feedthrough=ft)],
            outputs=outputs,
            params={"taps": H},
            state=state,
            fs=fs,
        )

    @property
    def n_bands(self) -> int:
        return self.params["taps"].shape[0]
