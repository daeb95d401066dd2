"""The joint tracking (``schedule.mode = "tracking"``, ``tracking = "joint"``, the robust
default): how the builder wires it, and the spec's checks. Its results are the robustness
study's (tests/system/test_robustness.py)."""

from __future__ import annotations

import dataclasses

import pytest

from freqsep.application import SpecError
from freqsep.application.builder import frequency_separation
from freqsep.application.config import default_config
from freqsep.application.spec import JOINT_TRACKING_EVERY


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
        act = builtin.actuator_names[builtin.region_actuator_index()[i]]
        src, _ = _driver(g, f"xcorr:{act}", "x")
        assert src == f"exc:{act}"
        # the regions' filtered references are held through the joint phase (no reader)
        assert _driver(g, f"xref{i}", "hold") == ("scheduler", "joint")


def test_tracking_regions_is_the_per_region_tracking(builtin):
    spec = builtin.with_(schedule=dataclasses.replace(builtin.schedule, tracking="regions"))
    g = frequency_separation(spec).graph
    assert "joint" not in g.blocks and "fxref0" not in g.blocks
    # the actuator's cross-correlation model only for its regions' identification checks
    act = builtin.actuator_names[builtin.region_actuator_index()[0]]
    mine = [
        i
        for i, c in enumerate(builtin.region_actuator_index())
        if c == builtin.region_actuator_index()[0]
    ]
    assert sorted({c.dst for c in g.connections if c.src == f"xcorr:{act}"}) == [
        f"check{i}" for i in mine
    ]
    assert type(g.blocks["ctrl0"]).__name__ == "FxRLSController"
    assert g.blocks["xref0"].input("hold") is None
    # the optional finite joint phase: its followers supervise with x after it, not held
    finite = builtin.with_(
        schedule=dataclasses.replace(builtin.schedule, mode="sequential", joint_dwell=100_000)
    )
    assert frequency_separation(finite).graph.blocks["xref0"].input("hold") is None


def test_the_tracking_key_is_checked(builtin):
    with pytest.raises(SpecError, match=r"schedule.tracking: must be 'joint' or 'regions'"):
        builtin.with_(schedule=dataclasses.replace(builtin.schedule, tracking="both"))
    with pytest.raises(SpecError, match=r"schedule.tracking = 'joint'.*white.*'regions'"):
        builtin.with_(schedule=dataclasses.replace(builtin.schedule, band_limited_excitation=True))


def test_the_joint_step_every_d_samples_reaches_the_controller_and_its_references(builtin):
    s = builtin.schedule
    # the joint tracking steps the joint FxRLS every D samples, the optional joint phase at each
    assert s.joint_every is None and s.joint_step_every() == JOINT_TRACKING_EVERY > 1
    finite = dataclasses.replace(s, mode="sequential", joint_dwell=100_000)
    assert finite.joint_step_every() == 1
    for every in (1, 5):
        spec = builtin.with_(schedule=dataclasses.replace(s, joint_every=every))
        g = frequency_separation(spec).graph
        joint = g.blocks["joint"]
        assert joint.params["every"][0] == every
        lam = s.lambda_joint or spec.regions[0].lambda_q
        assert joint.params["lam"][0] == pytest.approx(lam**every, rel=1e-15)
        for i in range(len(spec.regions)):
            ref = g.blocks[f"fxref{i}"]
            assert (ref.params["every"][0], ref.params["span"][0]) == (
                every,
                min(joint.n_q, every),
            )
    with pytest.raises(SpecError, match=r"schedule.joint_every: must be a whole number >= 1"):
        builtin.with_(schedule=dataclasses.replace(s, joint_every=0))
