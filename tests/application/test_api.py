"""The public API (freqsep.run, freqsep.evaluate, freqsep.Result), saved signals, and the TOML
expressiveness of issue 9 item 5 (regions as bank bands, variants by name, per-actuator
excitation, split identifier, initial taps). The README's "Your own data" example runs here."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import freqsep
from freqsep import blocks
from freqsep.application import builder
from freqsep.application.config import ConfigError, from_table
from freqsep.application.spec import FreqSepSpec, RegionSpec, ScheduleSpec, SpecError
from freqsep.library.evaluation import EvaluationSettings
from freqsep.library.filterbank import cosine_modulated_bank
from freqsep.library.scenario import ScenarioError, VibrationScenario, make_signals

README = Path(__file__).resolve().parents[2] / "README.md"
FS = 41_760.0
R_VCM = ([0.0, 0.5, 0.2], [1.0, -0.9, 0.3])
R_MA = ([0.0, 0.3], [1.0, -0.5])
P = ([0.0, 0.0, 0.0, 0.4, 0.2], [1.0, -1.2, 0.6])
S_D = ([0.5, 0.1], [1.0, -0.3])
N = 60_000
SETTINGS = EvaluationSettings(bound_min_samples=10_000, welch_nperseg=1024)


def test_readme_your_own_data_example_runs(tmp_path, monkeypatch):
    text = README.read_text()
    start = text.index("## Your own data")
    end = text.index("\n## ", start + 1)
    (code,) = re.findall(r"```python\n(.*?)```", text[start:end], flags=re.S)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {"__name__": "readme_own_data"})  # noqa: S102
    assert (tmp_path / "my_record.npz").exists()


def test_import_freqsep_does_not_load_the_api():
    code = "import sys, freqsep; print('freqsep.application.api' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    assert {"run", "evaluate", "Result"} <= set(dir(freqsep))


def _spec(**changes) -> FreqSepSpec:
    """A small two-actuator drive of (b, a) models, two regions: quick to compile and run."""
    kw = dict(
        fs=FS,
        actuators={"vcm": R_VCM, "ma": R_MA},
        P=P,
        S_D=S_D,
        regions=[RegionSpec("vcm", excitation=1.0), RegionSpec("ma", excitation=1.0)],
        schedule=ScheduleSpec(warmup=5000, min_dwell=5000, max_dwell=10_000, check_every=1000),
        bank_taps=33,
        vibration=VibrationScenario(),
        samples=N,
        name="tiny",
    )
    kw.update(changes)
    return FreqSepSpec(**kw)


@pytest.fixture(scope="module")
def record():
    sig = make_signals(VibrationScenario(), P, S_D, N, FS, 11)
    return {"a": sig.a, "d": sig.d}


def _config(spec):
    from freqsep.application.config import RunConfig

    return RunConfig(spec, SETTINGS, source="<test>")


def test_run_on_arrays_and_on_npy_files(record, tmp_path):
    res = freqsep.run(_config(_spec()), {**record, "fs": FS}, save_signals=tmp_path / "s.npz")
    assert isinstance(res, freqsep.Result)
    m = res.metrics
    assert m["samples"] == N and m["schedule"]["done_at"] > 0
    s = res.signals
    assert res.signals_path == tmp_path / "s.npz"
    assert np.array_equal(s["a"], record["a"]) and np.array_equal(s["d"], record["d"])
    assert s["fs"] == FS and s["eval_start"] == m["schedule"]["evaluated_from"]
    np.save(tmp_path / "a.npy", record["a"])
    np.save(tmp_path / "d.npy", record["d"])
    again = freqsep.run(_config(_spec()), {"a": tmp_path / "a.npy", "d": str(tmp_path / "d.npy")})
    assert again.signals is None
    assert again.metrics["attenuation_db"] == m["attenuation_db"]

    class Measured:  # any object with attributes a and d
        a = record["a"]
        d = record["d"]

    short = freqsep.run(_config(_spec()), Measured(), samples=N - 10_000, save_signals=True)
    folder = short.signals_path.parent
    assert short.metrics["samples"] == N - 10_000 and folder.exists()
    del short
    import gc

    gc.collect()
    assert not folder.exists()  # the temporary signals go with the Result


def test_run_signal_errors(record):
    cfg = _config(_spec())
    with pytest.raises(SpecError, match="signals: no 'd'"):
        freqsep.run(cfg, {"a": record["a"]})
    with pytest.raises(SpecError, match="loop=True"):
        freqsep.run(cfg, record, samples=N + 1)
    with pytest.raises(ScenarioError, match="sample rate is 40000 Hz but the run's is 41760 Hz"):
        freqsep.run(cfg, {**record, "fs": 40_000.0})
    with pytest.raises(SpecError, match="config_or_spec: must be"):
        freqsep.run(42)
    # another algorithm is not run as FREQ_SEPA in silence
    with pytest.raises(SpecError, match=r"algorithm = 'delayless': run\(\) runs FREQ_SEPA"):
        freqsep.run(dataclasses.replace(cfg, algorithm="delayless"), record)


def test_evaluate_any_pes_record(record):
    spec = _spec()
    ev = freqsep.evaluate(spec, record, record["d"], eval_start=30_000, evaluation=SETTINGS)
    assert ev["schedule"]["evaluated_from"] == 30_000
    assert ev["attenuation_db"]["total"] == 0.0
    assert ev["bounds_db"]["structure"] > 0.5 and len(ev["regions"]) == 2
    assert "controller_error_median" not in ev["regions"][0]
    w = [np.array(r["theta_q_optimum"]) for r in ev["regions"]]
    # the structure optimum applied by hand reaches the bound
    from scipy import signal

    H = builder.region_filters(spec)[0]
    e = record["d"].copy()
    for h, taps, R in zip(H, w, (R_VCM, R_MA), strict=True):
        e += signal.lfilter(*R, signal.lfilter(np.convolve(h, taps), [1.0], record["a"]))
    best = freqsep.evaluate(
        spec, record, e, eval_start=30_000, evaluation=SETTINGS, controller_taps=w
    )
    assert best["attenuation_db"]["total"] == pytest.approx(ev["bounds_db"]["structure"], abs=0.05)
    assert best["regions"][0]["controller_error_median"] < 1e-9
    with pytest.raises(SpecError, match="e: give the PES record"):
        freqsep.evaluate(spec, record)


# -- TOML: item 5 ------------------------------------------------------------------------------


def _table(extra: str) -> dict:
    import tomllib

    base = f"""
    samples = {N}
    [models]
    kind = "tf"
    fs = {FS}
    actuators = ["vcm", "ma"]
    P = {{num = {P[0]}, den = {P[1]}}}
    S_D = {{num = {S_D[0]}, den = {S_D[1]}}}
    "R:vcm" = {{num = {R_VCM[0]}, den = {R_VCM[1]}}}
    "R:ma" = {{num = {R_MA[0]}, den = {R_MA[1]}}}
    [schedule]
    warmup = 5000
    min_dwell = 5000
    max_dwell = 10000
    check_every = 1000
    [evaluation]
    bound_min_samples = 10000
    welch_nperseg = 1024
    """
    return tomllib.loads(textwrap.dedent(base) + textwrap.dedent(extra))


PROTOTYPE_LIKE = """
[bank]
bands = 7
taps = 56
[regions]
bands = [[0], [2, 3]]
actuator = ["vcm", "ma"]
n_q = 3
lambda_m = 0.9999
p0_m = 1e4
theta0_q = [[0.1, 0.0, 0.0], [0.0, 0.2, 0.0]]
excitation = [1.0, 2.0]
[regions.blocks]
controller = {kind = "nlms", mu = 0.01, decay = [0.98, 1.0], decay_every = 500}
[excitation.ma]
kind = "band"
bands = [2, 3, 5]
"""


def test_toml_regions_as_bank_bands_variants_excitation_and_initial_taps(tmp_path):
    cfg = from_table(_table(PROTOTYPE_LIKE), base=tmp_path, source="t.toml")
    spec = cfg.spec
    assert [r.bands for r in spec.regions] == [(0,), (2, 3)]
    n, cover, edges = builder.region_bands(spec)
    step = FS / 14
    assert n == 7 and cover == [[0], [2, 3]]
    assert edges == [(0.0, step), (2 * step, 4 * step)]
    built = builder.frequency_separation(spec)
    g = built.graph
    bank = cosine_modulated_bank(7, 56)
    assert np.allclose(built.filters[1], bank[2] + bank[3])
    assert isinstance(g.blocks["ident0"], blocks.SplitRLSIdentifier)
    assert np.allclose(np.diag(g.blocks["ident1"].state["P_m"]), 1e4)
    ctrl = g.blocks["ctrl1"]
    assert isinstance(ctrl, blocks.FxNLMSController)
    assert ctrl.params["decay_every"][0] == 500 and ctrl.state["mu"][0] == 0.01
    assert np.array_equal(ctrl.state["theta"], [0.0, 0.2, 0.0])
    assert np.array_equal(g.blocks["ctrl0"].params["decay"], [0.98])
    exc = g.blocks["exc:ma"]
    assert np.allclose(exc.params["taps"], np.tile(bank[[2, 3, 5]].sum(axis=0), (2, 1)))
    assert type(g.blocks["exc:vcm"]) is blocks.Excitation
    assert g.blocks["exc:vcm"].params["taps"].shape == (1, 1)  # white
    # the identification check needs white excitation: region 0 (vcm) has one, region 1 (the
    # band-limited ma excitation) not
    assert "check0" in g.blocks and "check1" not in g.blocks


def test_prototype_like_toml_runs_with_a_recorded_excitation(tmp_path, record):
    w = np.random.default_rng(5).standard_normal(N)
    np.save(tmp_path / "exc.npy", w)
    extra = PROTOTYPE_LIKE + '[excitation.vcm]\nkind = "file"\npath = "exc.npy"\n'
    extra = extra.replace("theta0_q = [[0.1, 0.0, 0.0], [0.0, 0.2, 0.0]]\n", "")
    cfg = from_table(_table(extra), base=tmp_path, source="t.toml")
    assert isinstance(cfg.spec.blocks["excitation"], builder.excitation_by_actuator)
    res = freqsep.run(cfg, record, save_signals=True)
    u = np.asarray(res.signals["u_vcm"])
    # nothing is excited while the scheduler listens; during region 0's warm-up its W is zero:
    # the VCM command is the recorded excitation (played from sample 0)
    L = cfg.spec.schedule.listen
    assert L == 20_000
    assert np.all(u[:L] == 0.0)
    assert np.array_equal(u[L : L + 4000], 1.0 * w[L : L + 4000])
    assert res.metrics["schedule"]["done_at"] > 0


@pytest.mark.parametrize(
    "extra, message",
    [
        ('[regions.blocks]\ncontroller = "lms"', r"unknown variant 'lms'; variants: 'rls'"),
        ('[regions.blocks]\nscheduler = "x"', r"unknown key 'regions.blocks.scheduler'"),
        ("[regions.blocks]\ncontroller = {mu = 1}", r"regions.blocks.controller.kind must name"),
        ('[excitation.pzt]\nkind = "band"', r"unknown key 'excitation.pzt'"),
        ('[excitation.vcm]\nkind = "pink"', r"excitation.vcm.kind: must be one of"),
        ('[excitation.vcm]\nkind = "file"', r"excitation.vcm.path: kind = 'file' needs"),
        ("[regions]\ncount = 2\ntheta0_q = [[1.0], [2.0]]", r"theta0_q: has 1 taps, n_q = 4"),
        ("[regions]\ncount = 2\nlambda_m = 1.5", r"regions\[0\].lambda_m: must be in \(0, 1\]"),
        ("[bank]\nbands = 4\n[regions]\nbands = [[0, 2]]", r"bands \[0, 2\] are not adjacent"),
        ("[bank]\nbands = 4\n[regions]\nbands = [[0], [0]]", r"band 0 is also in regions\[0\]"),
        ("[bank]\nbands = 4\n[regions]\nbands = [[4]]", r"band 4 is not one of the bank's"),
        ("[regions]\nbands = [[0]]", r"regions given by bands need the bank's number"),
    ],
)
def test_toml_item5_errors_name_the_key(tmp_path, extra, message):
    with pytest.raises(ConfigError, match=message):
        from_table(_table(extra), base=tmp_path, source="t.toml")


def test_variant_parameters_are_checked_when_built():
    spec = _spec(blocks={"controller": builder.variant("controller", "nlms", mu=[0.1, 0.2, 0.3])})
    with pytest.raises(SpecError, match=r"blocks.controller.mu: 3 values for 2 regions"):
        builder.frequency_separation(spec)
    spec = _spec(blocks={"controller": builder.variant("controller", "nlms", mu=5.0)})
    with pytest.raises(SpecError, match=r"regions\[0\].*'mu' must be in \(0, 2\)"):
        builder.frequency_separation(spec)
    spec = _spec(blocks={"identifier": builder.variant("identifier", "nlms", speed=1)})
    with pytest.raises(SpecError, match="blocks.identifier = 'nlms'.*speed"):
        builder.frequency_separation(spec)
