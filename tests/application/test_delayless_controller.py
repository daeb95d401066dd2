"""The delayless subband controller (``algorithm = "delayless"``): the spec it derives, its
graph (every region's part filters the full-band accelerometer: no bank in the signal path),
and a run on the built-in drive against the least-squares bounds of the same signals."""

from __future__ import annotations

import numpy as np
import pytest

from freqsep import blocks
from freqsep.application.builder import frequency_separation, region_filters
from freqsep.application.compare import compare
from freqsep.application.config import default_config
from freqsep.application.delayless import (
    DEFAULT_RECHECK,
    _band_correlation,
    band_basis,
    delayless_spec,
    mapped_bound_db,
)

TWO_REGIONS = {"regions.count": 2, "regions.actuator": ["vcm", "ma"], "schedule.warmup": 30_000}


def _drivers(graph, block, port):
    return [(c.src, c.src_port) for c in graph.connections if (c.dst, c.dst_port) == (block, port)]


def test_spec_keeps_the_identification_and_takes_the_tracking_schedule():
    spec = default_config().spec
    dl = delayless_spec(spec, taps=32, mu=0.01, leak=0.002, dwell=10_000)
    assert [r.n_q for r in dl.regions] == [32] * len(spec.regions)
    for r, q in zip(spec.regions, dl.regions, strict=True):
        assert (q.n_a, q.n_b, q.n_m, q.lambda_s, q.p0_s, q.excitation, q.actuator) == (
            r.n_a,
            r.n_b,
            r.n_m,
            r.lambda_s,
            r.p0_s,
            r.excitation,
            r.actuator,
        )
    s = dl.schedule
    assert (s.mode, s.min_dwell, s.max_dwell, s.check_every) == ("tracking", 0, 10_000, 10_000)
    assert (s.warmup, s.listen, s.supervisor_window) == (
        spec.schedule.warmup,
        spec.schedule.listen,
        spec.schedule.supervisor_window,
    )


def test_every_region_part_filters_the_fullband_accelerometer():
    spec = default_config().spec
    dl = frequency_separation(delayless_spec(spec, taps=16, watch=False))
    watched = frequency_separation(delayless_spec(spec, taps=16, watch=True))
    assert "plant_watch" in frequency_separation(delayless_spec(spec, taps=16)).graph.blocks
    plain = frequency_separation(spec)
    acts = spec.actuator_names
    ract = spec.region_actuator_index()
    for i in range(len(spec.regions)):
        ctrl = dl.graph.blocks[f"ctrl{i}"]
        assert isinstance(ctrl, blocks.DelaylessRegionFxRLS)
        assert ctrl.params["sup_window"][0] > 0  # supervised
        assert _drivers(dl.graph, f"ctrl{i}", "a") == [("a", "out")]
        assert _drivers(plain.graph, f"ctrl{i}", "a") == [("bank_a", f"out{i}")]
        # the adaptation reads the region's subband signals ...
        assert _drivers(dl.graph, f"ctrl{i}", "x") == [(f"xref{i}", "x")]
        assert _drivers(dl.graph, f"ctrl{i}", "e") == [("bank_e", f"out{i}")]
        # ... the model's estimate of its actuator's contribution, R_hat_i H_i u_act ...
        act = acts[ract[i]]
        mine = [r for r in range(len(spec.regions)) if ract[r] == ract[i]]
        bank_u = dl.graph.blocks[f"bank_u:{act}"]
        np.testing.assert_array_equal(
            bank_u.params["taps"], dl.filters[mine]
        )  # the actuator's regions' filters, side by side
        assert _drivers(dl.graph, f"bank_u:{act}", "in") == [(f"u:{act}", "out")]
        # every band at every sample (band{j}); the identifier reads the selected band (out{j})
        j = mine.index(i)
        assert _drivers(dl.graph, f"yref{i}", "a") == [(f"bank_u:{act}", f"band{j}")]
        assert _drivers(dl.graph, f"ident{i}", "u") == [(f"bank_u:{act}", f"out{j}")]
        assert not any(name.startswith("bank_y") for name in dl.graph.blocks)
        assert plain.graph.blocks[f"bank_u:{act}"].output("band0") is None
        assert _drivers(dl.graph, f"yref{i}", "theta") == [(f"ident{i}", "theta")]
        assert _drivers(dl.graph, f"ctrl{i}", "y") == [(f"yref{i}", "x")]
        # ... and the sum of its actuator's parts
        assert _drivers(dl.graph, f"ctrl{i}", "w") == [(f"w:{act}", "out")]
        # unwatched no band watch; with watch = True the band watch, its rechecks and the
        # PlantWatch, as FREQ_SEPA's supervised controllers
        assert ctrl.input("bands") is None and "plant_watch" not in dl.graph.blocks
        assert _drivers(watched.graph, f"ctrl{i}", "bands") == [("e_bands", "out")]
        assert _drivers(watched.graph, f"ctrl{i}", "command") == [("plant_watch", "command")]
        wc = watched.graph.blocks[f"ctrl{i}"]
        assert list(wc.params["sup_slot"]) == [i, len(spec.regions)]
        assert wc.params["sup_recheck"][0] == DEFAULT_RECHECK
    for c, act in enumerate(acts):
        mine = [i for i in range(len(spec.regions)) if ract[i] == c]
        assert sorted(_drivers(dl.graph, f"w:{act}", f"in{j}")[0] for j in range(len(mine))) == [
            (f"ctrl{i}", "theta") for i in mine
        ]
        # summed again only when a part's taps changed: the sum of the parts' revisions
        assert dl.graph.blocks[f"w:{act}"].revised
        assert _drivers(dl.graph, f"w:{act}", "revision") == [(f"w:{act}:revision", "out")]
        assert sorted(
            _drivers(dl.graph, f"w:{act}:revision", f"in{j}")[0] for j in range(len(mine))
        ) == [(f"ctrl{i}", "revision") for i in mine]
    nlms = frequency_separation(delayless_spec(spec, taps=16, update="nlms"))
    assert isinstance(nlms.graph.blocks["ctrl0"], blocks.DelaylessRegionController)
    assert "yref0" not in nlms.graph.blocks


def test_band_bases_are_orthonormal_nearly_disjoint_and_own_their_band():
    """Each basis has orthonormal columns; every column passes its own region's filter more
    than all other regions' filters together (white input); neighbours' bases are nearly
    disjoint (their cross products are small), and together they split the taps' space."""
    spec = default_config().spec
    H, _ = region_filters(spec)
    n, L = H.shape[0], 64
    bases = [band_basis(H, i, L) for i in range(n)]
    C = [_band_correlation(h, L) for h in H]
    for i, V in enumerate(bases):
        np.testing.assert_allclose(V.T @ V, np.eye(V.shape[1]), atol=1e-10)
        own = np.einsum("jc,jk,kc->c", V, C[i], V)
        others = np.einsum("jc,jk,kc->c", V, sum(C[j] for j in range(n) if j != i), V)
        assert np.all(own > others)
        if i + 1 < n:
            assert np.linalg.norm(bases[i].T @ bases[i + 1], 2) < 0.6
    assert sum(V.shape[1] for V in bases) <= L
    assert min(V.shape[1] for V in bases) >= L // n - 2


@pytest.fixture(scope="module")
def built_in_run():
    return compare(None, ["delayless"], samples=300_000, overrides=TWO_REGIONS)["algorithms"]


def test_delayless_reaches_most_of_the_fullband_bound_on_the_built_in_drive(built_in_run):
    """Two regions (VCM, MA), 300,000 samples: over the last quarter the delayless
    controller (64 taps per actuator, models identified online) reaches at least 80 % of the
    causal 64-tap full-band bound and beats the subband structure's own bound by 3 dB (5.6
    dB against 6.2 and 0.66 when measured); no band is made worse by more than 0.5 dB."""
    row = built_in_run["delayless"]
    total, bounds = row["attenuation_db"]["total"], row["bounds_db"]
    assert total >= 0.8 * bounds["fullband_causal_64"], row
    assert total >= bounds["structure"] + 3.0, row
    assert min(row["attenuation_db"]["per_band"]) > -0.5, row
    n_reg = 2  # identifiers, and the parts' band-basis coefficients (32 of 64 taps each)
    assert row["adapted_parameters"] == n_reg * (5 + 5 + 6) + 2 * 32


def test_mapped_bound_is_the_fullband_bound_for_one_region_and_below_it_for_a_split():
    """One region whose filter passes everything (a unit impulse): its basis is every
    direction and the mapped bound equals the causal full-band FIR bound of the same taps
    (an independent least-squares solve). Two regions of a bank on two actuators: at most
    the full-band bound of both actuators."""
    from freqsep.library import evaluation
    from freqsep.library.filterbank import cosine_modulated_bank

    rng = np.random.default_rng(3)
    n, taps = 20_000, 12
    a = rng.standard_normal(n)
    from scipy import signal as sps

    d = sps.lfilter([0.0, 0.3, -0.2, 0.1], [1.0, -0.5], a) + 0.1 * rng.standard_normal(n)
    paths = [(np.array([0.0, 1.0, 0.5]), np.array([1.0, -0.3])), (np.array([0.0, 0.4]), [1.0])]
    one = mapped_bound_db(a, d, paths[:1], np.array([[1.0]]), [0], taps=taps, fs=1.0)
    ref = evaluation.fullband_fir_optimum(a, d, paths[:1], taps, skip=taps - 1, fs=1.0)
    assert one == pytest.approx(ref.reduction_db, abs=1e-9)
    bank = cosine_modulated_bank(2, 17)
    two = mapped_bound_db(a, d, paths, bank, [0, 1], taps=taps, fs=1.0)
    both = evaluation.fullband_fir_optimum(a, d, paths, taps, skip=taps - 1, fs=1.0)
    assert 0.0 < two <= both.reduction_db + 1e-9
