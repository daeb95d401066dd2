"""The block variants behind examples/prototype.toml: FxNLMSController, SplitRLSIdentifier,
RecordedExcitation. Each passes the block contract (check_block) and does what it says."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs
from freqsep.blocks import BlockError

N = 400
M = N // 2  # the sample check_block perturbs
ON = np.ones(N)
OFF_AT_M = ON.copy()
OFF_AT_M[M] = 0.0
BAND_1_AT_M = np.zeros(N)
BAND_1_AT_M[M] = 1.0


def _x(n, seed):
    return np.random.default_rng(seed).standard_normal(n)


CONTRACT_CASES = {
    # (make, inputs, perturb, later_effect)
    "fxnlms": (
        lambda: blocks.FxNLMSController(3, mu=0.5, decay=0.9, decay_every=10),
        {"a": _x(N, 1), "x": _x(N, 2), "e": _x(N, 3), "enable": ON, "excited": 0 * ON},
        {"enable": OFF_AT_M},
        1,
    ),
    # x(k) enters the update at k + D: visible at k + D + 1 (as the FxRLS block)
    "fxnlms_delay5_theta0": (
        lambda: blocks.FxNLMSController(4, mu=0.2, delay=5, theta0=[0.1, 0.2, 0.3, 0.4]),
        {"a": _x(N, 4), "x": _x(N, 5), "e": _x(N, 6), "enable": ON, "excited": 0 * ON},
        {"enable": OFF_AT_M},
        6,
    ),
    "split_rls_identifier": (
        lambda: blocks.SplitRLSIdentifier(2, 2, 3, lam_ab=0.99, lam_m=0.98, p0_m=10.0),
        {"e": _x(N, 7), "u": _x(N, 8), "a": _x(N, 9), "enable": ON},
        {"enable": OFF_AT_M},
        1,
    ),
    "recorded_excitation": (
        lambda: blocks.RecordedExcitation(_x(2 * N, 10)),
        {"level": np.abs(_x(N, 11)), "band": np.zeros(N)},
        None,
        None,  # no state: nothing acts later
    ),
    "recorded_excitation_band": (
        lambda: blocks.RecordedExcitation(_x(2 * N, 12), taps=np.array([[1.0, 0.5], [0.2, -1]])),
        {"level": np.abs(_x(N, 13)) + 0.1, "band": np.zeros(N)},
        {"band": BAND_1_AT_M},
        None,
    ),
}


@pytest.mark.parametrize("case", sorted(CONTRACT_CASES))
def test_block_contract(case, check_contract):
    make, inputs, perturb, lag = CONTRACT_CASES[case]
    if "excited" in inputs:  # read by the supervisor only at a window's end
        lag = {**dict.fromkeys(inputs, lag), "excited": None}
    check_contract(make, inputs, perturb=perturb, later_effect=lag)


def _loop(ctrl, n, seed=0):
    """u = W a through R = 0.5 z^-1 into e = d + R u, d = -(0.3 + 0.2 z^-1 + 0.1 z^-2) a:
    the optimum is W = [0.6, 0.4, 0.2] (x = R a)."""
    a = _x(n, seed)
    d = -signal.lfilter([0.0, 0.5], [1.0], signal.lfilter([0.6, 0.4, 0.2], [1.0], a))
    g = graphs.Graph(fs=1.0)
    g.add("a", blocks.ArraySource(a))
    g.add("d", blocks.ArraySource(d))
    g.add("R", blocks.FIR([0.0, 0.5]))
    g.add("Rx", blocks.FIR([0.0, 0.5]))
    g.add("on", blocks.Constant(1.0))
    g.add("ctrl", ctrl)
    g.add("e", blocks.Sum("++"))
    g.connect("a", "ctrl.a")
    g.connect("a", "Rx")
    g.connect("Rx", "ctrl.x")
    g.connect("ctrl.u", "R")
    g.connect("d", "e.in0")
    g.connect("R", "e.in1")
    g.connect("e", "ctrl.e")
    g.connect("on", "ctrl.enable")
    g.add("quiet", blocks.Constant(0.0))
    g.connect("quiet", "ctrl.excited")
    g.add("theta", blocks.Probe())
    g.connect("ctrl.theta", "theta")
    g.add("pes", blocks.Probe())
    g.connect("e", "pes")
    sim = g.compile()
    out = sim.run(n)
    return out, sim


def test_fxnlms_converges_to_the_optimum_and_its_step_decays():
    out, sim = _loop(blocks.FxNLMSController(3, mu=0.5), 20_000)
    assert np.allclose(out["theta"][-1], [0.6, 0.4, 0.2], atol=1e-6)
    assert np.mean(out["pes"][-1000:] ** 2) < 1e-12
    _, sim = _loop(blocks.FxNLMSController(3, mu=0.5, decay=0.5, decay_every=100), 1000)
    assert sim.state("ctrl")["mu"][0] == pytest.approx(0.5 * 0.5**10)


def test_fxnlms_arguments():
    with pytest.raises(BlockError, match="'mu' must be in \\(0, 2\\)"):
        blocks.FxNLMSController(3, mu=2.0)
    with pytest.raises(BlockError, match="'decay' must be in \\(0, 1\\]"):
        blocks.FxNLMSController(3, decay=1.5)
    with pytest.raises(BlockError, match="'theta0' must be a vector of n_q = 3 taps"):
        blocks.FxNLMSController(3, theta0=[1.0, 2.0])


def test_split_identifier_finds_an_arx_model_and_keeps_its_own_covariances():
    """e = (B u + C a) / A: the ARX model's [A, B] and M parts, each with its own RLS."""
    n = 40_000
    u, a = _x(n, 20), _x(n, 21)
    A = [1.0, -0.6, 0.2]
    e = signal.lfilter([0.0, 0.5, 0.2], A, u) + signal.lfilter([0.3, 0.1, -0.05], A, a)
    g = graphs.Graph(fs=1.0)
    for name, x in (("e", e), ("u", u), ("a", a)):
        g.add(name, blocks.ArraySource(x))
    g.add("on", blocks.Constant(1.0))
    ident = blocks.SplitRLSIdentifier(2, 2, 3, lam_ab=1.0, lam_m=1.0, p0_ab=1e4, p0_m=1e3)
    g.add("id", ident)
    for port in ("e", "u", "a"):
        g.connect(port, f"id.{port}")
    g.connect("on", "id.enable")
    g.add("err", blocks.Probe())
    g.connect("id.error", "err")
    sim = g.compile()
    out = sim.run(n)
    theta = sim.state("id")["theta"]
    tA, tB, tM = ident.split(theta)
    assert np.allclose(tA, [0.6, -0.2], atol=0.05)
    assert np.allclose(tB, [0.5, 0.2], atol=0.05)
    assert np.allclose(tM, [0.3, 0.1, -0.05], atol=0.05)
    assert np.mean(out["err"][-1000:] ** 2) < 1e-2 * np.mean(e**2)
    b, den = ident.model_ba(theta)
    assert b[0] == 0.0 and den[0] == 1.0
    st = sim.state("id")
    assert st["P_ab"].shape == (4, 4) and st["P_m"].shape == (3, 3)


def test_recorded_excitation_plays_its_source_run_by_run():
    n = 3000
    w = _x(n, 30)
    level = np.linspace(0.0, 2.0, n)

    def run(block, pieces):
        g = graphs.Graph(fs=1.0)
        g.add("level", blocks.ArraySource(level))
        g.add("band", blocks.Constant(0.0))
        g.add("x", block)
        g.connect("level", "x.level")
        g.connect("band", "x.band")
        g.add("y", blocks.Probe())
        g.connect("x.out", "y")
        sim = g.compile()
        return np.concatenate([sim.run(m)["y"] for m in pieces])

    memmap_like = np.lib.stride_tricks.as_strided(w)  # any array-like with slicing
    got = run(blocks.RecordedExcitation(memmap_like), [1000, 1000, 1000])
    assert np.array_equal(got, level * w)
    ref = run(blocks.Excitation(sequence=w, taps=np.ones((1, 4)) / 4), [n])
    assert np.array_equal(run(blocks.RecordedExcitation(w, taps=np.ones((1, 4)) / 4), [n]), ref)
    bad = w.copy()
    bad[2500] = np.inf
    with pytest.raises(BlockError, match="sample 2500 is inf"):
        run(blocks.RecordedExcitation(bad), [n])
    with pytest.raises(BlockError, match="at least 3000 samples"):
        run(blocks.RecordedExcitation(w[:2000]), [n])
