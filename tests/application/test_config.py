"""Every configuration mistake names the key and what is allowed; no traceback in the CLI."""

import textwrap
from pathlib import Path

import pytest

from freqsep.application.config import ConfigError, load_config

ROOT = Path(__file__).resolve().parents[2]
MAT = ROOT.parent / "shared" / "data" / "aafc" / "Model.mat"

BASE = f"""
samples = 100_000
[models]
kind = "mat"
path = "{MAT}"
[regions]
count = 4
actuator = ["vcm", "vcm", "ma", "ma"]
"""


def write(tmp_path, text):
    p = tmp_path / "c.toml"
    p.write_text(textwrap.dedent(text))
    return p


def test_the_paper_config_loads(tmp_path):
    if not MAT.exists():
        pytest.fail(f"missing {MAT} (the authors' models, present in CI)", pytrace=False)
    cfg = load_config(write(tmp_path, BASE))
    assert cfg.spec.fs == pytest.approx(41_760.0)
    assert [r.actuator for r in cfg.spec.regions] == ["vcm", "vcm", "ma", "ma"]


@pytest.mark.parametrize(
    "patch, match",
    [
        ({"[regions]": "[regions]\nbogus = 1"}, r"unknown key 'regions.bogus'"),
        (
            {'actuator = ["vcm", "vcm", "ma", "ma"]': 'actuator = ["vcm", "pzt", "ma", "ma"]'},
            r"regions\[1\].actuator: unknown actuator 'pzt'; the drive has: vcm, ma",
        ),
        ({"count = 4": "count = 4\nn_a = 0"}, r"regions\[0\].n_a: must be a whole number >= 1"),
        ({"count = 4": "count = 4\nn_q = [4, 4, 0, 4]"}, r"regions\[2\].n_q"),
        ({"count = 4": "count = 4\nlambda_s = 1.5"}, r"regions\[0\].lambda_s: must be in \(0, 1\]"),
        ({"count = 4": "count = 4\nlambda_q = 0.0"}, r"lambda_q: must be in \(0, 1\]"),
        ({"count = 4": "count = 4\nn_b = [5, 5]"}, r"regions.n_b has 2 values for 4 regions"),
        (
            {"samples = 100_000": "samples = 100_000\nfs = 50000.0"},
            r"fs = 50000.0 Hz but the models",
        ),
        ({'path = "': 'path = "/nonexistent/'}, r"models.path: file not found"),
        ({'kind = "mat"': 'kind = "excel"'}, r"models.kind must be 'benchmark', 'mat' or 'tf'"),
        ({"[regions]": "[schedule]\nerror = 'both'\n[regions]"}, r"schedule.error: must be"),
        ({"[regions]": "[vibration]\nloud = 3\n[regions]"}, r"unknown key 'vibration.loud'"),
    ],
)
def test_config_errors_name_the_key(tmp_path, patch, match):
    text = BASE
    for old, new in patch.items():
        assert old in text
        text = text.replace(old, new, 1)
    if "nonexistent" not in text and not MAT.exists():
        pytest.fail(f"missing {MAT} (the authors' models, present in CI)", pytrace=False)
    with pytest.raises(ConfigError, match=match):
        load_config(write(tmp_path, text))


def test_explicit_band_edges_overlap_and_grid(tmp_path):
    if not MAT.exists():
        pytest.fail(f"missing {MAT} (the authors' models, present in CI)", pytrace=False)
    bad = (
        BASE.replace(
            "count = 4", "edges_hz = [[0, 5220], [2610, 10440], [10440, 15660], [15660, 20880]]"
        ).replace("[bank]", "")
        + "[bank]\nbands = 8\n"
    )
    with pytest.raises(ConfigError, match=r"regions\[1\].band_hz: overlaps regions\[0\]"):
        load_config(write(tmp_path, bad))
    off = bad.replace("[2610, 10440]", "[5300, 10440]")
    with pytest.raises(ConfigError, match=r"multiples of fs/\(2\*bank_bands\) = 2610 Hz"):
        load_config(write(tmp_path, off))
    beyond = bad.replace("[15660, 20880]", "[15660, 30000]").replace(
        "[2610, 10440]", "[5220, 10440]"
    )
    with pytest.raises(ConfigError, match=r"regions\[3\].band_hz: need 0 <= lo < hi <= fs/2"):
        load_config(write(tmp_path, beyond))


def test_unreadable_toml_names_the_file(tmp_path):
    p = write(tmp_path, "samples = [1,")
    with pytest.raises(ConfigError, match="c.toml: not valid TOML"):
        load_config(p)
    with pytest.raises(ConfigError, match="cannot read the configuration"):
        load_config(tmp_path / "missing.toml")


# -- value types, limits and the key list (built-in benchmark drive: no Model.mat needed) -------


@pytest.mark.parametrize(
    "text, value",
    [
        ("samples = 2e6", 2_000_000),  # an integral float is a whole number
        ("samples = 300_000", 300_000),
    ],
)
def test_integral_floats_are_whole_numbers(tmp_path, text, value):
    cfg = load_config(write(tmp_path, text))
    assert cfg.spec.samples == value and isinstance(cfg.spec.samples, int)


@pytest.mark.parametrize(
    "text, match",
    [
        ("seed = 1.5", r"seed must be a whole number >= 0, got 1.5"),
        ("seed = -1", r"seed must be a whole number >= 0, got -1"),
        ("[regions]\nlambda_q = true", r"regions.lambda_q must be a finite number, got True"),
        ("[regions]\nexcitation = 1e300", r"excitation: 1e\+300 is above the 'vcm' actuator's"),
        ('fs = "abc"', r"fs must be a sample rate in Hz \(a number\), got 'abc'"),
        ("[schedule]\nexcite_during_control = 0", r"schedule.excite_during_control must be true"),
        ("samples = 19_999", r"samples = 19,999 is too short: a run needs at least 20,000"),
        (
            "[models]\nmax_command = {vcm = 0.5}\n[regions]\nexcitation = 1.0",
            r"regions\[0\].excitation: 1 is above .*= 0.5 ",
        ),
        ("[regions]\nexcitation = 'loud'", r"regions.excitation must be a finite number"),
        (
            "[regions]\nexcitation = 'auto'\n[schedule]\nlisten = 0",
            r"schedule.listen: excitation = 'auto' measures the PES in the listening phase",
        ),
        (
            "[schedule]\nmode = 'simultaneous'",
            r"regions.excitation: 'auto' needs schedule.mode = 'sequential' or 'tracking'",
        ),
        ("[schedule]\nmode = 'drifting'", r"schedule.mode: must be 'sequential', 'simultaneous'"),
        ("[schedule]\nsupervisor_margin_db = -1", r"schedule.supervisor_margin_db: must be"),
    ],
)
def test_types_and_limits_are_checked(tmp_path, text, match):
    with pytest.raises(ConfigError, match=match):
        load_config(write(tmp_path, text))


def test_max_command_and_pes_unit(tmp_path):
    cfg = load_config(write(tmp_path, "[models]\nmax_command = 50.0\npes_unit = 'um'"))
    assert cfg.spec.max_command == {"vcm": 50.0, "ma": 50.0} and cfg.pes_unit == "um"
    assert load_config(write(tmp_path, "")).pes_unit == "nm"  # the built-in drive's PES


def test_the_minimum_run_follows_the_check_interval(tmp_path):
    text = "samples = 5000\n[schedule]\ncheck_every = 1000\n[evaluation]\nwelch_nperseg = 1024"
    assert load_config(write(tmp_path, text)).spec.samples == 5000


def test_every_key_of_the_list_has_a_default_and_a_meaning():
    import dataclasses

    from freqsep.application import RegionSpec, ScheduleSpec
    from freqsep.application.config import KEY_DOCS, describe_keys
    from freqsep.library.evaluation import EvaluationSettings

    rows = {key: (default, meaning) for key, default, meaning in describe_keys()}
    for prefix, cls in (
        ("regions.", RegionSpec),
        ("schedule.", ScheduleSpec),
        ("evaluation.", EvaluationSettings),
    ):
        for f in dataclasses.fields(cls):
            if f.name == "band_hz":
                continue
            default, meaning = rows[prefix + f.name]
            assert meaning and "see the docstring" not in meaning, (prefix + f.name, meaning)
    assert set(KEY_DOCS) <= set(rows)
    assert rows["regions.lambda_q"][0] == "0.99999"
    assert rows["schedule.warmup"][0] == "100_000"


def test_the_vibration_kinds_listed_are_those_the_parser_takes():
    import re

    from freqsep.application.config import VIBRATION_KINDS, _vibration

    with pytest.raises(ConfigError) as err:
        _vibration({"kind": "?"}, "<t>", "peaks")
    assert set(re.findall(r"'(\w+)'", str(err.value))) == set(VIBRATION_KINDS)
