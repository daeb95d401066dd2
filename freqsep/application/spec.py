"""Declarative description of a FREQ_SEPA experiment, as dataclasses (and TOML, see
:mod:`freqsep.config`).

A :class:`FreqSepSpec` names the sample rate, the regions (uniform count or explicit band
edges, each with its actuator, model orders, forgetting factors, covariances and excitation
level), the actuators (name -> R model), the primary path P, the sensor S_D, the vibration and
noise, and the schedule. :func:`freqsep.graphs.frequency_separation` turns it into a graph.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np


class SpecError(ValueError):
    """An invalid experiment description; the message names the key and what is allowed."""


@dataclass(frozen=True)
class RegionSpec:
    """One frequency region: its band, actuator, model orders and adaptation settings.

    ``band_hz`` None means "the i-th of the uniform bands". ``n_a``, ``n_b``, ``n_m``: orders of
    A, B and the disturbance term M of the region's ARX model; ``n_q``: taps of W_i.
    ``lambda_s`` / ``lambda_q``: forgetting factors of the identifier and the controller;
    ``p0_s`` / ``p0_q``: their initial covariances (times the identity). ``excitation``: level
    (standard deviation, actuator units) of the white excitation while the region identifies.
    """

    actuator: str
    band_hz: tuple[float, float] | None = None
    n_a: int = 5
    n_b: int = 5
    n_m: int = 6
    n_q: int = 4
    lambda_s: float = 0.99999
    lambda_q: float = 0.99999
    p0_s: float = 1e3
    p0_q: float = 1e2
    trace_max: float = 1e6
    excitation: float = 1.0


@dataclass(frozen=True)
class ScheduleSpec:
    """Algorithm 1's schedule (see :class:`~freqsep.blocks.RegionScheduler`).

    ``error``: ``"subband"`` (FxRLS on e_i with x_i delayed by the bank delay) or
    ``"fullband"`` (FxRLS on the PES e). ``band_limited_excitation``: filter the excitation
    with the active region's bank filter.

    Optional joint phase (off with ``joint_dwell = 0``, the default): during each region's
    warm-up a ``reference_taps``-tap FIR model G_i of its actuator's R is also estimated by
    cross-correlation with the white excitation; after the last region froze, one FxRLS over
    all regions' taps (filtered references ``x_i = G_i a_i``, full-band PES, covariance
    ``p0_joint`` times the identity, forgetting factor ``lambda_joint`` (default: region 0's
    ``lambda_q``), warm-started from the regions' W_i) adapts for
    ``joint_dwell`` samples and then freezes (see
    :class:`~freqsep.blocks.JointFxRLSController`). It needs the sequential mode and white
    excitation that stays on whenever an identifier adapts.
    """

    mode: str = "sequential"
    warmup: int = 100_000
    min_dwell: int = 150_000
    max_dwell: int = 350_000
    check_every: int = 20_000
    tol: float = 0.01
    identify_during_control: bool = False
    excite_during_control: bool = False
    error: str = "subband"
    band_limited_excitation: bool = False
    joint_dwell: int = 0
    reference_taps: int = 128
    p0_joint: float = 100.0
    lambda_joint: float | None = None


BlockFactory = Callable[..., Any]
ROLES = ("identifier", "reference", "controller", "scheduler", "excitation")
"""Roles whose block ``FreqSepSpec.blocks`` can replace."""


@dataclass(frozen=True)
class FreqSepSpec:
    """A FREQ_SEPA experiment; validated when made (:func:`check_spec`).

    ``actuators`` maps actuator names to their R models (anything
    :func:`freqsep.library.lti.as_model` accepts, at ``fs``); ``P`` and ``S_D`` likewise.
    ``bank_taps``: length of the cosine-modulated analysis filters (65 = 64th order);
    ``bank_bands``: number of uniform bands of the bank (default: the number of regions; with
    explicit ``band_hz`` every edge must lie on that grid). ``blocks``: optional factories that
    replace the default block of a role (``"identifier"``, ``"reference"``, ``"controller"``,
    ``"scheduler"``, ``"excitation"``), called as ``factory(region_spec, index, spec)`` (the
    scheduler and excitation factories get ``(spec,)`` / ``(spec, actuator)``).
    """

    fs: float
    actuators: Mapping[str, Any]
    P: Any
    S_D: Any
    regions: Sequence[RegionSpec]
    schedule: ScheduleSpec = field(default_factory=ScheduleSpec)
    bank_taps: int = 65
    bank_bands: int | None = None
    vibration: Any = None
    samples: int = 2_000_000
    seed: int = 0
    record_every: int = 100
    blocks: Mapping[str, BlockFactory] = field(default_factory=dict)
    name: str = "freqsep"

    def __post_init__(self) -> None:
        check_spec(self)

    def with_(self, **changes: Any) -> FreqSepSpec:
        """A copy with some fields replaced."""
        return replace(self, **changes)

    @property
    def actuator_names(self) -> tuple[str, ...]:
        return tuple(self.actuators)

    def region_actuator_index(self) -> list[int]:
        names = self.actuator_names
        return [names.index(r.actuator) for r in self.regions]


def check_spec(spec: FreqSepSpec) -> None:
    """Raise :class:`SpecError` naming the key when the description is inconsistent."""
    if not (np.isfinite(spec.fs) and spec.fs > 0):
        raise SpecError(f"fs: must be a positive sample rate in Hz, got {spec.fs!r}")
    if not spec.actuators:
        raise SpecError("actuators: give at least one actuator name -> R model")
    if not spec.regions:
        raise SpecError("regions: give at least one region")
    unknown = set(spec.blocks) - set(ROLES)
    if unknown:
        raise SpecError(f"blocks: unknown role(s) {sorted(unknown)}; roles are {', '.join(ROLES)}")
    names = spec.actuator_names
    for i, r in enumerate(spec.regions):
        key = f"regions[{i}]"
        if r.actuator not in names:
            raise SpecError(
                f"{key}.actuator: unknown actuator {r.actuator!r}; "
                f"the drive has: {', '.join(names)}"
            )
        for order in ("n_a", "n_b", "n_m", "n_q"):
            v = getattr(r, order)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise SpecError(f"{key}.{order}: must be a whole number >= 1, got {v!r}")
        for lam in ("lambda_s", "lambda_q"):
            v = getattr(r, lam)
            if not (isinstance(v, (int, float)) and 0.0 < v <= 1.0):
                raise SpecError(f"{key}.{lam}: must be in (0, 1], got {v!r}")
        for pos in ("p0_s", "p0_q", "trace_max"):
            v = getattr(r, pos)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise SpecError(f"{key}.{pos}: must be a positive number, got {v!r}")
        if not (isinstance(r.excitation, (int, float)) and r.excitation >= 0):
            raise SpecError(f"{key}.excitation: must be a level >= 0, got {r.excitation!r}")
    if any(r.n_q != spec.regions[0].n_q for r in spec.regions):
        raise SpecError("regions.n_q: every region must have the same n_q (the scheduler's input)")
    s = spec.schedule
    if s.mode not in ("sequential", "simultaneous"):
        raise SpecError(f"schedule.mode: must be 'sequential' or 'simultaneous', got {s.mode!r}")
    if s.error not in ("subband", "fullband"):
        raise SpecError(f"schedule.error: must be 'subband' or 'fullband', got {s.error!r}")
    for key in ("warmup", "max_dwell", "check_every"):
        v = getattr(s, key)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise SpecError(f"schedule.{key}: must be a whole number >= 1, got {v!r}")
    if not isinstance(s.min_dwell, (int, np.integer)) or s.min_dwell < 0:
        raise SpecError(f"schedule.min_dwell: must be a whole number >= 0, got {s.min_dwell!r}")
    if not (isinstance(s.tol, (int, float)) and s.tol > 0):
        raise SpecError(f"schedule.tol: must be a number > 0, got {s.tol!r}")
    _check_joint(spec)
    if not isinstance(spec.bank_taps, (int, np.integer)) or spec.bank_taps < 2 * len(spec.regions):
        raise SpecError(
            f"bank_taps: must be a whole number >= {2 * len(spec.regions)} "
            f"(twice the number of bands), got {spec.bank_taps!r}"
        )
    if not isinstance(spec.samples, (int, np.integer)) or spec.samples < 1:
        raise SpecError(f"samples: must be a whole number >= 1, got {spec.samples!r}")
    if not isinstance(spec.record_every, (int, np.integer)) or spec.record_every < 1:
        raise SpecError(f"record_every: must be a whole number >= 1, got {spec.record_every!r}")
    region_bands(spec)


def _check_joint(spec: FreqSepSpec) -> None:
    s = spec.schedule
    v = s.joint_dwell
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
        raise SpecError(
            f"schedule.joint_dwell: must be a whole number >= 0 (0: no joint phase), got {v!r}"
        )
    v = s.reference_taps
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise SpecError(f"schedule.reference_taps: must be a whole number >= 1, got {v!r}")
    v = s.p0_joint
    if isinstance(v, bool) or not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
        raise SpecError(f"schedule.p0_joint: must be a positive number, got {v!r}")
    v = s.lambda_joint
    if v is not None and not (isinstance(v, (int, float)) and 0.0 < v <= 1.0):
        raise SpecError(f"schedule.lambda_joint: must be in (0, 1], got {v!r}")
    if s.joint_dwell == 0:
        return
    if s.mode != "sequential":
        raise SpecError(
            "schedule.joint_dwell: the joint phase needs mode = 'sequential' (one excited "
            f"region at a time for its cross-correlation model), got mode = {s.mode!r}"
        )
    if s.band_limited_excitation:
        raise SpecError(
            "schedule.joint_dwell: the joint phase's cross-correlation model needs white "
            "excitation; set band_limited_excitation = false"
        )
    if s.identify_during_control and not s.excite_during_control:
        raise SpecError(
            "schedule.joint_dwell: with identify_during_control = true the excitation must "
            "stay on too (excite_during_control = true), or the cross-correlation model is biased"
        )
    for i, r in enumerate(spec.regions):
        if not r.excitation > 0:
            raise SpecError(
                f"regions[{i}].excitation: the joint phase needs a level > 0 in every region "
                f"(its cross-correlation model divides by it), got {r.excitation!r}"
            )


def region_bands(spec: FreqSepSpec) -> tuple[int, list[list[int]], list[tuple[float, float]]]:
    """The bank's band count, the bank bands each region covers, and each region's edges (Hz).

    Uniform regions: region i is band i of a ``len(regions)``-band bank. Explicit ``band_hz``:
    edges on the grid ``fs / (2 * bank_bands)``; a region is the union of the bands it covers.
    """
    nyq = spec.fs / 2
    explicit = [r.band_hz is not None for r in spec.regions]
    if not any(explicit):
        n = spec.bank_bands or len(spec.regions)
        if n != len(spec.regions):
            raise SpecError(
                f"bank_bands: {n} uniform bands do not match {len(spec.regions)} regions; "
                "give band_hz for every region to group bands"
            )
        step = nyq / n
        return n, [[i] for i in range(n)], [(i * step, (i + 1) * step) for i in range(n)]
    if not all(explicit):
        missing = [i for i, e in enumerate(explicit) if not e]
        raise SpecError(f"regions[{missing[0]}].band_hz: give band_hz for every region or for none")
    n = spec.bank_bands
    if n is None:
        raise SpecError("bank_bands: explicit band edges need the bank's number of uniform bands")
    step = nyq / n
    cover: list[list[int]] = []
    edges: list[tuple[float, float]] = []
    used: dict[int, int] = {}
    for i, r in enumerate(spec.regions):
        lo, hi = (float(x) for x in r.band_hz)  # type: ignore[union-attr]
        key = f"regions[{i}].band_hz"
        if not (0.0 <= lo < hi <= nyq * (1 + 1e-12)):
            raise SpecError(f"{key}: need 0 <= lo < hi <= fs/2 = {nyq:g} Hz, got [{lo:g}, {hi:g}]")
        a, b = lo / step, hi / step
        if abs(a - round(a)) > 1e-6 or abs(b - round(b)) > 1e-6:
            raise SpecError(
                f"{key}: edges must be multiples of fs/(2*bank_bands) = {step:g} Hz, "
                f"got [{lo:g}, {hi:g}]"
            )
        bands = list(range(round(a), round(b)))
        for m in bands:
            if m in used:
                raise SpecError(
                    f"{key}: overlaps regions[{used[m]}] in [{m * step:g}, {(m + 1) * step:g}] Hz"
                )
            used[m] = i
        cover.append(bands)
        edges.append((lo, hi))
    return n, cover, edges
