"""FIR blocks: FIR (one filter) and FIRBank (one input, one output per band)."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, float_array, kernel
from .lanes import lane_axpy4
from .lines import line_push, line_state


@kernel
def _fir_output(k, p, s, u):
    b = p.taps
    line = s.line
    h = s.head[0]
    acc = b[0] * u
    for j in range(1, b.shape[0]):
        acc += b[j] * line[np.uint64(h + j - 1)]
    return (acc,)


@kernel
def _fir_output_delayed(k, p, s):
    b = p.taps
    line = s.line
    h = s.head[0]
    acc = 0.0
    for j in range(1, b.shape[0]):
        acc += b[j] * line[np.uint64(h + j - 1)]
    return (acc,)


@kernel
def _line_update(k, p, s, u):
    line_push(s.line, s.head, u)


def _line_state(n_taps: int) -> dict[str, np.ndarray]:
    line, head = line_state(n_taps - 1)
    return {"line": line, "head": head}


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
def _bank_row(H, line, h, u, y, m):
    # band m alone: y_m = H[m, 0] u + sum_{j >= 1} H[m, j] u(k - j), in the order of j (the
    # line indexed with np.uint64: no negative-index wraparound code)
    a0 = H[m, 0] * u
    for j in range(1, H.shape[1]):
        a0 += H[m, j] * line[np.uint64(h + j - 1)]
    y[m] = a0


@kernel
def _bank_all(HT, line, h, u, y):
    # every band, four at a time in the lanes of one vector (HT: the taps transposed, columns
    # padded to a multiple of 4 with zeros): each band sums its taps in the order j = 0, 1, ...,
    # the same sums bit for bit as _bank_row
    B = y.shape[0]
    L, W = HT.shape
    m = 0
    while m < B:
        init = (HT[0, m] * u, HT[0, m + 1] * u, HT[0, m + 2] * u, HT[0, m + 3] * u)
        a0, a1, a2, a3 = lane_axpy4(init, HT, W + m, W, line, h, L - 1)
        y[m] = a0
        if m + 1 < B:
            y[m + 1] = a1
        if m + 2 < B:
            y[m + 2] = a2
        if m + 3 < B:
            y[m + 3] = a3
        m += 4


@kernel
def _bank_output(k, p, s, u):
    y = s.out
    _bank_all(p.taps_t, s.line, s.head[0], u, y)
    return (y,)


@kernel
def _bank_output_delayed(k, p, s):
    # H[:, 0] == 0 for every band, so the current input does not matter
    y = s.out
    _bank_all(p.taps_t, s.line, s.head[0], 0.0, y)
    return (y,)


@kernel
def _selected_row(rows, sel):
    # the band row for index `sel`: rows[sel], or -1 for none (an index outside rows included)
    i = int(sel)
    return rows[i] if 0 <= i < rows.shape[0] else -1


@kernel
def _bank_select_output(k, p, s, u, sel):
    # Only the selected band is filtered (the others output 0). The delay line is always kept,
    # so the selected output is exact.
    y = s.out
    for m in range(y.shape[0]):
        y[m] = 0.0
    m = _selected_row(p.rows, sel)
    if m >= 0:
        _bank_row(p.taps, s.line, s.head[0], u, y, m)
    return (y,)


@kernel
def _bank_select_every_output(k, p, s, u, sel):
    # every band into s.every (outputs band{m}), and the selected band alone (outputs out{m}):
    # the same row sums as the plain bank and as the selecting one, bit for bit
    every, y = s.every, s.out
    B = every.shape[0]
    _bank_all(p.taps_t, s.line, s.head[0], u, every)
    for m in range(B):
        y[m] = 0.0
        y[B + m] = every[m]
    m = _selected_row(p.rows, sel)
    if m >= 0:
        y[m] = every[m]
    return (y,)


@kernel
def _select_update(k, p, s, u, sel):
    line_push(s.line, s.head, u)


def _lanes_layout(H: np.ndarray) -> np.ndarray:
    """``H`` transposed, ``(length, bands)`` with the bands padded to a multiple of 4 by zero
    columns: the taps of four bands at one lag side by side, for :func:`_bank_all`."""
    B, L = H.shape
    HT = np.zeros((L, -(-B // 4) * 4))
    HT[:, :B] = H.T
    return HT


class FIRBank(Block):
    """Bank of FIR filters on one input: ``y_m(k) = sum_j H[m, j] u(k - j)``, m = 0..B-1.

    ``taps`` has shape (bands, length), e.g. from
    :func:`freqsep.library.filterbank.cosine_modulated_bank`. Ports: input ``in`` (feedthrough iff
    any ``H[m, 0] != 0``); outputs ``out0`` .. ``out{B-1}`` (width 1 each), or with
    ``vector=True`` one output ``out`` of width B.

    With ``select`` (a sequence: index -> band row, or -1) the bank gets a second input
    ``select`` (feedthrough) and filters only band ``select[int(select_input)]``, the others
    giving 0 (index outside the sequence or row -1: all 0): one band's cost per sample, for
    banks whose outputs are only used one at a time (FREQ_SEPA's active region). With
    ``select`` and ``every_band=True`` it also has outputs ``band0`` .. ``band{B-1}``, every band
    at every sample: one bank for consumers of the selected band and consumers of all of them.
    """

    def __init__(
        self, taps, *, vector: bool = False, select=None, every_band: bool = False, fs=None
    ) -> None:
        H = float_array(self, "taps", taps, ndim=2)
        if H.shape[0] < 1 or H.shape[1] < 1:
            raise fail(self, "taps", "an array of shape (bands, length)", H.shape)
        ft = bool(np.any(H[:, 0] != 0.0))
        self.output_kernel = _bank_output if ft else _bank_output_delayed
        self.update_kernel = _line_update
        inputs = [Port("in", 1, feedthrough=ft)]
        rows = np.zeros(1, dtype=np.int64)
        if select is not None:
            rows = np.asarray(select, dtype=np.int64)
            if rows.ndim != 1 or np.any(rows < -1) or np.any(rows >= H.shape[0]):
                raise fail(
                    self, "select", f"a sequence of band rows in -1..{H.shape[0] - 1}", select
                )
            self.output_kernel, self.update_kernel = _bank_select_output, _select_update
            inputs.append(Port("select", 1))
            inputs[0] = Port("in", 1)
        elif every_band:
            raise fail(self, "every_band", "True only with select", every_band)
        if every_band and vector:
            raise fail(self, "every_band", "False with vector=True", every_band)
        B = H.shape[0]
        # packed slicing turns a single band's 1-element buffer into the float a width-1 port needs
        self.packed_outputs = not vector or B == 1
        outputs = [Port("out", B)] if vector else [Port(f"out{m}", 1) for m in range(B)]
        state = _line_state(H.shape[1])
        state["out"] = np.zeros(B)
        if every_band:
            self.output_kernel = _bank_select_every_output
            outputs += [Port(f"band{m}", 1) for m in range(B)]
            state["out"] = np.zeros(2 * B)
            state["every"] = np.zeros(B)
            self.packed_outputs = True
        super().__init__(
            inputs=inputs,
            outputs=outputs,
            params={"taps": H, "taps_t": _lanes_layout(H), "rows": rows},
            state=state,
            fs=fs,
        )

    @property
    def n_bands(self) -> int:
        return self.params["taps"].shape[0]
