"""Builder of the FREQ_SEPA diagram (the paper's Fig. 2 and Fig. 4) from a :class:`FreqSepSpec`.

Blocks (names in the graph)::

    a, d              ArraySource: accelerometer a = S_D vib, PES without feed-forward d = P vib + n
    bank_a            FIRBank of the region filters H_i on a          -> a_i
    ctrl{i}           FxRLSController W_i                              -> u_Qi
    exc:{act}         Excitation u_E of the actuator
    u:{act}           Sum  u_act = u_E + sum of the actuator's u_Qi
    R:{act}           the true plant R_act (IIR / StateSpace)
    e                 Sum  e = d + sum_act R_act u_act                 (the PES)
    bank_e            FIRBank on e                                     -> e_i
    bank_u:{act}      FIRBank on u_act (rows of the actuator's regions) -> u_i
                      (sequential schedule: both filter only the active region's band)
    ident{i}          SubbandIdentifier (R_hat_i, M_i)
    xref{i}           FilteredReference x_i = R_hat_i a_i
    scheduler         RegionScheduler (Algorithm 1)
    probes            pes, u:{act}, region, theta_q{i}, theta_s{i}

With ``spec.schedule.joint_dwell > 0`` (the optional joint phase) also::

    xcorr{i}          CrossCorrelationIdentifier: FIR model G_i of R from e and the excitation
    fxref{i}          FIRReference x_i = G_i a_i
    joint_a, joint_x, joint_theta_init   Mux of a_i, x_i and the ctrl{i} taps
    joint             JointFxRLSController: drives u:{act} with its u_i (the per-region taps
                      until the scheduler's joint phase, then one FxRLS over all taps)

and ctrl{i} are FxRLSFollower blocks that take the joint controller's taps while they do not
adapt (so that ctrl{i}.theta and the theta_q{i} probes show the taps in use).

Every block of a role can be replaced through ``spec.blocks`` without editing this module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import blocks
from ..graphs import Graph
from ..library import lti
from ..library.filterbank import cosine_modulated_bank
from .spec import FreqSepSpec, SpecError, region_bands


class Names:
    """The names of the FREQ_SEPA graph's blocks and probes, in one place."""

    scheduler = "scheduler"
    joint = "joint"

    @staticmethod
    def identifier(i: int) -> str:
        return f"ident{i}"

    @staticmethod
    def reference(i: int) -> str:
        return f"xref{i}"

    @staticmethod
    def controller(i: int) -> str:
        return f"ctrl{i}"

    @staticmethod
    def probe(signal: str) -> str:
        """Probe of a signal: ``pes``, ``region``, ``u:<actuator>``, ``theta_q<i>``,
        ``theta_s<i>``."""
        return f"probe:{signal}"


@dataclass
class FreqSepGraph:
    """The built graph and what the evaluation needs to read its results."""

    graph: Graph
    spec: FreqSepSpec
    filters: np.ndarray
    edges_hz: list[tuple[float, float]]
    region_actuator: list[int]
    error_delay: int
    names: type[Names] = Names

    def identifier(self, i: int):
        """Region i's identifier block (its ``model_ba(theta)`` gives R_hat_i)."""
        return self.graph.blocks[Names.identifier(i)]


def region_filters(spec: FreqSepSpec) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """The regions' analysis filters (regions x taps) and their band edges in Hz."""
    n_bands, cover, edges = region_bands(spec)
    bank = cosine_modulated_bank(n_bands, spec.bank_taps)
    return np.array([bank[c].sum(axis=0) for c in cover]), edges


def frequency_separation(
    spec: FreqSepSpec,
    a: np.ndarray | None = None,
    d: np.ndarray | None = None,
    *,
    excitation: np.ndarray | None = None,
) -> FreqSepGraph:
    """Build the FREQ_SEPA graph for ``spec`` driven by the signals ``a`` and ``d``.

    ``a`` is the accelerometer signal (S_D vib), ``d`` the PES without feed-forward
    (P vib + n); with ``a = d = None`` the sources ``a`` and ``d`` are empty and the signals are
    streamed: ``sim.run(m, inputs={"a": a_chunk, "d": d_chunk})``. ``excitation``: a unit white
    sequence for the excitation (default: ``numpy.random.default_rng(spec.seed + 7919)``
    drawn run by run, the same numbers as one draw of the whole run).
    """
    if (a is None) != (d is None):
        raise SpecError("signals: give both a and d, or neither (to stream them)")
    if a is not None:
        a = np.asarray(a, dtype=float)
        d = np.asarray(d, dtype=float)
        if a.ndim != 1 or a.shape != d.shape:
            raise SpecError(
                f"signals: a and d must be 1-D of equal length, got {a.shape}, {d.shape}"
            )
    H, edges = region_filters(spec)
    n_reg, L = H.shape
    acts = spec.actuator_names
    ract = spec.region_actuator_index()
    sched = spec.schedule
    delay = (L - 1) // 2 if sched.error == "subband" else 0
    factories = dict(spec.blocks)

    g = Graph(fs=spec.fs, name=spec.name)
    g.add("a", blocks.ArraySource(a))
    g.add("d", blocks.ArraySource(d))  # empty (streamed) when a, d are None
    g.add("bank_a", blocks.FIRBank(H))
    g.connect("a", "bank_a")
    # sequential: only the active region's subband e_i, u_i are used, so the banks on e and u
    # filter that band alone (the scheduler's `region` output selects it)
    one_at_a_time = sched.mode == "sequential"
    g.add("bank_e", blocks.FIRBank(H, select=range(n_reg) if one_at_a_time else None))

    n_q = spec.regions[0].n_q
    if "scheduler" in factories:
        scheduler = factories["scheduler"](spec)
    else:
        scheduler = blocks.RegionScheduler(
            ract,
            [r.excitation for r in spec.regions],
            n_q=n_q,
            n_actuators=len(acts),
            warmup=sched.warmup,
            min_dwell=sched.min_dwell,
            max_dwell=sched.max_dwell,
            check_every=sched.check_every,
            tol=sched.tol,
            identify_during_control=sched.identify_during_control,
            excite_during_control=sched.excite_during_control,
            mode=sched.mode,
            joint_dwell=sched.joint_dwell,
        )
    g.add("scheduler", scheduler)
    joint = sched.joint_dwell > 0
    if joint:
        r0 = spec.regions[0]
        g.add(
            "joint",
            blocks.JointFxRLSController(
                n_reg,
                n_q,
                lam=sched.lambda_joint or r0.lambda_q,
                p0=sched.p0_joint,
                trace_max=r0.trace_max,
            ),
        )

    w = None if excitation is None else np.asarray(excitation, float)
    e_inputs = ["d"]
    # the PES e = d + sum_act R_act u_act, added before the regions: with schedule.error =
    # "fullband" their controllers read it
    g.add("e", blocks.Sum("+" * (1 + len(acts))))
    for c, act in enumerate(acts):
        mine = [i for i in range(n_reg) if ract[i] == c]
        if "excitation" in factories:
            exc = factories["excitation"](spec, act)
        else:
            taps = H if sched.band_limited_excitation else None
            exc = blocks.Excitation(seed=spec.seed + 7919, sequence=w, taps=taps, unit_output=joint)
        g.add(f"exc:{act}", exc)
        g.connect(f"scheduler.level{c}", f"exc:{act}.level")
        g.connect("scheduler.region", f"exc:{act}.band")
        g.add(f"u:{act}", blocks.Sum("+" * (1 + len(mine))))
        g.connect(f"exc:{act}.out", f"u:{act}.in0")
        g.add(f"R:{act}", lti.plant_block(spec.actuators[act], spec.fs))
        g.connect(f"u:{act}", f"R:{act}")
        e_inputs.append(f"R:{act}")
        if mine:
            rows = [mine.index(r) if r in mine else -1 for r in range(n_reg)]
            g.add(f"bank_u:{act}", blocks.FIRBank(H[mine], select=rows if one_at_a_time else None))
            g.connect(f"u:{act}", f"bank_u:{act}.in")
            if one_at_a_time:
                g.connect("scheduler.region", f"bank_u:{act}.select")
        for j, i in enumerate(mine):
            _add_region(g, spec, i, act, j, delay, factories)
            g.connect(f"joint.u{i}" if joint else f"{Names.controller(i)}.u", f"u:{act}.in{j + 1}")
    for j, src in enumerate(e_inputs):
        g.connect(src, f"e.in{j}")
    g.connect("e", "bank_e.in")
    if one_at_a_time:
        g.connect("scheduler.region", "bank_e.select")
    if joint:
        _wire_joint(g, spec, n_q)

    dec = spec.record_every
    probe = Names.probe
    g.add(probe("pes"), blocks.Probe())
    g.connect("e", probe("pes"))
    g.add(probe("region"), blocks.Probe(decimation=dec))
    g.connect("scheduler.region", probe("region"))
    for act in acts:
        g.add(probe(f"u:{act}"), blocks.Probe())
        g.connect(f"u:{act}", probe(f"u:{act}"))
    for i in range(n_reg):
        g.add(probe(f"theta_q{i}"), blocks.Probe(decimation=dec))
        g.connect(f"{Names.controller(i)}.theta", probe(f"theta_q{i}"))
        g.add(probe(f"theta_s{i}"), blocks.Probe(decimation=dec))
        g.connect(f"{Names.identifier(i)}.theta", probe(f"theta_s{i}"))
        g.connect(f"{Names.controller(i)}.theta", f"scheduler.theta{i}")
    return FreqSepGraph(g, spec, H, edges, ract, delay)


def _add_region(g: Graph, spec: FreqSepSpec, i: int, act: str, j: int, delay: int, factories):
    r = spec.regions[i]
    if "identifier" in factories:
        ident = factories["identifier"](r, i, spec)
    else:
        ident = blocks.SubbandIdentifier(
            r.n_a, r.n_b, r.n_m, lam=r.lambda_s, p0=r.p0_s, trace_max=r.trace_max
        )
    if "reference" in factories:
        xref = factories["reference"](r, i, spec)
    else:
        xref = blocks.FilteredReference(r.n_a, r.n_b, r.n_m)
    if "controller" in factories:
        ctrl = factories["controller"](r, i, spec)
    else:
        kind = blocks.FxRLSFollower if spec.schedule.joint_dwell > 0 else blocks.FxRLSController
        ctrl = kind(r.n_q, lam=r.lambda_q, p0=r.p0_q, trace_max=r.trace_max, delay=delay)
    idn, xrn, ctn = Names.identifier(i), Names.reference(i), Names.controller(i)
    g.add(f"{idn}", ident)
    g.add(f"{xrn}", xref)
    g.add(f"{ctn}", ctrl)
    g.connect(f"bank_e.out{i}", f"{idn}.e")
    g.connect(f"bank_u:{act}.out{j}", f"{idn}.u")
    g.connect(f"bank_a.out{i}", f"{idn}.a")
    g.connect(f"scheduler.identify{i}", f"{idn}.enable")
    g.connect(f"bank_a.out{i}", f"{xrn}.a")
    g.connect(f"{idn}.theta", f"{xrn}.theta")
    g.connect(f"bank_a.out{i}", f"{ctn}.a")
    g.connect(f"{xrn}", f"{ctn}.x")
    err = f"bank_e.out{i}" if spec.schedule.error == "subband" else "e"
    g.connect(err, f"{ctn}.e")
    g.connect(f"scheduler.adapt{i}", f"{ctn}.enable")


def _wire_joint(g: Graph, spec: FreqSepSpec, n_q: int) -> None:
    """The joint phase: per region a cross-correlation model G_i of R and the filtered
    reference x_i = G_i a_i; the joint controller's inputs (Mux of a_i, x_i and the ctrl{i}
    taps), and the ctrl{i} followers' taps."""
    n_reg = len(spec.regions)
    acts = spec.actuator_names
    taps = spec.schedule.reference_taps
    multi = n_reg > 1
    if multi:
        g.add("joint_a", blocks.Mux([1] * n_reg))
        g.add("joint_x", blocks.Mux([1] * n_reg))
        g.add("joint_theta_init", blocks.Mux([n_q] * n_reg))
        g.connect("joint_a", "joint.a")
        g.connect("joint_x", "joint.x")
        g.connect("joint_theta_init", "joint.theta_init")
    g.connect("e", "joint.e")
    g.connect("scheduler.joint", "joint.enable")
    for i, (r, c) in enumerate(zip(spec.regions, spec.region_actuator_index(), strict=True)):
        exc = f"exc:{acts[c]}"
        if g.blocks[exc].output("w") is None:
            raise SpecError(
                "blocks.excitation: the joint phase (schedule.joint_dwell > 0) needs an "
                f"excitation block with a 'w' output (its unit sequence); '{exc}' has none"
            )
        g.add(f"xcorr{i}", blocks.CrossCorrelationIdentifier(taps, r.excitation))
        g.add(f"fxref{i}", blocks.FIRReference(taps))
        g.connect("e", f"xcorr{i}.e")
        g.connect(f"{exc}.w", f"xcorr{i}.w")
        g.connect(f"scheduler.identify{i}", f"xcorr{i}.enable")
        g.connect(f"bank_a.out{i}", f"fxref{i}.a")
        g.connect(f"xcorr{i}.g", f"fxref{i}.g")
        g.connect("scheduler.joint", f"fxref{i}.enable")
        g.connect(f"bank_a.out{i}", f"joint_a.in{i}" if multi else "joint.a")
        g.connect(f"fxref{i}", f"joint_x.in{i}" if multi else "joint.x")
        g.connect(
            f"{Names.controller(i)}.theta",
            f"joint_theta_init.in{i}" if multi else "joint.theta_init",
        )
        if g.blocks[f"{Names.controller(i)}"].input("theta_joint") is not None:
            g.connect(f"joint.theta{i}", f"{Names.controller(i)}.theta_joint")
