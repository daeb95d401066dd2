"""The delayless controller on the paper's own models and scenario (examples/paper.toml with
the authors' Model.mat from ../shared, never copied): it ends far above FREQ_SEPA's structure
bound and close to its own structure's least-squares bound, and makes no band worse."""

from __future__ import annotations

from pathlib import Path

import pytest

from freqsep.application.builder import region_filters
from freqsep.application.compare import compare, draw_signals, load_compare_config
from freqsep.application.delayless import mapped_bound_db
from freqsep.library.evaluation import evaluation_window

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper.toml"
SAMPLES = 800_000  # the schedule (4 x 120,000) ends before the last quarter starts


@pytest.fixture(scope="module")
def paper_run(model_mat):
    overrides = {"samples": SAMPLES, "models.path": str(model_mat)}
    row = compare(PAPER, ["delayless"], overrides=overrides)["algorithms"]
    cfg, _ = load_compare_config(PAPER, overrides)
    spec = cfg.spec
    a, d = draw_signals(cfg)
    start = evaluation_window(a.size, -1, cfg.evaluation).start
    acts = [spec.actuators[x] for x in spec.actuator_names]
    mapped = mapped_bound_db(
        a, d, acts, region_filters(spec)[0], spec.region_actuator_index(), start=start, fs=spec.fs
    )
    return row["delayless"], mapped


def test_delayless_beats_the_subband_structure_and_nears_its_own_bound(paper_run):
    """Measured 2026-12-18 on 2.2e6 samples (unwatched, then the default): +8.61 dB against the
    structure bound 5.43, its own structure's bound 9.45 and the full-band 64-tap bound 10.47;
    watched (the default since 2026-12-24): +8.46 dB. Here (800,000 samples): at least 2.5 dB
    above the subband structure's bound, at least 85 % of its own structure's bound, every band
    better than no control, and converged within three quarters of the run. (Its cost against
    full-band FxRLS is measured by ``freqsep compare``, not here: 47 % of it on 2026-12-24.)"""
    row, mapped = paper_run
    total, bounds = row["attenuation_db"]["total"], row["bounds_db"]
    assert total >= bounds["structure"] + 2.5, row
    assert total >= 0.85 * mapped, (row, mapped)
    assert mapped <= bounds["fullband_causal_64"] + 1e-9
    assert min(row["attenuation_db"]["per_band"]) > 0.0, row
    assert row["converge_samples"] < 0.75 * SAMPLES, row
