"""Shared harness for the per-block tests: wire one block between sources and probes and run it.

A *rig* is a :class:`~freqsep.graphs.Graph` holding the block under test as ``"dut"``, one
streaming :class:`~freqsep.blocks.ArraySource` ``"src_<port>"`` per input port and one
:class:`~freqsep.blocks.Probe` ``"out_<port>"`` per output port. The compiled graph loop is cached
by structure, so rigs of the same block kind and port widths share one Numba compilation.

Fixtures (pytest fixtures, so that several test folders can each keep their own conftest):

* ``run_block(block, inputs, n, debug=False) -> {output port: array}``
* ``make_rig(block, debug=False) -> Rig`` (``rig.run(n, inputs)``, ``rig.reset()``,
  ``rig.state()``)
* ``check_contract(block, inputs, ...)``: the block-contract checks every block type must pass.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest

from freqsep import blocks, graphs

FS = 41_760.0


class Rig:
    """One block wired to streaming sources and probes, compiled (JIT or ``debug``)."""

    def __init__(self, block: blocks.Block, *, debug: bool = False, fs: float = FS) -> None:
        self.block = block
        g = graphs.Graph(fs=fs, name=f"rig_{block.kind}")
        g.add("dut", block)
        self.input_ports = [p.name for p in block.inputs]
        self.output_ports = [p.name for p in block.outputs]
        for p in block.inputs:
            g.add(f"src_{p.name}", blocks.ArraySource(width=max(p.width, 1)))
            g.connect(f"src_{p.name}", f"dut.{p.name}")
        for p in block.outputs:
            g.add(f"out_{p.name}", blocks.Probe())
            g.connect(f"dut.{p.name}", f"out_{p.name}")
        self.graph = g
        self.sim = g.compile(debug=debug)

    def run(self, n: int, inputs: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Run ``n`` samples; ``inputs`` maps input port -> its next ``n`` samples."""
        inputs = dict(inputs or {})
        missing = set(self.input_ports) - set(inputs)
        if missing and self.sim.samples == 0:
            raise KeyError(f"rig for {self.block.kind}: no data for input ports {sorted(missing)}")
        unknown = set(inputs) - set(self.input_ports)
        if unknown:
            raise KeyError(f"{self.block.kind} has no input ports {sorted(unknown)}")
        feed = {f"src_{k}": np.asarray(v, dtype=float)[:n] for k, v in inputs.items()}
        rec = self.sim.run(n, inputs=feed)
        return {p: rec[f"out_{p}"] for p in self.output_ports}

    def reset(self) -> None:
        self.sim.reset()

    def state(self) -> dict[str, np.ndarray]:
        """A copy of the block's state arrays (``Simulation.state``)."""
        return self.sim.state("dut")


@pytest.fixture
def make_rig():
    """``make_rig(block, debug=False, fs=FS) -> Rig``."""
    return Rig


def _run_block(
    block: blocks.Block,
    inputs: Mapping[str, np.ndarray],
    n: int,
    debug: bool = False,
    fs: float = FS,
) -> dict[str, np.ndarray]:
    return Rig(block, debug=debug, fs=fs).run(n, inputs)


@pytest.fixture
def run_block():
    """``run_block(block, inputs: {port: array}, n, debug=False) -> {output port: array}``."""
    return _run_block


def _slice(inputs: Mapping[str, np.ndarray], a: int, b: int) -> dict[str, np.ndarray]:
    return {k: np.asarray(v)[a:b] for k, v in inputs.items()}


def _perturbed(x: np.ndarray, m: int, rng: np.random.Generator) -> np.ndarray:
    y = np.array(x, dtype=float, copy=True)
    y[m] = y[m] + 1.0 + rng.standard_normal(y[m].shape) * 3.0
    return y


def _check_contract(
    make_block,
    inputs: Mapping[str, np.ndarray],
    *,
    n: int = 400,
    n_debug: int = 120,
    later_effect: int | None = 1,
    perturb: Mapping[str, np.ndarray] | None = None,
) -> None:
    """The contract every block type must satisfy.

    ``make_block()`` builds a fresh block; ``inputs`` maps each input port to ``n`` samples.

    1. Debug mode (plain Python kernels) equals the JIT loop to 1e-12 over ``n_debug`` samples.
    2. ``run(a)`` then ``run(b)`` equals ``run(a + b)`` bit for bit (also after ``reset()``).
    3. For every input port, a different value at sample ``m``: the outputs before ``m`` are
       unchanged; a *non-feedthrough* input leaves the outputs at ``m`` unchanged too and (when
       ``later_effect`` is a lag) changes some output ``later_effect`` samples later; a
       feedthrough input changes some output at ``m`` (its feedthrough is real).
       ``perturb`` optionally gives the perturbed signal per port.
    """
    rig = Rig(make_block())
    whole = rig.run(n, inputs)

    # 2. chunked runs: three uneven chunks, after a reset, equal the single run bit for bit.
    rig.reset()
    cuts = [0, 1, n // 3, n]
    parts = [rig.run(b - a, _slice(inputs, a, b)) for a, b in zip(cuts, cuts[1:], strict=False)]
    for port in rig.output_ports:
        joined = np.concatenate([p[port] for p in parts])
        assert np.array_equal(joined, whole[port]), f"{rig.block!r}: chunked run differs on {port}"

    # 1. debug mode equals JIT.
    dbg = Rig(make_block(), debug=True)
    short = dbg.run(n_debug, _slice(inputs, 0, n_debug))
    for port in rig.output_ports:
        ref = whole[port][:n_debug]
        np.testing.assert_allclose(short[port], ref, rtol=1e-12, atol=1e-12, err_msg=port)

    # 3. feedthrough declarations.
    rng = np.random.default_rng(1234)
    m = n // 2
    for port in rig.input_ports:
        declared_ft = rig.block.input(port).feedthrough
        changed = dict(inputs)
        changed[port] = (
            perturb[port] if perturb and port in perturb else _perturbed(inputs[port], m, rng)
        )
        rig.reset()
        alt = rig.run(n, changed)
        for out in rig.output_ports:
            assert np.array_equal(alt[out][:m], whole[out][:m]), (
                f"{rig.block!r}: changing input {port} at sample {m} changed output {out} earlier"
            )
        differs_at = [not np.array_equal(alt[o][m], whole[o][m]) for o in rig.output_ports]
        if declared_ft:
            assert any(differs_at), (
                f"{rig.block!r}: input {port} is declared feedthrough but no output changed at "
                f"the same sample"
            )
        else:
            assert not any(differs_at), (
                f"{rig.block!r}: input {port} is declared non-feedthrough but an output changed "
                f"at the same sample"
            )
            if later_effect is not None:
                j = m + later_effect
                assert any(not np.array_equal(alt[o][j], whole[o][j]) for o in rig.output_ports), (
                    f"{rig.block!r}: input {port} changed at {m} has no effect at {j}"
                )


@pytest.fixture
def check_contract():
    """``check_contract(make_block, inputs, n=400, ...)``: see :func:`_check_contract`."""
    return _check_contract
