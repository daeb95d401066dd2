"""Full-band adaptive feed-forward baselines: the graphs FREQ_SEPA is compared against.

One FIR ``W_act`` of ``n_taps`` taps per actuator on the accelerometer ``a``, all actuators
adapted jointly on the full-band PES (sign convention of the whole project)::

    u_act = W_act a (+ v_act),     e = d + sum_act R_act u_act

:func:`fullband_graph` builds it for ``algorithm``:

* ``"fxrls_oracle"``: :class:`~freqsep.blocks.FullbandFxRLS` with the filtered references
  through the TRUE paths, ``x_act = R_act a``; no excitation. Its PES tends to the causal
  full-band bound :func:`~freqsep.library.evaluation.fullband_fir_optimum`.
* ``"fxrls"``: Eriksson's online modelling: a white excitation ``v_act`` (std
  ``excitation``) added to each actuator's command, an FIR model ``g_act`` of ``R_act`` by
  :class:`~freqsep.blocks.OnlineSecondaryPath` (NLMS on ``v_act`` and the PES), the filtered
  references ``x_act = g_act * a`` (:class:`~freqsep.blocks.FIRReference`) and the same FxRLS.
* ``"fxlms"``: the online modelling of ``"fxrls"`` with :class:`~freqsep.blocks.FullbandFxNLMS`.

Blocks (names in the graph)::

    a, d            ArraySource: accelerometer a, PES without feed-forward d
    ctrl            FullbandFxRLS / FullbandFxNLMS       -> u0 .. u{n_act-1}
    enable          ArraySource: 1.0 from sample ``start`` on (the controller adapts), else 0
    x:{act}         the filtered reference: plant_block(R_act) on a (oracle) or FIRReference
    v:{act}         WhiteNoise excitation of std ``excitation`` (online modelling only)
    u:{act}         Sum u_act = ctrl.u{c} + v_act         (online modelling only)
    R:{act}         the true path R_act (freqsep.library.lti.plant_block)
    e               Sum e = d + sum_act R_act u_act       (the PES)
    model:{act}     OnlineSecondaryPath g_act             (online modelling only)
    vhat:{act}, e_ctrl   with ``clean_error``: g_act * v_act and e_ctrl = e - sum_act vhat_act,
                    the controller's error without the excitation's estimated share
    probe:pes, probe:u:{act}, probe:g:{act} (decimated by ``record_every``)

The controller adapts on ``e`` (or ``e_ctrl``); the models adapt from sample 0, the controller
from ``start``, so that it does not adapt through a model still far from R (a poor early model
can drive the loop unstable).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np

from .. import blocks
from ..graphs import Graph
from ..library import lti

ALGORITHMS = ("fxrls_oracle", "fxrls", "fxlms")
"""The algorithms :func:`fullband_graph` builds."""

PES = "probe:pes"
"""The probe of the PES ``e`` in every baseline graph."""


class FullbandGraph(NamedTuple):
    """A built baseline: the graph, the PES probe's name, and every probe by signal
    (``"pes"``, ``"u:<act>"``, ``"g:<act>"``)."""

    graph: Graph
    pes: str
    probes: dict[str, str]


def _per_actuator(value: Any, names: list[str], what: str) -> dict[str, float]:
    if isinstance(value, Mapping):
        missing = set(names) - set(value)
        if missing:
            raise ValueError(f"fullband_graph: {what} has no value for {sorted(missing)}")
        return {n: float(value[n]) for n in names}
    return {n: float(value) for n in names}


def fullband_graph(
    acts: Mapping[str, Any] | Sequence[Any],
    a: np.ndarray,
    d: np.ndarray,
    *,
    algorithm: str,
    n_taps: int = 64,
    fs: float = 41_760.0,
    lam: float = 1.0,
    p0: float | None = None,
    trace_max: float | None = 1e6,
    mu: float = 0.01,
    delta: float = 1e-12,
    model_taps: int = 64,
    model_mu: float | Mapping[str, float] = 1e-3,
    model_delay: int = 1,
    excitation: float | Mapping[str, float] = 1.0,
    modified: bool | None = None,
    clean_error: bool = True,
    start: int | None = None,
    seed: int = 0,
    record_every: int = 100,
) -> FullbandGraph:
    """The full-band baseline ``algorithm`` (one of :data:`ALGORITHMS`) on the signals ``a``,
    ``d`` (1-D, equal length: the graph runs ``len(a)`` samples).

    ``acts``: the actuators' paths R_act (actuator command -> PES; anything
    :func:`~freqsep.library.lti.plant_block` takes), by name, or a sequence (named ``act0``,
    ``act1``, ...). Controller: ``n_taps`` per actuator; RLS ``lam``, ``p0``, ``trace_max``
    (FxRLS) or NLMS ``mu``, ``delta`` (FxLMS).

    ``modified`` (default: True for the oracle, False with online modelling) selects the
    modified filtered-x update: the controller also gets ``y_act = R_hat_act u_act`` (the true
    R's output for the oracle, ``g_act * u_act`` online) and adapts on the error its current
    taps would give, ``e - sum y_act + theta^T phi``, an exact linear regression when
    ``R_hat = R``: it takes a large ``p0`` without the start-up blow-up of the plain update,
    and a large ``p0`` is what reaches the bound on the paper's ill-conditioned references
    (the prior ``theta^T theta / p0`` costs 0.3-0.6 dB at p0 = 1-10). With a model error the
    modified update itself diverged on the paper's models, hence plain online.
    ``p0`` defaults to 1e3 (oracle) and 1.0 (online).

    Online modelling (``"fxrls"``, ``"fxlms"``): ``model_taps`` FIR taps of which the first
    ``model_delay`` are fixed at 0, NLMS step ``model_mu``, excitation std ``excitation``
    (both scalars or per actuator), white noise seeded ``seed + 1 + c`` for actuator c;
    ``clean_error`` (plain update only) feeds the controller ``e - sum g_act * v_act``.
    The model's tap noise is about ``model_mu / 2 var(e) / excitation^2`` in total, so the
    weak paths of the paper need ``excitation ~ 1`` and ``model_mu ~ 1e-3`` (10-20 % model
    error after 1e5 samples). ``start``: the first sample the controller adapts (default 0
    for the oracle, ``2 model_taps / min(model_mu)`` with online modelling).

    Returns a :class:`FullbandGraph` (the graph, the PES probe's name, all probe names).
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(
            f"fullband_graph: algorithm must be one of {ALGORITHMS}, got {algorithm!r}"
        )
    a = np.asarray(a, dtype=np.float64)
    d = np.asarray(d, dtype=np.float64)
    if a.ndim != 1 or a.shape != d.shape:
        raise ValueError(
            f"fullband_graph: a and d must be 1-D of equal length, got {a.shape}, {d.shape}"
        )
    if isinstance(acts, Mapping):
        paths = dict(acts)
    else:
        paths = {f"act{c}": m for c, m in enumerate(acts)}
    names = list(paths)
    if not names:
        raise ValueError("fullband_graph: give at least one actuator path")
    online = algorithm != "fxrls_oracle"
    mus = _per_actuator(model_mu, names, "model_mu")
    levels = _per_actuator(excitation, names, "excitation")
    if modified is None:
        modified = not online
    if p0 is None:
        p0 = 1.0 if online else 1e3
    if start is None:
        start = int(np.ceil(2 * model_taps / min(mus.values()))) if online else 0
    n = a.size

    g = Graph(fs=fs, name=f"fullband_{algorithm}")
    g.add("a", blocks.ArraySource(a))
    g.add("d", blocks.ArraySource(d))
    on = np.zeros(n)
    on[min(max(int(start), 0), n) :] = 1.0
    g.add("enable", blocks.ArraySource(on))
    if algorithm == "fxlms":
        ctrl = blocks.FullbandFxNLMS(n_taps, len(names), mu=mu, delta=delta, modified=modified)
    else:
        ctrl = blocks.FullbandFxRLS(
            n_taps, len(names), lam=lam, p0=p0, trace_max=trace_max, modified=modified
        )
    g.add("ctrl", ctrl)
    g.connect("a", "ctrl.a")
    g.connect("enable", "ctrl.enable")
    g.add("e", blocks.Sum("+" * (1 + len(names))))
    g.connect("d", "e.in0")
    probes = {"pes": PES}

    def through_model(name: str, act: str, src: str, dst: str) -> None:
        """``name = G_hat_act src``: ``src`` through actuator ``act``'s online FIR model."""
        g.add(name, blocks.FIRReference(model_taps))
        g.connect(src, f"{name}.a")
        g.connect(f"model:{act}.g", f"{name}.g")
        g.connect("one", f"{name}.enable")
        g.connect(name, dst)

    if online:
        g.add("one", blocks.Constant(1.0))
        clean_error = clean_error and not modified  # the modified update removes v itself
        if clean_error:
            g.add("e_ctrl", blocks.Sum("+" + "-" * len(names)))
            g.connect("e", "e_ctrl.in0")
    for c, act in enumerate(names):
        g.add(f"R:{act}", lti.plant_block(paths[act], fs))
        g.connect(f"R:{act}", f"e.in{c + 1}")
        if not online:
            g.add(f"x:{act}", lti.plant_block(paths[act], fs))
            g.connect("a", f"x:{act}")
            g.connect(f"ctrl.u{c}", f"R:{act}")
            g.connect(f"x:{act}", f"ctrl.x{c}")
            if modified:
                g.connect(f"R:{act}", f"ctrl.y{c}")
            continue
        g.add(f"v:{act}", blocks.WhiteNoise(levels[act], seed=seed + 1 + c))
        g.add(f"u:{act}", blocks.Sum("++"))
        g.connect(f"ctrl.u{c}", f"u:{act}.in0")
        g.connect(f"v:{act}", f"u:{act}.in1")
        g.connect(f"u:{act}", f"R:{act}")
        g.add(
            f"model:{act}",
            blocks.OnlineSecondaryPath(model_taps, mus[act], delay=model_delay),
        )
        g.connect(f"v:{act}", f"model:{act}.v")
        g.connect("e", f"model:{act}.e")
        g.connect("one", f"model:{act}.enable")
        through_model(f"x:{act}", act, "a", f"ctrl.x{c}")
        if modified:
            through_model(f"yhat:{act}", act, f"u:{act}", f"ctrl.y{c}")
        if clean_error:
            through_model(f"vhat:{act}", act, f"v:{act}", f"e_ctrl.in{c + 1}")
        probes[f"g:{act}"] = f"probe:g:{act}"
        g.add(probes[f"g:{act}"], blocks.Probe(decimation=record_every))
        g.connect(f"model:{act}.g", probes[f"g:{act}"])
    g.connect("e_ctrl" if online and clean_error else "e", "ctrl.e")
    g.add(PES, blocks.Probe())
    g.connect("e", PES)
    for c, act in enumerate(names):
        probes[f"u:{act}"] = f"probe:u:{act}"
        g.add(probes[f"u:{act}"], blocks.Probe())
        g.connect(f"u:{act}" if online else f"ctrl.u{c}", probes[f"u:{act}"])
    return FullbandGraph(g, PES, probes)
