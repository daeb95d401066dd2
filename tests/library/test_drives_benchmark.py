"""The Atsumi benchmark drive: transcription, loop margins, 3-sigma per case, graph equivalence.

References: the issue's target numbers (nominal margins, the manual's 3-sigma per case), the
benchmark JSON in ``../shared/data/atsumi`` (numbers read from the MATLAB originals, and margins
computed there independently), python-control, scipy.signal, and a line-by-line transcription of
the benchmark's own ``Function_simulation.m`` loop.
"""

from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.signal as sg

from freqsep.library import drives
from freqsep.library.drives import atsumi, report
from freqsep.library.drives import atsumi_data as data

JSON = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "atsumi"
JSON = JSON / "atsumi_benchmark.json"

TS = 1.0 / 50400.0
TSC = TS / 20


@pytest.fixture(scope="module")
def bench_json():
    if not JSON.is_file():
        pytest.fail(
            f"missing benchmark data {JSON} (../shared beside the repository)", pytrace=False
        )
    return json.loads(JSON.read_text())


# ----------------------------------------------------------------------------- transcription


def test_transcribed_numbers_equal_the_json(bench_json):
    d = bench_json
    assert data.TS == d["timing"]["Ts"]["value"]
    assert data.TRACK_PITCH == d["timing"]["track_pitch_Tp"]["value"]
    assert data.KP_VCM == d["vcm_plant"]["Kp"]
    assert data.VCM_MODES == tuple(
        (m["f_Hz"], m["zeta"], m["kappa"]) for m in d["vcm_plant"]["modes"]
    )
    assert data.PZT_MODES == tuple(
        (m["f_Hz"], m["zeta"], m["kappa"]) for m in d["pzt_plant"]["modes"]
    )
    for c in d["variation_cases"]["cases"]:
        keys = ("temperature", "vcm_freq", "vcm_zeta", "pzt_freq", "pzt_zeta", "pzt_gain")
        assert data.CASES[c["case"]] == tuple(c[k] for k in keys)
    for key, name in (
        ("Cd_vcm", "CD_VCM"),
        ("Cd_pzt", "CD_PZT"),
        ("Fm_vcm", "FM_VCM"),
        ("Fm_pzt", "FM_PZT"),
    ):
        c = d["controllers"][key]
        assert np.array_equal(np.array(getattr(data, name + "_A")), np.array(c["A"]))
        assert np.array_equal(np.array(getattr(data, name + "_B")), np.array(c["B"]))
        assert np.array_equal(np.array(getattr(data, name + "_C")), np.array(c["C"]))
        assert getattr(data, name + "_D") == c["D"]
    dist = d["disturbances"]
    fan = tuple(
        (t["f_Hz"], t["zeta"], t["K"], t["noise_seed"]) for t in dist["fan_induced_dp"]["terms"]
    )
    assert data.FAN_TERMS == fan
    assert np.array_equal(data.RRO_DATA, dist["RRO"]["data_raw"])
    assert data.RRO_SCALE == dist["RRO"]["scale_factor"]
    rv = dist["rotational_vibration_df"]
    # Df(s) rebuilt from the transcribed factors equals the JSON's polynomial form
    wz, wp = 2 * np.pi * data.RV_ZERO_HZ, 2 * np.pi * data.RV_POLE_HZ
    (fn, zn), (fd, zd) = data.RV_ZERO_PAIR, data.RV_POLE_PAIR
    wn, wd = 2 * np.pi * fn, 2 * np.pi * fd
    num = np.polymul([data.RV_GAIN, data.RV_GAIN * wz], [1, 2 * zn * wn, wn * wn])
    den = np.polymul([1, wp], [1, 2 * zd * wd, wd * wd])
    np.testing.assert_allclose(num, rv["num_s_descending"], rtol=1e-14)
    np.testing.assert_allclose(den, rv["den_s_descending"], rtol=1e-14)


# ------------------------------------------------------------------------------ loop, margins


def _control_lifted_plant(case: int, actuator: str):
    """Pd = d2d(c2d(Pc, Ts/2, zoh) * Fm, Ts, zoh) built with python-control, mode by mode."""
    _, vf, vz, pf, pz, g = data.CASES[case]
    if actuator == "vcm":
        modes, gain = [(f * vf, z * vz, k) for f, z, k in data.VCM_MODES], data.KP_VCM
        pre = "FM_VCM"
    else:
        modes = [(f * pf, z * pz, k) for f, z, k in data.PZT_MODES]
        gain = g / abs(sum(k / (2 * np.pi * f) ** 2 for f, _, k in modes))
        pre = "FM_PZT"
    parts = []
    for f, z, k in modes:
        w = 2 * np.pi * f
        sys = control.ss(control.tf([gain * k], [1.0, 2 * z * w, w * w]))
        parts.append(control.c2d(sys, TS / 2, "zoh"))
    pc = parts[0]
    for p in parts[1:]:
        pc = control.parallel(pc, p)
    fm = control.ss(
        np.array(getattr(data, pre + "_A")),
        np.array(getattr(data, pre + "_B")).reshape(-1, 1),
        np.array(getattr(data, pre + "_C")).reshape(1, -1),
        [[getattr(data, pre + "_D")]],
        TS / 2,
    )
    half = control.series(fm, pc)
    A, B, C, D = half.A, half.B, half.C, half.D
    return control.ss(A @ A, A @ B + B, C, D, TS)


@pytest.mark.parametrize("case,actuator", [(2, "vcm"), (2, "ma"), (9, "vcm"), (4, "ma")])
def test_lifted_plant_equals_python_control(case, actuator):
    f = np.logspace(1, np.log10(25_000), 300)
    z = np.exp(2j * np.pi * f * TS)
    ref = _control_lifted_plant(case, actuator)(z)
    got = atsumi.lifted_plant(case, actuator).freqresp(f)
    np.testing.assert_allclose(got, ref, rtol=1e-8)


def test_nominal_margins_match_the_reference_check(bench_json):
    # the JSON's margins of the nominal loop, computed there from the benchmark's matrices by
    # an independent script (not freqsep); the targets 2897.8 Hz / 55.6 deg / 5.92 dB
    # at 12.09 kHz are these, rounded
    ref = bench_json["sanity_check_computed"]["nominal_case2"]
    rep = report.loop_report(drives.benchmark(2))["loop"]
    assert rep["first_gain_crossover_Hz"] == pytest.approx(ref["first_gain_crossover_Hz"], rel=1e-6)
    assert rep["phase_margin_deg"] == pytest.approx(
        ref["phase_margin_deg_at_first_crossover"], rel=1e-6
    )
    assert rep["peak_S_dB"] == pytest.approx(ref["peak_S_dB"], rel=1e-6)
    assert rep["peak_S_f_Hz"] == pytest.approx(ref["peak_S_f_Hz"], rel=1e-6)
    assert rep["stable"]


@pytest.mark.parametrize("case", atsumi.CASES)
def test_all_cases_stable_with_margins_of_the_reference_check(case, bench_json):
    ref = bench_json["sanity_check_computed"]["per_case"][str(case)]
    loop = drives.benchmark_loop(case)
    poles = loop.closed_loop_poles()
    assert np.max(np.abs(poles)) < 1.0
    assert np.max(np.abs(poles)) == pytest.approx(ref["closed_loop_max_abs_pole"], abs=1e-9)
    m = report.margins(loop.open_loop, atsumi.FS)
    got = np.array(m["gain_crossovers"])
    want = np.array(ref["all_gain_crossovers_Hz_PM_deg"])
    np.testing.assert_allclose(got, want, rtol=1e-6)
    got_pc = np.array(m["phase_crossovers"])
    want_pc = np.array(ref["phase_crossovers_Hz_GM_dB"])
    np.testing.assert_allclose(got_pc, want_pc, rtol=1e-6)


def test_closed_loop_poles_agree_with_python_control_feedback():
    # independent closed loop: python-control feedback of L = Pd_vcm Cd_vcm + Pd_pzt Cd_pzt
    def cd(pre):
        return control.ss(
            np.array(getattr(data, pre + "_A")),
            np.array(getattr(data, pre + "_B")).reshape(-1, 1),
            np.array(getattr(data, pre + "_C")).reshape(1, -1),
            [[getattr(data, pre + "_D")]],
            TS,
        )

    for case in (1, 6):
        L = control.parallel(
            control.series(cd("CD_VCM"), _control_lifted_plant(case, "vcm")),
            control.series(cd("CD_PZT"), _control_lifted_plant(case, "ma")),
        )
        ref = np.sort_complex(control.feedback(L, 1).poles())
        got = np.sort_complex(drives.benchmark_loop(case).closed_loop_poles())
        assert np.max(np.abs(np.abs(ref).max() - np.abs(got).max())) < 1e-9
        np.testing.assert_allclose(np.sort(np.abs(got)), np.sort(np.abs(ref)), atol=1e-7)


# ---------------------------------------------------------------------- 3-sigma per case


def test_three_sigma_per_case_matches_the_benchmark(bench_json):
    """1 s of yc after 0.1 s, all nine cases (about 7 s on 2 cores). References: the manual's
    Figures 8 (3 sigma of yc, % of the track pitch) and 5 (max |ycp|), read off the PDF to about
    +-0.002 (the benchmark JSON's reported_performance)."""
    perf = bench_json["reported_performance"]
    three_sigma = perf["three_sigma_yc_percent_track_pitch"]["values_case1_to_9"]
    max_ycp = perf["max_abs_ycp_nm"]["values_case1_to_9"]
    ts_only = []
    for case, ref, ycp in zip(atsumi.CASES, three_sigma, max_ycp, strict=True):
        res = drives.simulate_baseline(case)
        assert res.yc.size == 1_008_000
        got = res.three_sigma_percent
        assert got == pytest.approx(ref, rel=0.10)  # the criterion
        assert got == pytest.approx(ref, rel=1e-3)  # the reproduction is exact (plot accuracy)
        assert res.max_abs_ycp_nm == pytest.approx(ycp, rel=1e-3)
        assert data.REPORTED_MAX_ABS_YCP_NM[case - 1] == ycp  # the transcription
        ts_only.append(res.three_sigma_percent_at_ts / got)
    # sampling yc at Ts only overestimates it by 8-14 %: measured on this code (documented in
    # atsumi.py); no independent source gives this ratio
    assert 1.07 < min(ts_only) and max(ts_only) < 1.15


def _brute_force_benchmark(case: int, n_fast: int) -> np.ndarray:
    """Function_simulation.m transcribed step by step at Tsc (scipy ZOH per mode)."""
    _, vf, vz, pf, pz, g = data.CASES[case]

    def zoh_modes(modes, gain):
        A, B, C = [], [], []
        for f, z, k in modes:
            w = 2 * np.pi * f
            a = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
            sys = (a, np.array([[0.0], [1.0]]), np.array([[gain * k, 0.0]]), np.zeros((1, 1)))
            ad, bd, cd, _, _ = sg.cont2discrete(sys, TSC)
            A.append(ad)
            B.append(bd)
            C.append(cd)
        from scipy.linalg import block_diag

        return block_diag(*A), np.vstack(B), np.hstack(C)

    Av, Bv, Cv = zoh_modes([(f * vf, z * vz, k) for f, z, k in data.VCM_MODES], data.KP_VCM)
    pm = [(f * pf, z * pz, k) for f, z, k in data.PZT_MODES]
    Ap, Bp, Cp = zoh_modes(pm, g / abs(sum(k / (2 * np.pi * f) ** 2 for f, _, k in pm)))
    fan = [zoh_modes([(f, z, K)], 1.0) for f, z, K, _ in data.FAN_TERMS]
    wz, wp = 2 * np.pi * data.RV_ZERO_HZ, 2 * np.pi * data.RV_POLE_HZ
    (fn, zn), (fd, zd) = data.RV_ZERO_PAIR, data.RV_POLE_PAIR
    wn, wd = 2 * np.pi * fn, 2 * np.pi * fd
    num = np.polymul([data.RV_GAIN, data.RV_GAIN * wz], [1, 2 * zn * wn, wn * wn])
    den = np.polymul([1, wp], [1, 2 * zd * wd, wd * wd])
    Adf, Bdf, Cdf, _, _ = sg.cont2discrete(sg.tf2ss(num, den), TSC)

    def mats(pre):
        return (
            np.array(getattr(data, pre + "_A")),
            np.array(getattr(data, pre + "_B")),
            np.array(getattr(data, pre + "_C")),
            getattr(data, pre + "_D"),
        )

    cdv, cdp, fmv, fmp = mats("CD_VCM"), mats("CD_PZT"), mats("FM_VCM"), mats("FM_PZT")
    u = [np.random.RandomState(s).rand(n_fast) - 0.5 for s in range(1, 15)]
    rro = data.RRO_SCALE * np.asarray(data.RRO_DATA)
    x = {
        k: np.zeros(m[0].shape[0])
        for k, m in (("cdv", cdv), ("cdp", cdp), ("fmv", fmv), ("fmp", fmp))
    }
    xv, xp, xdf = np.zeros(Av.shape[0]), np.zeros(Ap.shape[0]), np.zeros(Adf.shape[0])
    xf = [np.zeros(2) for _ in fan]
    yc = np.zeros(n_fast)
    ud_v = ud_p = uc_v = uc_p = 0.0
    i_rro = 0
    for n in range(n_fast):
        # yc(n) = C x(n) of both plants and the fan filters (MATLAB: dyc from the last step)
        yc[n] = (
            (Cv @ xv)[0] + (Cp @ xp)[0] + sum((Cf @ xf[j])[0] for j, (_, _, Cf) in enumerate(fan))
        )
        if n % 20 == 0:
            e = -yc[n] + rro[i_rro]
            i_rro = (i_rro + 1) % 420
            A, B, C, D = cdv
            ud_v = C @ x["cdv"] + D * e
            x["cdv"] = A @ x["cdv"] + B * e
            A, B, C, D = cdp
            ud_p = C @ x["cdp"] + D * e
            x["cdp"] = A @ x["cdp"] + B * e
        if n % 10 == 0:
            A, B, C, D = fmv
            uc_v = C @ x["fmv"] + D * ud_v
            x["fmv"] = A @ x["fmv"] + B * ud_v
            A, B, C, D = fmp
            uc_p = C @ x["fmp"] + D * ud_p
            x["fmp"] = A @ x["fmp"] + B * ud_p
        df = (Cdf @ xdf)[0]
        xdf = Adf @ xdf + Bdf[:, 0] * u[0][n]
        xv = Av @ xv + Bv[:, 0] * (uc_v + df)
        xp = Ap @ xp + Bp[:, 0] * uc_p
        for j, (Af, Bf, _) in enumerate(fan):
            xf[j] = Af @ xf[j] + Bf[:, 0] * u[j + 1][n]
    return yc


def test_single_rate_reduction_equals_the_benchmark_loop_step_by_step():
    n = 12_000  # 600 servo periods, 11.9 ms
    ref = _brute_force_benchmark(4, n)
    dist = drives.benchmark_disturbances(4, duration=n * TSC, keep_fast=True)
    got = atsumi.simulate_head_position(4, dist, 0, n).yc
    assert np.max(np.abs(got - ref)) < 1e-9 * np.max(np.abs(ref))


# ------------------------------------------------------------------------- drive paths


def test_drive_paths_and_signs():
    drv = drives.benchmark(2)
    assert drv.actuators == ("vcm", "ma")
    assert set(drv.paths) == {"P", "S_D", "R:vcm", "R:ma"}
    loop = drv.loop
    f = np.logspace(1, np.log10(25_000), 200)
    S = loop.sensitivity(f)
    np.testing.assert_allclose(drv.freqresp("R:vcm", f), -S * loop.Pd_vcm.freqresp(f), rtol=1e-9)
    np.testing.assert_allclose(drv.freqresp("R:ma", f), -S * loop.Pd_pzt.freqresp(f), rtol=1e-8)
    # P = -S V with V the open-loop vibration-to-head path (mode-by-mode ZOH at Ts)
    V = loop.vibration_to_head().freqresp(f)
    np.testing.assert_allclose(drv.freqresp("P", f), -S * V, rtol=1e-8)
    # R starts with b0 = 0 (one sample of delay), like the paper's R_V and R_M
    assert drv.R("vcm").impulse(3)[0] == 0.0 and drv.R("ma").impulse(3)[0] == 0.0


def test_accelerometer_equals_python_control_c2d_and_delay():
    vm = drives.VibrationModel()
    wh, wn, wa = (
        2 * np.pi * vm.acc_highpass_hz,
        2 * np.pi * vm.acc_resonance_hz,
        2 * np.pi * vm.acc_antialias_hz,
    )
    s = control.tf("s")
    analog = s / (s + wh) * wn**2 / (s**2 + 2 * vm.acc_resonance_zeta * wn * s + wn**2)
    analog = analog * wa**2 / (s**2 + np.sqrt(2) * wa * s + wa**2)
    sd = control.c2d(control.ss(analog), TS, "zoh") * control.tf([1], [1, 0], TS)
    f = np.logspace(0.5, np.log10(25_000), 200)
    np.testing.assert_allclose(
        drives.benchmark(2).freqresp("S_D", f), sd(np.exp(2j * np.pi * f * TS)), rtol=1e-8
    )


def test_vibration_path_differs_from_actuator_path():
    drv = drives.benchmark(2)
    f = np.linspace(1000, 8000, 300)
    ratio_db = 20 * np.log10(np.abs(drv.freqresp("P", f) / drv.freqresp("R:vcm", f)))
    # a design property of the built-in vibration path (no independent source gives a number):
    # P/R varies by more than 20 dB over 1-8 kHz, so R is no stand-in for P
    assert ratio_db.max() - ratio_db.min() > 20.0


def test_default_vibration_dominates_pes_in_band():
    drv = drives.benchmark(2)
    seq = drives.benchmark_sequences(2)
    k0 = 5040  # 0.1 s of transient
    noise = drives.benchmark_pes_noise(2)[k0:]
    vib_pes = drv.P.simulate(seq["vib"])[k0:]
    f, p_n = sg.welch(noise, atsumi.FS, nperseg=4096)
    _, p_v = sg.welch(vib_pes, atsumi.FS, nperseg=4096)
    band = (f >= 500) & (f <= 10_000)
    ratio_db = 10 * np.log10(p_v[band].sum() / p_n[band].sum())
    # the default vibration's design goal (no independent source): it dominates the
    # benchmark's own PES noise in 0.5-10 kHz by more than 6 dB
    assert ratio_db > 6.0
    assert np.std(seq["vib"]) == pytest.approx(drives.vibration.DEFAULT_VIB_RMS, rel=1e-9)


# --------------------------------------------------------------------------- the graph


def _run_loop_graph(n, **inputs):
    g = drives.benchmark_loop_graph(2, disturbances=False)
    z = np.zeros(n)
    feed = {k: inputs.get(k, z) for k in ("ff_vcm", "ff_ma", "rro", "d_head", "vib")}
    return g.compile().run(n, inputs=feed)


def test_graph_equals_single_rate_R_for_white_noise_at_the_vcm_feedforward():
    n = 20_000
    x = np.random.default_rng(0).standard_normal(n)
    rec = _run_loop_graph(n, ff_vcm=x)
    R = drives.benchmark(2).R("vcm")
    _, ref, _ = sg.dlsim((R.A, R.B, R.C, R.D, TS), x)
    ref = ref[:, 0]
    assert np.max(np.abs(rec["probe:pes"] - ref)) < 1e-9 * np.max(np.abs(ref))
    # the same through the micro-actuator point
    rec = _run_loop_graph(n, ff_ma=x)
    ref = drives.benchmark(2).R("ma").simulate(x)
    assert np.max(np.abs(rec["probe:pes"] - ref)) < 1e-9 * np.max(np.abs(ref))


def test_graph_equals_P_and_S_D_for_vibration():
    n = 20_000
    v = drives.default_vibration(n, atsumi.FS, seed=3)
    rec = _run_loop_graph(n, vib=v)
    drv = drives.benchmark(2)
    ref = drv.P.simulate(v)
    assert np.max(np.abs(rec["probe:pes"] - ref)) < 1e-9 * np.max(np.abs(ref))
    acc = drv.S_D.simulate(v)
    assert np.max(np.abs(rec["probe:acc"] - acc)) < 1e-12 * np.max(np.abs(acc))


def test_graph_with_benchmark_sources_equals_closed_loop():
    g = drives.benchmark_loop_graph(2, duration=0.05, vib=None)
    sim = g.compile()
    n = drives.benchmark_sequences(2, duration=0.05, vib=None)["rro"].size
    rec = sim.run(n)
    ref = drives.benchmark_pes_noise(2, duration=0.05)
    assert np.max(np.abs(rec["probe:pes"] - ref)) < 1e-9 * np.max(np.abs(ref))
    src = drives.benchmark_sources(2, duration=0.05)
    assert set(src) == {"rro", "rv", "fan", "d_head", "vib"}
    rro = drives.benchmark_sequences(2, duration=0.05)["rro"]
    np.testing.assert_array_equal(rro[:420], rro[420:840])  # one value per sector, periodic


def test_errors_name_valid_choices():
    with pytest.raises(drives.BenchmarkError, match="case must be one of"):
        drives.benchmark(10)
    with pytest.raises(drives.DriveError, match="unknown actuator 'pzt'"):
        drives.benchmark(2).R("pzt")
    with pytest.raises(drives.BenchmarkError, match="feedforward must be"):
        drives.benchmark_loop_graph(2, feedforward="yes")


def test_report_and_plots_for_the_benchmark(tmp_path):
    drv = drives.benchmark(3)
    rep = report.loop_report(drv)
    assert rep["loop"]["case"] == 3 and rep["loop"]["stable"]
    json.dumps(rep)  # serialisable for the CLI
    files = report.plot_drive(drv, tmp_path)
    assert [p.name for p in files][-1].endswith("_sensitivity.png")
    assert all(p.stat().st_size > 1000 for p in files)
