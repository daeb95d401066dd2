"""Bring your own data (issue 9): a run on signals made outside freqsep, checked independently
from the saved signals; and the authors' prototype configuration.

The record is made here with numpy/scipy alone from the paper's models
(``../shared/data/aafc/models_extracted.json``, read by the ``paper_models`` fixture; the test
fails, not skips, when it is missing): white noise through four peak filters at 2, 7, 13 and
18 kHz (Q = 20, equal power) into P and S_D, 1 % measurement noise; about 600k samples.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import signal

import freqsep
from freqsep.library.filterbank import cosine_modulated_bank

ROOT = Path(__file__).resolve().parents[2]
FS = 41_760.0
N = 600_000


@pytest.fixture(scope="module")
def record(tmp_path_factory, paper_models) -> Path:
    """``signals.npz`` with ``a``, ``d`` and ``fs``, made without freqsep."""
    rng = np.random.default_rng(20261214)
    w = rng.standard_normal(N)
    vib = np.zeros(N)
    for f0 in (2000.0, 7000.0, 13000.0, 18000.0):
        c = signal.lfilter(*signal.iirpeak(f0, 20.0, fs=FS), w)
        vib += c / np.std(c)
    a = signal.lfilter(*paper_models["TF_vib2acc"], vib)
    v_b = signal.lfilter(*paper_models["TF_vib2pes"], vib)
    d = v_b + 0.01 * np.std(v_b) * rng.standard_normal(N)
    path = tmp_path_factory.mktemp("own") / "signals.npz"
    np.savez(path, a=a, d=d, fs=FS)
    return path


def _config(tmp: Path, model_mat: Path, record: Path) -> Path:
    """The paper's structure on the record (``samples`` left out: the record's length)."""
    text = f"""
name = "own_data"
seed = 0

[models]
kind = "mat"
path = "{model_mat}"

[regions]
count = 4
actuator = ["vcm", "vcm", "ma", "ma"]
n_q = 4
lambda_q = 0.99995
p0_q = 1000.0
excitation = [22.1, 65.3, 30.9, 2.6]

[schedule]
warmup = 50_000
min_dwell = 50_000
max_dwell = 80_000

[vibration]
kind = "file"
path = "{record.name}"

[evaluation]
bound_min_samples = 20_000
"""
    cfg = record.parent / "own.toml"
    cfg.write_text(text)
    return cfg


@pytest.fixture(scope="module")
def own_run(tmp_path_factory, model_mat, record):
    cfg = _config(tmp_path_factory.mktemp("cfg"), model_mat, record)
    return freqsep.run(cfg, save_signals=record.parent / "run")


def test_the_run_uses_the_files_a_and_d_bit_for_bit(own_run, record):
    given = np.load(record)
    saved = own_run.signals
    assert own_run.metrics["samples"] == N  # samples defaults to the record's length
    for name in ("a", "d"):
        assert saved[name].dtype == np.float64
        assert np.array_equal(saved[name].view(np.uint64), given[name].view(np.uint64)), name
    assert saved["fs"] == FS
    assert set(saved) == {"a", "d", "e", "u_vcm", "u_ma", "fs", "eval_start"}
    assert saved["eval_start"] == own_run.metrics["schedule"]["evaluated_from"]
    assert own_run.metrics["schedule"]["done_at"] > 0  # the schedule finished inside the record


def test_structure_bound_matches_an_independent_least_squares(own_run, paper_models):
    """Regressors (R H_i a)(k - j), j < n_q, by scipy from the true models; numpy lstsq over
    [eval_start, end) of the saved signals."""
    s = own_run.signals
    a, d = np.asarray(s["a"]), np.asarray(s["d"])
    k0 = int(s["eval_start"])
    H = cosine_modulated_bank(4, 65)
    R = [paper_models["VCM"], paper_models["VCM"], paper_models["MA"], paper_models["MA"]]
    cols = []
    for h, (b, den) in zip(H, R, strict=True):
        x = signal.lfilter(b, den, signal.lfilter(h, [1.0], a))
        for j in range(4):
            cols.append(np.concatenate([np.zeros(j), x[: x.size - j]])[k0:])
    X = np.column_stack(cols)
    target = d[k0:]
    w, *_ = np.linalg.lstsq(X, -target, rcond=None)
    bound = 10 * np.log10(np.sum(target**2) / np.sum((target + X @ w) ** 2))
    got = own_run.metrics["bounds_db"]["structure"]
    assert bound > 3.0  # the paper scenario's bound is about 5 dB
    assert abs(got - bound) <= 0.2, (got, bound)


def test_total_attenuation_is_the_variance_ratio_of_the_saved_signals(own_run):
    s = own_run.signals
    k0 = int(s["eval_start"])
    d, e = np.asarray(s["d"])[k0:], np.asarray(s["e"])[k0:]
    ratio = 10 * np.log10(np.var(d) / np.var(e))
    assert own_run.metrics["attenuation_db"]["total"] > 1.0
    assert abs(own_run.metrics["attenuation_db"]["total"] - ratio) <= 0.01


def test_evaluate_on_the_saved_signals_gives_the_runs_figures(own_run):
    ev = freqsep.evaluate(own_run.config, own_run.signals_path)
    m = own_run.metrics
    assert ev["schedule"]["evaluated_from"] == m["schedule"]["evaluated_from"]
    assert ev["attenuation_db"]["total"] == pytest.approx(m["attenuation_db"]["total"], abs=1e-9)
    for key in ("structure", "fullband_causal"):
        assert ev["bounds_db"][key] == pytest.approx(m["bounds_db"][key], abs=1e-6)
    no_ff = freqsep.evaluate(own_run.config, own_run.signals, own_run.signals["d"])
    assert no_ff["attenuation_db"]["total"] == pytest.approx(0.0, abs=1e-12)


def test_a_run_longer_than_the_record_needs_loop(tmp_path, model_mat, record):
    from freqsep.application.config import ConfigError, load_config

    cfg = _config(tmp_path, model_mat, record)
    with pytest.raises(ConfigError, match=r"holds 600,000 samples.*loop = true"):
        load_config(cfg, {"samples": N + 1})
    looped = load_config(cfg, {"samples": N + 1, "vibration.loop": True})
    assert looped.spec.samples == N + 1
    with pytest.raises(ConfigError, match="45000 Hz"):
        load_config(cfg, {"vibration.fs": 45_000.0})


def test_prototype_config_runs(model_mat, tmp_path):
    """examples/prototype.toml: the authors' prototype setup (7-band bank, bands 0/2/4/6,
    split identifier, NLMS controllers, per-actuator band-limited excitation)."""
    from freqsep import blocks
    from freqsep.application.config import load_config

    cfg = load_config(ROOT / "examples" / "prototype.toml", {"models.path": str(model_mat)})
    spec = cfg.spec
    assert spec.bank_bands == 7 and spec.bank_taps == 56
    assert [r.bands for r in spec.regions] == [(0,), (2,), (4,), (6,)]
    res = freqsep.run(cfg, save_signals=tmp_path)
    built = res.experiment.built
    assert isinstance(built.graph.blocks["ident0"], blocks.SplitRLSIdentifier)
    assert isinstance(built.graph.blocks["ctrl3"], blocks.FxNLMSController)
    m = res.metrics
    assert m["schedule"]["done_at"] == 90_000
    assert [r["band_hz"] for r in m["regions"]][1] == pytest.approx([5965.714, 8948.571], abs=1e-2)
    # the authors' stored figures show a 23-37 % PES std reduction (2.3-4.0 dB)
    assert 1.5 <= m["attenuation_db"]["total"] <= m["bounds_db"]["structure"] + 0.3
    # the excitation is off after the warm-up, so the saved e is the PES of the controllers
    e = np.asarray(res.signals["e"])
    assert np.all(np.isfinite(e))
