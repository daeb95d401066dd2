"""Simulation: runs a compiled graph, owns its state, returns probe records."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Mapping

import numpy as np

from ..blocks.base import Block
from ..blocks.records import record
from .cache import mark_compiled
from .compiler import compile_plan, packed_layout
from .errors import GraphError, NonFiniteError
from .noalias import overlapping
from .validation import validate


class Simulation:
    """A compiled graph with its state. Build with :meth:`Graph.compile`.

    ``run(n)`` advances ``n`` samples and returns ``{probe name: record}``; a later ``run``
    continues from where this one stopped (``run(a)`` then ``run(b)`` equals ``run(a + b)`` bit
    for bit) and ``reset()`` restores the initial state.
    """

    def __init__(
        self,
        graph,
        *,
        debug: bool = False,
        cache: bool = True,
        chunk: int = 262_144,
        inline: bool | None = None,
    ):
        t0 = time.perf_counter()
        self.graph = graph
        self.plan = validate(graph)
        for blk in self.plan.blocks.values():
            blk.bind(self.plan.fs)
        self.fs = self.plan.fs
        self.debug = debug
        self.chunk = max(int(chunk), 1)
        self._compiled = compile_plan(self.plan, debug=debug, cache=cache, inline=inline)
        self._marked = self._compiled.path is None
        self._layout = packed_layout(self.plan)[1]
        self.order: list[str] = self._compiled.block_names
        self.blocks: dict[str, Block] = {n: self.plan.blocks[n] for n in self.order}
        # the simulation's own copy of the parameters, made once: kernels never write them
        # (prepare and feed replace entries, e.g. a probe's record), so reset() restores the
        # entries without copying the arrays again (an ArraySource's data can be the whole run)
        self._initial_params = {
            n: {k: v.copy() for k, v in b.params.items()} for n, b in self.blocks.items()
        }
        self.reset()
        self.build_seconds = time.perf_counter() - t0
        self.run_seconds = 0.0
        self.last_run_seconds = 0.0

    # -- state ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Restore every block's initial state and parameters; time back to sample 0."""
        self.k = 0
        self._params = {n: dict(p) for n, p in self._initial_params.items()}
        self._state = {n: {k: v.copy() for k, v in b.state.items()} for n, b in self.blocks.items()}
        self._runtime: dict[str, dict] = {n: {} for n in self.blocks}

    def state(self, name: str) -> dict[str, np.ndarray]:
        """A copy of block ``name``'s current state arrays."""
        self._check_name(name)
        return {k: v.copy() for k, v in self._state[name].items()}

    def set_state(self, name: str, key: str, value) -> None:
        """Overwrite one state array of block ``name`` (same shape)."""
        self._check_name(name)
        if key not in self._state[name]:
            raise KeyError(f"block '{name}' has no state '{key}' ({', '.join(self._state[name])})")
        np.copyto(self._state[name][key], value)
        self.blocks[name].state_written(key, self._state[name])

    @property
    def samples(self) -> int:
        """Samples simulated since the last reset."""
        return self.k

    # -- running -------------------------------------------------------------------------
    def run(
        self,
        n: int,
        inputs: Mapping[str, np.ndarray] | None = None,
        *,
        progress: bool | Callable[[int, int], None] = False,
    ) -> dict[str, np.ndarray]:
        """Advance ``n`` samples; stream ``inputs`` (``{source name: array}``) into sources."""
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 0:
            raise GraphError(
                f"run(n): n must be a whole number of samples >= 0 (an int, not a float or a "
                f"bool), got {n!r}"
            )
        n = int(n)
        for name, data in (inputs or {}).items():
            self._check_name(name)
            try:
                data = np.asarray(data, dtype=float)
            except (TypeError, ValueError):
                raise GraphError(
                    f"run(inputs): the data for block '{name}' must be an array of real numbers"
                ) from None
            try:
                self.blocks[name].feed(data, self.k, self._params[name], self._state[name])
            except ValueError as exc:
                raise type(exc)(f"block '{name}': {exc}") from None
        for name, blk in self.blocks.items():
            try:
                blk.prepare(n, self.k, self._params[name], self._state[name], self._runtime[name])
            except ValueError as exc:
                raise type(exc)(f"block '{name}': {exc}") from None
        args = self._arguments()
        loop = self._compiled.run_aliased if overlapping(args) else self._compiled.run
        if n == 0 or not self._marked:
            loop(0, self.k, *args)  # compiles (or loads from the cache)
        if not self._marked and loop is self._compiled.run:
            mark_compiled(self._compiled.path)
            self._marked = True
        report = progress_printer(n) if progress is True else (progress or None)
        start = self.k
        t0 = time.perf_counter()
        while self.k < start + n:
            m = min(self.chunk, start + n - self.k)
            snapshot = {b: {k: v.copy() for k, v in s.items()} for b, s in self._state.items()}
            chk = loop(m, self.k, *args)
            held = self._non_finite_result(self.k + m) if chk == 0.0 else None
            if chk != 0.0 or held is not None:
                self._restore(snapshot)
                self._raise_non_finite(m, args)  # returns if every output was finite
                if held is not None:
                    self._raise_non_finite_result(held, m)
            self.k += m
            if report:
                report(self.k - start, n)
        self.last_run_seconds = time.perf_counter() - t0
        self.run_seconds += self.last_run_seconds
        if report is not None and progress is True:
            sys.stderr.write("\n")
        results = {}
        for name, blk in self.blocks.items():
            res = blk.result(self._params[name], self._state[name], self._runtime[name])
            if res is not None:
                results[name] = res
        return results

    # -- internals -----------------------------------------------------------------------
    def _arguments(self) -> list:
        args: list = [self._layout]
        for name in self.order:
            args.append(record(self._params[name]))
            args.append(record(self._state[name]))
        return args

    def _restore(self, snapshot) -> None:
        for b, s in snapshot.items():
            for k, v in s.items():
                np.copyto(self._state[b][k], v)

    def _raise_non_finite(self, m: int, args) -> None:
        """Rerun the chunk checking every output; raise at the first non-finite one.

        If there is none (finite outputs whose sum overflowed), the rerun has advanced the
        state exactly as the fast loop did, and this returns.
        """
        i, b, p = self._compiled.locate(m, self.k, *args)
        if i < 0:
            return
        self.k += int(i)
        name = self.order[b]
        blk = self.blocks[name]
        port = blk.outputs[p].name
        raise NonFiniteError(
            f"block '{name}' ({blk.kind}) produced a non-finite value (NaN or Inf) on output "
            f"'{port}' at sample {self.k}; the simulation stopped there (its state is that of "
            f"sample {self.k}). Check the block's parameters and inputs, or reset().",
            block=name,
            port=port,
            sample=self.k,
        )

    def _non_finite_result(self, k: int) -> tuple[str, str] | None:
        """(block, what) of the first block holding a non-finite state or record, or ``None``."""
        for name, blk in self.blocks.items():
            what = blk.non_finite(self._params[name], self._state[name], self._runtime[name], k)
            if what is not None:
                return name, what
        return None

    def _raise_non_finite_result(self, held: tuple[str, str], m: int) -> None:
        name, what = held
        blk = self.blocks[name]
        first = self.k
        self.k += m
        raise NonFiniteError(
            f"block '{name}' ({blk.kind}): its {what} became non-finite (NaN or Inf) during "
            f"samples {first}..{self.k - 1}, though no scalar output was; the simulation stopped "
            f"at sample {self.k}. Check the block's parameters and inputs, or reset().",
            block=name,
            port=None,
            sample=self.k,
        )

    def _check_name(self, name: str) -> None:
        if name not in self.blocks:
            raise KeyError(f"no block named '{name}' (blocks: {', '.join(self.blocks)})")

    def __repr__(self) -> str:
        return f"Simulation({len(self.order)} blocks, k={self.k})"


def progress_printer(total: int) -> Callable[[int, int], None]:
    """A ``report(done, n)`` that draws a progress bar with the rate on stderr."""
    t0 = time.perf_counter()

    def report(done: int, n: int) -> None:
        frac = done / max(n, 1)
        bar = "#" * int(30 * frac)
        dt = time.perf_counter() - t0
        rate = done / dt if dt > 0 else 0.0
        sys.stderr.write(f"\r[{bar:<30}] {done:>12,}/{n:,} samples  {rate / 1e6:6.2f} M/s")
        sys.stderr.flush()

    return report
