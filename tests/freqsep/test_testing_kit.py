"""freqsep.testing.check_block: accepts contract-abiding blocks, names each violation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from freqsep import blocks, graphs
from freqsep.blocks import Block, Port, kernel
from freqsep.testing import ContractError, check_block


@kernel
def _smooth_output(k, p, s, u):
    return (p.alpha[0] * u + (1.0 - p.alpha[0]) * s.acc[0],)


@kernel
def _smooth_update(k, p, s, u):
    s.acc[0] = p.alpha[0] * u + (1.0 - p.alpha[0]) * s.acc[0]


class Smoother(Block):
    """``y(k) = alpha u(k) + (1 - alpha) y(k-1)``; ports ``in`` (feedthrough), ``out``."""

    output_kernel = _smooth_output
    update_kernel = _smooth_update

    def __init__(self, alpha: float, *, claim_feedthrough: bool = True) -> None:
        super().__init__(
            inputs=[Port("in", 1, feedthrough=claim_feedthrough)],
            outputs=[Port("out", 1)],
            params={"alpha": np.array([alpha])},
            state={"acc": np.zeros(1)},
        )


@kernel
def _energy_update(k, p, s, u):
    for q in range(u.shape[0]):
        s.energy[0] += u[q] * u[q]


class EnergyMeter(Block):
    """Sink: ``E = sum_k |u(k)|^2`` over a vector input of any width."""

    update_kernel = _energy_update

    def __init__(self) -> None:
        super().__init__(
            inputs=[Port("in", None, feedthrough=False)], state={"energy": np.zeros(1)}
        )

    def result(self, params, state, runtime):
        return state["energy"].copy()


@kernel
def _clobber_update(k, p, s, u):
    s.last[0] = u[0]
    u[0] = 0.0


class Clobber(Block):
    """Breaks the contract: its update kernel writes into its input array."""

    update_kernel = _clobber_update

    def __init__(self) -> None:
        super().__init__(inputs=[Port("in", 2, feedthrough=False)], state={"last": np.zeros(1)})


@kernel
def _drift_update(k, p, s, u):
    p.gain[0] += u  # breaks the contract: parameters are constant


class Drifter(Block):
    """Breaks the contract: its update kernel changes a parameter."""

    update_kernel = _drift_update

    def __init__(self) -> None:
        super().__init__(
            inputs=[Port("in", 1, feedthrough=False)], params={"gain": np.ones(1)}, state={}
        )


@kernel
def _count_output(k, p, s):
    return (float(k % p.period[0]),)


def test_user_block_reads_fields_by_name_and_matches_lfilter():
    x = np.random.default_rng(0).standard_normal(5000)
    g = graphs.Graph(fs=41_760.0)
    g.add("x", blocks.ArraySource(x))
    g.add("smooth", Smoother(0.1))
    g.add("y", blocks.Probe())
    g.chain("x", "smooth", "y")
    y = g.compile().run(x.size)["y"]
    ref = signal.lfilter([0.1], [1.0, -0.9], x)
    assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_sink_with_no_outputs_compiles_and_returns_its_result():
    x = np.random.default_rng(1).standard_normal((3000, 3))
    g = graphs.Graph(fs=41_760.0)
    g.add("x", blocks.ArraySource(x))
    g.add("E", EnergyMeter())
    g.connect("x", "E")
    out = g.compile().run(x.shape[0])
    assert out["E"][0] == pytest.approx(np.sum(x**2), rel=1e-12)


def test_check_block_accepts_both():
    check_block(lambda: Smoother(0.3))
    check_block(EnergyMeter, {"in": np.random.default_rng(2).standard_normal((400, 2))})


def test_check_block_rejects_writing_into_an_input_and_names_block_and_kernel():
    with pytest.raises(ContractError) as err:
        check_block(Clobber)
    msg = str(err.value)
    assert "Clobber" in msg and "update_kernel '_clobber_update'" in msg and "'in'" in msg


def test_check_block_rejects_writing_into_a_parameter_and_names_it():
    # the simulation resets without copying parameters, so a kernel that changes one would
    # carry it over into the next run
    with pytest.raises(ContractError) as err:
        check_block(Drifter)
    msg = str(err.value)
    assert "Drifter" in msg and "'_drift_update'" in msg and "parameter 'gain'" in msg


def test_reset_restores_parameters_that_a_run_replaced():
    x = np.arange(10.0)
    g = graphs.Graph(fs=41_760.0)
    g.add("x", blocks.ArraySource(x))
    g.add("y", blocks.Probe())
    g.connect("x", "y")
    sim = g.compile()
    first = sim.run(4)["y"]
    sim.reset()
    sim.run(2, {"x": np.array([7.0, 8.0])})  # streamed data replaces the source's entry
    sim.reset()
    np.testing.assert_array_equal(sim.run(4)["y"], first)
    np.testing.assert_array_equal(first, x[:4])


def test_check_block_rejects_a_kernel_signature_that_does_not_match_the_ports():
    with pytest.raises(ContractError, match="takes 1 input argument.*0 feedthrough inputs"):
        check_block(lambda: Smoother(0.3, claim_feedthrough=False))


@kernel
def _stale_output(k, p, s, u):
    return (s.acc[0],)


class Stale(Smoother):
    """Declares feedthrough but its output does not depend on u(k)."""

    output_kernel = _stale_output


def test_check_block_rejects_a_false_feedthrough_declaration():
    with pytest.raises(ContractError, match="declared feedthrough but no output changed"):
        check_block(lambda: Stale(0.3))


def test_check_block_rejects_a_kernel_that_is_not_importable():
    from numba import njit

    @njit(_nrt=False)
    def local_output(k, p, s):
        return (0.0,)

    class Local(Block):
        output_kernel = local_output

        def __init__(self) -> None:
            super().__init__(outputs=[Port("out", 1)])

    with pytest.raises(ContractError, match="not a module-level function"):
        check_block(Local)


def test_check_block_rejects_float32_state():
    class Narrow(Smoother):
        def __init__(self) -> None:
            super().__init__(0.5)
            self.state["acc"] = np.zeros(1, dtype=np.float32)

    with pytest.raises(ContractError, match="float64"):
        check_block(Narrow)


def test_block_rejects_a_key_kernels_cannot_read():
    with pytest.raises(blocks.BlockError, match="'_x'"):
        Block(state={"_x": np.zeros(1)})
