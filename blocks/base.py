"""The block contract.

A block is a small Python object that *declares* what the graph compiler needs and carries up to
two Numba kernels that do the per-sample arithmetic:

* ``inputs`` / ``outputs``: ordered :class:`Port` declarations (name, width). Each input port says
  whether it has *direct feedthrough*, i.e. whether the block's output at sample ``k`` depends on
  that input at the same sample ``k``. An input of width ``None`` takes the width of the output
  that drives it; the block learns it in :meth:`Block.bind_widths`.
* ``params``: an ordered mapping ``name -> ndarray`` of constant data (coefficients, settings).
* ``state``: an ordered mapping ``name -> ndarray`` of the initial state (float64 for every
  adaptive quantity; int64 counters allowed). The simulation owns copies of it.
  Keys of both are identifiers without a leading ``_`` and without ``__``.
* ``output_kernel(k, p, s, *u_ft) -> tuple``: the block's outputs at sample ``k`` from its state
  ``s`` and its *feedthrough* inputs ``u_ft`` (in port order). It must not change ``s`` in a way
  that changes its outputs: it writes into output buffers, and may keep values in scratch
  state for the update kernel of the same sample (computed once, read there). A *sink* (a
  block with no outputs) has ``output_kernel = None``.
* ``update_kernel(k, p, s, *u) -> None``: next state from state and *all* inputs (in port order);
  ``None`` for a block without state to update.

Inside a kernel, ``p`` and ``s`` are named tuples whose fields are the keys of ``params`` and
``state``: a kernel reads ``s.theta``, ``s.P`` and ``p.lam`` (a 1-element array for a scalar:
``p.lam[0]``), never ``s[3]``. Reading a key the block does not declare is a Numba
``TypingError`` at compile time ("Unknown attribute 'x' of type Record__...").

Kernels never allocate: they are compiled with ``_nrt=False`` (no reference-counted memory), so
``np.zeros``, ``np.empty``, slicing arithmetic that makes a new array (``a + b`` on arrays) or a
list fail to compile with a Numba ``TypingError`` ("No implementation of function ... zeros").
Keep scratch buffers in ``state`` and loop over elements.

Values on ports: a width-1 port carries a float64 scalar, a wider port a C-contiguous 1-D float64
array. An array returned by an output kernel must be a buffer the block's update kernel does not
modify (copy an adaptive vector into an ``*_out`` buffer in the output kernel), and a block never
modifies the arrays it receives. A block with ``packed_outputs = True`` returns one 1-D array
holding all its outputs concatenated; the compiler slices it into ports. A block with
``packed_inputs = True`` (a variable number of inputs, e.g. ``Sum``) receives its inputs as one
tuple argument instead of one argument per port (a kernel that gets no inputs gets no tuple);
with ``packed_count = m`` as well, only the first ``m`` inputs it gets are in the tuple and the
rest follow it one argument per port.

At each sample the compiled graph evaluates every output kernel in topological order of the
feedthrough graph, then every update kernel (Simulink semantics). A new block is one class in one
module of its family; kernels must be module-level functions decorated with :func:`kernel` so
that the graph compiler can import them by name and Numba can cache them.
:func:`freqsep.testing.check_block` checks a block against this contract.

A block that produces a result for :meth:`Simulation.run` (a sink such as ``Probe``) returns it
from :meth:`Block.result`; ``prepare`` may allocate the buffer its kernel writes into. Kernels
never write into ``params`` otherwise: the simulation copies them once and shares them across
runs and resets.

Non-finite values: the loop checks every scalar output at every sample; after each chunk the
simulation asks every block :meth:`Block.non_finite` (by default: are all floating-point state
arrays finite; a Probe of a vector also checks its new record rows). Either way a NaN or Inf
stops the run at the output and sample where it first appeared (a rerun of the chunk checks
every output at every sample), or, if it reached only a state, names the block and the state.
State arrays are therefore finite by contract.
"""

from __future__ import annotations

import inspect
import math
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from .records import valid_field


def _callee(f: Callable) -> Callable:
    """``f`` as a separately compiled, disk-cached callee for compiled code only: no wrapper for
    Python callers (2 s less of a cold compile of the built-in graph). A copy of ``f`` under its
    own qualified name, so that Numba caches it apart from ``f``'s own dispatcher (which Python
    may call, and which needs its wrapper)."""
    g = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__, f.__closure__)
    g.__qualname__ = f"{f.__qualname__}__called"
    g.__module__, g.__doc__, g.__kwdefaults__ = f.__module__, f.__doc__, f.__kwdefaults__
    return njit(cache=True, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)(g)


def kernel(fn: Callable | None = None, *, inline: bool = True) -> Callable:
    """Decorate a block kernel: cached, no reference counting.

    Small kernels are inlined into the graph loop at Numba IR level (``inline=True``), so that
    their values stay in registers; heavy kernels (``@kernel(inline=False)``) are compiled and
    cached once on their own, which keeps a large graph's compile time short. ``k.called`` is
    the kernel as a separately compiled callee: the graph compiler calls large update kernels
    that way (they return nothing, so no array crosses the call), see
    :data:`freqsep.graphs.compiler.CALL_ABOVE`. Numba's inliner
    does not take ``*args``; such kernels are never inlined.
    """

    def wrap(f: Callable) -> Callable:
        params = inspect.signature(f).parameters.values()
        star = any(p.kind is p.VAR_POSITIONAL for p in params)
        mode = "always" if inline and not star else "never"
        d = njit(cache=True, _nrt=False, inline=mode, no_cfunc_wrapper=True)(f)
        d.called = d if mode == "never" else _callee(f)
        return d

    return wrap if fn is None else wrap(fn)


class BlockError(ValueError):
    """A block was made with an invalid parameter; the message names the block and parameter."""


@dataclass(frozen=True)
class Port:
    """A named port of ``width`` float64 values; ``feedthrough`` matters for inputs only.

    ``width=None`` (inputs only): the width of the output that drives the port.
    """

    name: str
    width: int | None = 1
    feedthrough: bool = True


class Block:
    """Base class of all blocks; see the module docstring for the contract."""

    output_kernel: Callable | None = None
    update_kernel: Callable | None = None
    packed_outputs: bool = False
    packed_inputs: bool = False
    packed_count: int | None = None

    def __init__(
        self,
        *,
        inputs: Sequence[Port] = (),
        outputs: Sequence[Port] = (),
        params: Mapping[str, np.ndarray] | None = None,
        state: Mapping[str, np.ndarray] | None = None,
        fs: float | None = None,
    ) -> None:
        self.inputs: tuple[Port, ...] = tuple(inputs)
        self.outputs: tuple[Port, ...] = tuple(outputs)
        self.params: dict[str, np.ndarray] = {
            k: np.ascontiguousarray(v) for k, v in (params or {}).items()
        }
        self.state: dict[str, np.ndarray] = {
            k: np.ascontiguousarray(v) for k, v in (state or {}).items()
        }
        for what, table in (("params", self.params), ("state", self.state)):
            for key in table:
                if not valid_field(key):
                    raise BlockError(
                        f"{self.kind}: {what} key {key!r} must be an identifier without a "
                        "leading '_' or '__' (kernels read it as a field: s.key, p.key)"
                    )
        for port in self.outputs:
            if port.width is None:
                raise BlockError(f"{self.kind}: output '{port.name}' needs a width")
        if self.outputs and self.output_kernel is None:
            raise BlockError(f"{self.kind}: a block with outputs needs an output_kernel")
        if fs is not None:
            fs = positive_float(self, "fs", fs)
        self.fs = fs

    # -- introspection -------------------------------------------------------------------
    @property
    def kind(self) -> str:
        return type(self).__name__

    def input(self, name: str) -> Port | None:
        return next((p for p in self.inputs if p.name == name), None)

    def output(self, name: str) -> Port | None:
        return next((p for p in self.outputs if p.name == name), None)

    def feedthrough_inputs(self) -> tuple[Port, ...]:
        return tuple(p for p in self.inputs if p.feedthrough)

    # -- runtime hooks -------------------------------------------------------------------
    def bind(self, fs: float) -> None:
        """Called at compile time with the graph's sample rate (blocks that need it override)."""

    def bind_widths(self, widths: Mapping[str, int]) -> None:
        """Called by validation with the width of every input port (``None`` ports resolved)."""
        self.input_widths = dict(widths)

    def result(
        self, params: dict[str, np.ndarray], state: dict[str, np.ndarray], runtime: dict
    ) -> np.ndarray | None:
        """What :meth:`Simulation.run` returns under this block's name after a run, or ``None``."""
        return None

    def prepare(
        self,
        n: int,
        k0: int,
        params: dict[str, np.ndarray],
        state: dict[str, np.ndarray],
        runtime: dict,
    ) -> None:
        """Called before each run of samples ``k0 .. k0+n-1``; may replace ``params`` entries.

        ``runtime`` is a per-simulation scratch dict, emptied by ``Simulation.reset()``.
        Raise :class:`BlockError` (or ``ValueError``) if the block cannot provide ``n`` samples.
        """

    def non_finite(
        self,
        params: dict[str, np.ndarray],
        state: dict[str, np.ndarray],
        runtime: dict,
        k: int,
    ) -> str | None:
        """The name of a result this block holds that is not finite (NaN or Inf), else ``None``.

        Called after every chunk of a run (``k``: samples simulated so far), so that a NaN
        that reaches a state or a recorded result stops the run even where no scalar output
        shows it. The default checks every floating-point state array; a block whose results
        live elsewhere (a probe's record) checks those too.
        """
        for key, v in state.items():
            if v.dtype.kind == "f" and not np.isfinite(v).all():
                return f"state '{key}'"
        return None

    def packed_head(self, n_args: int) -> int:
        """How many of a kernel's ``n_args`` input arguments go into the packed tuple (0: none,
        the block does not pack its inputs or the kernel gets none): all of them, or the first
        ``packed_count``."""
        if not self.packed_inputs or n_args == 0:
            return 0
        return n_args if self.packed_count is None else self.packed_count

    def state_written(self, key: str, state: dict[str, np.ndarray]) -> None:
        """Called after ``Simulation.set_state`` overwrote ``state[key]``: a block whose output
        kernel caches values computed from that state (an output buffer copied only after a
        change) marks the cache stale here. The default does nothing."""

    def feed(
        self, data: np.ndarray, k0: int, params: dict[str, np.ndarray], state: dict[str, np.ndarray]
    ) -> None:
        """Accept streamed input data that starts playing at sample ``k0`` (sources only)."""
        raise BlockError(f"{self.kind} does not accept streamed data")

    def __repr__(self) -> str:
        ins = ", ".join(f"{p.name}[{p.width}]" for p in self.inputs)
        outs = ", ".join(f"{p.name}[{p.width}]" for p in self.outputs)
        return f"{self.kind}({ins} -> {outs})"


# -- parameter validation helpers (errors name the block and the parameter) -----------------


def _kind(block: Any) -> str:
    return block if isinstance(block, str) else type(block).__name__


def fail(block: Any, name: str, expected: str, got: Any) -> BlockError:
    kind = _kind(block)
    text = repr(got)
    if len(text) > 80:
        text = text[:77] + "..."
    return BlockError(f"{kind}: parameter '{name}' must be {expected}, got {text}")


def positive_float(block: Any, name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise fail(block, name, "a positive number", value) from None
    if not (math.isfinite(v) and v > 0):
        raise fail(block, name, "a positive finite number", value)
    return v


def nlms_step_size(block: Any, mu: Any) -> float:
    """An NLMS step size ``mu``, checked to be in (0, 2) (errors name the block)."""
    mu = positive_float(block, "mu", mu)
    if mu >= 2.0:
        raise fail(block, "mu", "in (0, 2) (NLMS is unstable from 2 on)", mu)
    return mu


def finite_float(block: Any, name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise fail(block, name, "a finite number", value) from None
    if not math.isfinite(v):
        raise fail(block, name, "a finite number", value)
    return v


def flag(block: Any, name: str, value: Any) -> bool:
    """A true-or-false parameter (``bool`` or ``numpy.bool_``), checked (errors name the block)."""
    if not isinstance(value, (bool, np.bool_)):
        raise fail(block, name, "true or false", value)
    return bool(value)


def whole(block: Any, name: str, value: Any, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if not (isinstance(value, float) and value.is_integer()):
            raise fail(block, name, f"a whole number >= {minimum}", value)
    v = int(value)
    if v < minimum:
        raise fail(block, name, f"a whole number >= {minimum}", value)
    return v


def float_array(block: Any, name: str, value: Any, ndim: int | None = None) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise fail(block, name, "an array of real numbers", value) from None
    if ndim is not None and a.ndim != ndim:
        raise fail(block, name, f"a {ndim}-D array of real numbers (shape {a.shape})", value)
    if a.size == 0:
        raise fail(block, name, "a non-empty array", value)
    if not np.all(np.isfinite(a)):
        raise BlockError(
            f"{_kind(block)}: parameter '{name}' must be finite (no NaN or Inf); "
            + non_finite_where(a, name)
        )
    return np.require(a, requirements="C")


def non_finite_where(a: np.ndarray, name: str) -> str:
    """Where the first NaN or Inf of ``a`` is, without the array: ``"x[12] is nan (1 of 100)"``."""
    bad = ~np.isfinite(a)
    first = tuple(int(i) for i in np.argwhere(bad)[0]) if a.ndim else ()
    index = ", ".join(str(i) for i in first)
    where = f"{name}[{index}]" if a.ndim else name
    return f"{where} is {float(a[first])} ({int(bad.sum())} non-finite of {a.size} values)"
