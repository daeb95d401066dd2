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
"""

from __future__ import annotations

import copy
import math
import numbers
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from .drives.vibration import PASS_CHUNK, chunk_sizes, streaming_std
from .lti import DiscreteLTI, LTIError, Simulator, as_model
from .lti.streaming import LfilterSimulator

__all__ = [
    "ScenarioError",
    "VibrationScenario",
    "BenchmarkScenario",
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
    """

    peaks_hz: tuple[float, ...] = (2000.0, 7000.0, 13000.0, 18000.0)
    q: float = 20.0
    noise_fraction: float = 0.01
    shared_source: bool = True

    def __post_init__(self) -> None:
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
    vibration, ``n`` measurement noise, ``d = v_b + n`` PES without feed-forward.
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
    """

    vib_rms: float = 30.0
    band_hz: tuple[float, float] = (300.0, 12_000.0)
    case: int = 2
    benchmark_noise: bool = True
    pes_scale: float = 1e9

    def __post_init__(self) -> None:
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

    def __init__(self, producer: _PeakedSignals | _BenchmarkSignals) -> None:
        self._producer = producer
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
    scenario: VibrationScenario | BenchmarkScenario,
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
    kind = _BenchmarkSignals if isinstance(scenario, BenchmarkScenario) else _PeakedSignals
    return SignalStream(
        kind(scenario, P, S_D, n, fs, seed, method, bool(exact_std), int(pass_chunk))
    )


def make_signals(
    scenario: VibrationScenario | BenchmarkScenario,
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
