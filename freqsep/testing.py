"""Test kit for blocks: check a block against the block contract, run one block in a rig.

:func:`check_block` is what every block of freqsep passes and what a user's own block should
pass::

    from freqsep.testing import check_block
    check_block(lambda: MyBlock(0.5))          # raises ContractError naming the violation

A *rig* (:class:`Rig`) is a :class:`~freqsep.graphs.Graph` holding the block under test as
``"dut"``, one streaming :class:`~freqsep.blocks.ArraySource` ``"src_<port>"`` per input port and
one :class:`~freqsep.blocks.Probe` ``"out_<port>"`` per output port.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import import_module

import numpy as np

from . import blocks, graphs
from .blocks.records import record, valid_field

FS = 41_760.0

__all__ = ["ContractError", "Rig", "check_block", "run_block"]


class ContractError(AssertionError):
    """A block breaks the block contract; the message names the block and the violation."""


class Rig:
    """One block wired to streaming sources and probes, compiled (JIT or ``debug``).

    ``widths`` gives the width of input ports declared with width ``None``.
    """

    def __init__(
        self,
        block: blocks.Block,
        *,
        debug: bool = False,
        fs: float = FS,
        widths: Mapping[str, int] | None = None,
    ) -> None:
        self.block = block
        g = graphs.Graph(fs=fs, name=f"rig_{block.kind}")
        g.add("dut", block)
        self.input_ports = [p.name for p in block.inputs]
        self.output_ports = [p.name for p in block.outputs]
        for p in block.inputs:
            w = p.width if p.width is not None else (widths or {}).get(p.name, 1)
            g.add(f"src_{p.name}", blocks.ArraySource(width=w))
            g.connect(f"src_{p.name}", f"dut.{p.name}")
        for p in block.outputs:
            g.add(f"out_{p.name}", blocks.Probe())
            g.connect(f"dut.{p.name}", f"out_{p.name}")
        self.graph = g
        self.sim = g.compile(debug=debug)

    def run(self, n: int, inputs: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Run ``n`` samples; ``inputs`` maps input port -> its next ``n`` samples.

        Returns ``{output port: record}``, and the block's own result (a sink's) under
        ``"result"``.
        """
        inputs = dict(inputs or {})
        missing = set(self.input_ports) - set(inputs)
        if missing and self.sim.samples == 0:
            raise KeyError(f"rig for {self.block.kind}: no data for input ports {sorted(missing)}")
        unknown = set(inputs) - set(self.input_ports)
        if unknown:
            raise KeyError(f"{self.block.kind} has no input ports {sorted(unknown)}")
        feed = {f"src_{k}": np.asarray(v, dtype=float)[:n] for k, v in inputs.items()}
        rec = self.sim.run(n, inputs=feed)
        out = {p: rec[f"out_{p}"] for p in self.output_ports}
        if "dut" in rec:
            out["result"] = rec["dut"]
        return out

    def reset(self) -> None:
        self.sim.reset()

    def state(self) -> dict[str, np.ndarray]:
        """A copy of the block's state arrays (``Simulation.state``)."""
        return self.sim.state("dut")


def run_block(
    block: blocks.Block, inputs: Mapping[str, np.ndarray], n: int, debug: bool = False, fs=FS
) -> dict[str, np.ndarray]:
    """Run ``block`` alone on ``inputs`` (``{port: array}``) for ``n`` samples."""
    return Rig(block, debug=debug, fs=fs, widths=_widths_of(block, inputs)).run(n, inputs)


def _widths_of(block: blocks.Block, inputs: Mapping[str, np.ndarray]) -> dict[str, int]:
    return {
        p.name: (1 if np.ndim(inputs[p.name]) == 1 else np.shape(inputs[p.name])[1])
        for p in block.inputs
        if p.width is None and p.name in inputs
    }


def _fail(block: blocks.Block, what: str) -> ContractError:
    return ContractError(f"{block.kind} ({block!r}): {what}")


def _random_inputs(block: blocks.Block, n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    out = {}
    for p in block.inputs:
        w = 3 if p.width is None else p.width
        out[p.name] = rng.standard_normal(n if w == 1 else (n, w))
    return out


def _check_declarations(block: blocks.Block) -> None:
    names = [p.name for p in block.inputs] + [p.name for p in block.outputs]
    if len(set(p.name for p in block.inputs)) != len(block.inputs):
        raise _fail(block, "two input ports share a name")
    if len(set(p.name for p in block.outputs)) != len(block.outputs):
        raise _fail(block, "two output ports share a name")
    for n in names:
        if not isinstance(n, str) or not n or "." in n or "/" in n:
            raise _fail(block, f"port name {n!r} must be a non-empty string without '.' or '/'")
    for p in block.outputs:
        if not (isinstance(p.width, int) and p.width >= 1):
            raise _fail(block, f"output '{p.name}' has width {p.width!r}; need a whole number >= 1")
    for p in block.inputs:
        if p.width is not None and not (isinstance(p.width, int) and p.width >= 1):
            raise _fail(block, f"input '{p.name}' has width {p.width!r}; need >= 1 or None")
        if not isinstance(p.feedthrough, bool):
            raise _fail(block, f"input '{p.name}': feedthrough must be True or False")
    for what, table in (("params", block.params), ("state", block.state)):
        for key, value in table.items():
            if not valid_field(key):
                raise _fail(block, f"{what} key {key!r} is not a valid field name")
            if not isinstance(value, np.ndarray):
                raise _fail(block, f"{what}['{key}'] must be a NumPy array")
    for key, value in block.state.items():
        if value.dtype.kind == "f" and value.dtype != np.float64:
            raise _fail(block, f"state['{key}'] is {value.dtype}; adaptive state must be float64")
    if block.outputs and block.output_kernel is None:
        raise _fail(block, "has outputs but no output_kernel")
    if block.output_kernel is None and block.update_kernel is None:
        raise _fail(block, "has neither an output_kernel nor an update_kernel")
    for role in ("output_kernel", "update_kernel"):
        fn = getattr(block, role)
        if fn is None:
            continue
        py = getattr(fn, "py_func", None)
        if py is None:
            raise _fail(block, f"{role} {fn!r} is not a Numba kernel (decorate it with @kernel)")
        try:
            found = getattr(import_module(py.__module__), py.__qualname__)
        except (ImportError, AttributeError):
            found = None
        if getattr(found, "py_func", None) is not py:
            raise _fail(
                block,
                f"{role} '{py.__qualname__}' is not a module-level function of "
                f"{py.__module__} (the compiler imports kernels by name)",
            )


def _check_signatures(block: blocks.Block) -> None:
    import inspect

    for role, ft_only in (("output_kernel", True), ("update_kernel", False)):
        fn = getattr(block, role)
        if fn is None:
            continue
        params = list(inspect.signature(fn.py_func).parameters.values())
        if any(p.kind is p.VAR_POSITIONAL for p in params):
            continue
        ports = [p.name for p in block.inputs if p.feedthrough or not ft_only]
        m = block.packed_head(len(ports))
        want = 3 + len(ports) - m + (1 if m else 0)
        if len(params) != want:
            which = "feedthrough inputs" if ft_only else "inputs"
            raise _fail(
                block,
                f"{role} '{fn.py_func.__qualname__}' takes {len(params) - 3} input argument(s) "
                f"after (k, p, s), but the block has {len(ports)} {which} "
                f"({', '.join(ports) or 'none'}); the output kernel gets the feedthrough inputs, "
                "the update kernel all inputs, in port order",
            )


def _call_args(block, k, p, s, values, feedthrough_only: bool) -> list:
    vals = [values[port.name] for port in block.inputs if port.feedthrough or not feedthrough_only]
    m = block.packed_head(len(vals))
    if m:
        vals = [tuple(vals[:m]), *vals[m:]]
    return [k, p, s, *vals]


def _check_no_input_mutation(block: blocks.Block, n: int, seed: int) -> None:
    """Call each kernel as plain Python on random inputs; inputs must come back unchanged."""
    if not block.inputs:
        return
    rng = np.random.default_rng(seed + 1)
    params = {k: v.copy() for k, v in block.params.items()}
    state = {k: v.copy() for k, v in block.state.items()}
    before_prepare = dict(params)
    block.prepare(n, 0, params, state, {})
    # parameters that prepare did not replace are constant: the simulation shares them
    # across runs and resets without copying
    constant = {k: v.copy() for k, v in params.items() if before_prepare.get(k) is v}
    p, s = record(params), record(state)
    widths = getattr(block, "input_widths", {})
    for k in range(n):
        values = {}
        for port in block.inputs:
            w = port.width if port.width is not None else widths.get(port.name, 3)
            values[port.name] = float(rng.standard_normal()) if w == 1 else rng.standard_normal(w)
        copies = {name: np.copy(v) for name, v in values.items()}
        for role, ft_only in (("output_kernel", True), ("update_kernel", False)):
            fn = getattr(block, role)
            if fn is None:
                continue
            fn.py_func(*_call_args(block, k, p, s, values, ft_only))  # plain Python
            for name, v in constant.items():
                if not np.array_equal(params[name], v, equal_nan=True):
                    raise _fail(
                        block,
                        f"{role} '{fn.py_func.__qualname__}' wrote into its parameter '{name}' "
                        f"at sample {k}; parameters are constant data (keep what changes in "
                        "state, or give each run its own buffer in prepare)",
                    )
            for name, v in values.items():
                if not np.array_equal(np.asarray(v), copies[name]):
                    raise _fail(
                        block,
                        f"{role} '{fn.py_func.__qualname__}' wrote into its input '{name}' at "
                        f"sample {k}; a block never modifies the arrays it receives (copy into "
                        "a state buffer instead)",
                    )


def _slice(inputs: Mapping[str, np.ndarray], a: int, b: int) -> dict[str, np.ndarray]:
    return {k: np.asarray(v)[a:b] for k, v in inputs.items()}


def _perturbed(x: np.ndarray, m: int, rng: np.random.Generator) -> np.ndarray:
    y = np.array(x, dtype=float, copy=True)
    y[m] = y[m] + 1.0 + rng.standard_normal(y[m].shape) * 3.0
    return y


def check_block(
    make_block: Callable[[], blocks.Block] | blocks.Block,
    inputs: Mapping[str, np.ndarray] | None = None,
    *,
    n: int = 400,
    n_debug: int = 120,
    later_effect: int | None | Mapping[str, int | None] = 1,
    perturb: Mapping[str, np.ndarray] | None = None,
    seed: int = 0,
    fs: float = FS,
) -> None:
    """Check a block against the block contract (:mod:`freqsep.blocks.base`).

    ``make_block`` is a function that builds a fresh block (or a block, which is then used for
    the first rig and copied for the others); ``inputs`` maps each input port to ``n`` samples
    (default: standard normal noise). Checks, in order:

    1. declarations: port names and widths, feedthrough flags, params/state keys and arrays
       (float state is float64), kernels present, Numba-compiled and importable by name;
    2. the kernels compile in a graph and the outputs are finite on the inputs;
    3. no kernel writes into an input array (each kernel is called as plain Python);
    4. ``run(a)`` then ``run(b)`` equals ``run(a + b)`` bit for bit (after ``reset()``): the
       outputs and a sink's per-run results concatenate, a cumulative result ends equal;
    5. debug mode (plain Python kernels) equals the JIT loop to 1e-12 over ``n_debug`` samples;
    6. feedthrough declarations: for every input, a different value at sample ``m`` leaves the
       outputs before ``m`` unchanged; a non-feedthrough input leaves sample ``m`` unchanged
       too (and, when ``later_effect`` is a lag, changes some output that many samples later;
       a mapping gives the lag per port, ``None`` for a port whose effect is conditional);
       a feedthrough input changes some output at ``m``. ``perturb`` gives the perturbed signal
       per port where a random change would not do.

    Raises :class:`ContractError` naming the block and the violation.
    """
    if isinstance(make_block, blocks.Block):
        proto = make_block

        def make_block() -> blocks.Block:
            import copy

            return copy.deepcopy(proto)

    block = make_block()
    if not isinstance(block, blocks.Block):
        raise ContractError(f"make_block() returned {type(block).__name__}, not a freqsep Block")
    _check_declarations(block)
    _check_signatures(block)
    inputs = dict(inputs) if inputs is not None else _random_inputs(block, n, seed)
    missing = {p.name for p in block.inputs} - set(inputs)
    if missing:
        raise ContractError(f"{block.kind}: give inputs for ports {sorted(missing)}")
    widths = _widths_of(block, inputs)

    def rig(debug: bool = False) -> Rig:
        try:
            return Rig(make_block(), debug=debug, fs=fs, widths=widths)
        except graphs.GraphError as exc:
            raise ContractError(f"{block.kind}: cannot be wired in a graph: {exc}") from None

    r = rig()
    try:
        whole = r.run(n, inputs)
    except graphs.NonFiniteError as exc:
        raise _fail(r.block, f"non-finite output on finite inputs: {exc}") from None
    except Exception as exc:
        if type(exc).__module__.startswith("numba"):
            raise _fail(r.block, f"a kernel does not compile: {exc}") from None
        raise
    _check_no_input_mutation(r.block, min(n, 16), seed)
    ports = list(whole)

    r.reset()
    cuts = [0, 1, n // 3, n]
    parts = [r.run(b - a, _slice(inputs, a, b)) for a, b in zip(cuts, cuts[1:], strict=False)]
    for port in ports:
        joined = np.concatenate([p[port] for p in parts])
        same = np.array_equal(joined, whole[port])
        if port == "result" and not same:  # a sink's result may be cumulative, not per run
            same = np.array_equal(parts[-1][port], whole[port])
        if not same:
            raise _fail(r.block, f"a chunked run differs from a single run on '{port}'")

    dbg = rig(debug=True)
    short = dbg.run(n_debug, _slice(inputs, 0, n_debug))
    for port in ports:
        ref = whole[port][:n_debug] if port != "result" else short[port]
        if not np.allclose(short[port], ref, rtol=1e-12, atol=1e-12):
            raise _fail(r.block, f"debug mode differs from the JIT loop on '{port}'")

    rng = np.random.default_rng(1234 + seed)
    m = n // 2
    outs = r.output_ports
    for port in r.input_ports:
        declared_ft = r.block.input(port).feedthrough
        changed = dict(inputs)
        changed[port] = (
            perturb[port] if perturb and port in perturb else _perturbed(inputs[port], m, rng)
        )
        r.reset()
        alt = r.run(n, changed)
        for out in outs:
            if not np.array_equal(alt[out][:m], whole[out][:m]):
                raise _fail(
                    r.block, f"changing input '{port}' at sample {m} changed output '{out}' earlier"
                )
        if not outs:
            continue
        differs_at = [not np.array_equal(alt[o][m], whole[o][m]) for o in outs]
        if declared_ft and not any(differs_at):
            raise _fail(
                r.block,
                f"input '{port}' is declared feedthrough but no output changed at the same sample",
            )
        if not declared_ft and any(differs_at):
            raise _fail(
                r.block,
                f"input '{port}' is declared non-feedthrough but an output changed at the same "
                "sample",
            )
        lag = later_effect.get(port, 1) if isinstance(later_effect, Mapping) else later_effect
        if not declared_ft and lag is not None:
            j = m + lag
            if not any(not np.array_equal(alt[o][j], whole[o][j]) for o in outs):
                raise _fail(r.block, f"input '{port}' changed at {m} has no effect at {j}")
