"""How the builder wires each region's IdentificationCheck (``schedule.poor_model_error``), and
the spec's check of the key. What the check measures: tests/blocks/test_identification_check.py;
what it does on a run: tests/system/test_poor_identification.py."""

from __future__ import annotations

import dataclasses

import pytest

from freqsep.application import SpecError
from freqsep.application.builder import frequency_separation
from freqsep.application.config import default_config
from freqsep.application.spec import check_spec


def _driver(graph, dst, port):
    (c,) = [c for c in graph.connections if c.dst == dst and c.dst_port == port]
    return c.src, c.src_port


def _with(spec, **schedule):
    return spec.with_(schedule=dataclasses.replace(spec.schedule, **schedule))


@pytest.fixture(scope="module")
def builtin():
    return default_config().spec


@pytest.mark.parametrize("mode", ["tracking", "sequential"])
def test_each_controller_adapts_through_its_regions_check(builtin, mode):
    spec = _with(builtin, mode=mode)
    built = frequency_separation(spec)
    g = built.graph
    for i, band in enumerate(built.edges_hz):
        check = g.blocks[f"check{i}"]
        assert check.band_hz == pytest.approx(band)
        assert check.params["threshold"][0] == spec.schedule.poor_model_error
        assert _driver(g, f"ctrl{i}", "enable") == (f"check{i}", "enable")
        assert _driver(g, f"check{i}", "adapt") == ("scheduler", f"adapt{i}")
        assert _driver(g, f"check{i}", "identify") == ("scheduler", f"identify{i}")
        assert _driver(g, f"check{i}", "theta") == (f"ident{i}", "theta")
        # one model per actuator, pooled over its regions' identification phases
        act = spec.actuator_names[spec.region_actuator_index()[i]]
        mine = [
            j
            for j, c in enumerate(spec.region_actuator_index())
            if c == spec.region_actuator_index()[i]
        ]
        xcorr = f"xcorr:{act}"
        assert _driver(g, f"check{i}", "g") == (xcorr, "g")
        assert _driver(g, f"check{i}", "noise") == (xcorr, "noise")
        assert g.blocks[xcorr].params["level"][0] == 1.0 and g.blocks[xcorr].input("x")
        if len(mine) == 1:
            assert _driver(g, xcorr, "enable") == ("scheduler", f"identify{i}")
        else:
            assert _driver(g, xcorr, "enable") == (f"{xcorr}:identify", "out")
            ors = {_driver(g, f"{xcorr}:identify", f"in{k}") for k in range(len(mine))}
            assert ors == {("scheduler", f"identify{j}") for j in mine}
        if mode == "tracking":
            # the joint phase filters through G_i only while the check finds it significant
            assert _driver(g, f"fxref{i}", "use") == (f"check{i}", "significant")
            assert _driver(g, f"fxref{i}", "g") == (xcorr, "g")


@pytest.mark.parametrize(
    "change", [{"poor_model_error": 0.0}, {"band_limited_excitation": True, "mode": "sequential"}]
)
def test_no_check_when_off_or_without_white_excitation(builtin, change):
    g = frequency_separation(_with(builtin, **change)).graph
    assert not [b for b in g.blocks if b.startswith("check")]
    assert _driver(g, "ctrl0", "enable") == ("scheduler", "adapt0")
    if "fxref0" in g.blocks:
        assert g.blocks["fxref0"].input("use") is None


@pytest.mark.parametrize("bad", [-0.1, float("nan"), "high"])
def test_poor_model_error_must_be_a_non_negative_number(builtin, bad):
    with pytest.raises(SpecError, match=r"schedule.poor_model_error: must be a finite"):
        check_spec(_with(builtin, poor_model_error=bad))
