"""Graph: a block diagram that validates and compiles itself.

A connection endpoint is ``"name"`` for a block's only port or ``"name.port"``. A :class:`Graph`
can itself be added to another graph as a block (a subgraph): declare its boundary with
:meth:`Graph.expose_input` / :meth:`Graph.expose_output`; it is flattened at compile time, its
blocks named ``"outer/inner"``.
"""

from __future__ import annotations

from .diagram import Diagram
from .simulation import Simulation
from .validation import Plan, validate


class Graph(Diagram):
    """A block diagram at one sample rate ``fs`` (Hz)."""

    def validate(self) -> Plan:
        """Check the graph; return the flat, ordered description the compiler uses."""
        return validate(self)

    def compile(
        self,
        *,
        debug: bool = False,
        cache: bool = True,
        chunk: int = 262_144,
        inline: bool | None = None,
    ) -> Simulation:
        """Validate and compile into a :class:`~freqsep.graphs.simulation.Simulation`.

        ``debug=True`` runs the same kernels as plain Python (no JIT); ``cache`` keeps the
        generated kernel on disk, keyed by the graph's structure; ``inline=False`` calls the
        kernels instead of inlining them: a much quicker first compile, a slower loop, the
        same results (:func:`~freqsep.graphs.compiler.compile_plan`).
        """
        return Simulation(self, debug=debug, cache=cache, chunk=chunk, inline=inline)

    def compiled_in_cache(self, inline: bool) -> bool:
        """True when this graph's loop (kernels inlined or called) is compiled in the per-user
        cache already (:func:`~freqsep.graphs.compiler.compiled_in_cache`)."""
        from .compiler import compiled_in_cache

        return compiled_in_cache(validate(self), inline)

    def structure_key(self, inline: bool | None = None) -> str:
        """Digest of the compiled loop this graph needs: graphs with equal keys compile once
        (:func:`~freqsep.graphs.compiler.structure_key`)."""
        from .compiler import structure_key

        return structure_key(validate(self), inline)
