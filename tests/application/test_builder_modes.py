"""FREQ_SEPA graphs (``application.frequency_separation``) in the configurations no system test
runs: the full-band FxRLS error, three actuators with a non-contiguous region-to-actuator
mapping, explicit band edges grouping the bands of a finer bank, and a role swapped through
``spec.blocks``.

To keep the suite short all four are one graph (one compilation), each checked by its own test:
4 regions on an 8-band bank, bands [0, 2) [2, 3) [3, 5) [5, 8), on actuators [a, b, a, c];
``schedule.error = "fullband"``; region 3's identifier an NLMSIdentifier. Low-order models with
an exact subband ARX relation for actuator a: R_a = B/A, P = C/A, S_D = 1, so that region 0's
identifier must find [A, B, C] (C: the disturbance term M).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep import application as app
from freqsep import blocks
from freqsep.library import lti
from freqsep.library.filterbank import cosine_modulated_bank

FS = 41_760.0
N = 240_000
A = [1.0, -1.2, 0.5]
C = [0.4, -0.3]  # P = C / A: the disturbance term M of an actuator with the same A
MODELS = {
    "a": ([0.0, 0.5, 0.2], A),
    "b": ([0.0, 0.3, -0.1], [1.0, -0.5]),
    "c": ([0.0, 0.8], [1.0, 0.3]),
}
BANK_BANDS, BANK_TAPS = 8, 65
BANDS = [(0, 2), (2, 3), (3, 5), (5, 8)]  # in bank bands of fs / (2 * 8) = 2610 Hz
REGION_ACTUATOR = ["a", "b", "a", "c"]
N_Q = 4


def _signals():
    rng = np.random.default_rng(0)
    vib = np.zeros(N)
    for f0 in (2500.0, 6500.0, 10000.0, 16000.0):  # one peak per region
        b, a = signal.iirpeak(f0, 20, fs=FS)
        c = signal.lfilter(b, a, rng.standard_normal(N))
        vib += c / np.std(c)
    vib += 0.2 * rng.standard_normal(N)
    d = signal.lfilter(C, A, vib)
    return vib, d + 0.01 * np.std(d) * rng.standard_normal(N)


@pytest.fixture(scope="module")
def run():
    vib, d = _signals()
    step = FS / 2 / BANK_BANDS
    regions = [
        app.RegionSpec(
            actuator=act,
            band_hz=(lo * step, hi * step),
            n_a=2,
            n_b=2,
            n_m=2,
            n_q=N_Q,
            excitation=0.5,
        )
        for act, (lo, hi) in zip(REGION_ACTUATOR, BANDS, strict=True)
    ]
    calls = []

    def identifier(region, i, spec):
        calls.append((i, region))
        if i == 3:
            return blocks.NLMSIdentifier(region.n_a, region.n_b, region.n_m, mu=0.5)
        return blocks.SubbandIdentifier(
            region.n_a,
            region.n_b,
            region.n_m,
            lam=region.lambda_s,
            p0=region.p0_s,
            trace_max=region.trace_max,
        )

    spec = app.FreqSepSpec(
        fs=FS,
        actuators={k: lti.DiscreteTF(b, a, FS) for k, (b, a) in MODELS.items()},
        P=lti.DiscreteTF(C + [0.0], A, FS),
        S_D=lti.DiscreteTF([1.0], [1.0], FS),
        regions=regions,
        schedule=app.ScheduleSpec(
            warmup=15_000,
            min_dwell=15_000,
            max_dwell=40_000,
            check_every=5_000,
            error="fullband",
        ),
        bank_taps=BANK_TAPS,
        bank_bands=BANK_BANDS,
        samples=N,
        blocks={"identifier": identifier},
    )
    fg = app.frequency_separation(spec, vib, d)
    sim = fg.graph.compile()
    rec = sim.run(N)
    events = sim.state("scheduler")["events"]
    assert events[-1, 1] > 0, "the schedule should complete within the run"
    return {
        "vib": vib,
        "d": d,
        "fg": fg,
        "sim": sim,
        "rec": rec,
        "events": events,
        "calls": calls,
        "spec": spec,
    }


def _driver(graph, dst, port):
    (c,) = [c for c in graph.connections if c.dst == dst and c.dst_port == port]
    return c.src, c.src_port


def _expected_filters():
    bank = cosine_modulated_bank(BANK_BANDS, BANK_TAPS)
    return np.array([bank[lo:hi].sum(axis=0) for lo, hi in BANDS])


def _structure_bound_db(run, start):
    """LS optimum of the structure (4-tap W_i on H_i a through the true R), same window."""
    vib, d, H = run["vib"], run["d"], _expected_filters()
    cols = []
    for i, act in enumerate(REGION_ACTUATOR):
        x = signal.lfilter(*MODELS[act], signal.lfilter(H[i], [1.0], vib))
        cols += [np.r_[np.zeros(j), x[: N - j]] for j in range(N_Q)]
    X = np.column_stack(cols)[start:]
    w = np.linalg.lstsq(X, -d[start:], rcond=None)[0]
    return 10 * np.log10(np.mean(d[start:] ** 2) / np.mean((d[start:] + X @ w) ** 2))


def test_explicit_band_edges_group_the_banks_bands(run):
    fg = run["fg"]
    step = FS / 2 / BANK_BANDS
    assert fg.edges_hz == [(lo * step, hi * step) for lo, hi in BANDS]
    H = _expected_filters()
    np.testing.assert_allclose(fg.filters, H, rtol=0, atol=1e-15)
    for bank in ("bank_a", "bank_e"):
        np.testing.assert_array_equal(fg.graph.blocks[bank].params["taps"], H)
    # the merged filters pass their band: |H_i| near 1 at the band centres
    for i, (lo, hi) in enumerate(BANDS):
        f = (lo + hi) / 2 * step
        _, h = signal.freqz(H[i], worN=[f], fs=FS)
        assert abs(abs(h[0]) - 1.0) < 0.05, (i, abs(h[0]))


def test_fullband_error_drives_every_controller_and_reduces_the_pes(run):
    fg, events = run["fg"], run["events"]
    assert fg.error_delay == 0
    for i in range(4):
        assert _driver(fg.graph, f"ctrl{i}", "e") == ("e", "out")
        assert fg.graph.blocks[f"ctrl{i}"].delay == 0
    start = int(events[-1, 1])
    e = run["rec"][fg.names.probe("pes")]
    att = 10 * np.log10(np.mean(run["d"][start:] ** 2) / np.mean(e[start:] ** 2))
    bound = _structure_bound_db(run, start)
    assert bound > 1.0
    # measured 1.49 dB against a bound of 1.57 dB (95 %)
    assert att > 0.85 * bound, (att, bound)


def test_three_actuators_non_contiguous_mapping(run):
    fg, rec, events = run["fg"], run["rec"], run["events"]
    assert fg.region_actuator == [0, 1, 0, 2]
    assert run["spec"].actuator_names == ("a", "b", "c")
    H = _expected_filters()
    a_i = [signal.lfilter(H[i], [1.0], run["vib"]) for i in range(4)]
    W = [run["sim"].state(f"ctrl{i}")["theta"] for i in range(4)]
    u = {act: rec[fg.names.probe(f"u:{act}")] for act in "abc"}
    f = events[:, 1]  # freeze samples; region r + 1 starts at f[r]

    def ff(*regions):
        return sum(signal.lfilter(W[i], [1.0], a_i[i]) for i in regions)

    tol = {"rtol": 0, "atol": 1e-9}
    # nothing reaches b before region 1 starts, nor c before region 3
    assert np.all(u["b"][: f[0]] == 0.0) and np.all(u["c"][: f[2]] == 0.0)
    assert np.std(u["b"][f[0] : events[1, 0]]) > 0.1  # region 1's excitation goes to b
    assert np.std(u["c"][f[2] : events[3, 0]]) > 0.1  # region 3's to c
    # once frozen (and the excitation off), each actuator sums exactly its regions' W_i a_i
    np.testing.assert_allclose(u["a"][f[0] : f[1]], ff(0)[f[0] : f[1]], **tol)
    np.testing.assert_allclose(u["a"][f[2] :], ff(0, 2)[f[2] :], **tol)
    np.testing.assert_allclose(u["b"][f[1] :], ff(1)[f[1] :], **tol)
    np.testing.assert_allclose(u["c"][f[3] :], ff(3)[f[3] :], **tol)
    # and the PES is d plus the three actuators' effect through their own models
    e_ref = run["d"] + sum(signal.lfilter(*MODELS[k], u[k]) for k in "abc")
    e = rec[fg.names.probe("pes")]
    np.testing.assert_allclose(e, e_ref, rtol=0, atol=1e-9 * np.max(np.abs(e_ref)))


def test_role_swap_through_spec_blocks(run):
    fg = run["fg"]
    assert sorted(i for i, _ in run["calls"]) == [0, 1, 2, 3]
    assert all(r is run["spec"].regions[i] for i, r in run["calls"])
    assert type(fg.graph.blocks["ident3"]) is blocks.NLMSIdentifier
    for i in range(3):
        assert type(fg.graph.blocks[f"ident{i}"]) is blocks.SubbandIdentifier
    theta = run["rec"][fg.names.probe("theta_s3")]
    assert np.all(np.isfinite(theta)) and np.any(theta[-1] != 0.0)
    # it adapted during its own region's identification only
    k = run["events"][2, 1] // run["spec"].record_every
    assert np.all(theta[:k] == 0.0)


def test_identifier_finds_the_disturbance_term_in_the_graph(run):
    # actuator a: R = B/A and P/S_D = C/A share A, so region 0's subband ARX is exact:
    # theta_S = [theta_A, theta_B, theta_M] = [1.2, -0.5, 0.5, 0.2, 0.4, -0.3]
    theta = run["sim"].state("ident0")["theta"]
    np.testing.assert_allclose(theta, [1.2, -0.5, 0.5, 0.2, *C], atol=5e-3)
