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

from ..blocks.identification_check import POOR_MODEL_ERROR
from ..blocks.supervision import (
    DEFAULT_MARGIN_DB,
    DEFAULT_MAX_STRIKES,
    DEFAULT_REOPEN,
    DEFAULT_WINDOW,
)

JOINT_TRACKING_EVERY = 8
"""``schedule.joint_every`` of the joint tracking: the joint FxRLS steps every 8 samples. Measured
on the robustness study (60 runs, 2026-12-24): totals 0.00 to 0.07 dB (median 0.01) below
stepping every sample, every target still met; every 16 samples lost up to 0.12 dB."""


class SpecError(ValueError):
    """An invalid experiment description; the message names the key and what is allowed."""


@dataclass(frozen=True)
class RegionSpec:
    """One frequency region: its band, actuator, model orders and adaptation settings.

    * ``actuator``: name of the actuator that drives the region (a key of ``actuators``);
    * ``band_hz``: ``(lo, hi)`` edges in Hz; None means "the i-th of the uniform bands";
    * ``n_a``, ``n_b``, ``n_m``: orders of A, B and the disturbance term M of the region's ARX
      model (whole numbers >= 1);
    * ``n_q``: taps of the region's FIR controller W_i (the same in every region);
    * ``lambda_s``: forgetting factor of the identifier, in (0, 1];
    * ``lambda_q``: forgetting factor of the controller, in (0, 1];
    * ``p0_s``: initial covariance of the identifier (times the identity), > 0;
    * ``p0_q``: initial covariance of the controller (times the identity), > 0;
    * ``trace_max``: largest trace of a covariance (larger ones are rescaled), > 0;
    * ``excitation``: level (standard deviation, actuator units) of the white excitation
      while the region identifies, 0 <= level <= the actuator's ``max_command``; or ``"auto"``
      (the default): set during the identification by :class:`~freqsep.blocks.AutoExcitation`
      so that the excitation's in-band PES is ``schedule.excitation_ratio_db`` above the
      vibration's, measured in the listening phase (``schedule.listen``);
    * ``bands``: the region as a set of adjacent bands of the bank, by index from 0 (the
      bank has ``bank_bands`` bands), instead of ``band_hz``; bands no region takes are not
      controlled (e.g. ``[0]``, ``[2]``, ``[4]``, ``[6]`` of a 7-band bank);
    * ``lambda_m``: forgetting factor of the identifier's M part, in (0, 1]; given (or with
      ``p0_m``), the [A, B] part keeps ``lambda_s`` and ``p0_s`` and the two parts are
      identified apart (:class:`~freqsep.blocks.SplitRLSIdentifier`); default: one RLS;
    * ``p0_m``: initial covariance of the identifier's M part (times the identity), > 0;
    * ``theta0_q``: initial taps of the controller W_i (``n_q`` numbers; default zeros).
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
    excitation: float | str = "auto"
    bands: tuple[int, ...] | int | None = None
    lambda_m: float | None = None
    p0_m: float | None = None
    theta0_q: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        b = self.bands
        if b is not None and not isinstance(b, tuple):
            object.__setattr__(self, "bands", (b,) if _is_whole(b) else _as_tuple(b))
        t = self.theta0_q
        if t is not None and not isinstance(t, tuple):
            object.__setattr__(self, "theta0_q", _as_tuple(t))


def _as_tuple(v: Any) -> Any:
    """A list or array as a tuple (anything else as it is, for validation to reject)."""
    if isinstance(v, (list, np.ndarray)):
        return tuple(v.tolist() if isinstance(v, np.ndarray) else v)
    return v


def _check_region_extras(r: RegionSpec, key: str) -> None:
    """``bands``, ``lambda_m``, ``p0_m``, ``theta0_q`` of one region (key: ``regions[i]``)."""
    if r.bands is not None:
        if not isinstance(r.bands, tuple) or not r.bands or not all(map(_is_whole, r.bands)):
            raise SpecError(
                f"{key}.bands: must be a list of bank band indices (whole numbers >= 0), "
                f"got {r.bands!r}"
            )
        if r.band_hz is not None:
            raise SpecError(f"{key}: give band_hz or bands, not both")
    if r.lambda_m is not None:
        _in_unit_interval(r.lambda_m, f"{key}.lambda_m")
    if r.p0_m is not None:
        _positive(r.p0_m, f"{key}.p0_m")
    if r.theta0_q is not None:
        t = r.theta0_q
        if not isinstance(t, tuple) or not all(map(_is_number, t)):
            raise SpecError(f"{key}.theta0_q: must be a list of {r.n_q} finite taps, got {t!r}")
        if len(t) != r.n_q:
            raise SpecError(f"{key}.theta0_q: has {len(t)} taps, n_q = {r.n_q}")


@dataclass(frozen=True)
class ScheduleSpec:
    """Algorithm 1's schedule (see :class:`~freqsep.blocks.RegionScheduler`).

    * ``mode``: ``"sequential"`` (one region after another, Algorithm 1), ``"simultaneous"``
      (every region at once) or ``"tracking"`` (sequential, and the control keeps adapting after
      the regions converged, so that it follows a drifting vibration; how: ``tracking``);
    * ``tracking``: in mode ``"tracking"``, ``"joint"`` (the default: once the last region
      froze, the joint phase below runs to the end of the run, every W_i adapting together on
      the full-band PES) or ``"regions"`` (each converged region's controller keeps adapting
      on its own subband PES through its frozen ARX model);
    * ``warmup``: samples of identification (with excitation) before a region's controller
      starts;
    * ``min_dwell``: fewest samples of a region's controller phase before it may freeze;
    * ``max_dwell``: most samples of a region's controller phase (then it freezes anyway);
    * ``check_every``: samples between two convergence checks of the active controller;
    * ``tol``: relative change of W_i between two checks below which it counts as converged;
    * ``identify_during_control``: keep identifying while the controller adapts;
    * ``excite_during_control``: keep the excitation on while the controller adapts;
    * ``error``: ``"subband"`` (FxRLS on e_i with x_i delayed by the bank delay) or
      ``"fullband"`` (FxRLS on the PES e);
    * ``band_limited_excitation``: filter the excitation with the active region's bank filter;
    * ``joint_dwell``: samples of the optional joint phase (0: none, see below; with mode
      ``"tracking"`` and ``tracking = "joint"``, 0 means to the end of the run);
    * ``reference_taps``: taps of the joint phase's cross-correlation models G_i of R;
    * ``p0_joint``: initial covariance of the joint FxRLS (times the identity); default: fitted
      to the data over the first ``joint_prior`` samples of the joint phase, the taps held
      meanwhile, ``F = (C + ridge)^-1`` with ``C = sum phi phi^T`` (a prior worth that many
      samples of data; the ridge and the bounds of F: see
      :class:`~freqsep.blocks.JointFxRLSController`): a fixed p0 that suits one drive's signal
      scale gave a start transient on another;
    * ``joint_prior``: samples of that measurement (with ``p0_joint`` unset);
    * ``lambda_joint``: forgetting factor of the joint FxRLS (default: region 0's ``lambda_q``);
    * ``joint_every``: samples per step of the joint FxRLS (its filtered references computed
      only where a step reads them; the forgetting factor per step ``lambda_joint^joint_every``:
      the same memory in samples); default :data:`JOINT_TRACKING_EVERY` with the joint
      tracking (which runs to the end of the run, so its cost is the run's), 1 (every sample)
      for the optional joint phase (whose taps are frozen at its end: fewer equations leave
      them less certain);
    * ``listen``: samples at the start in which nothing adapts and nothing is excited: the
      supervisors and the automatic excitation measure the PES without control then;
    * ``excitation_ratio_db``: target of ``excitation = "auto"``: the excitation's in-band PES
      power this many dB above the vibration's;
    * ``excitation_settle``: samples at the start of a region's identification in which its
      automatic level is adjusted (then held; default half of ``warmup``);
    * ``excitation_every``: samples per adjustment of an automatic level;
    * ``supervisor_window``: samples per window of each region's supervisor (0: none, the
      paper's algorithm verbatim; see :mod:`freqsep.blocks.supervision`);
    * ``supervisor_margin_db``: how much worse than its estimated PES without control a
      region's subband PES may be over a window before its W_i is reverted;
    * ``supervisor_reopen``: samples of re-opened adaptation after a revert;
    * ``supervisor_max_strikes``: harmful windows in a row after which a region's control stays
      off;
    * ``poor_model_error``: the in-band model error (median of ``|R_hat_i - G_i| / |G_i|``
      against the cross-correlation model G_i estimated during the same identification) above
      which a region's identification is poor: its controller is not adapted (see
      :class:`~freqsep.blocks.IdentificationCheck`); 0: no check. It needs white excitation
      (``band_limited_excitation = false``).

    Optional joint phase (off with ``joint_dwell = 0``, the default): during each region's
    warm-up a ``reference_taps``-tap FIR model G_i of its actuator's R is also estimated by
    cross-correlation with the white excitation; after the last region froze, one FxRLS over
    all regions' taps (filtered references ``x_i = G_i a_i``, full-band PES, covariance
    ``p0_joint`` times the identity, forgetting factor ``lambda_joint`` (default: region 0's
    ``lambda_q``), warm-started from the regions' W_i) adapts for
    ``joint_dwell`` samples and then freezes (see
    :class:`~freqsep.blocks.JointFxRLSController`). It needs the sequential or tracking mode
    and white excitation that stays on whenever an identifier adapts. In mode ``"tracking"``
    (``tracking = "joint"``) the supervisors stay on: the regions' until the joint phase, then
    the :class:`~freqsep.blocks.PlantWatch`'s all-off probes judge the joint control.
    """

    mode: str = "sequential"
    tracking: str = "joint"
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
    p0_joint: float | None = None
    joint_prior: int = 2_000
    lambda_joint: float | None = None
    joint_every: int | None = None
    listen: int = DEFAULT_WINDOW
    excitation_ratio_db: float = 10.0
    excitation_settle: int | None = None
    excitation_every: int = 2_000
    supervisor_window: int = DEFAULT_WINDOW
    supervisor_margin_db: float = DEFAULT_MARGIN_DB
    supervisor_reopen: int = DEFAULT_REOPEN
    supervisor_max_strikes: int = DEFAULT_MAX_STRIKES
    poor_model_error: float = POOR_MODEL_ERROR

    @property
    def supervised(self) -> bool:
        """Whether the regions' supervisors are on (``supervisor_window > 0``)."""
        return self.supervisor_window > 0

    @property
    def joint_tracking(self) -> bool:
        """Whether the control tracks jointly (mode ``"tracking"``, ``tracking = "joint"``)."""
        return self.mode == "tracking" and self.tracking == "joint"

    def joint_step_every(self) -> int:
        """Samples per step of the joint FxRLS (``joint_every``, or its default)."""
        if self.joint_every is not None:
            return self.joint_every
        return JOINT_TRACKING_EVERY if self.joint_tracking else 1

    def joint_samples(self, samples: int) -> int:
        """Samples of the joint phase in a run of ``samples`` (0: no joint phase)."""
        if self.joint_tracking:
            return self.joint_dwell or samples
        return self.joint_dwell


AUTO = "auto"
"""``RegionSpec.excitation`` value: the level is set during identification."""

MAX_COMMAND = 1e6
"""Generic limit of a command level (actuator units) for an actuator without its own
``max_command``: far above any excitation an identification needs (levels of order 1-100 in
the examples), far below the levels where the PES stops being meaningful in float64."""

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
    ``max_command``: the largest command level (actuator units) per actuator name; an
    actuator not in it has the generic limit :data:`MAX_COMMAND` (1e6). A region's
    ``excitation`` above its actuator's limit is an error.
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
    max_command: Mapping[str, float] = field(default_factory=dict)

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

    @property
    def auto_excitation(self) -> bool:
        """Whether any region's excitation level is ``"auto"``."""
        return any(r.excitation == AUTO for r in self.regions)

    def command_limit(self, actuator: str) -> float:
        """The largest command level of ``actuator`` (``max_command``, else :data:`MAX_COMMAND`)."""
        return float(self.max_command.get(actuator, MAX_COMMAND))


def _is_whole(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_number(v: Any) -> bool:
    return (
        isinstance(v, (int, float, np.integer, np.floating))
        and not isinstance(v, (bool, np.bool_))
        and bool(np.isfinite(v))
    )


def _whole(v: Any, key: str, minimum: int, why: str = "") -> None:
    if not _is_whole(v) or v < minimum:
        raise SpecError(f"{key}: must be a whole number >= {minimum}{why}, got {v!r}")


def _in_unit_interval(v: Any, key: str) -> None:
    if not (_is_number(v) and 0.0 < v <= 1.0):
        raise SpecError(f"{key}: must be in (0, 1], got {v!r}")


def _positive(v: Any, key: str) -> None:
    if not (_is_number(v) and v > 0):
        raise SpecError(f"{key}: must be a positive number, got {v!r}")


def check_spec(spec: FreqSepSpec) -> None:
    """Raise :class:`SpecError` naming the key when the description is inconsistent.

    Whole numbers must be integers (not booleans, not floats), numbers finite reals (not
    booleans), flags booleans.
    """
    if not (_is_number(spec.fs) and spec.fs > 0):
        raise SpecError(f"fs: must be a positive sample rate in Hz, got {spec.fs!r}")
    if not spec.actuators:
        raise SpecError("actuators: give at least one actuator name -> R model")
    if not spec.regions:
        raise SpecError("regions: give at least one region")
    if not isinstance(spec.name, str) or not spec.name:
        raise SpecError(f"name: must be a non-empty string, got {spec.name!r}")
    unknown = set(spec.blocks) - set(ROLES)
    if unknown:
        raise SpecError(f"blocks: unknown role(s) {sorted(unknown)}; roles are {', '.join(ROLES)}")
    names = spec.actuator_names
    for act, limit in dict(spec.max_command).items():
        if act not in names:
            raise SpecError(
                f"max_command: unknown actuator {act!r}; the drive has: {', '.join(names)}"
            )
        _positive(limit, f"max_command.{act}")
    for i, r in enumerate(spec.regions):
        key = f"regions[{i}]"
        if r.actuator not in names:
            raise SpecError(
                f"{key}.actuator: unknown actuator {r.actuator!r}; "
                f"the drive has: {', '.join(names)}"
            )
        for order in ("n_a", "n_b", "n_m", "n_q"):
            _whole(getattr(r, order), f"{key}.{order}", 1)
        for lam in ("lambda_s", "lambda_q"):
            _in_unit_interval(getattr(r, lam), f"{key}.{lam}")
        for pos in ("p0_s", "p0_q", "trace_max"):
            _positive(getattr(r, pos), f"{key}.{pos}")
        if r.excitation == AUTO:
            pass
        elif not (_is_number(r.excitation) and r.excitation >= 0):
            raise SpecError(
                f"{key}.excitation: must be a finite level >= 0 or 'auto', got {r.excitation!r}"
            )
        _check_region_extras(r, key)
        limit = spec.command_limit(r.actuator)
        if r.excitation != AUTO and r.excitation > limit:
            raise SpecError(
                f"{key}.excitation: {r.excitation:g} is above the {r.actuator!r} actuator's "
                f"limit max_command = {limit:g} (actuator units)"
            )
    if any(r.n_q != spec.regions[0].n_q for r in spec.regions):
        raise SpecError("regions.n_q: every region must have the same n_q (the scheduler's input)")
    s = spec.schedule
    if s.mode not in ("sequential", "simultaneous", "tracking"):
        raise SpecError(
            f"schedule.mode: must be 'sequential', 'simultaneous' or 'tracking', got {s.mode!r}"
        )
    _whole(s.listen, "schedule.listen", 0, " (0: no listening phase)")
    _whole(s.excitation_every, "schedule.excitation_every", 1)
    if s.excitation_settle is not None:
        _whole(s.excitation_settle, "schedule.excitation_settle", s.excitation_every)
    if not _is_number(s.excitation_ratio_db):
        raise SpecError(
            f"schedule.excitation_ratio_db: must be a finite ratio in dB, got "
            f"{s.excitation_ratio_db!r}"
        )
    if spec.auto_excitation:
        if s.listen == 0:
            raise SpecError(
                "schedule.listen: excitation = 'auto' measures the PES in the listening phase; "
                "give listen > 0 (e.g. 20000) or explicit excitation levels"
            )
        if s.mode == "simultaneous":
            raise SpecError(
                "regions.excitation: 'auto' needs schedule.mode = 'sequential' or 'tracking' "
                "(one region excited at a time); give explicit levels"
            )
    _whole(s.supervisor_window, "schedule.supervisor_window", 0, " (0: no supervisor)")
    _whole(s.supervisor_reopen, "schedule.supervisor_reopen", 0)
    _whole(s.supervisor_max_strikes, "schedule.supervisor_max_strikes", 1)
    if not (_is_number(s.supervisor_margin_db) and s.supervisor_margin_db >= 0):
        raise SpecError(
            "schedule.supervisor_margin_db: must be a finite margin >= 0 dB, "
            f"got {s.supervisor_margin_db!r}"
        )
    if not (_is_number(s.poor_model_error) and s.poor_model_error >= 0):
        raise SpecError(
            "schedule.poor_model_error: must be a finite model error >= 0 (0: no check), "
            f"got {s.poor_model_error!r}"
        )
    if s.tracking not in ("joint", "regions"):
        raise SpecError(f"schedule.tracking: must be 'joint' or 'regions', got {s.tracking!r}")
    if s.error not in ("subband", "fullband"):
        raise SpecError(f"schedule.error: must be 'subband' or 'fullband', got {s.error!r}")
    for key in ("warmup", "max_dwell", "check_every"):
        _whole(getattr(s, key), f"schedule.{key}", 1)
    _whole(s.min_dwell, "schedule.min_dwell", 0)
    _positive(s.tol, "schedule.tol")
    for flag in (
        "identify_during_control",
        "excite_during_control",
        "band_limited_excitation",
    ):
        v = getattr(s, flag)
        if not isinstance(v, (bool, np.bool_)):
            raise SpecError(f"schedule.{flag}: must be true or false, got {v!r}")
    _check_joint(spec)
    n_bands = len(spec.regions)
    _whole(spec.bank_taps, "bank_taps", 2 * n_bands, " (twice the number of bands)")
    if spec.bank_bands is not None:
        _whole(spec.bank_bands, "bank_bands", 1)
    _whole(spec.samples, "samples", 1)
    _whole(spec.seed, "seed", 0)
    _whole(spec.record_every, "record_every", 1)
    region_bands(spec)


def _check_joint(spec: FreqSepSpec) -> None:
    s = spec.schedule
    _whole(s.joint_dwell, "schedule.joint_dwell", 0, " (0: no joint phase)")
    _whole(s.reference_taps, "schedule.reference_taps", 1)
    if s.p0_joint is not None:
        _positive(s.p0_joint, "schedule.p0_joint")
    _whole(s.joint_prior, "schedule.joint_prior", 1)
    if s.joint_every is not None:
        _whole(s.joint_every, "schedule.joint_every", 1)
    if s.lambda_joint is not None:
        _in_unit_interval(s.lambda_joint, "schedule.lambda_joint")
    if s.joint_samples(spec.samples) == 0:
        return
    key = "schedule.tracking = 'joint'" if s.joint_tracking else "schedule.joint_dwell"
    if s.mode == "simultaneous":
        raise SpecError(
            f"{key}: the joint phase needs mode = 'sequential' or 'tracking' (one excited "
            f"region at a time for its cross-correlation model), got mode = {s.mode!r}"
        )
    if s.band_limited_excitation:
        raise SpecError(
            f"{key}: the joint phase's cross-correlation model needs white "
            "excitation; set band_limited_excitation = false"
            + (" or schedule.tracking = 'regions'" if s.joint_tracking else "")
        )
    if s.identify_during_control and not s.excite_during_control:
        raise SpecError(
            f"{key}: with identify_during_control = true the excitation must "
            "stay on too (excite_during_control = true), or the cross-correlation model is biased"
        )
    for i, r in enumerate(spec.regions):
        if r.excitation == AUTO:
            continue
        if not r.excitation > 0:
            raise SpecError(
                f"regions[{i}].excitation: the joint phase needs a level > 0 in every region "
                f"(its cross-correlation model divides by it), got {r.excitation!r}"
            )


def region_bands(spec: FreqSepSpec) -> tuple[int, list[list[int]], list[tuple[float, float]]]:
    """The bank's band count, the bank bands each region covers, and each region's edges (Hz).

    Uniform regions: region i is band i of a ``len(regions)``-band bank. Explicit ``band_hz``:
    edges on the grid ``fs / (2 * bank_bands)``; a region is the union of the bands it covers.
    ``bands`` (band indices, :func:`_bands_by_index`): the same, given by index.
    """
    if any(r.bands is not None for r in spec.regions):
        return _bands_by_index(spec)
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


def _bands_by_index(spec: FreqSepSpec) -> tuple[int, list[list[int]], list[tuple[float, float]]]:
    """:func:`region_bands` for regions given as sets of bank bands (``RegionSpec.bands``).

    Every region gives ``bands`` (adjacent indices ``0 .. bank_bands - 1``, each band in one
    region at most); bands no region takes are left out. Edges: ``[min, max + 1]`` times the
    grid step ``fs / (2 * bank_bands)``.
    """
    n = spec.bank_bands
    if n is None:
        raise SpecError("bank_bands: regions given by bands need the bank's number of bands")
    step = spec.fs / 2 / n
    cover: list[list[int]] = []
    edges: list[tuple[float, float]] = []
    used: dict[int, int] = {}
    for i, r in enumerate(spec.regions):
        key = f"regions[{i}].bands"
        if r.bands is None:
            raise SpecError(f"{key}: give bands for every region or for none")
        bands = sorted(int(b) for b in r.bands)
        for m in bands:
            if not 0 <= m < n:
                raise SpecError(f"{key}: band {m} is not one of the bank's bands 0..{n - 1}")
            if m in used:
                who = "appears twice" if used[m] == i else f"is also in regions[{used[m]}]"
                raise SpecError(f"{key}: band {m} {who}")
            used[m] = i
        if bands != list(range(bands[0], bands[-1] + 1)):
            raise SpecError(
                f"{key}: bands {bands} are not adjacent; a region is one run of adjacent "
                "bands (give one region per run)"
            )
        cover.append(bands)
        edges.append((bands[0] * step, (bands[-1] + 1) * step))
    return n, cover, edges
