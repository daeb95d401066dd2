"""Full-band baselines (freqsep/application/baselines.py) against the least-squares bound of
:mod:`freqsep.library.evaluation` on the paper's models.

Needs ``../shared/data/aafc/Model.mat`` (the authors' models): the tests fail, not skip,
without it.
"""

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from freqsep.application.baselines import ALGORITHMS, fullband_graph
from freqsep.benchmarks.paper_loop import find_models, paper_signals, synthetic_paths
from freqsep.library import evaluation

FS = 41_760.0
MODEL_MAT = Path(__file__).resolve().parents[3] / "shared/data/aafc/Model.mat"


@pytest.fixture(scope="module")
def paper_models():
    assert MODEL_MAT.exists(), f"the paper's models are needed: {MODEL_MAT} is missing"
    acts, P, S, source = find_models(str(MODEL_MAT))
    assert Path(source) == MODEL_MAT
    return acts, P, S


def _db(d, e):
    return float(10 * np.log10(np.sum(d**2) / np.sum(e**2)))


def test_fxrls_oracle_reaches_the_causal_fullband_bound(paper_models):
    """FxRLS with the true R in the filtered references, 64 taps on each of VCM and MA, on
    the paper's scenario: over the last quarter of an 80,000-sample run (1.9 s of drive
    time) the PES reduction is within 0.3 dB of the 64-tap causal full-band bound
    (``fullband_fir_optimum`` fitted on that same quarter). Measured: 0.15-0.19 dB short for
    seeds 0-2 at 80,000 samples (0.17 at 60,000; 0.24 at 40,000; the plain update, p0 = 10,
    is 0.34 short at 80,000)."""
    acts, P, S = paper_models
    n, taps = 80_000, 64
    a, d, _ = paper_signals(P, S, n)
    fg = fullband_graph(acts, a, d, algorithm="fxrls_oracle", n_taps=taps)
    e = fg.graph.compile().run(n)[fg.pes]
    skip = 3 * n // 4
    bound = evaluation.fullband_fir_optimum(a, d, list(acts.values()), taps, skip=skip, fs=FS)
    got = _db(d[skip:], e[skip:])
    assert bound.reduction_db > 8.0  # the scenario leaves something to cancel
    assert bound.reduction_db - 0.3 < got < bound.reduction_db + 0.05


@pytest.mark.parametrize("algorithm", ["fxrls", "fxlms"])
def test_online_modelling_baselines_learn_the_paths_and_reduce_the_pes(algorithm):
    """On the low-order stand-in paths (b0 = 0, as the paper's), 60,000 samples: the online
    FIR models end within 30 % (norm) of the true impulse responses (scipy lfilter), and the
    controller, adapting from sample 20,000, ends within 3 dB of the 16-tap bound of the PES
    that includes the excitation's share (``d + sum R_act v_act``, which no feed-forward on
    ``a`` can cancel). Measured: 2.0 dB (fxrls) and 1.9 dB (fxlms) short of that bound."""
    acts, P, S = synthetic_paths(FS)
    n, taps, model_taps, level, seed = 60_000, 16, 32, 0.01, 0
    a, d, _ = paper_signals(P, S, n)
    fg = fullband_graph(
        acts,
        a,
        d,
        algorithm=algorithm,
        n_taps=taps,
        model_taps=model_taps,
        model_mu=0.002,
        excitation=level,
        mu=0.05,
        start=20_000,
        seed=seed,
    )
    rec = fg.graph.compile().run(n)
    imp = np.r_[1.0, np.zeros(model_taps - 1)]
    for act, model in acts.items():
        r = signal.lfilter(model.num, model.den, imp)
        g = rec[fg.probes[f"g:{act}"]][-1]
        assert np.linalg.norm(g - r) < 0.3 * np.linalg.norm(r), act
    e = rec[fg.pes]
    skip = 3 * n // 4
    # the excitation of actuator c is WhiteNoise(level, seed=seed + 1 + c)
    d_exc = d + sum(
        signal.lfilter(m.num, m.den, level * np.random.default_rng(seed + 1 + c).standard_normal(n))
        for c, m in enumerate(acts.values())
    )
    paths = list(acts.values())
    bound = evaluation.fullband_fir_optimum(a, d_exc, paths, taps, skip=skip, fs=FS)
    bound_db = _db(d[skip:], bound.residual)
    got = _db(d[skip:], e[skip:])
    assert bound_db > 3.0
    assert bound_db - 3.0 < got < bound_db + 0.05


def test_fullband_graph_rejects_unknown_algorithms():
    acts, P, S = synthetic_paths(FS)
    a = np.zeros(10)
    with pytest.raises(ValueError, match="algorithm must be one of"):
        fullband_graph(acts, a, a, algorithm="fxrls_magic")
    assert set(ALGORITHMS) == {"fxrls_oracle", "fxrls", "fxlms"}
