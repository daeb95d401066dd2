"""FIR and FIRBank against scipy.signal.lfilter."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from freqsep import blocks
from freqsep.library.filterbank import cosine_modulated_bank

N = 2000


def _x(shape, seed=0):
    return np.random.default_rng(seed).standard_normal(shape)


@pytest.fixture(scope="module")
def bank() -> np.ndarray:
    return cosine_modulated_bank(4, 65)


# -- FIR -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "taps",
    [
        [0.5, -0.25, 0.125],  # b0 != 0: feedthrough
        [0.0, 1.0, -0.5, 0.2],  # b0 = 0: one-sample delay, no shift of the response
        [0.0, 0.0, 0.0, 0.7],
        [2.0],
        np.hanning(33),  # hanning(...)[0] == 0
    ],
    ids=["b0", "b0_zero", "pure_delay", "one_tap", "hanning33"],
)
def test_fir_equals_lfilter(run_block, taps):
    u = _x(N)
    blk = blocks.FIR(taps)
    assert blk.input("in").feedthrough == (taps[0] != 0.0)
    y = run_block(blk, {"in": u}, N)["out"]
    np.testing.assert_allclose(y, lfilter(taps, [1.0], u), rtol=1e-12, atol=1e-13)


def test_fir_impulse_response_is_the_taps(run_block):
    taps = np.array([0.0, 0.3, -0.1, 0.05])
    imp = np.zeros(10)
    imp[0] = 1.0
    y = run_block(blocks.FIR(taps), {"in": imp}, 10)["out"]
    assert np.array_equal(y, np.r_[taps, np.zeros(6)])


# -- FIRBank ---------------------------------------------------------------------------------


def test_firbank_packed_outputs_equal_lfilter_per_band(run_block, bank):
    u = _x(N, 3)
    blk = blocks.FIRBank(bank)
    assert [p.name for p in blk.outputs] == ["out0", "out1", "out2", "out3"]
    assert blk.n_bands == 4
    y = run_block(blk, {"in": u}, N)
    for m in range(4):
        np.testing.assert_allclose(
            y[f"out{m}"], lfilter(bank[m], [1.0], u), rtol=1e-12, atol=1e-12, err_msg=f"band {m}"
        )


def test_firbank_vector_output_equals_lfilter(run_block, bank):
    u = _x(N, 4)
    y = run_block(blocks.FIRBank(bank, vector=True), {"in": u}, N)["out"]
    ref = np.column_stack([lfilter(h, [1.0], u) for h in bank])
    np.testing.assert_allclose(y, ref, rtol=1e-12, atol=1e-12)


def test_firbank_without_feedthrough(run_block, bank):
    H = np.c_[np.zeros(4), bank]  # one sample later
    blk = blocks.FIRBank(H)
    assert not blk.input("in").feedthrough
    u = _x(300)
    y = run_block(blk, {"in": u}, 300)
    for m in range(4):
        np.testing.assert_allclose(y[f"out{m}"], lfilter(H[m], [1.0], u), rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("vector", [False, True])
def test_firbank_single_band(run_block, vector):
    h = np.array([[0.25, 0.5, 0.25]])
    u = _x(300)
    y = run_block(blocks.FIRBank(h, vector=vector), {"in": u}, 300)
    out = y["out"] if vector else y["out0"]
    np.testing.assert_allclose(out, lfilter(h[0], [1.0], u), rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("vector", [False, True])
def test_firbank_select_filters_the_selected_band_exactly(run_block, bank, vector):
    """``select``: index -> band row (-1: none). Output m is lfilter(bank[m], u) at the samples
    where the index selects row m and 0 elsewhere; the delay line runs all the time, so a band
    selected late is exact from its first sample (no start-up transient)."""
    u = _x(N, 5)
    rows = [2, -1, 0, 3]  # index 1 selects nothing; row 1 is never selected
    idx = np.repeat([0, 1, 2, 3, 0, 7, -1, 2], N // 8).astype(float)  # 7, -1: outside
    blk = blocks.FIRBank(bank, vector=vector, select=rows)
    assert blk.input("select").feedthrough and blk.input("in").feedthrough
    y = run_block(blk, {"in": u, "select": idx}, N)
    out = y["out"] if vector else np.column_stack([y[f"out{m}"] for m in range(4)])
    ref = np.zeros((N, 4))
    for k, i in enumerate(idx.astype(int)):
        if 0 <= i < len(rows) and rows[i] >= 0:
            ref[k, rows[i]] = 1.0
    for m in range(4):
        want = np.where(ref[:, m] == 1.0, lfilter(bank[m], [1.0], u), 0.0)
        np.testing.assert_allclose(out[:, m], want, rtol=1e-12, atol=1e-12, err_msg=f"band {m}")
    assert np.all(out[:, 1] == 0.0) and np.any(out[:, 2] != 0.0)


@pytest.mark.parametrize("n_bands", [1, 2, 3, 4])
def test_firbank_every_band_is_the_plain_and_the_selecting_bank_bit_for_bit(
    run_block, bank, n_bands
):
    """``select`` with ``every_band``: outputs ``out{m}`` are the selecting bank's and
    ``band{m}`` the plain bank's, to the last bit (one bank serves both kinds of consumer), and
    ``band{m}`` is lfilter(bank[m], u)."""
    H = bank[:n_bands]
    u = _x(N, 6)
    rows = list(range(n_bands))[::-1] + [-1]
    idx = np.repeat(np.arange(-1, n_bands + 2), N // (n_bands + 3) + 1)[:N].astype(float)
    blk = blocks.FIRBank(H, select=rows, every_band=True)
    assert [p.name for p in blk.outputs] == [f"out{m}" for m in range(n_bands)] + [
        f"band{m}" for m in range(n_bands)
    ]
    y = run_block(blk, {"in": u, "select": idx}, N)
    sel = run_block(blocks.FIRBank(H, select=rows), {"in": u, "select": idx}, N)
    plain = run_block(blocks.FIRBank(H), {"in": u}, N)
    for m in range(n_bands):
        np.testing.assert_array_equal(y[f"out{m}"], sel[f"out{m}"])
        np.testing.assert_array_equal(y[f"band{m}"], plain[f"out{m}"])
        np.testing.assert_allclose(y[f"band{m}"], lfilter(H[m], [1.0], u), rtol=1e-12, atol=1e-12)
        assert np.any(y[f"out{m}"] == 0.0) and np.any(y[f"out{m}"] != 0.0)


# -- contract --------------------------------------------------------------------------------

# 4-band banks: the same graph structures (one Numba compilation each) as the tests above
_H = np.arange(16.0).reshape(4, 4) - 4.0
FIR_CASES = {
    "fir": lambda: blocks.FIR([0.5, 0.3, -0.2]),
    "fir_delayed": lambda: blocks.FIR([0.0, 0.3, -0.2]),
    "bank": lambda: blocks.FIRBank(_H),
    "bank_vector": lambda: blocks.FIRBank(_H, vector=True),
    "bank_delayed": lambda: blocks.FIRBank(np.c_[np.zeros(4), _H]),
    "bank_every_band": lambda: blocks.FIRBank(_H, select=[1, 0, -1], every_band=True),
}


@pytest.mark.parametrize("case", sorted(FIR_CASES))
def test_fir_contract(case, check_contract):
    inputs = {"in": _x(400, 8)}
    perturb = None
    if FIR_CASES[case]().input("select") is not None:
        inputs["select"] = np.repeat([0.0, 1.0, 2.0, -1.0], 100)
        perturb = {"select": inputs["select"].copy()}
        perturb["select"][200] = 0.0  # the contract's sample: another band selected
    check_contract(FIR_CASES[case], inputs, perturb=perturb)


# -- parameter validation --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "kind", "param"),
    [
        (lambda: blocks.FIR([]), "FIR", "taps"),
        (lambda: blocks.FIR([[1.0, 2.0]]), "FIR", "taps"),
        (lambda: blocks.FIR([1.0, np.nan]), "FIR", "taps"),
        (lambda: blocks.FIRBank([1.0, 2.0]), "FIRBank", "taps"),
        (lambda: blocks.FIRBank(np.ones((2, 2, 2))), "FIRBank", "taps"),
        (lambda: blocks.FIR([1.0], fs=0.0), "FIR", "fs"),
        (lambda: blocks.FIRBank(np.ones((2, 3)), every_band=True), "FIRBank", "every_band"),
        (
            lambda: blocks.FIRBank(np.ones((2, 3)), select=[0], every_band=True, vector=True),
            "FIRBank",
            "every_band",
        ),
    ],
)
def test_fir_parameter_errors_name_block_and_parameter(make, kind, param):
    with pytest.raises(blocks.BlockError) as info:
        make()
    assert isinstance(info.value, ValueError)
    assert kind in str(info.value) and f"'{param}'" in str(info.value)


@pytest.mark.parametrize("n_bands", [1, 2, 3, 4, 5, 7, 8, 9])
def test_firbank_bands_are_each_their_own_sum_bit_for_bit(run_block, n_bands):
    """Band m is H[m, 0] u(k) + H[m, 1] u(k-1) + ..., summed in that order, to the last bit,
    however many bands the bank filters side by side."""
    rng = np.random.default_rng(n_bands)
    H = rng.standard_normal((n_bands, 17)) * 10.0 ** rng.integers(-6, 6, (n_bands, 17))
    u = rng.standard_normal(200) * 10.0 ** rng.integers(-6, 6, 200)
    y = run_block(blocks.FIRBank(H), {"in": u}, u.size)
    for m in range(n_bands):
        want = np.zeros(u.size)
        for k in range(u.size):
            acc = H[m, 0] * u[k]
            for j in range(1, H.shape[1]):
                acc += H[m, j] * (u[k - j] if k - j >= 0 else 0.0)
            want[k] = acc
        np.testing.assert_array_equal(y[f"out{m}"], want, err_msg=f"band {m}")
