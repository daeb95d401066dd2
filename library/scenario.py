"""Vibration scenario of the NOTES bounds: peaked vibration into P and S_D, plus PES noise.

Construction (the one that reproduces every number of NOTES "What is achievable on the paper's
models (measured)" to 0.1-0.2 dB, except the 16-tap structure bound, about 0.5 dB high)::

    w(k)   white Gaussian, unit variance                       (ONE source for all peaks)
    c_p    = B_p w,  B_p(z) = scipy.signal.iirpeak(f_p, Q, fs)  (biquad band-pass, unit peak gain)
    vib    = sum_p c_p / std(c_p)                               (equal power at the vibration)
    a      = S_D vib                                            (accelerometer)
    v_b    = P vib                                              (PES without feed-forward)
    n      = noise_fraction * std(v_b) * w_n,  w_n white, unit variance, independent of w
    d      = v_b + n                                            (measured PES, no feed-forward)

The peak components share one white source, so they are coherent: between two peaks their
band-pass skirts (phase +90 degrees below a resonance, -90 degrees above) partly cancel. With
independent sources per peak (``shared_source=False``) the skirts add in power instead and the
4-tap structure bound drops by about 1 dB (4.4-4.5 dB) and bands 2-3 improve instead of
worsening, which does not match the NOTES.

Streaming: :func:`signal_stream` gives the same realisation chunk by chunk (``.next(m)``), for
runs too long to hold whole: same draws in the same order, filters carrying their state, and the
whole-run stds computed first by streaming passes over the regenerated signals, bit-identical to
``np.std``. :func:`make_signals` is its whole run in one chunk.

Other kinds (same streaming contract):

* :class:`SpectrumScenario` (``kind = "spectrum"``): a sum of components, each a peak
  (:class:`PeakComponent`), a band-limited broadband part (:class:`BandComponent`) or a peak
  whose frequency drifts over the run (:class:`DriftComponent`), each with its own level;
* :class:`FileScenario` (``kind = "file"``) and :class:`ArrayScenario`: the accelerometer ``a``
  and the PES without feed-forward ``d`` given as records (files read chunk by chunk through
  :mod:`freqsep.library.signals_io`, memory-mapped where the format allows);
* :class:`BenchmarkScenario`: the built-in drive's vibration and its own disturbances.

Runout: every kind takes ``rro_hz`` / ``rro_amplitude`` (repeatable runout, sines at those
frequencies) and ``nrro_level`` (non-repeatable runout, white, that standard deviation), added
to the PES path only (``n`` and ``d``, never ``a``); file records may also hold ``rro`` and
``nrro`` arrays, added the same way::

    rro(k)  = sum_j A_j sin(2 pi f_j k / fs)
    nrro(k) = nrro_level * w_r(k),  w_r white, unit variance, its own generator
    n      <- n + rro + nrro,  d <- d + rro + nrro
"""

from __future__ import annotations

import copy
import math
import numbers
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy import signal

from .drives.vibration import PASS_CHUNK, chunk_sizes, streaming_std
from .lti import DiscreteLTI, LTIError, Simulator, as_model
from .lti.streaming import LfilterSimulator, SosfiltSimulator

__all__ = [
    "ScenarioError",
    "VibrationScenario",
    "BenchmarkScenario",
    "SpectrumScenario",
    "PeakComponent",
    "BandComponent",
    "DriftComponent",
    "FileScenario",
    "ArrayScenario",
    "ScenarioSignals",
    "SignalStream",
    "make_signals",
    "signal_stream",
    "PASS_CHUNK",
]


class ScenarioError(ValueError):
    """A scenario or one of its inputs is invalid; the message names the parameter."""


@dataclass(frozen=True)
class VibrationScenario:
    """Parameters of the peaked-vibration scenario (see the module docstring for the equations).

    Attributes
    ----------
    peaks_hz:
        Centre frequencies ``f_p`` [Hz] of the band-pass peak filters, each in ``(0, fs/2)``.
    q:
        Quality factor of every peak filter, as :func:`scipy.signal.iirpeak` defines it
        (``Q = f_p / (-3 dB bandwidth)``).
    noise_fraction:
        Measurement-noise level as a ratio of STANDARD DEVIATIONS:
        ``std(n) = noise_fraction * std(v_b)`` (0.01 means noise power 1e-4 of the PES power,
        i.e. -40 dB). White Gaussian, independent of the vibration.
    shared_source:
        True (the NOTES construction): every peak filters the same white source ``w``. False:
        each peak filters its own independent white source.
    rro_hz:
        Frequencies [Hz] of sine runout (RRO) added to the PES path (module docstring).
    rro_amplitude:
        Amplitude of each rro_hz sine (one for all, or one per frequency), PES units.
    nrro_level:
        Standard deviation of white non-repeatable runout added to the PES path, PES units.
    """

    peaks_hz: tuple[float, ...] = (2000.0, 7000.0, 13000.0, 18000.0)
    q: float = 20.0
    noise_fraction: float = 0.01
    shared_source: bool = True
    rro_hz: tuple[float, ...] = ()
    rro_amplitude: float | tuple[float, ...] = 0.0
    nrro_level: float = 0.0

    def __post_init__(self) -> None:
        _check_runout(self)
        peaks = tuple(self.peaks_hz)
        if len(peaks) == 0:
            raise ScenarioError("peaks_hz must hold at least one frequency [Hz]")
        for f in peaks:
            if isinstance(f, bool) or not isinstance(f, numbers.Real) or not math.isfinite(f):
                raise ScenarioError(f"peaks_hz must hold finite frequencies in Hz, got {f!r}")
            if f <= 0.0:
                raise ScenarioError(f"peaks_hz must be > 0 Hz, got {f}")
        object.__setattr__(self, "peaks_hz", tuple(float(f) for f in peaks))
        if not (isinstance(self.q, numbers.Real) and math.isfinite(self.q) and self.q > 0.0):
            raise ScenarioError(f"q must be a finite quality factor > 0, got {self.q!r}")
        nf = self.noise_fraction
        if not (isinstance(nf, numbers.Real) and math.isfinite(nf) and nf >= 0.0):
            raise ScenarioError(f"noise_fraction must be a finite std ratio >= 0, got {nf!r}")


@dataclass(frozen=True)
class ScenarioSignals:
    """Signals of one scenario realisation, all float64 arrays of shape ``(n,)`` (``(m,)`` for
    a chunk of a :class:`SignalStream`).

    ``vib`` vibration, ``a = S_D vib`` accelerometer, ``v_b = P vib`` PES caused by the
    vibration, ``n`` measurement noise (plus runout, if any), ``d = v_b + n`` PES without
    feed-forward. From a record (:class:`FileScenario`, :class:`ArrayScenario`): ``v_b`` is the
    record's ``d``, ``n`` its runout (zeros without), ``vib`` its ``vib`` (zeros without).
    """

    vib: NDArray[np.float64]
    a: NDArray[np.float64]
    v_b: NDArray[np.float64]
    n: NDArray[np.float64]
    d: NDArray[np.float64]


@dataclass(frozen=True)
class BenchmarkScenario:
    """Vibration and noise of the built-in drive (:func:`freqsep.library.drives.benchmark`).

    ``vib``: :func:`~freqsep.library.drives.vibration.default_vibration`, Gaussian noise
    band-passed to ``band_hz`` and scaled to ``vib_rms`` [rad/s^2]. ``n``: the PES of the
    benchmark's own disturbances (RRO, fan-induced vibration, rotational vibration at the VCM
    input; not seen by the accelerometer) for ``case``, feed-forward off: the benchmark's 1 s
    steady-state window (exactly 120 revolutions, so the RRO stays in phase), repeated as needed.
    Both are multiplied by ``pes_scale`` (1e9: PES in nm, matching a drive scaled the same way).
    ``benchmark_noise``: add that PES of the benchmark's own disturbances (true) or not (false).
    ``rro_hz``: frequencies [Hz] of extra sine runout added to the PES path (module docstring);
    ``rro_amplitude``: their amplitude (one, or one per frequency), PES units;
    ``nrro_level``: standard deviation of extra white runout, PES units (none by default: the
    benchmark's own runout is in ``n`` already).
    """

    vib_rms: float = 30.0
    band_hz: tuple[float, float] = (300.0, 12_000.0)
    case: int = 2
    benchmark_noise: bool = True
    pes_scale: float = 1e9
    rro_hz: tuple[float, ...] = ()
    rro_amplitude: float | tuple[float, ...] = 0.0
    nrro_level: float = 0.0

    def __post_init__(self) -> None:
        _check_runout(self)
        if not (isinstance(self.vib_rms, numbers.Real) and self.vib_rms >= 0):
            raise ScenarioError(f"vib_rms must be a level >= 0 rad/s^2, got {self.vib_rms!r}")
        if len(self.band_hz) != 2 or not 0 < self.band_hz[0] < self.band_hz[1]:
            raise ScenarioError(f"band_hz must be [lo, hi] with 0 < lo < hi, got {self.band_hz!r}")


class _WholeRunPath:
    """A model known only by its ``.simulate(u)`` (not a :mod:`freqsep.library.lti` model).

    ``simulate`` starts from zero state at every call, so such a model can run on the whole run
    in one call (:func:`make_signals`) but not chunk by chunk.
    """

    form = "simulate"

    def __init__(self, model: Any) -> None:
        self.model = model

    def fresh(self) -> _WholeRunPath:
        """The same object: it has no state between calls."""
        return self

    def process(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """``model.simulate(u)`` as a float64 vector."""
        return np.asarray(self.model.simulate(u), dtype=np.float64).reshape(-1)


_Path = Simulator | _WholeRunPath


def _path(model: Any, name: str, fs: float, method: str) -> _Path:
    """A zero-state streaming simulator of ``u -> model u``.

    :mod:`freqsep.library.lti` models (any object with ``.simulate`` that is a
    :class:`~freqsep.library.lti.DiscreteLTI`, at sample rate ``fs``) run as
    ``model.simulator(method)``; ``(b, a)`` pairs as :func:`scipy.signal.lfilter` with its
    ``zi`` state (coefficients as given, so the numbers are those of ``lfilter(b, a, u)``);
    other objects that :func:`~freqsep.library.lti.as_model` accepts (an SOS array, a scipy or
    python-control discrete system) as their model's simulator; other objects with
    ``.simulate(u)`` on the whole run only.
    """
    if hasattr(model, "simulate") and callable(model.simulate):
        if not isinstance(model, DiscreteLTI):
            return _WholeRunPath(model)
        try:
            return as_model(model, fs=fs).simulator(method)
        except LTIError as exc:
            raise ScenarioError(f"{name}: {exc}") from None
    try:
        b, a = model
        b = np.atleast_1d(np.asarray(b, dtype=np.float64))
        a = np.atleast_1d(np.asarray(a, dtype=np.float64))
    except (TypeError, ValueError) as exc:
        try:
            return as_model(model, fs=fs).simulator(method)
        except (TypeError, ValueError):
            pass
        raise TypeError(
            f"{name} must have a .simulate(u) method or be a (b, a) pair of coefficient arrays "
            f"in ascending powers of z^-1 (scipy.signal.lfilter convention), got {model!r:.80}"
        ) from exc
    if b.ndim != 1 or a.ndim != 1 or a.size == 0 or a[0] == 0.0:
        raise ScenarioError(f"{name}: b and a must be 1-D coefficient arrays with a[0] != 0")
    return LfilterSimulator(b, a)


def _require_chunks(path: _Path, name: str) -> None:
    if isinstance(path, _WholeRunPath):
        raise ScenarioError(
            f"{name} ({type(path.model).__name__}) has a .simulate(u) method but is not a "
            f"freqsep.library.lti model, so it cannot run chunk by chunk: pass an lti model or "
            f"(b, a) coefficients, or draw the whole run at once (make_signals)"
        )


def _run(path: _Path, u: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    """``path`` on the next chunk ``u``; one output sample per input sample."""
    y = path.process(u)
    if y.shape != u.shape:
        raise ScenarioError(
            f"P and S_D must return one output sample per input sample, got shape {y.shape} "
            f"from {name} for {u.size} samples"
        )
    return y


def _copy_rng(rng: np.random.Generator) -> np.random.Generator:
    """An independent generator in the same state (the same draws to come)."""
    return copy.deepcopy(rng)


# ------------------------------------------------------------------ producers of the two kinds


class _PeakedSignals:
    """:class:`VibrationScenario` chunk by chunk (see :class:`SignalStream`).

    Draws: source block ``j`` (one block when shared, one per peak otherwise) is draws
    ``j n .. (j+1) n - 1`` of ``default_rng(seed)``, the noise follows all blocks: each block
    and the noise get a generator copied at their first draw, found by the first normalisation
    pass (which draws the blocks in order).
    """

    def __init__(
        self,
        sc: VibrationScenario,
        P: Any,
        S_D: Any,
        n: int,
        fs: float,
        seed: Any,
        method: str,
        exact_std: bool,
        pass_chunk: int,
    ) -> None:
        self.p_path = _path(P, "P", fs, method)
        self.s_path = _path(S_D, "S_D", fs, method)
        self.sc = sc
        self.n = n
        self.filters = [signal.iirpeak(f0, sc.q, fs=fs) for f0 in sc.peaks_hz]
        self.peaks_of_block = (
            [list(range(len(self.filters)))]
            if sc.shared_source
            else [[p] for p in range(len(self.filters))]
        )
        self.exact_std = exact_std
        self.pass_chunk = pass_chunk
        self._rng = np.random.default_rng(seed)  # never drawn from: copied for every use
        self.std_peaks: list[np.float64] | None = None
        self.std_v_b: np.float64 | None = None
        self.noise_scale: np.float64 | None = None
        self._block_rngs: list[np.random.Generator] | None = None
        self._noise_rng: np.random.Generator | None = None

    @property
    def prepared(self) -> bool:
        return self.std_peaks is not None and self.noise_scale is not None

    def _zero_states(self) -> list[NDArray[np.float64]]:
        return [np.zeros(max(a.size, b.size) - 1) for b, a in self.filters]

    def prepare(self) -> None:
        """Whole-run stds of every peak component and of ``v_b`` by streaming passes."""
        if self.std_peaks is None:
            self._prepare_peaks()
        if self.noise_scale is None:
            self._prepare_noise()

    def _prepare_peaks(self) -> None:
        stds: list[np.float64] = []
        starts: list[np.random.Generator] = []
        start = _copy_rng(self._rng)
        for peaks in self.peaks_of_block:
            starts.append(start)
            ends: list[np.random.Generator] = []

            def passes(start=start, peaks=peaks, ends=ends) -> Iterator[list[NDArray]]:
                rng = _copy_rng(start)
                zi = self._zero_states()
                for m in chunk_sizes(self.n, self.pass_chunk):
                    w = rng.standard_normal(m)
                    out = []
                    for p in peaks:
                        b, a = self.filters[p]
                        c, zi[p] = signal.lfilter(b, a, w, zi=zi[p])
                        out.append(c)
                    yield out
                ends.append(rng)

            stds += streaming_std(passes, self.n, self.exact_std)
            start = ends[0]  # after this block's n draws: the next block's first draw
        self.std_peaks = stds
        self._block_rngs = starts
        self._noise_rng = start

    def _prepare_noise(self) -> None:
        if self.sc.noise_fraction == 0:
            # noise = 0 * std(v_b) * w_n: +-0.0 for any finite std(v_b), so skip its passes
            self.noise_scale = self.sc.noise_fraction * np.float64(1.0)
            return
        _require_chunks(self.p_path, "P")

        def passes() -> Iterator[tuple[NDArray]]:
            rngs = [_copy_rng(g) for g in self._block_rngs]
            zi = self._zero_states()
            p_sim = self.p_path.fresh()
            for m in chunk_sizes(self.n, self.pass_chunk):
                yield (_run(p_sim, self._vib(rngs, zi, m, self.std_peaks), "P"),)

        (self.std_v_b,) = streaming_std(passes, self.n, self.exact_std)
        self.noise_scale = self.sc.noise_fraction * self.std_v_b

    def _vib(
        self,
        rngs: list[np.random.Generator],
        zi: list[NDArray[np.float64]],
        m: int,
        stds: list[np.float64],
    ) -> NDArray[np.float64]:
        """The next ``m`` samples of ``vib = sum_p c_p / std(c_p)``.

        ``stds`` missing entries (the whole run in one chunk) are taken from the chunk and
        appended: ``np.std(c_p)`` as the original whole-array code does.
        """
        sources = [g.standard_normal(m) for g in rngs]
        vib = np.zeros(m)
        for j, peaks in enumerate(self.peaks_of_block):
            for p in peaks:
                b, a = self.filters[p]
                c, zi[p] = signal.lfilter(b, a, sources[j], zi=zi[p])
                if len(stds) <= p:
                    stds.append(np.std(c))
                vib += c / stds[p]
        return vib

    def start(self, whole: bool) -> None:
        """Generation state; ``whole``: the whole run comes in one chunk, not prepared."""
        if whole:
            # one generator drawn in the original order: block 0, block 1, ..., then the noise
            rng = _copy_rng(self._rng)
            self._rngs = [rng] * len(self.peaks_of_block)
            self._noise = rng
        else:
            _require_chunks(self.p_path, "P")
            _require_chunks(self.s_path, "S_D")
            self._rngs = [_copy_rng(g) for g in self._block_rngs]
            self._noise = _copy_rng(self._noise_rng)
        self._zi = self._zero_states()
        self._p = self.p_path.fresh()
        self._s = self.s_path.fresh()

    def produce(self, m: int, position: int) -> ScenarioSignals:
        whole = self.std_peaks is None
        stds: list[np.float64] = [] if whole else self.std_peaks
        vib = self._vib(self._rngs, self._zi, m, stds)
        if whole:
            self.std_peaks = stds
        acc = _run(self._s, vib, "S_D")
        v_b = _run(self._p, vib, "P")
        if self.noise_scale is None:
            self.std_v_b = np.std(v_b)
            self.noise_scale = self.sc.noise_fraction * self.std_v_b
        noise = self.noise_scale * self._noise.standard_normal(m)
        return ScenarioSignals(
            vib=vib,
            a=np.ascontiguousarray(acc, dtype=np.float64),
            v_b=np.ascontiguousarray(v_b, dtype=np.float64),
            n=noise,
            d=v_b + noise,
        )

    def normalisation(self) -> dict[str, Any]:
        return {
            "std_peaks": tuple(self.std_peaks),
            "std_v_b": self.std_v_b,
            "noise_scale": self.noise_scale,
        }


class _BenchmarkSignals:
    """:class:`BenchmarkScenario` chunk by chunk (see :class:`SignalStream`)."""

    def __init__(
        self,
        sc: BenchmarkScenario,
        P: Any,
        S_D: Any,
        n: int,
        fs: float,
        seed: Any,
        method: str,
        exact_std: bool,
        pass_chunk: int,
    ) -> None:
        from .drives import benchmark_pes_noise
        from .drives.vibration import VibrationStream

        self.vib = VibrationStream(
            n,
            fs,
            seed=seed,
            rms=sc.vib_rms,
            band_hz=tuple(sc.band_hz),
            exact_std=exact_std,
            pass_chunk=pass_chunk,
        )
        self.s_path = _path(S_D, "S_D", fs, method)
        self.p_path = _path(P, "P", fs, method)
        self.n = n
        self.base: NDArray[np.float64] | None = None
        if sc.benchmark_noise:
            period = int(round(fs))  # 1 s = 120 revolutions of 420 sectors at 7200 rpm
            self.base = benchmark_pes_noise(sc.case)[-period:] * sc.pes_scale

    @property
    def prepared(self) -> bool:
        return self.vib.std_known

    def prepare(self) -> None:
        """The whole-run std of the vibration by streaming passes."""
        _ = self.vib.std  # computed on first access

    def start(self, whole: bool) -> None:
        """Generation state; ``whole``: the whole run comes in one chunk."""
        if not whole:
            _require_chunks(self.p_path, "P")
            _require_chunks(self.s_path, "S_D")
        self._p = self.p_path.fresh()
        self._s = self.s_path.fresh()

    def produce(self, m: int, position: int) -> ScenarioSignals:
        vib = self.vib.next(m)
        acc = _run(self._s, vib, "S_D")
        v_b = _run(self._p, vib, "P")
        if self.base is None:
            noise = np.zeros(m)
        else:  # np.resize(base, n) repeats base: sample k is base[k % len(base)]
            noise = np.take(self.base, np.arange(position, position + m), mode="wrap")
        return ScenarioSignals(vib=vib, a=acc, v_b=v_b, n=noise, d=v_b + noise)

    def normalisation(self) -> dict[str, Any]:
        return {"std_vib": self.vib.std, "vib_scale": self.vib.rms / self.vib.std}


# ------------------------------------------------------------------ the stream


class SignalStream:
    """One realisation of a scenario, ``n`` samples, generated chunk by chunk.

    Made by :func:`signal_stream`. ``next(m)`` returns the next ``m`` samples of every signal as
    :class:`ScenarioSignals`; ``remaining`` and ``position`` count samples; ``chunks(size)``
    iterates over the rest. The chunks of any chunking, concatenated, are the realisation of
    :func:`make_signals` with the same arguments: the same random draws in the same order
    (each source block and the noise from their own copy of the generator), filters carrying
    their state, and the whole-run normalisations (``std(c_p)``, ``std(v_b)``, the default
    vibration's ``std(x)``) computed before the first chunk by streaming passes that regenerate
    the signals from the seed (:func:`~freqsep.library.drives.vibration.streaming_std`: two
    passes per level, bit-identical to ``np.std``; one with ``exact_std=False``). When the first
    chunk is the whole run, no pass runs: the normalisations come from that chunk, as in the
    original whole-array code. Memory: O(chunk + filter state), independent of ``n``.
    """

    def __init__(self, producer: Any, runout: _Runout | None = None) -> None:
        self._producer = producer
        self._runout = runout
        self.n: int = producer.n
        self.position = 0
        self._started = False

    @property
    def remaining(self) -> int:
        """Samples not yet returned by :meth:`next`."""
        return self.n - self.position

    def next(self, m: int) -> ScenarioSignals:
        """The next ``m`` samples (``0 <= m <= remaining``) of ``vib, a, v_b, n, d``."""
        if (
            isinstance(m, bool)
            or not isinstance(m, numbers.Integral)
            or not (0 <= m <= self.remaining)
        ):
            raise ScenarioError(f"m must be an int in [0, remaining = {self.remaining}], got {m!r}")
        m = int(m)
        if m == 0:
            e = np.zeros(0)
            return ScenarioSignals(vib=e, a=e.copy(), v_b=e.copy(), n=e.copy(), d=e.copy())
        if not self._started:
            whole = m == self.n and not self._producer.prepared
            if not whole:
                self._producer.prepare()
            self._producer.start(whole)
            self._started = True
        out = self._producer.produce(m, self.position)
        if self._runout is not None:
            r = self._runout.next(m, self.position)
            out = ScenarioSignals(vib=out.vib, a=out.a, v_b=out.v_b, n=out.n + r, d=out.d + r)
        self.position += m
        return out

    def chunks(self, size: int = PASS_CHUNK) -> Iterator[ScenarioSignals]:
        """The remaining samples in chunks of ``size`` (the last one shorter)."""
        for m in chunk_sizes(self.remaining, size):
            yield self.next(m)

    def prepare(self) -> SignalStream:
        """Run the normalisation passes now (otherwise done by the first :meth:`next`)."""
        self._producer.prepare()
        return self

    def normalisation(self) -> dict[str, Any]:
        """The whole-run numbers the signals are scaled with (runs the passes if needed).

        :class:`VibrationScenario`: ``std_peaks`` (``std(c_p)`` per peak), ``std_v_b`` (``None``
        when ``noise_fraction`` is 0 and the run is streamed), ``noise_scale``
        (``noise_fraction * std(v_b)``). :class:`BenchmarkScenario`: ``std_vib`` (``std(x)`` of
        the unscaled band-passed noise) and ``vib_scale = vib_rms / std_vib``.
        """
        if not self._producer.prepared:
            self._producer.prepare()
        return self._producer.normalisation()


def _check_run(scenario: Any, n: Any, fs: Any, method: str) -> tuple[int, float]:
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 2:
        raise ScenarioError(f"n must be an int number of samples >= 2, got {n!r}")
    if (
        isinstance(fs, bool)
        or not isinstance(fs, numbers.Real)
        or not (math.isfinite(fs) and fs > 0.0)
    ):
        raise ScenarioError(f"fs must be a finite sample rate > 0 Hz, got {fs!r}")
    for f in getattr(scenario, "peaks_hz", ()):
        if f >= fs / 2.0:
            raise ScenarioError(
                f"peaks_hz entry {f} Hz is not below the Nyquist rate fs/2 = {fs / 2}"
            )
    if method not in ("auto", "dense"):
        raise ScenarioError(f"method must be 'auto' or 'dense', got {method!r}")
    return int(n), float(fs)


def signal_stream(
    scenario: Any,
    P: Any,
    S_D: Any,
    n: int,
    fs: float,
    seed: int,
    method: str = "auto",
    *,
    exact_std: bool = True,
    pass_chunk: int = PASS_CHUNK,
) -> SignalStream:
    """A :class:`SignalStream` of the realisation of :func:`make_signals` (same arguments).

    ``method`` runs P and S_D: ``"auto"`` (default) in their fastest accurate form
    (:func:`freqsep.library.lti.streaming.simulator`: modal sections or factor by factor, to
    ~1e-9 relative of the realisation as it is), ``"dense"`` as realised (the numbers of
    ``.simulate``, so the chunks equal :func:`make_signals` bit for bit). ``(b, a)`` pairs run
    as :func:`scipy.signal.lfilter` either way. ``exact_std=False`` computes each whole-run std
    in one streaming pass instead of two (a few 1e-16 relative from ``np.std``); ``pass_chunk``
    is the chunk length of those passes.
    """
    n, fs = _check_run(scenario, n, fs, method)
    if (
        isinstance(pass_chunk, bool)
        or not isinstance(pass_chunk, numbers.Integral)
        or (pass_chunk < 1)
    ):
        raise ScenarioError(f"pass_chunk must be an int number of samples >= 1, got {pass_chunk!r}")
    if isinstance(scenario, BenchmarkScenario):
        kind = _BenchmarkSignals
    elif isinstance(scenario, SpectrumScenario):
        kind = _SpectrumSignals
    elif isinstance(scenario, (FileScenario, ArrayScenario)):
        kind = _RecordSignals
    elif isinstance(scenario, VibrationScenario):
        kind = _PeakedSignals
    else:
        raise ScenarioError(
            f"scenario must be a VibrationScenario, SpectrumScenario, BenchmarkScenario, "
            f"FileScenario or ArrayScenario, got {type(scenario).__name__}"
        )
    return SignalStream(
        kind(scenario, P, S_D, n, fs, seed, method, bool(exact_std), int(pass_chunk)),
        _Runout.of(scenario, fs, seed),
    )


def make_signals(
    scenario: Any,
    P: Any,
    S_D: Any,
    n: int,
    fs: float,
    seed: int,
    method: str = "dense",
) -> ScenarioSignals:
    """Draw one realisation of ``scenario`` of ``n`` samples at ``fs`` [Hz], whole.

    ``vib = sum_p c_p / std(c_p)`` with ``c_p = iirpeak(f_p, Q, fs)`` applied to the white source
    (shared or per peak), ``a = S_D vib``, ``v_b = P vib``,
    ``n = noise_fraction * std(v_b) * w_n``, ``d = v_b + n``; filters start from zero state.

    P, S_D: shaker-to-PES and shaker-to-accelerometer models, either objects with a
    ``.simulate(u)`` method (e.g. :mod:`freqsep.library.lti` models) or ``(b, a)`` tuples in
    :func:`scipy.signal.lfilter` convention. ``seed`` seeds :func:`numpy.random.default_rng`;
    the draws are, in order, the vibration source(s) then the measurement noise.
    ``method="dense"`` (default) runs P and S_D as realised (the numbers of their
    ``.simulate``); ``"auto"`` as :func:`signal_stream` does. It is
    ``signal_stream(...).next(n)``: the whole run in one chunk, so no normalisation pass runs.
    """
    return signal_stream(scenario, P, S_D, n, fs, seed, method).next(n)


# ------------------------------------------------------------------ runout


def _real(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, numbers.Real) and math.isfinite(x)


def _check_runout(sc: Any) -> None:
    """Validate and normalise ``rro_hz``, ``rro_amplitude``, ``nrro_level`` of a scenario."""
    freqs = sc.rro_hz
    if _real(freqs):
        freqs = (freqs,)
    freqs = tuple(freqs)
    for f in freqs:
        if not (_real(f) and f > 0):
            raise ScenarioError(f"rro_hz must hold frequencies > 0 Hz, got {f!r}")
    amp = sc.rro_amplitude
    if isinstance(amp, (list, tuple)):
        amps = tuple(amp)
        if len(amps) != len(freqs):
            raise ScenarioError(
                f"rro_amplitude has {len(amps)} values for {len(freqs)} rro_hz frequencies "
                "(give one amplitude for all, or one per frequency)"
            )
    else:
        amps = (amp,)
    for v in amps:
        if not (_real(v) and v >= 0):
            raise ScenarioError(f"rro_amplitude must be amplitudes >= 0 (PES units), got {v!r}")
    if freqs and not any(amps):
        raise ScenarioError("rro_hz is given but rro_amplitude is 0: give the RRO amplitude")
    if not (_real(sc.nrro_level) and sc.nrro_level >= 0):
        raise ScenarioError(f"nrro_level must be a std >= 0 (PES units), got {sc.nrro_level!r}")
    object.__setattr__(sc, "rro_hz", tuple(float(f) for f in freqs))
    if isinstance(amp, (list, tuple)):
        object.__setattr__(sc, "rro_amplitude", tuple(float(v) for v in amps))


def _seed_sequence(seed: Any, key: int) -> np.random.SeedSequence:
    """An independent stream of ``seed`` for one purpose ``key`` (chunking-invariant)."""
    base = np.random.SeedSequence(seed)
    return np.random.SeedSequence(base.entropy, spawn_key=(*base.spawn_key, key))


_NRRO_KEY = 0x4E52524F  # "NRRO"
_SPECTRUM_KEY = 0x53504543  # "SPEC"


class _Runout:
    """``rro(k) + nrro(k)`` (module docstring) chunk by chunk."""

    def __init__(self, freqs, amps, level: float, fs: float, seed: Any) -> None:
        self.freqs = np.asarray(freqs, dtype=np.float64) / fs  # cycles per sample
        self.amps = np.asarray(amps, dtype=np.float64)
        self.level = float(level)
        self.rng = np.random.default_rng(_seed_sequence(seed, _NRRO_KEY)) if level > 0 else None

    @classmethod
    def of(cls, sc: Any, fs: float, seed: Any) -> _Runout | None:
        freqs = tuple(getattr(sc, "rro_hz", ()))
        level = float(getattr(sc, "nrro_level", 0.0))
        amp = getattr(sc, "rro_amplitude", 0.0)
        amps = tuple(amp) if isinstance(amp, (list, tuple)) else (amp,) * len(freqs)
        for f in freqs:
            if f >= fs / 2:
                raise ScenarioError(f"rro_hz entry {f} Hz is not below fs/2 = {fs / 2} Hz")
        if not freqs and level == 0.0:
            return None
        return cls(freqs, amps, level, fs, seed)

    def next(self, m: int, position: int) -> NDArray[np.float64]:
        k = np.arange(position, position + m, dtype=np.float64)
        r = np.zeros(m)
        for f, amp in zip(self.freqs, self.amps, strict=True):
            r += amp * np.sin(2.0 * np.pi * np.mod(f * k, 1.0))
        if self.rng is not None:
            r += self.level * self.rng.standard_normal(m)
        return r


# ------------------------------------------------------------------ the spectrum kind


def _level(level_db: Any, name: str) -> float:
    if not _real(level_db):
        raise ScenarioError(f"{name}: level_db must be a finite level in dB, got {level_db!r}")
    return float(level_db)


def _positive(v: Any, name: str, what: str) -> float:
    if not (_real(v) and v > 0):
        raise ScenarioError(f"{name} must be {what} > 0, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class PeakComponent:
    """A resonance: white noise through a peak biquad (``type = "peak"``).

    ``frequency_hz`` centre, ``q = frequency_hz / bandwidth``, the bandwidth measured
    ``bandwidth_db`` below the peak (default: half power, 3.01 dB, as
    :func:`scipy.signal.iirpeak`; MATLAB's ``iirpeak(w0, bw, Ab)`` takes it as ``Ab``).
    ``level_db``: the component's RMS in dB re one vibration unit.
    """

    frequency_hz: float
    q: float = 20.0
    level_db: float = 0.0
    bandwidth_db: float | None = None

    def __post_init__(self) -> None:
        _positive(self.frequency_hz, "peak: frequency_hz", "a frequency in Hz")
        _positive(self.q, "peak: q", "a quality factor")
        _level(self.level_db, "peak")
        if self.bandwidth_db is not None:
            _positive(self.bandwidth_db, "peak: bandwidth_db", "a level in dB")

    def top_hz(self) -> float:
        return float(self.frequency_hz)


@dataclass(frozen=True)
class BandComponent:
    """Band-limited broadband vibration: white noise through a Butterworth filter of ``order``
    (``type = "band"``): band-pass ``[lo_hz, hi_hz]``, low-pass if ``lo_hz = 0``, high-pass if
    ``hi_hz`` is ``fs/2`` or above. ``level_db``: its RMS in dB re one vibration unit."""

    lo_hz: float
    hi_hz: float
    order: int = 2
    level_db: float = 0.0

    def __post_init__(self) -> None:
        if not (_real(self.lo_hz) and _real(self.hi_hz) and 0 <= self.lo_hz < self.hi_hz):
            raise ScenarioError(
                f"band: need 0 <= lo_hz < hi_hz (Hz), got [{self.lo_hz!r}, {self.hi_hz!r}]"
            )
        o = self.order
        if isinstance(o, bool) or not isinstance(o, numbers.Integral) or not 1 <= o <= 12:
            raise ScenarioError(f"band: order must be a whole number 1..12, got {o!r}")
        _level(self.level_db, "band")

    def top_hz(self) -> float:
        return float(self.lo_hz)


@dataclass(frozen=True)
class DriftComponent:
    """A resonance whose centre frequency moves over the run (``type = "drift"``).

    A peak biquad (as :class:`PeakComponent`, half-power bandwidth) whose coefficients are
    recomputed every sample from ``f(k)``, ``k = 0 .. n-1`` of the run: ``law = "linear"``:
    ``f(k) = start + (end - start) k / (n - 1)``; ``"log"``: ``start (end / start)^(k / (n-1))``.
    Its state carries across chunks, so any chunking gives the same numbers.
    """

    start_hz: float
    end_hz: float
    q: float = 20.0
    level_db: float = 0.0
    law: str = "linear"

    def __post_init__(self) -> None:
        _positive(self.start_hz, "drift: start_hz", "a frequency in Hz")
        _positive(self.end_hz, "drift: end_hz", "a frequency in Hz")
        _positive(self.q, "drift: q", "a quality factor")
        _level(self.level_db, "drift")
        if self.law not in ("linear", "log"):
            raise ScenarioError(f"drift: law must be 'linear' or 'log', got {self.law!r}")

    def top_hz(self) -> float:
        return float(max(self.start_hz, self.end_hz))


COMPONENT_TYPES = {"peak": PeakComponent, "band": BandComponent, "drift": DriftComponent}
"""``type`` of a ``[[vibration.components]]`` entry -> its class."""


@dataclass(frozen=True)
class SpectrumScenario:
    """Vibration as a sum of components, each with its own level (``kind = "spectrum"``)::

        c_p   = F_p w_p                       (w_p white, unit variance; F_p the component's
                                               filter: peak, band or drifting peak)
        vib   = sum_p 10^(level_db_p / 20) c_p / std(c_p)
        a = S_D vib,  v_b = P vib,  n = noise_fraction std(v_b) w_n,  d = v_b + n

    Level normalisation: ``std(c_p)`` is the whole run's standard deviation of that component
    (streaming passes before the first chunk, bit-identical to ``np.std`` of the whole
    component), so each component's RMS at the vibration is exactly ``10^(level_db/20)``; with
    a shared source the components are coherent and the vibration's RMS is not the power sum.
    ``shared_source``: all components filter one white source (True) or each its own (False).
    Sources and noise draw from independent streams of the seed (``SeedSequence`` children),
    so the realisation does not depend on the chunking. Runout as in the module docstring.

    Attributes
    ----------
    components:
        The components ([[vibration.components]] tables): type = 'peak' (frequency_hz, q,
        level_db, bandwidth_db), 'band' (order, lo_hz, hi_hz, level_db) or 'drift' (start_hz,
        end_hz, q, level_db, law = 'linear' or 'log'); level_db is the component's RMS in dB.
    shared_source:
        All components filter one white source (true) or each its own (false).
    noise_fraction:
        Measurement noise std as a fraction of std(P vib).
    rro_hz:
        Frequencies [Hz] of sine runout added to the PES path.
    rro_amplitude:
        Amplitude of each rro_hz sine (one for all, or one per frequency), PES units.
    nrro_level:
        Standard deviation of white runout added to the PES path, PES units.
    """

    components: tuple[Any, ...]
    shared_source: bool = True
    noise_fraction: float = 0.01
    rro_hz: tuple[float, ...] = ()
    rro_amplitude: float | tuple[float, ...] = 0.0
    nrro_level: float = 0.0

    def __post_init__(self) -> None:
        comps = tuple(self.components)
        if not comps:
            raise ScenarioError("components: give at least one component (peak, band or drift)")
        for i, c in enumerate(comps):
            if not isinstance(c, tuple(COMPONENT_TYPES.values())):
                raise ScenarioError(
                    f"components[{i}] must be a PeakComponent, BandComponent or DriftComponent, "
                    f"got {type(c).__name__}"
                )
        object.__setattr__(self, "components", comps)
        if not isinstance(self.shared_source, bool):
            raise ScenarioError(f"shared_source must be true or false, got {self.shared_source!r}")
        nf = self.noise_fraction
        if not (_real(nf) and nf >= 0.0):
            raise ScenarioError(f"noise_fraction must be a finite std ratio >= 0, got {nf!r}")
        _check_runout(self)


@njit(cache=True)
def _drift_run(w, y, st, k0, n, f0, f1, log_law, q, fs):  # pragma: no cover - compiled
    """The drifting peak biquad on ``w`` from run sample ``k0`` (``st``: x1, x2, y1, y2)."""
    x1, x2, y1, y2 = st[0], st[1], st[2], st[3]
    span = max(n - 1, 1)
    for i in range(w.shape[0]):
        t = (k0 + i) / span
        if log_law:
            f = f0 * (f1 / f0) ** t
        else:
            f = f0 + (f1 - f0) * t
        w0 = 2.0 * np.pi * f / fs
        beta = np.tan(0.5 * w0 / q)
        g = 1.0 / (1.0 + beta)
        yk = (1.0 - g) * (w[i] - x2) + 2.0 * g * np.cos(w0) * y1 - (2.0 * g - 1.0) * y2
        x2, x1 = x1, w[i]
        y2, y1 = y1, yk
        y[i] = yk
    st[0], st[1], st[2], st[3] = x1, x2, y1, y2


class _DriftFilter:
    """:class:`DriftComponent` as a chunk-by-chunk filter."""

    def __init__(self, c: DriftComponent, fs: float, n: int) -> None:
        self.c, self.fs, self.n = c, fs, n
        self.state = np.zeros(4)

    def fresh(self) -> _DriftFilter:
        return _DriftFilter(self.c, self.fs, self.n)

    def run(self, w: NDArray[np.float64], k0: int) -> NDArray[np.float64]:
        y = np.empty_like(w)
        c = self.c
        _drift_run(w, y, self.state, k0, self.n, c.start_hz, c.end_hz, c.law == "log", c.q, self.fs)
        return y


class _LTIFilter:
    """A fixed component filter (``lfilter`` or ``sosfilt`` with state)."""

    def __init__(self, sim: Any) -> None:
        self.sim = sim

    def fresh(self) -> _LTIFilter:
        return _LTIFilter(self.sim.fresh())

    def run(self, w: NDArray[np.float64], k0: int) -> NDArray[np.float64]:
        return self.sim.process(w)


def _peak_ba(c: PeakComponent, fs: float) -> tuple[NDArray, NDArray]:
    if c.bandwidth_db is None:
        return signal.iirpeak(c.frequency_hz, c.q, fs=fs)
    # MATLAB iirpeak(w0, bw, Ab): the bandwidth is measured Ab dB below the peak
    gb = 10.0 ** (-c.bandwidth_db / 20.0)
    w0 = 2.0 * np.pi * c.frequency_hz / fs
    beta = gb / math.sqrt(1.0 - gb * gb) * math.tan(0.5 * w0 / c.q)  # -Ab dB at f0 -+ bw/2
    g = 1.0 / (1.0 + beta)
    return (1.0 - g) * np.array([1.0, 0.0, -1.0]), np.array(
        [1.0, -2.0 * g * math.cos(w0), 2 * g - 1]
    )


def _component_filter(c: Any, fs: float, n: int) -> _LTIFilter | _DriftFilter:
    nyq = fs / 2.0
    if isinstance(c, DriftComponent):
        if c.top_hz() >= nyq:
            raise ScenarioError(f"drift: start_hz and end_hz must be below fs/2 = {nyq:g} Hz")
        return _DriftFilter(c, fs, n)
    if isinstance(c, PeakComponent):
        if c.frequency_hz >= nyq:
            raise ScenarioError(
                f"peak: frequency_hz {c.frequency_hz:g} is not below fs/2 = {nyq:g}"
            )
        return _LTIFilter(LfilterSimulator(*_peak_ba(c, fs)))
    if c.lo_hz >= nyq:
        raise ScenarioError(f"band: lo_hz {c.lo_hz:g} is not below fs/2 = {nyq:g} Hz")
    if c.lo_hz == 0 and c.hi_hz >= nyq:
        raise ScenarioError("band: [0, fs/2] is not a band: give lo_hz > 0 or hi_hz < fs/2")
    if c.lo_hz == 0:
        sos = signal.butter(c.order, c.hi_hz, btype="lowpass", fs=fs, output="sos")
    elif c.hi_hz >= nyq:
        sos = signal.butter(c.order, c.lo_hz, btype="highpass", fs=fs, output="sos")
    else:
        sos = signal.butter(c.order, [c.lo_hz, c.hi_hz], btype="bandpass", fs=fs, output="sos")
    return _LTIFilter(SosfiltSimulator(sos))


class _SpectrumSignals:
    """:class:`SpectrumScenario` chunk by chunk (see :class:`SignalStream`)."""

    def __init__(self, sc, P, S_D, n, fs, seed, method, exact_std, pass_chunk) -> None:
        self.sc = sc
        self.n = n
        self.p_path = _path(P, "P", fs, method)
        self.s_path = _path(S_D, "S_D", fs, method)
        self.filters = [_component_filter(c, fs, n) for c in sc.components]
        self.gains = [10.0 ** (c.level_db / 20.0) for c in sc.components]
        n_src = 1 if sc.shared_source else len(self.filters)
        self.source_of = [0 if sc.shared_source else p for p in range(len(self.filters))]
        self._sources = [_seed_sequence(seed, _SPECTRUM_KEY + 1 + j) for j in range(n_src)]
        self._noise_seq = _seed_sequence(seed, _SPECTRUM_KEY)
        self.exact_std = exact_std
        self.pass_chunk = pass_chunk
        self.std_parts: list[np.float64] | None = None
        self.std_v_b: np.float64 | None = None
        self.noise_scale: np.float64 | None = None

    @property
    def prepared(self) -> bool:
        return self.std_parts is not None and self.noise_scale is not None

    def _start(self) -> tuple[list[np.random.Generator], list[Any]]:
        return [np.random.default_rng(s) for s in self._sources], [f.fresh() for f in self.filters]

    @staticmethod
    def _parts(rngs, filters, source_of, m: int, k0: int) -> list[NDArray[np.float64]]:
        w = [g.standard_normal(m) for g in rngs]
        return [f.run(w[source_of[p]], k0) for p, f in enumerate(filters)]

    def _vib(self, parts, stds) -> NDArray[np.float64]:
        vib = np.zeros(parts[0].size)
        for c, g, s in zip(parts, self.gains, stds, strict=True):
            vib += (g / s) * c
        return vib

    def prepare(self) -> None:
        """Whole-run stds of every component and of ``v_b`` by streaming passes."""
        if self.std_parts is None:

            def passes() -> Iterator[list[NDArray]]:
                rngs, filters = self._start()
                k0 = 0
                for m in chunk_sizes(self.n, self.pass_chunk):
                    yield self._parts(rngs, filters, self.source_of, m, k0)
                    k0 += m

            self.std_parts = list(streaming_std(passes, self.n, self.exact_std))
            self._check_stds()
        if self.noise_scale is None:
            if self.sc.noise_fraction == 0:
                self.noise_scale = np.float64(0.0)
                return
            _require_chunks(self.p_path, "P")

            def v_b_passes() -> Iterator[tuple[NDArray]]:
                rngs, filters = self._start()
                p_sim = self.p_path.fresh()
                k0 = 0
                for m in chunk_sizes(self.n, self.pass_chunk):
                    parts = self._parts(rngs, filters, self.source_of, m, k0)
                    k0 += m
                    yield (_run(p_sim, self._vib(parts, self.std_parts), "P"),)

            (self.std_v_b,) = streaming_std(v_b_passes, self.n, self.exact_std)
            self.noise_scale = self.sc.noise_fraction * self.std_v_b

    def _check_stds(self) -> None:
        for i, s in enumerate(self.std_parts):
            if not (np.isfinite(s) and s > 0):
                raise ScenarioError(
                    f"components[{i}] is zero over the run (std {s}): its filter passes nothing"
                )

    def start(self, whole: bool) -> None:
        if not whole:
            _require_chunks(self.p_path, "P")
            _require_chunks(self.s_path, "S_D")
        self._rngs, self._filters = self._start()
        self._noise = np.random.default_rng(self._noise_seq)
        self._p = self.p_path.fresh()
        self._s = self.s_path.fresh()

    def produce(self, m: int, position: int) -> ScenarioSignals:
        parts = self._parts(self._rngs, self._filters, self.source_of, m, position)
        if self.std_parts is None:  # the whole run in one chunk
            self.std_parts = [np.std(c) for c in parts]
            self._check_stds()
        vib = self._vib(parts, self.std_parts)
        acc = _run(self._s, vib, "S_D")
        v_b = _run(self._p, vib, "P")
        if self.noise_scale is None:
            self.std_v_b = np.std(v_b)
            self.noise_scale = self.sc.noise_fraction * self.std_v_b
        noise = self.noise_scale * self._noise.standard_normal(m)
        return ScenarioSignals(
            vib=vib,
            a=np.ascontiguousarray(acc, dtype=np.float64),
            v_b=np.ascontiguousarray(v_b, dtype=np.float64),
            n=noise,
            d=v_b + noise,
        )

    def normalisation(self) -> dict[str, Any]:
        return {
            "std_components": tuple(self.std_parts),
            "gains": tuple(self.gains),
            "std_v_b": self.std_v_b,
            "noise_scale": self.noise_scale,
        }


# ------------------------------------------------------------------ records: files and arrays

RECORD_SIGNALS = ("a", "d", "vib", "rro", "nrro")
"""Signals a record may hold: ``a`` and ``d`` required, the others optional."""


@dataclass(frozen=True, eq=False)
class FileScenario:
    """Measured (or externally made) signals from files (``kind = "file"``).

    The record's ``a`` (accelerometer) and ``d`` (PES without feed-forward) are used exactly
    as given (float64); ``vib`` is optional, ``rro`` and ``nrro`` (optional) are added to ``d``.
    Reading is chunk by chunk (:mod:`freqsep.library.signals_io`): ``.npz`` and ``.npy`` keep
    memory flat (memory maps), ``.mat`` and ``.csv`` are read whole. Lengths must agree, and a
    sample rate in the file (or ``fs``) must be the run's. Relative paths are taken from the
    current folder (the TOML loader makes them relative to the config file).

    Attributes
    ----------
    path:
        One .npz, .mat or .csv file holding the signals (and optionally the scalar fs).
    a_path:
        The accelerometer in a file of its own (.npy, or any file holding one array).
    d_path:
        The PES without feed-forward in a file of its own.
    vib_path:
        The vibration in a file of its own (optional).
    rro_path:
        Repeatable runout in a file of its own (optional, added to d).
    nrro_path:
        Non-repeatable runout in a file of its own (optional, added to d).
    a:
        Name of the accelerometer array in path (.npz member, .mat variable, .csv column
        name or number); default 'a'.
    d:
        Name of the PES-without-feed-forward array in path; default 'd'.
    vib:
        Name of the vibration array in path; default 'vib' (used when present).
    rro:
        Name of the RRO array in path; default 'rro' (added to d when present).
    nrro:
        Name of the NRRO array in path; default 'nrro' (added to d when present).
    fs:
        The record's sample rate in Hz, or the name of the scalar holding it in path
        (default: 'fs' when present); checked against the models' sample rate.
    loop:
        Repeat the record when the run is longer than it (otherwise an error).
    rro_hz:
        Frequencies [Hz] of sine runout added to the PES path (see the scenario module).
    rro_amplitude:
        Amplitude of each rro_hz sine (one for all, or one per frequency), PES units.
    nrro_level:
        Standard deviation of white runout added to the PES path, PES units.
    """

    path: str | Path | None = None
    a_path: str | Path | None = None
    d_path: str | Path | None = None
    vib_path: str | Path | None = None
    rro_path: str | Path | None = None
    nrro_path: str | Path | None = None
    a: str | int | None = None
    d: str | int | None = None
    vib: str | int | None = None
    rro: str | int | None = None
    nrro: str | int | None = None
    fs: float | str | None = None
    loop: bool = False
    rro_hz: tuple[float, ...] = ()
    rro_amplitude: float | tuple[float, ...] = 0.0
    nrro_level: float = 0.0

    def __post_init__(self) -> None:
        paths = {s: getattr(self, f"{s}_path") for s in RECORD_SIGNALS}
        if self.path is None and (paths["a"] is None or paths["d"] is None):
            raise ScenarioError(
                "give path (one .npz, .mat or .csv holding a and d) or both a_path and d_path"
            )
        for key in ("path", *(f"{s}_path" for s in RECORD_SIGNALS)):
            v = getattr(self, key)
            if v is not None and not (isinstance(v, (str, Path)) and str(v)):
                raise ScenarioError(f"{key} must be a file path, got {v!r}")
        for s in RECORD_SIGNALS:
            v = getattr(self, s)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (str, int))):
                raise ScenarioError(
                    f"{s} must name the array in path (a name, or a column number), got {v!r}"
                )
        fs = self.fs
        if fs is not None and not isinstance(fs, str) and not (_real(fs) and fs > 0):
            raise ScenarioError(
                f"fs must be the record's sample rate > 0 Hz or the name of the scalar holding "
                f"it, got {fs!r}"
            )
        if not isinstance(self.loop, bool):
            raise ScenarioError(f"loop must be true or false, got {self.loop!r}")
        _check_runout(self)

    @cached_property
    def record(self):
        """The opened :class:`~freqsep.library.signals_io.SignalRecord` (checked once)."""
        from .signals_io import SignalsIOError, open_record

        paths = {s: getattr(self, f"{s}_path") for s in RECORD_SIGNALS}
        names = {s: getattr(self, s) for s in RECORD_SIGNALS if getattr(self, s) is not None}
        try:
            return open_record(
                self.path,
                paths={s: p for s, p in paths.items() if p is not None},
                names=names,
                fs=self.fs,
            )
        except SignalsIOError as exc:
            raise ScenarioError(str(exc)) from None

    @property
    def samples(self) -> int:
        """The record's length (the default run length)."""
        return self.record.length

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the opened record (memory maps, open streams): reopened on use."""
        state = dict(self.__dict__)
        state.pop("record", None)
        return state


class ArrayScenario:
    """Signals given as arrays (or array-likes such as memory maps): ``signals`` maps ``"a"``
    and ``"d"`` (and optionally ``"vib"``, ``"rro"``, ``"nrro"``) to 1-D records of one
    length; ``fs`` their sample rate, checked against the run's if given. Otherwise as
    :class:`FileScenario`."""

    def __init__(
        self,
        signals: Mapping[str, Any],
        *,
        fs: float | None = None,
        loop: bool = False,
        source: str = "signals",
        rro_hz: tuple[float, ...] = (),
        rro_amplitude: float | tuple[float, ...] = 0.0,
        nrro_level: float = 0.0,
    ) -> None:
        from .signals_io import SignalsIOError, record_from_arrays

        missing = [s for s in ("a", "d") if s not in signals]
        if missing:
            raise ScenarioError(f"{source}: signal {missing[0]!r} is missing (need a and d)")
        unknown = set(signals) - set(RECORD_SIGNALS)
        if unknown:
            raise ScenarioError(
                f"{source}: unknown signal {sorted(unknown)[0]!r}; signals are "
                f"{', '.join(RECORD_SIGNALS)}"
            )
        try:
            self.record = record_from_arrays(dict(signals), fs=fs, source=source)
        except SignalsIOError as exc:
            raise ScenarioError(str(exc)) from None
        self.fs = self.record.fs
        self.loop = bool(loop)
        self.rro_hz, self.rro_amplitude, self.nrro_level = rro_hz, rro_amplitude, nrro_level
        _check_runout(self)

    @property
    def samples(self) -> int:
        return self.record.length

    def __repr__(self) -> str:
        return f"ArrayScenario({self.record.source}, {self.samples} samples, fs={self.fs})"


class _RecordSignals:
    """A record (:class:`FileScenario`, :class:`ArrayScenario`) chunk by chunk: the record's
    ``a`` and ``d`` exactly (float64), its runout arrays added to ``d``."""

    def __init__(self, sc, P, S_D, n, fs, seed, method, exact_std, pass_chunk) -> None:
        rec = sc.record
        self.rec = rec
        self.n = n
        self.loop = sc.loop
        if rec.fs is not None and abs(rec.fs - fs) > 1e-9 * fs:
            raise ScenarioError(
                f"{rec.source}: the record's sample rate is {rec.fs:g} Hz but the run's is "
                f"{fs:g} Hz (the models' sample rate)"
            )
        if n > rec.length and not self.loop:
            raise ScenarioError(
                f"{rec.where('a')}: the record holds {rec.length} samples but the run asks for "
                f"{n}: set samples <= {rec.length}, or loop = true to repeat the record"
            )

    prepared = True

    def prepare(self) -> None:
        """Nothing to prepare: a record has no normalisation."""

    def start(self, whole: bool) -> None:
        """Reading starts at the record's first sample."""

    def _read(self, name: str, m: int, position: int) -> NDArray[np.float64]:
        from .signals_io import read_chunk

        x, length = self.rec.arrays[name], self.rec.length
        parts, k, left = [], position % length, m
        while left > 0:
            take = min(left, length - k)
            parts.append(read_chunk(x, k, take))
            left -= take
            k = 0
        out = parts[0] if len(parts) == 1 else np.concatenate(parts)
        if not np.all(np.isfinite(out)):
            bad = int(np.flatnonzero(~np.isfinite(out))[0])
            raise ScenarioError(
                f"{self.rec.where(name)}: sample {(position + bad) % length} is {out[bad]} "
                "(records must be finite)"
            )
        return out

    def produce(self, m: int, position: int) -> ScenarioSignals:
        arrays = self.rec.arrays
        a = self._read("a", m, position)
        d0 = self._read("d", m, position)
        vib = self._read("vib", m, position) if "vib" in arrays else np.zeros(m)
        runout = None
        for name in ("rro", "nrro"):
            if name in arrays:
                r = self._read(name, m, position)
                runout = r if runout is None else runout + r
        if runout is None:
            return ScenarioSignals(vib=vib, a=a, v_b=d0, n=np.zeros(m), d=d0.copy())
        return ScenarioSignals(vib=vib, a=a, v_b=d0, n=runout, d=d0 + runout)

    def normalisation(self) -> dict[str, Any]:
        return {"source": self.rec.source, "record_samples": self.rec.length}
