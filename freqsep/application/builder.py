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
                      (sequential schedule without supervisors: both filter only the
                      active region's band; tracking, or supervised: bank_u only; with
                      controllers that read a model input y, such as the delayless parts,
                      bank_u also outputs every band at every sample, band{j}, for yref{i})
    ident{i}          SubbandIdentifier (R_hat_i, M_i)
    xref{i}           FilteredReference x_i = R_hat_i a_i (the joint tracking: held, x_i = 0,
                      through the joint phase, whose band-watching followers read no x_i)
    scheduler         RegionScheduler (Algorithm 1; or the tracking schedule)
    level:{act}       AutoExcitation: the actuator's level from the measured PES (regions with
                      excitation = "auto"), fed by e_bands (Mux of every e_i)
    probes            pes, u:{act}, region, theta_q{i}, theta_s{i}

With ``spec.schedule.joint_dwell > 0`` (the optional joint phase), or the joint tracking
(``mode = "tracking"``, ``tracking = "joint"``: the joint phase to the end of the run) also::

    xcorr:{act}       CrossCorrelationIdentifier: FIR model G of the actuator's R from e and
                      the white excitation, pooled over its regions' identification phases
                      (xcorr{i}, one per region, with a band-limited excitation); G_i below is
                      region i's
    fxref{i}          FIRReference x_i = G_i a_i (held at zero while check{i} finds G_i not
                      significant in the region's band)
    joint_a, joint_x, joint_theta_init   Mux of a_i, x_i and the ctrl{i} taps
    joint             JointFxRLSController: drives u:{act} with its u_i (the per-region taps
                      until the scheduler's joint phase, then one FxRLS over all taps)

With ``spec.schedule.poor_model_error > 0`` (the default), per region whose actuator's excitation
is white::

    xcorr:{act}       CrossCorrelationIdentifier G_i (shared with the joint phase)
    check{i}          IdentificationCheck: R_hat_i against G_i in the region's band; its
                      ``enable`` (the scheduler's adapt{i}, or 0 while the model is poor)
                      drives ctrl{i}.enable

and ctrl{i} are FxRLSFollower blocks that take the joint controller's taps while they do not
adapt (so that ctrl{i}.theta and the theta_q{i} probes show the taps in use).

Every block of a role can be replaced through ``spec.blocks`` without editing this module; the
variants freqsep ships are named in :data:`VARIANTS` (``[regions.blocks]`` in TOML, see
:func:`variant`), and :func:`excitation_by_actuator` gives each actuator its own excitation
(``[excitation.<actuator>]``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import blocks
from ..blocks.supervision import DEFAULT_SPILL_MARGIN_DB
from ..graphs import Graph
from ..library import lti
from ..library.filterbank import cosine_modulated_bank
from .spec import AUTO, FreqSepSpec, SpecError, region_bands

AUTO_START = 1e-6
"""An automatic excitation level starts at this share of its actuator's ``max_command`` (1.0
actuator unit with the generic limit) and grows by up to 4x per adjustment until its response
shows in the PES."""

MAX_TRACE_POINTS = 20_000
"""The decimated probes (coefficients, region) keep at most this many points: a run longer
than ``record_every * MAX_TRACE_POINTS`` samples records more coarsely, so that memory stays
flat however long the run."""


def record_decimation(spec: FreqSepSpec) -> int:
    """Decimation of the coefficient and region probes: ``record_every``, coarser for long runs
    (:data:`MAX_TRACE_POINTS`)."""
    return max(int(spec.record_every), -(-int(spec.samples) // MAX_TRACE_POINTS))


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
    def check(i: int) -> str:
        return f"check{i}"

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

    @property
    def record_every(self) -> int:
        """Samples between two points of the decimated probes (:func:`record_decimation`)."""
        return record_decimation(self.spec)

    def identifier(self, i: int):
        """Region i's identifier block (its ``model_ba(theta)`` gives R_hat_i)."""
        return self.graph.blocks[Names.identifier(i)]

    def region_of(self, block: str) -> int | None:
        """The region whose blocks include ``block`` (``ident2``, ``probe:theta_q2``), or None."""
        for i in range(len(self.spec.regions)):
            own = {Names.identifier(i), Names.reference(i), Names.controller(i), f"yref{i}"}
            if block in own or block.endswith(f"q{i}") or block.endswith(f"s{i}"):
                return i
        return None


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
    # ... and the supervisors read every region's e_i; in tracking mode only the identified
    # region's u_i is used
    one_at_a_time = sched.mode in ("sequential", "tracking")
    e_one = sched.mode == "sequential" and not sched.supervised and not spec.auto_excitation
    g.add("bank_e", blocks.FIRBank(H, select=range(n_reg) if e_one else None))
    if (spec.auto_excitation or sched.supervised) and n_reg > 1:
        # every region's e_i, for the automatic excitation and the supervisors' band watch
        g.add("e_bands", blocks.Mux([1] * n_reg))
        for i in range(n_reg):
            g.connect(f"bank_e.out{i}", f"e_bands.in{i}")

    n_q = spec.regions[0].n_q
    if "scheduler" in factories:
        scheduler = factories["scheduler"](spec)
    else:
        scheduler = blocks.RegionScheduler(
            ract,
            [1.0 if r.excitation == AUTO else r.excitation for r in spec.regions],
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
            joint_dwell=sched.joint_samples(spec.samples),
            listen=sched.listen,
        )
    g.add("scheduler", scheduler)
    joint = sched.joint_samples(spec.samples) > 0
    checked = model_checked(spec)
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
                watched=sched.joint_tracking and sched.supervised,
                prior=sched.joint_prior,
                every=sched.joint_step_every(),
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
            unit = joint or (checked and taps is None)
            exc = blocks.Excitation(seed=spec.seed + 7919, sequence=w, taps=taps, unit_output=unit)
        g.add(f"exc:{act}", exc)
        if spec.auto_excitation:
            g.add(f"level:{act}", _auto_level(spec, act, c))
            g.connect(f"scheduler.level{c}", f"level:{act}.gate")
            g.connect("scheduler.region", f"level:{act}.region")
            g.connect("e_bands" if n_reg > 1 else "bank_e.out0", f"level:{act}.e")
            g.connect(f"level:{act}", f"exc:{act}.level")
        else:
            g.connect(f"scheduler.level{c}", f"exc:{act}.level")
        g.connect("scheduler.region", f"exc:{act}.band")
        g.add(f"u:{act}", blocks.Sum("+" * (1 + len(mine))))
        g.connect(f"exc:{act}.out", f"u:{act}.in0")
        g.add(f"R:{act}", lti.plant_block(spec.actuators[act], spec.fs))
        g.connect(f"u:{act}", f"R:{act}")
        e_inputs.append(f"R:{act}")
        ctrls = {i: _controller(factories, spec.regions[i], i, spec) for i in mine}
        if mine:
            rows = [mine.index(r) if r in mine else -1 for r in range(n_reg)]
            # controllers with a model input y read every band of u_act (one bank for both)
            every = one_at_a_time and any(c.input("y") is not None for c in ctrls.values())
            g.add(
                f"bank_u:{act}",
                blocks.FIRBank(H[mine], select=rows if one_at_a_time else None, every_band=every),
            )
            g.connect(f"u:{act}", f"bank_u:{act}.in")
            if one_at_a_time:
                g.connect("scheduler.region", f"bank_u:{act}.select")
        for j, i in enumerate(mine):
            check = checked and _white_with_unit_sequence(g.blocks[f"exc:{act}"])
            _add_region(g, spec, i, act, j, delay, factories, ctrls[i], edges[i] if check else None)
            g.connect(f"joint.u{i}" if joint else f"{Names.controller(i)}.u", f"u:{act}.in{j + 1}")
        _wire_actuator_taps(g, act, mine)
    _wire_plant_watch(g, spec)
    for j, src in enumerate(e_inputs):
        g.connect(src, f"e.in{j}")
    g.connect("e", "bank_e.in")
    if e_one:
        g.connect("scheduler.region", "bank_e.select")

    if joint:
        _wire_joint(g, spec, n_q)
    if checked:
        _wire_model_checks(g, spec)

    dec = record_decimation(spec)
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


def _add_region(
    g: Graph,
    spec: FreqSepSpec,
    i: int,
    act: str,
    j: int,
    delay: int,
    factories,
    ctrl,
    check_band: tuple[float, float] | None = None,
):
    r = spec.regions[i]
    if "identifier" in factories:
        ident = factories["identifier"](r, i, spec)
    else:
        ident = _rls_identifier(r, i, spec)
    # the joint tracking: from its start to the end of the run the joint controller drives the
    # plant through its own references, and a band-watching follower reads no x_i
    hold = spec.schedule.joint_tracking and ctrl.input("joint") is not None
    xref = _reference(factories, r, i, spec, hold=hold)
    if r.theta0_q is not None:
        _initial_taps(ctrl, r, i)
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
    if xref.input("hold") is not None:
        g.connect("scheduler.joint", f"{xrn}.hold")
    # a delayless controller's W^(i) filters the full-band a (no bank in the signal path)
    full = getattr(ctrl, "input_band", "subband") == "fullband"
    g.connect("a" if full else f"bank_a.out{i}", f"{ctn}.a")
    g.connect(f"{xrn}", f"{ctn}.x")
    err = f"bank_e.out{i}" if spec.schedule.error == "subband" else "e"
    g.connect(err, f"{ctn}.e")
    if check_band is None:
        g.connect(f"scheduler.adapt{i}", f"{ctn}.enable")
    else:
        width = ident.output("theta").width
        g.add(
            Names.check(i),
            blocks.IdentificationCheck(
                r.n_a,
                r.n_b,
                width,
                spec.schedule.reference_taps,
                check_band,
                fs=spec.fs,
                threshold=spec.schedule.poor_model_error,
            ),
        )
        g.connect(f"scheduler.adapt{i}", f"{Names.check(i)}.adapt")
        g.connect(f"{idn}.theta", f"{Names.check(i)}.theta")
        g.connect(f"scheduler.identify{i}", f"{Names.check(i)}.identify")
        g.connect(f"{Names.check(i)}.enable", f"{ctn}.enable")
    if ctrl.input("excited") is not None:
        g.connect("scheduler.excited", f"{ctn}.excited")
    if ctrl.input("bands") is not None:
        g.connect("e_bands", f"{ctn}.bands")
    if ctrl.input("region") is not None:
        g.connect("scheduler.region", f"{ctn}.region")
    if ctrl.input("y") is not None:
        # the model's estimate of the actuator's contribution to e_i: R_hat_i H_i u_act, on
        # bank_u's band j at every sample
        bank = g.blocks[f"bank_u:{act}"]
        band = "band" if bank.output(f"band{j}") is not None else "out"
        g.add(f"yref{i}", _reference(factories, r, i, spec))
        g.connect(f"bank_u:{act}.{band}{j}", f"yref{i}.a")
        g.connect(f"{idn}.theta", f"yref{i}.theta")
        g.connect(f"yref{i}", f"{ctn}.y")


def _wire_plant_watch(g: Graph, spec: FreqSepSpec) -> None:
    """``plant_watch``: every region's control judged together (:class:`~freqsep.blocks.
    PlantWatch`), for the controllers that take its ``command`` (and the joint controller of
    the joint tracking)."""
    ctrls = [Names.controller(i) for i in range(len(spec.regions))] + ["joint"]
    ctrls = [c for c in ctrls if c in g.blocks and g.blocks[c].input("command") is not None]
    if not ctrls:
        return
    s = spec.schedule
    g.add(
        "plant_watch",
        # a reset zeroes every region: it needs a clear excess (1 dB), beyond the 0.3-0.5 dB
        # by which a narrow peak's power varies from window to window
        blocks.PlantWatch(
            len(spec.regions),
            window=s.supervisor_window,
            margin_db=max(s.supervisor_margin_db, DEFAULT_SPILL_MARGIN_DB),
            listen=s.listen,
            joint="joint" in ctrls,
        ),
    )
    bands = "e_bands" if len(spec.regions) > 1 else "bank_e.out0"
    if "joint" in ctrls:
        g.connect("scheduler.joint", "plant_watch.joint")
        g.connect(bands, "joint.bands")
    g.connect(bands, "plant_watch.bands")
    g.connect("scheduler.excited", "plant_watch.excited")
    for c in ctrls:
        g.connect("plant_watch", f"{c}.command")


def _wire_actuator_taps(g: Graph, act: str, mine: list[int]) -> None:
    """``w:{act}``: the sum of the actuator's controllers' taps, for controllers that read it
    (a ``w`` input: the parts of a delayless full-band filter)."""
    ctrls = [g.blocks[Names.controller(i)] for i in mine]
    if not mine or all(c.input("w") is None for c in ctrls):
        return
    width = ctrls[0].output("theta").width
    # taps that change at a few samples only are summed again only then, when every
    # controller counts its changes (a revision output); else at every sample
    revised = width > 1 and all(c.output("revision") is not None for c in ctrls)
    g.add(f"w:{act}", blocks.Sum("+" * len(mine), width=width, revised=revised))
    if revised:
        g.add(f"w:{act}:revision", blocks.Sum("+" * len(mine)))
        g.connect(f"w:{act}:revision", f"w:{act}.revision")
    for j, i in enumerate(mine):
        g.connect(f"{Names.controller(i)}.theta", f"w:{act}.in{j}")
        if revised:
            g.connect(f"{Names.controller(i)}.revision", f"w:{act}:revision.in{j}")
        if ctrls[j].input("w") is not None:
            g.connect(f"w:{act}", f"{Names.controller(i)}.w")


def _reference(factories, r, i: int, spec: FreqSepSpec, hold: bool = False):
    """Region i's filtered reference: the user's block, else a FilteredReference (``hold``: with
    the input that holds it while nothing reads it)."""
    if "reference" in factories:
        return factories["reference"](r, i, spec)
    return blocks.FilteredReference(r.n_a, r.n_b, r.n_m, hold=hold)


def _auto_level(spec: FreqSepSpec, act: str, c: int) -> blocks.AutoExcitation:
    """The automatic excitation level of actuator ``act`` (its regions with ``"auto"``)."""
    s = spec.schedule
    limit = spec.command_limit(act)
    ract = spec.region_actuator_index()
    return blocks.AutoExcitation(
        [ract[i] == c and r.excitation == AUTO for i, r in enumerate(spec.regions)],
        AUTO_START * limit,
        ratio_db=s.excitation_ratio_db,
        listen=s.listen,
        settle=s.excitation_settle or max(s.warmup // 2, s.excitation_every),
        every=s.excitation_every,
        limit=limit,
    )


def model_checked(spec: FreqSepSpec) -> bool:
    """Whether the regions' identified models are checked (:class:`~freqsep.blocks.
    IdentificationCheck`, ``schedule.poor_model_error > 0``): each region whose actuator's
    excitation is white and gives its unit sequence ``w`` (:func:`_white_with_unit_sequence`:
    the cross-correlation model G_i needs it; a band-limited excitation, or a user's block
    without ``w``, leaves its regions unchecked)."""
    return spec.schedule.poor_model_error > 0


def _cross_correlation(g: Graph, spec: FreqSepSpec, i: int) -> str:
    """The cross-correlation model G of region i's actuator's R, added once.

    With a white excitation every region of an actuator identifies the same full-band R, so one
    model per actuator (``xcorr:{act}``) pools the sums of all their identification phases
    (enabled while any of them identifies; the excitation's level read at every sample, as it
    changes from region to region): a region whose own excitation is weak (little vibration in
    its band, an automatic level) gets the model its actuator's other regions made
    significant. With a band-limited excitation G is R times the region's filter, one model
    per region (``xcorr{i}``)."""
    ract = spec.region_actuator_index()
    act = spec.actuator_names[ract[i]]
    exc = f"exc:{act}"
    if g.blocks[exc].output("w") is None:
        raise SpecError(
            "blocks.excitation: the joint phase (schedule.joint_dwell > 0) needs an "
            f"excitation block with a 'w' output (its unit sequence); '{exc}' has none"
        )
    pooled = _white_with_unit_sequence(g.blocks[exc])
    name = f"xcorr:{act}" if pooled else f"xcorr{i}"
    if name in g.blocks:
        return name
    r = spec.regions[i]
    taps = spec.schedule.reference_taps
    auto = pooled or r.excitation == AUTO
    g.add(name, blocks.CrossCorrelationIdentifier(taps, None if auto else r.excitation))
    g.connect("e", f"{name}.e")
    g.connect(f"{exc}.w", f"{name}.w")
    if auto:
        g.connect(f"{exc}.out", f"{name}.x")
    mine = [j for j in range(len(spec.regions)) if ract[j] == ract[i]] if pooled else [i]
    if len(mine) == 1:
        g.connect(f"scheduler.identify{i}", f"{name}.enable")
    else:
        g.add(f"{name}:identify", blocks.Sum("+" * len(mine)))
        for k, j in enumerate(mine):
            g.connect(f"scheduler.identify{j}", f"{name}:identify.in{k}")
        g.connect(f"{name}:identify", f"{name}.enable")
    return name


def _white_with_unit_sequence(exc) -> bool:
    """Whether an actuator's excitation block is white and gives its unit sequence (``w``), as
    the cross-correlation model of an identification check needs."""
    taps = exc.params.get("taps")
    return exc.output("w") is not None and (taps is None or taps.shape == (1, 1))


def _wire_model_checks(g: Graph, spec: FreqSepSpec) -> None:
    """Each region's check{i} (where its actuator's excitation allows one) reads G_i
    (``xcorr{i}``)."""
    for i in range(len(spec.regions)):
        if Names.check(i) in g.blocks:
            xcorr = _cross_correlation(g, spec, i)
            g.connect(f"{xcorr}.g", f"{Names.check(i)}.g")
            g.connect(f"{xcorr}.noise", f"{Names.check(i)}.noise")


def _wire_joint(g: Graph, spec: FreqSepSpec, n_q: int) -> None:
    """The joint phase: per region a cross-correlation model G_i of R and the filtered
    reference x_i = G_i a_i; the joint controller's inputs (Mux of a_i, x_i and the ctrl{i}
    taps), and the ctrl{i} followers' taps."""
    n_reg = len(spec.regions)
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
    for i in range(n_reg):
        xcorr = _cross_correlation(g, spec, i)
        # a region whose G_i its check finds not significant is left out of the joint phase
        checked = Names.check(i) in g.blocks
        g.add(
            f"fxref{i}",
            blocks.FIRReference(
                taps, every=spec.schedule.joint_step_every(), span=n_q, gated=checked
            ),
        )
        g.connect(f"bank_a.out{i}", f"fxref{i}.a")
        g.connect(f"{xcorr}.g", f"fxref{i}.g")
        g.connect("scheduler.joint", f"fxref{i}.enable")
        if checked:
            g.connect(f"{Names.check(i)}.significant", f"fxref{i}.use")
        g.connect(f"bank_a.out{i}", f"joint_a.in{i}" if multi else "joint.a")
        g.connect(f"fxref{i}", f"joint_x.in{i}" if multi else "joint.x")
        g.connect(
            f"{Names.controller(i)}.theta",
            f"joint_theta_init.in{i}" if multi else "joint.theta_init",
        )
        if g.blocks[f"{Names.controller(i)}"].input("theta_joint") is not None:
            g.connect(f"joint.theta{i}", f"{Names.controller(i)}.theta_joint")
        if g.blocks[f"{Names.controller(i)}"].input("joint") is not None:
            g.connect("scheduler.joint", f"{Names.controller(i)}.joint")


# ------------------------------------------------------------------ variants by name


def error_delay(spec: FreqSepSpec) -> int:
    """The delay ``D`` of a controller's filtered reference: the bank's delay ``(L-1)//2`` with
    the subband error (``schedule.error = "subband"``), 0 with the full-band PES."""
    return (spec.bank_taps - 1) // 2 if spec.schedule.error == "subband" else 0


def split_identifier(r, **extra) -> blocks.SplitRLSIdentifier:
    """The region's identifier with [A, B] (``lambda_s``, ``p0_s``) and M (``lambda_m``,
    ``p0_m``; default the same) adapted apart; ``trace_max`` bounds both parts."""
    return blocks.SplitRLSIdentifier(
        r.n_a,
        r.n_b,
        r.n_m,
        lam_ab=r.lambda_s,
        lam_m=r.lambda_s if r.lambda_m is None else r.lambda_m,
        p0_ab=r.p0_s,
        p0_m=r.p0_s if r.p0_m is None else r.p0_m,
        trace_max_ab=r.trace_max,
        trace_max_m=r.trace_max,
        **extra,
    )


def _initial_taps(ctrl, r, i: int) -> None:
    theta = ctrl.state.get("theta")
    if theta is None or theta.shape != (r.n_q,):
        raise SpecError(
            f"regions[{i}].theta0_q: the controller block {ctrl.kind} has no theta of "
            f"{r.n_q} taps to start from"
        )
    ctrl.state["theta"] = np.array(r.theta0_q, dtype=np.float64)


def _rls_identifier(r, i, spec, **kw):
    if r.lambda_m is not None or r.p0_m is not None:
        return split_identifier(r, **kw)
    # the graph reads only theta: without the error port, only the identifying region computes
    # its regressor
    kw = {"error_output": False, **kw}
    return blocks.SubbandIdentifier(
        r.n_a, r.n_b, r.n_m, lam=r.lambda_s, p0=r.p0_s, trace_max=r.trace_max, **kw
    )


def supervisor_options(spec: FreqSepSpec) -> dict:
    """The controllers' ``supervisor_*`` parameters from ``spec.schedule`` (off with the
    optional joint phase, whose taps the followers copy; on with the joint tracking, whose
    followers supervise their regions until the joint phase)."""
    s = spec.schedule
    off = s.joint_samples(spec.samples) > 0 and not s.joint_tracking
    return {
        "supervisor_window": 0 if off else s.supervisor_window,
        "supervisor_margin_db": s.supervisor_margin_db,
        "supervisor_reopen": s.supervisor_reopen,
        "supervisor_max_strikes": s.supervisor_max_strikes,
    }


def _rls_controller(r, i, spec, **kw):
    s = spec.schedule
    joint = s.joint_samples(spec.samples) > 0
    kind = blocks.FxRLSFollower if joint else blocks.FxRLSController
    watch = {}
    if (s.joint_tracking or not joint) and len(spec.regions) > 1:
        # the supervisor watches every band for this region's spill, and probes (its slot: i)
        watch = {"supervisor_bands": len(spec.regions), "supervisor_slot": i}
    return kind(
        r.n_q,
        lam=r.lambda_q,
        p0=r.p0_q,
        trace_max=r.trace_max,
        delay=error_delay(spec),
        **{**supervisor_options(spec), **watch, **kw},
    )


def _controller(factories, r, i: int, spec: FreqSepSpec):
    """Region i's controller: the user's block, else an FxRLS controller (or follower)."""
    if "controller" in factories:
        return factories["controller"](r, i, spec)
    return _rls_controller(r, i, spec)


def _delayless_controller(r, i, spec, **kw):
    from .delayless import delayless_controller  # it imports this module

    return delayless_controller(r, i, spec, **kw)


VARIANTS = {
    "identifier": {
        "rls": (
            _rls_identifier,
            "SubbandIdentifier (one RLS; SplitRLSIdentifier when lambda_m or p0_m is given)",
        ),
        "split_rls": (
            lambda r, i, spec, **kw: split_identifier(r, **kw),
            "SplitRLSIdentifier: [A, B] and M by two RLS (lambda_s/p0_s, lambda_m/p0_m)",
        ),
        "nlms": (
            lambda r, i, spec, **kw: blocks.NLMSIdentifier(r.n_a, r.n_b, r.n_m, **kw),
            "NLMSIdentifier (parameters mu, delta)",
        ),
    },
    "reference": {
        "model": (
            lambda r, i, spec, **kw: blocks.FilteredReference(r.n_a, r.n_b, r.n_m, **kw),
            "FilteredReference x_i = R_hat_i a_i (parameter max_pole_radius)",
        ),
        "b_only": (
            lambda r, i, spec, **kw: blocks.FilteredReference(
                r.n_a, r.n_b, r.n_m, b_only=True, **kw
            ),
            "FilteredReference through B_hat_i alone, x_i = B_hat_i a_i (an FIR)",
        ),
    },
    "controller": {
        "rls": (_rls_controller, "FxRLSController (lambda_q, p0_q, trace_max)"),
        "nlms": (
            lambda r, i, spec, **kw: blocks.FxNLMSController(
                r.n_q, delay=error_delay(spec), **{**supervisor_options(spec), **kw}
            ),
            "FxNLMSController (parameters mu, delta, decay, decay_every)",
        ),
        "delayless": (
            _delayless_controller,
            "an n_q-tap part of a full-band FIR on a, adapted in the region's band basis: "
            "DelaylessRegionFxRLS (update = 'rls'; lam, p0, every) or "
            "DelaylessRegionController (update = 'nlms'; mu, leak, delta, project_every); "
            "floor_db sets the basis",
        ),
    },
}
"""Block variants by role and name: ``(factory(region_spec, index, spec, **params), what)``.
The defaults are ``identifier = "rls"``, ``reference = "model"``, ``controller = "rls"``."""


class variant:  # noqa: N801 - used like a function: blocks={"controller": variant(...)}
    """A ``spec.blocks`` factory for the shipped variant ``kind`` of ``role``
    (:data:`VARIANTS`), e.g. ``variant("controller", "nlms", mu=2e-3)``.

    Each parameter is one value for every region or a list with one value per region
    (``decay=[0.98, 1, 1, 1]``). A picklable object, not a closure, so specs can be sent to
    worker processes.
    """

    def __init__(self, role: str, kind: str, **params) -> None:
        if role not in VARIANTS:
            raise SpecError(
                f"blocks: role {role!r} has no variants by name; roles: {', '.join(VARIANTS)}"
            )
        if kind not in VARIANTS[role]:
            raise SpecError(
                f"blocks.{role}: unknown variant {kind!r}; variants: "
                + ", ".join(f"'{k}' ({v[1]})" for k, v in VARIANTS[role].items())
            )
        self.role, self.kind, self.params = role, kind, dict(params)

    def __call__(self, r, i, spec):
        n = len(spec.regions)
        kw = {}
        for key, v in self.params.items():
            if isinstance(v, (list, tuple)):
                if len(v) != n:
                    raise SpecError(
                        f"blocks.{self.role}.{key}: {len(v)} values for {n} regions (give one "
                        "value, or one per region)"
                    )
                v = v[i]
            kw[key] = v
        if self.role == "controller" and r.theta0_q is not None and self.kind == "nlms":
            kw.setdefault("theta0", r.theta0_q)
        try:
            return VARIANTS[self.role][self.kind][0](r, i, spec, **kw)
        except TypeError as exc:
            raise SpecError(f"blocks.{self.role} = {self.kind!r}: {exc}") from None
        except blocks.BlockError as exc:
            raise SpecError(f"blocks.{self.role} = {self.kind!r}, regions[{i}]: {exc}") from None

    def __repr__(self) -> str:
        args = "".join(f", {k}={v!r}" for k, v in self.params.items())
        return f"variant({self.role!r}, {self.kind!r}{args})"


EXCITATION_KINDS = {
    "white": "white noise (the default)",
    "band": "white noise through the bank filters of 'bands' (default: the active region's)",
    "file": "the sequence in 'path' ('key' names the array), optionally through 'bands'",
}
"""``[excitation.<actuator>] kind`` values."""


@dataclass(frozen=True)
class ExcitationVariant:
    """One actuator's excitation ``u_E = level w`` (``level`` from the scheduler: the active
    region's ``excitation``).

    * ``kind``: ``"white"``, ``"band"`` or ``"file"`` (:data:`EXCITATION_KINDS`);
    * ``bands``: bank band indices whose filters (summed) shape the excitation, fixed for the
      whole run (``"band"``: default the active region's filter; ``"file"``: optional);
    * ``path``, ``key``: ``"file"``: the unit sequence ``w`` (``.npy``, or ``key`` of a
      ``.npz``/``.mat``/``.csv``), read run by run (:class:`~freqsep.blocks.RecordedExcitation`),
      at least ``samples`` long;
    * ``seed``: the white sequence's seed (default ``spec.seed + 7919``, as every actuator).
    """

    kind: str = "white"
    bands: tuple[int, ...] | None = None
    path: str | None = None
    key: str | int | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in EXCITATION_KINDS:
            raise SpecError(
                f"kind: must be one of {', '.join(map(repr, EXCITATION_KINDS))}, got {self.kind!r}"
            )
        if self.bands is not None:
            b = tuple(self.bands) if isinstance(self.bands, (list, tuple)) else self.bands
            if (
                not isinstance(b, tuple)
                or not b
                or not all(
                    isinstance(x, (int, np.integer)) and not isinstance(x, bool) and x >= 0
                    for x in b
                )
            ):
                raise SpecError(f"bands: must be a list of bank band indices, got {self.bands!r}")
            object.__setattr__(self, "bands", tuple(int(x) for x in b))
        if self.kind == "file" and not self.path:
            raise SpecError("path: kind = 'file' needs the path of the excitation sequence")
        if self.kind != "file" and (self.path is not None or self.key is not None):
            raise SpecError(f"path, key: only with kind = 'file', not {self.kind!r}")
        if self.seed is not None and (
            isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0
        ):
            raise SpecError(f"seed: must be a whole number >= 0, got {self.seed!r}")


class excitation_by_actuator:  # noqa: N801 - a factory, used like a function
    """The ``spec.blocks["excitation"]`` factory giving each actuator its own
    :class:`ExcitationVariant` (actuators not named keep the default white excitation)."""

    def __init__(self, variants: dict[str, ExcitationVariant]) -> None:
        self.variants = dict(variants)

    def __call__(self, spec: FreqSepSpec, act: str):
        if act not in self.variants:
            return _excitation(spec, ExcitationVariant(), act)
        return _excitation(spec, self.variants[act], act)

    def check(self, spec: FreqSepSpec) -> None:
        unknown = set(self.variants) - set(spec.actuator_names)
        if unknown:
            raise SpecError(
                f"excitation.{sorted(unknown)[0]}: unknown actuator; the drive has: "
                f"{', '.join(spec.actuator_names)}"
            )

    def __repr__(self) -> str:
        return f"excitation_by_actuator({self.variants!r})"


def _excitation(spec: FreqSepSpec, v: ExcitationVariant, act: str):
    key = f"excitation.{act}"
    n_bands, _, _ = region_bands(spec)
    H, _ = region_filters(spec)
    taps = None
    if v.bands is not None:
        bad = [b for b in v.bands if b >= n_bands]
        if bad:
            raise SpecError(f"{key}.bands: band {bad[0]} is not one of the bank's 0..{n_bands - 1}")
        bank = cosine_modulated_bank(n_bands, spec.bank_taps)
        h = bank[list(v.bands)].sum(axis=0)
        taps = np.tile(h, (H.shape[0], 1))  # the same filter whichever region is active
    elif v.kind == "band" or (v.kind == "white" and spec.schedule.band_limited_excitation):
        taps = H
    unit = spec.schedule.joint_samples(spec.samples) > 0 or (taps is None and model_checked(spec))
    if v.kind == "file":
        from ..library.signals_io import SignalsIOError, open_array

        try:
            source = open_array(v.path, v.key)
        except SignalsIOError as exc:
            raise SpecError(f"{key}.path: {exc}") from None
        if len(source) < spec.samples:
            raise SpecError(
                f"{key}.path: {v.path} holds {len(source)} samples, the run needs {spec.samples}"
            )
        return blocks.RecordedExcitation(source, taps=taps, unit_output=unit)
    seed = spec.seed + 7919 if v.seed is None else v.seed
    return blocks.Excitation(seed=seed, taps=taps, unit_output=unit)
