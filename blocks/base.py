"""The block contract.

A block is a small Python object that *declares* what the graph compiler needs and carries two
Numba kernels that do the per-sample arithmetic:

* ``inputs`` / ``outputs``: ordered :class:`Port` declarations (name, width). Each input port says
  whether it has *direct feedthrough*, i.e. whether the block's output at sample ``k`` depends on
  that input at the same sample ``k``.
* ``params``: an ordered mapping ``name -> ndarray`` of constant data (coefficients, tables).
* ``state``: an ordered mapping ``name -> ndarray`` of the initial state (float64 for every
  adaptive quantity; int64 counters allowed). The simulation owns copies of it.
* ``output_kernel(k, p, s, *u_ft) -> tuple``: the block's outputs at sample ``k`` from its state
  ``s`` and its *feedthrough* inputs ``u_ft`` (in port order). It must not change ``s`` except
  for writing into output buffers.
* ``update_kernel(k, p, s, *u) -> None``: next state from state and *all* inputs (in port order);
  ``None`` for a block without state to update.

Values on ports: a width-1 port carries a float64 scalar, a wider port a C-contiguous 1-D float64
array. An array returned by an output kernel must be a buffer the block's update kernel does not
modify (copy an adaptive vector into an ``*_out`` buffer in the output kernel), and a block never
modifies the arrays it receives. A block with ``packed_outputs = True`` returns one 1-D array
holding all its outputs concatenated; the compiler slices it into ports. A block with
``packed_inputs = True`` (a variable number of inputs, e.g. ``Sum``) receives its inputs as one
tuple argument instead of one argument per port (a kernel that gets no inputs gets no tuple).

At each sample the compiled graph evaluates every output kernel in topological order of the
feedthrough graph, then every update kernel (Simulink semantics). A new block is one class in one
module of its family; kernels must be module-level functions decorated with :func:`kernel` so
that the graph compiler can import them by name and Numba can cache them.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit


def kernel(fn: Callable | None = None, *, inline: bool = True) -> Callable:
    """Decorate a block kernel: cached, no reference counting.

    Small kernels are inlined into the graph loop at Numba IR level (``inline=True``), so that
    their values stay in registers; heavy kernels (``@kernel(inline=False)``) are compiled and
    cached once on their own, which keeps a large graph's compile time short. Numba's inliner
    does not take ``*args``; such kernels are never inlined.
    """

    def wrap(f: Callable) -> Callable:
        params = inspect.signature(f).parameters.values()
        star = any(p.kind is p.VAR_POSITIONAL for p in params)
        mode = "always" if inline and not star else "never"
        return njit(cache=True, _nrt=False, inline=mode)(f)

    return wrap if fn is None else wrap(fn)


class BlockError(ValueError):
    """A block was made with an invalid parameter; the message names the block and parameter."""


@dataclass(frozen=True)
class Port:
    """A named port of ``width`` float64 values; ``feedthrough`` matters for inputs only."""

    name: str
    width: int = 1
    feedthrough: bool = True


class Block:
    """Base class of all blocks; see the module docstring for the contract."""

    output_kernel: Callable | None = None
    update_kernel: Callable | None = None
    packed_outputs: bool = False
    packed_inputs: bool = False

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
        if fs is not None:
            fs = positive_float(self, "fs", fs)
        self.fs = fs
        if not self.params:
            self.params["_none"] = np.zeros(1)
        if not self.state:
            self.state["_none"] = np.zeros(1)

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


def fail(block: Any, name: str, expected: str, got: Any) -> BlockError:
    kind = block if isinstance(block, str) else type(block).__name__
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


def finite_float(block: Any, name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise fail(block, name, "a finite number", value) from None
    if not math.isfinite(v):
        raise fail(block, name, "a finite number", value)
    return v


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
        raise fail(block, name, "finite (no NaN or Inf)", value)
    return np.require(a, requirements="C")
