"""The joint tracking (``schedule.mode = "tracking"``, ``tracking = "joint"``, the robust
default): how the builder wires it, and the spec's checks. Its results are the robustness
study's (tests/system/test_robustness.py)."""

from __future__ import annotations

import dataclasses

import pytest

from freqsep.application import SpecError
from freqsep.application.builder import frequency_separation
from freqsep.application.config import default_config


def _driver(graph, dst, port):
    (c,) = [c for c in graph.connections if c.dst == dst and c.dst_port == port]
    return c.src, c.src_port


@pytest.fixture(scope="module")
def builtin():
    return default_config().spec


def test_the_builtin_run_tracks_jointly_to_the_end_of_the_run(builtin):
    s = builtin.schedule
    assert s.joint_tracking and s.joint_dwell == 0
    assert s.joint_samples(builtin.samples) == builtin.samples
    g = frequency_separation(builtin).graph
    joint = g.blocks["joint"]
    assert joint.watched
    assert _driver(g, "joint", "command") == ("plant_watch", "command")
    assert _driver(g, "joint", "enable") == ("scheduler", "joint")
    assert _driver(g, "joint", "bands") == ("e_bands", "out")  # its prior's band shares
    for i in range(len(builtin.regions)):
        ctrl = f"ctrl{i}"
        # the regions' supervisors watch every band until the joint phase, then stand aside
        assert g.blocks[ctrl].input("bands") is not None
        assert _driver(g, ctrl, "joint") == ("scheduler", "joint")
        assert _driver(g, ctrl, "command") == ("plant_watch", "command")
        # no suspicion while another region is in its schedule: the scheduler's active region
        assert _driver(g, ctrl, "region") == ("scheduler", "region")
        # the automatic level varies: the cross-correlation model reads the excitation itself
        src, _ = _driver(g, f"xcorr{i}", "x")
        assert src.startswith("exc:")


def test_tracking_regions_is_the_per_region_tracking(builtin):
    spec = builtin.with_(schedule=dataclasses.replace(builtin.schedule, tracking="regions"))
    g = frequency_separation(spec).graph
    assert "joint" not in g.blocks and "fxref0" not in g.blocks
    # the cross-correlation model G_0 only for the identification check
    assert [c.dst for c in g.connections if c.src == "xcorr0"] == ["check0"]
    assert type(g.blocks["ctrl0"]).__name__ == "FxRLSController"


def test_the_tracking_key_is_checked(builtin):
    with pytest.raises(SpecError, match=r"schedule.tracking: must be 'joint' or 'regions'"):
        builtin.with_(schedule=dataclasses.replace(builtin.schedule, tracking="both"))
    with pytest.raises(SpecError, match=r"schedule.tracking = 'joint'.*white.*'regions'"):
        builtin.with_(schedule=dataclasses.replace(builtin.schedule, band_limited_excitation=True))
