"""Short run of the hand-fused FREQ_SEPA kernel on the paper's models."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from freqsep.benchmarks.handfused_paper import PaperLoopConfig, run_paper_loop
from freqsep.library.filterbank import cosine_modulated_bank

FS = 41760.0
MODELS = (
    Path(__file__).resolve().parents[2]
    / ".."
    / "shared"
    / "data"
    / "aafc"
    / "models_extracted.json"
)


def _models() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    if not MODELS.is_file():
        raise FileNotFoundError(
            f"authors' models not found at {MODELS}: this test needs shared/data/aafc/"
            "models_extracted.json beside the repository root"
        )
    raw = json.loads(MODELS.read_text())
    return {k: (np.array(v["num"]), np.array(v["den"])) for k, v in raw.items()}


def _bank(n_bands: int = 4, n_taps: int = 65) -> np.ndarray:
    return np.asarray(cosine_modulated_bank(n_bands, n_taps), dtype=np.float64)


def _scenario(n: int, seed: int, m: dict) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    v = np.zeros(n)
    for f0 in (2000.0, 7000.0, 13000.0, 18000.0):
        b, a = signal.iirpeak(f0, 20.0, fs=FS)
        c = signal.lfilter(b, a, rng.standard_normal(n))
        v += c / np.std(c)
    acc = signal.lfilter(*m["TF_vib2acc"], v)
    pv = signal.lfilter(*m["TF_vib2pes"], v)
    return acc, pv + 0.1 * np.std(pv) * rng.standard_normal(n)


@pytest.fixture(scope="module")
def short_run():
    m = _models()
    n = 200_000
    acc, d = _scenario(n, 0, m)
    w = np.random.default_rng(99).standard_normal(n)
    cfg = PaperLoopConfig(warmup=15_000, min_dwell=15_000, max_dwell=25_000, check_every=5_000)
    res = run_paper_loop(acc, d, w, _bank(), [m["VCM"], m["MA"]], [0, 0, 1, 1], cfg)
    return acc, d, w, res, m


def test_short_run_finite_and_schedule_completes(short_run) -> None:
    _, d, _, res, _ = short_run
    assert np.all(np.isfinite(res.e)) and np.all(np.isfinite(res.theta_q))
    assert 0 < res.schedule_done_at < d.size
    assert np.max(np.abs(res.e)) < 100 * np.max(np.abs(d))


def test_controller_reduces_pes_after_schedule(short_run) -> None:
    _, d, _, res, _ = short_run
    seg = slice(res.schedule_done_at + 2000, None)
    red = 10 * np.log10(np.mean(d[seg] ** 2) / np.mean(res.e[seg] ** 2))
    assert red > 0.5  # ~1.3 dB with these short dwells; ~3.9 dB with the defaults over 2e6


def test_plant_matches_lfilter(short_run) -> None:
    """e = d + R_V u_V + R_M u_M with the kernel's own u, recomputed with scipy."""
    _, d, _, res, m = short_run
    e_ref = d + signal.lfilter(*m["VCM"], res.u[0]) + signal.lfilter(*m["MA"], res.u[1])
    np.testing.assert_allclose(res.e, e_ref, rtol=0, atol=1e-9 * np.max(np.abs(e_ref)))


def test_excitation_off_after_schedule(short_run) -> None:
    acc, _, w, res, _ = short_run
    k = res.schedule_done_at
    bank = _bank()
    # after the schedule u_V = W_0 a_0 + W_1 a_1 exactly (no excitation)
    uv = sum(
        signal.lfilter(res.theta_q[i], [1.0], signal.lfilter(bank[i], [1.0], acc)) for i in (0, 1)
    )
    np.testing.assert_allclose(res.u[0, k + 1 :], uv[k + 1 :], atol=1e-9)


def test_bad_config_raises() -> None:
    with pytest.raises(ValueError, match="exc_gain"):
        run_paper_loop(
            np.zeros(10),
            np.zeros(10),
            np.zeros(10),
            np.ones((2, 3)),
            [([0.0, 1.0], [1.0, 0.0])],
            [0, 0],
            PaperLoopConfig(),
        )
