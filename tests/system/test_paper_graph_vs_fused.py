"""The FREQ_SEPA block graph reproduces the hand-fused reference kernel sample for sample."""

import numpy as np
from scipy import signal

from freqsep import application
from freqsep.benchmarks import handfused_paper as hp
from freqsep.benchmarks.paper_loop import paper_spec
from freqsep.library import lti

FS = 41_760.0


def test_graph_equals_hand_fused_kernel(paper_models):
    n = 150_000
    rng = np.random.default_rng(3)
    vib = np.zeros(n)
    for f0 in (2000, 7000, 13000, 18000):
        b, a = signal.iirpeak(f0, 20, fs=FS)
        c = signal.lfilter(b, a, rng.standard_normal(n))
        vib += c / np.std(c)
    acc = signal.lfilter(*paper_models["TF_vib2acc"], vib)
    vb = signal.lfilter(*paper_models["TF_vib2pes"], vib)
    d = vb + 0.1 * np.std(vb) * rng.standard_normal(n)
    w = rng.standard_normal(n)
    cfg = hp.PaperLoopConfig(warmup=8000, min_dwell=8000, max_dwell=24000, check_every=4000)
    R = {k: lti.DiscreteTF(*paper_models[m], FS) for k, m in (("vcm", "VCM"), ("ma", "MA"))}
    P = lti.DiscreteTF(*paper_models["TF_vib2pes"], FS)
    S_D = lti.DiscreteTF(*paper_models["TF_vib2acc"], FS)
    spec = paper_spec(cfg, R, P, S_D)
    fg = application.frequency_separation(spec, acc, d, excitation=w)
    sim = fg.graph.compile()
    rec = sim.run(n)

    plants = [(np.trim_zeros(paper_models[m][0], "f"), paper_models[m][1]) for m in ("VCM", "MA")]
    ref = hp.run_paper_loop(acc, d, w, fg.filters, plants, [0, 0, 1, 1], cfg)

    assert np.array_equal(sim.state("scheduler")["events"], ref.events)
    assert ref.events[-1, 1] > 0, "the schedule should complete within the run"
    scale = np.max(np.abs(ref.e))
    assert np.max(np.abs(rec[fg.names.probe("pes")] - ref.e)) <= 1e-12 * scale
    for i in range(4):
        np.testing.assert_allclose(sim.state(f"ctrl{i}")["theta"], ref.theta_q[i], rtol=1e-12)
        np.testing.assert_allclose(sim.state(f"ident{i}")["theta"], ref.theta_s[i], rtol=1e-12)
    # and the loop did something: the PES power after the schedule is lower than without it
    tail = slice(ref.events[-1, 1], n)
    assert np.mean(rec[fg.names.probe("pes")][tail] ** 2) < np.mean(d[tail] ** 2)
