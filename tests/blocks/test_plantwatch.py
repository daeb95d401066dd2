"""PlantWatch (blocks/plantwatch.py): every region's control judged together against the PES
with all of it off, by probes; it resets (then switches off) control that makes the PES worse."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs

W = 2_000
PLANT = [0.0, 0.5, 0.2]
TARGET = np.array([0.6, -0.3, 0.2])


def _signals(n, seed=0):
    rng = np.random.default_rng(seed)
    a = signal.lfilter([1.0], [1.0, -0.7], rng.standard_normal(n))
    d = -signal.lfilter(PLANT, [1.0], signal.lfilter(TARGET, [1.0], a))
    return a, d + 1e-3 * rng.standard_normal(n)


def _run(taps, *, max_resets=3, n=30 * W, seed=0, joint=None, again=None):
    """One watching controller (its own supervisor made blind: 100 dB margins, no re-opening)
    with fixed taps from sample W on, e = d + R W a, bands = [e, d1]; a PlantWatch listening
    over [0, W) commands it. ``joint``: the PlantWatch's joint input (a signal); ``again``: a
    sample at which the taps are set once more."""
    a, d = _signals(n, seed)
    d1 = 0.2 * np.random.default_rng(seed + 1).standard_normal(n)
    g = graphs.Graph(fs=1.0)
    for name, x in (("a", a), ("d", d), ("d1", d1), ("off", np.zeros(n))):
        g.add(name, blocks.ArraySource(x))
    g.add(
        "W",
        blocks.FxRLSController(
            3,
            supervisor_window=W,
            supervisor_margin_db=100.0,
            supervisor_spill_margin_db=100.0,
            supervisor_reopen=0,
            supervisor_bands=2,
        ),
    )
    g.add(
        "watch",
        blocks.PlantWatch(2, window=W, listen=W, max_resets=max_resets, joint=joint is not None),
    )
    if joint is not None:
        g.add("jt", blocks.ArraySource(joint))
        g.connect("jt", "watch.joint")
    g.add("R", blocks.FIR(PLANT))
    g.add("Rx", blocks.FIR(PLANT))
    g.add("e", blocks.Sum("++"))
    g.add("bands", blocks.Mux([1, 1]))
    g.connect("a", "W.a")
    g.chain("a", "Rx", "W.x")
    g.chain("W.u", "R", "e.in1")
    g.connect("d", "e.in0")
    g.connect("e", "W.e")
    g.connect("e", "bands.in0")
    g.connect("d1", "bands.in1")
    g.connect("bands", "W.bands")
    g.connect("bands", "watch.bands")
    for port in ("enable", "excited"):
        g.connect("off", f"W.{port}")
    g.connect("off", "watch.excited")
    g.connect("watch", "W.command")
    g.add("done", blocks.ArraySource(np.full(n, 2.0)))  # the schedule is done (region N)
    g.connect("done", "W.region")
    for name, src in (("pe", "e"), ("cmd", "watch"), ("th", "W.theta")):
        g.add(name, blocks.Probe())
        g.connect(src, name)
    sim = g.compile()
    parts = [sim.run(W)]
    sim.set_state("W", "theta", np.asarray(taps, dtype=float))
    if again is not None:
        parts.append(sim.run(again - W))
        sim.set_state("W", "theta", np.asarray(taps, dtype=float))
        parts.append(sim.run(n - again))
    else:
        parts.append(sim.run(n - W))
    out = {
        k: np.concatenate([r[k] for r in parts])
        if parts[0][k].ndim == 1
        else np.vstack([r[k] for r in parts])
        for k in parts[0]
    }
    return out, d, sim.state("W"), sim.state("watch")


def test_control_that_makes_the_pes_worse_is_found_by_an_all_off_probe_and_reset():
    """Taps of the wrong sign double the disturbance (4x its power). The first judged window
    after listening is worse than the listened PES; the next is a probe (command MUTE, the
    controller outputs zero: e = d), which confirms it; then RESET zeroes the taps (a strike)."""
    out, d, st, wst = _run(-TARGET)
    cmd = out["cmd"].ravel()
    mute = np.flatnonzero(cmd[: 4 * W] == blocks.plantwatch.MUTE)
    assert mute[0] == 2 * W and mute[-1] == 3 * W - 1 and mute.size == W  # window [2W, 3W)
    assert cmd[3 * W] == blocks.plantwatch.RESET
    assert np.all(cmd[3 * W + 1 :] != blocks.plantwatch.RESET)  # later probes find no harm
    e = out["pe"].ravel()
    # during the probe (after the plant's response) the PES is the disturbance itself
    np.testing.assert_allclose(e[2 * W + 10 : 3 * W], d[2 * W + 10 : 3 * W], atol=1e-12)
    assert np.mean(e[W : 2 * W] ** 2) > 3.0 * np.mean(d[W : 2 * W] ** 2)
    assert np.all(st["theta"] == 0.0) and st["sup_events"][0] == 1
    assert wst["resets"][0] == 1 and wst["log"][0] == -(3 * W - 1)  # the reset, logged
    np.testing.assert_allclose(e[3 * W + 10 :], d[3 * W + 10 :], atol=1e-12)


def test_control_that_helps_is_never_probed():
    out, d, st, wst = _run(TARGET)
    assert wst["probes"][0] == 0 and np.all(out["cmd"] == 0.0)
    e = out["pe"].ravel()
    assert np.mean(e[2 * W :] ** 2) < 1e-3 * np.mean(d[2 * W :] ** 2)
    np.testing.assert_allclose(st["theta"], TARGET)


def test_the_last_reset_switches_the_region_off():
    _, _, st, wst = _run(-TARGET, max_resets=1)
    assert wst["resets"][0] == 1 and st["sup_open"][0] == -1 and np.all(st["theta"] == 0.0)


def test_the_joint_phase_has_its_own_resets():
    """max_resets = 2: harmful taps are reset at 3W; set again at 10W they are confirmed once
    more: the second reset switches the region off. With ``joint = True`` and the joint phase
    beginning between the two (at 8W), the resets before it are not counted against it: the
    second is a reset, not a switch-off."""
    RESET, OFF = blocks.plantwatch.RESET, blocks.plantwatch.OFF
    out, _, st, wst = _run(-TARGET, max_resets=2, again=10 * W)
    cmd = out["cmd"].ravel()
    assert cmd[3 * W] == RESET and np.count_nonzero(cmd == OFF) == 1
    assert st["sup_open"][0] == -1
    joint = (np.arange(30 * W) >= 8 * W).astype(float)
    out, _, st, wst = _run(-TARGET, max_resets=2, again=10 * W, joint=joint)
    cmd = out["cmd"].ravel()
    assert np.count_nonzero(cmd == RESET) == 2 and np.count_nonzero(cmd == OFF) == 0
    assert wst["resets"][0] == 2 and wst["spent"][0] == 1
    assert st["sup_open"][0] != -1


def test_plantwatch_parameters_are_checked():
    with pytest.raises(blocks.BlockError, match="window"):
        blocks.PlantWatch(2, window=500)
    with pytest.raises(blocks.BlockError, match="spill_margin_db"):
        blocks.PlantWatch(2, spill_margin_db=-1.0)
    with pytest.raises(blocks.BlockError, match="max_resets"):
        blocks.PlantWatch(2, max_resets=0)


def test_plantwatch_and_watching_controller_keep_the_block_contract(check_contract):
    """check_block (JIT against debug, chunked runs, state and perturbation rules) on the
    PlantWatch and on a watching FxRLSController, with windows short enough that probes, a mute
    and a reset happen within the run."""
    n, w = 7_000, 1_200
    rng = np.random.default_rng(3)
    bands = rng.standard_normal((n, 2)) * np.r_[np.ones(2 * w), 3.0 * np.ones(n - 2 * w)][:, None]
    check_contract(
        lambda: blocks.PlantWatch(2, window=w, listen=w),
        {"bands": bands, "excited": np.zeros(n)},
        n=n,
        later_effect=None,  # its inputs act at window ends only
    )
    check_contract(
        lambda: blocks.PlantWatch(2, window=w, listen=w, joint=True),
        {"bands": bands, "excited": np.zeros(n), "joint": (np.arange(n) >= 3 * w).astype(float)},
        n=n,
        later_effect=None,
    )
    command = np.zeros(n)
    command[3 * w : 4 * w] = blocks.plantwatch.MUTE
    command[4 * w] = blocks.plantwatch.RESET
    check_contract(
        lambda: blocks.FxRLSController(
            3, lam=0.99, supervisor_window=w, supervisor_bands=2, supervisor_slot=1
        ),
        {
            "a": rng.standard_normal(n),
            "x": rng.standard_normal(n),
            "e": bands[:, 1],
            "enable": np.ones(n),
            "excited": np.zeros(n),
            "bands": bands,
            "command": command,
            "region": np.where(np.arange(n) < 2 * w, 0.0, 2.0),  # another region's, then done
        },
        n=n,
        # bands act at window ends; enable not while a probe is pending (adaptation held)
        later_effect={
            "bands": None,
            "command": None,
            "excited": None,
            "enable": None,
            "region": None,
        },
    )
