"""Vibration path and accelerometer added to the Atsumi benchmark for feed-forward studies.

The benchmark has no vibration sensor: its rotational vibration (RV) is a shaped noise ``df`` added
at the VCM input. On its own that would make the ideal feed-forward trivial (``-1/S_D`` through the
VCM). This module adds, with every number's reasoning stated here, the physical pieces that make the
feed-forward problem of the paper (Pan, Chen, Wang, Horowitz) non-trivial:

1. **Vibration signal** ``vib``: the rotational acceleration of the drive base,
   ``alpha`` [rad/s^2]. In the single-rate drive model it is a sequence at the servo rate ``Ts``
   held constant over each period (zero-order hold). This is an assumption: it makes the paths
   ``P`` and ``S_D`` exact single-rate LTI models; a real vibration is not piecewise constant, but
   above ~10 kHz the vibration is weak and the sensor filters it.

2. **Torque path** (the benchmark's own mechanism). A base rotation leaves the free-floating arm
   behind: relative to the disk the head accelerates by ``-r_h * alpha``. The benchmark plant is
   ``Pcv(s) = Kp (1/s^2 + flexible modes)`` per VCM input unit, so the equivalent VCM-input
   disturbance is ``df = -(r_h / Kp) * alpha`` and the head moves by ``Pcv(s) df``.
   ``r_h = ARM_RADIUS = 0.045 m`` is the pivot-to-head distance of a 3.5-inch drive (7200 rpm,
   482 kTPI: the class the benchmark describes); the arm of such drives is 45-50 mm long.
   The benchmark's own ``df`` then corresponds to ``alpha = -df Kp / r_h``: its standard
   deviation (2.0e-9 VCM units) is 1.7 rad/s^2 RMS, a mild desktop level; drives for loaded racks
   are specified and tested at 10-50 rad/s^2 RMS, hence the default level of item 7.

3. **Structural path** ``G_s(s) = -r_h * sum_i gamma_i / (s^2 + 2 zeta_i w_i s + w_i^2)``
   [m per rad/s^2]: the base motion also excites, through the inertia of the moving parts and of
   the casting, modes that the VCM coil force excites differently or not at all. ``gamma_i`` is the
   modal participation relative to the rigid-body response (quasi-static deflection
   ``gamma_i * r_h * alpha / w_i^2``). Modes (``STRUCTURAL_MODES``):

   ====== ====== ====== ==========================================================================
   f [Hz] zeta   gamma  what it stands for
   ====== ====== ====== ==========================================================================
   1450   0.03   0.20   base-casting / drive-on-mount rocking: moves the spindle (disk) relative to
                        the pivot; such modes of 3.5-inch drives in sleds lie at 1-2 kHz
   3200   0.02   0.12   disk-pack / spindle rocking: in-plane relative motion of the track under
                        the head (spindle rocking modes of multi-disk packs lie at 2-4 kHz)
   4600   0.015  0.08   E-block / pivot-bearing translation ("system mode") under base
                        excitation, below the 5.3 kHz coil-driven butterfly mode of the benchmark
   7400   0.01   0.05   suspension / head-gimbal sway excited by base motion (lightly damped,
                        small participation)
   ====== ====== ====== ==========================================================================

   The damping ratios are the usual 1-3 % of metal structures (the benchmark's own VCM modes have
   1-4 %). Near a resonance the structural response is ``gamma_i / (2 zeta_i)`` = 2.5-3.3 times the
   rigid-body response, so ``P`` differs clearly from ``R`` in 1-8 kHz.

4. **Propagation delay** ``VIB_DELAY_SAMPLES = 30`` (595 us) from the accelerometer to the head
   paths. The accelerometer sits where the vibration enters the drive (at the mounting rail of the
   sled, as rack-level feed-forward sensors do), and the vibration reaches the actuator pivot as
   bending waves in the casting and the sled: their group velocity in 2-3 mm aluminium or steel
   sheet is 50-140 m/s at 1-5 kHz (``c_g = 2 sqrt(w) (D / rho h)^(1/4)``,
   ``D = E h^3 / (12 (1 - nu^2))``), i.e. 70-600 us over the 1-3 cm from such a sensor to the
   pivot. The model takes the long end, 595 us (30 samples), as a pure (non-dispersive) delay, a
   simplification. It puts the drive in the regime of the paper's measured models, whose ideal
   feed-forward ``-P / (S_D R)`` has about 27 samples of causal margin: a frequency-separation
   controller filters the accelerometer through a linear-phase bank (32 samples of delay for 65
   taps), so with the short end (79 us, 4 samples) its structure bound falls to about 0.2 dB
   (measured, case 2) although a causal full-band FIR on ``a`` would still reach about 19 dB.
   Measured earlier with 4 samples (case 2, default vibration, least-squares FIR on ``a`` through
   the VCM only, 256 taps): causal 19.2 dB PES reduction against 17.6 dB for taps at lags
   -32..223; without the delay the causal FIR reaches only 6.7 dB against 17.7 dB.

5. **Accelerometer** ``S_D``: output in rad/s^2 (a calibrated angular-acceleration sensor, unit
   gain in its pass band), the series of

   * a charge-amplifier high-pass ``s / (s + 2 pi 10 Hz)``: piezoelectric sensors are AC-coupled,
     corner frequencies of a few Hz to tens of Hz are usual;
   * the seismic resonance ``w_n^2 / (s^2 + 2 zeta w_n s + w_n^2)``, ``f_n = 24 kHz``,
     ``zeta = 0.03`` (Q about 17): small piezoelectric shock/vibration sensors used in drives have
     mounted resonances of 20-30 kHz and little damping;
   * a 2nd-order Butterworth anti-alias low-pass at 12 kHz (Sallen-Key, 0.48 x Nyquist);
   * a zero-order hold at ``Ts`` (the held vibration) and a one-sample conversion delay ``z^-1``
     (the sample converted at ``k Ts`` is available to the controller at ``(k + 1) Ts``).

6. **What the accelerometer does not see**: the fan-induced vibration (acoustic/aerodynamic,
   acting at the head) and the RRO (written-in track runout) of the benchmark. They are noise for
   the feed-forward.

7. **Default vibration** (:func:`default_vibration`): Gaussian white noise through a 2nd-order
   Butterworth band-pass 300 Hz - 12 kHz (discretised at ``Ts``), scaled to
   ``DEFAULT_VIB_RMS = 30 rad/s^2`` RMS (a heavy rack environment). Measured on case 2 with
   feed-forward off (seed 0, 1 s after the 0.1 s transient): the vibration's PES is 6.7 nm RMS
   against 2.6 nm for all benchmark disturbances together (RRO, fan, benchmark RV); in
   0.5-10 kHz its PES power is 8.6 dB above theirs (8.2 / 8.3 dB for cases 1 / 3). Per
   1/3-octave band it dominates from 0.5 to 5 kHz (by 8-32 dB) and at 10 kHz (+10 dB); the
   6.3 kHz band (-9 dB) and the 8 kHz band (-1.5 dB) stay dominated by the benchmark's fan
   modes at 5.85 and 6.66 kHz, which the accelerometer does not see.

The per-case 3-sigma reproduction of the benchmark uses the benchmark disturbances only (no
``vib``, no structural path): the benchmark's RV is kept exactly as specified, at the VCM input.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.signal
from numba import njit

from freqsep.library import lti

__all__ = [
    "ARM_RADIUS",
    "STRUCTURAL_MODES",
    "VIB_DELAY_SAMPLES",
    "VibrationModel",
    "default_vibration",
    "default_vibration_stream",
    "VibrationStream",
    "PairwiseSum",
    "streaming_std",
    "chunk_sizes",
    "DEFAULT_VIB_RMS",
]

ARM_RADIUS = 0.045
"""Pivot-to-head distance r_h [m] of a 3.5-inch drive (see the module docstring, item 2)."""

STRUCTURAL_MODES = (
    (1450.0, 0.03, 0.20),
    (3200.0, 0.02, 0.12),
    (4600.0, 0.015, 0.08),
    (7400.0, 0.01, 0.05),
)
"""(f_Hz, zeta, gamma) of the base-excited structural modes (module docstring, item 3)."""

VIB_DELAY_SAMPLES = 30
"""Propagation delay from the accelerometer to the head paths, in servo samples (item 4)."""

ACC_HIGHPASS_HZ = 10.0
ACC_RESONANCE_HZ = 24_000.0
ACC_RESONANCE_ZETA = 0.03
ACC_ANTIALIAS_HZ = 12_000.0
ACC_CONVERSION_DELAY = 1

DEFAULT_VIB_RMS = 30.0
"""RMS of the default vibration [rad/s^2] (item 7)."""
DEFAULT_VIB_BAND_HZ = (300.0, 12_000.0)


@dataclass(frozen=True)
class VibrationModel:
    """Parameters of the vibration paths and of the accelerometer (module docstring)."""

    arm_radius: float = ARM_RADIUS
    structural_modes: tuple[tuple[float, float, float], ...] = STRUCTURAL_MODES
    delay_samples: int = VIB_DELAY_SAMPLES
    acc_highpass_hz: float = ACC_HIGHPASS_HZ
    acc_resonance_hz: float = ACC_RESONANCE_HZ
    acc_resonance_zeta: float = ACC_RESONANCE_ZETA
    acc_antialias_hz: float = ACC_ANTIALIAS_HZ
    acc_conversion_delay: int = ACC_CONVERSION_DELAY

    def torque_gain(self, kp_vcm: float) -> float:
        """VCM-input disturbance per unit base angular acceleration: ``df = -(r_h/Kp) alpha``."""
        return -self.arm_radius / kp_vcm

    def structural_path(self) -> lti.ContinuousStateSpace:
        """``G_s(s) = -r_h sum_i gamma_i / (s^2 + 2 zeta_i w_i s + w_i^2)`` [m per rad/s^2]."""
        return lti.modal(self.structural_modes, gain=-self.arm_radius)

    def accelerometer_analog(self) -> lti.ContinuousStateSpace:
        """Continuous sensor chain: high-pass, seismic resonance, anti-alias Butterworth."""
        wh = 2 * np.pi * self.acc_highpass_hz
        wn = 2 * np.pi * self.acc_resonance_hz
        zn = self.acc_resonance_zeta
        wa = 2 * np.pi * self.acc_antialias_hz
        hp = lti.ContinuousStateSpace.from_tf([1.0, 0.0], [1.0, wh])
        seis = lti.ContinuousStateSpace.from_tf([wn * wn], [1.0, 2 * zn * wn, wn * wn])
        aa = lti.ContinuousStateSpace.from_tf([wa * wa], [1.0, np.sqrt(2.0) * wa, wa * wa])
        return hp.balanced().then(seis.balanced()).then(aa.balanced())

    def accelerometer(self, fs: float) -> lti.DiscreteStateSpace:
        """``S_D(z) = z^-d * ZOH{analog chain}`` at ``fs`` [rad/s^2 per rad/s^2]."""
        analog = self.accelerometer_analog().c2d(fs)
        return lti.series(analog, lti.delay(self.acc_conversion_delay, fs))


PASS_CHUNK = 2**18
"""Samples per chunk of the passes that compute whole-run normalisations (2 MB of float64)."""

_WARMUP = 2000  # filter start-up samples that default_vibration draws and discards
_PW_BLOCK = 128  # numpy's PW_BLOCKSIZE: pairwise sums end in blocks of at most 128 elements
_PW_STACK = 64  # depth of the pairwise tree: log2(n / 64) + 1 < 64 for any int64 n


@njit(cache=True)
def _pairwise_leaf(a, o, n):  # pragma: no cover - compiled
    """numpy's sum of ``a[o:o+n]``, ``n <= 128``: 8 interleaved accumulators, then the rest."""
    if n < 8:
        res = -0.0
        for k in range(n):
            res += a[o + k]
        return res
    r0 = a[o]
    r1 = a[o + 1]
    r2 = a[o + 2]
    r3 = a[o + 3]
    r4 = a[o + 4]
    r5 = a[o + 5]
    r6 = a[o + 6]
    r7 = a[o + 7]
    i = 8
    stop = n - n % 8
    while i < stop:
        r0 += a[o + i]
        r1 += a[o + i + 1]
        r2 += a[o + i + 2]
        r3 += a[o + i + 3]
        r4 += a[o + i + 4]
        r5 += a[o + i + 5]
        r6 += a[o + i + 6]
        r7 += a[o + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[o + i]
        i += 1
    return res


@njit(cache=True)
def _pairwise_feed(x, sizes, phases, lefts, meta, buf, out):  # pragma: no cover - compiled
    """Feed ``x`` into the pairwise tree whose pending frames are on the stack.

    Frame ``t`` sums ``sizes[t]`` samples; ``phases[t]``: 0 not split yet, 1 left half running,
    2 right half running (``lefts[t]`` holds the left sum). ``meta = [depth, fill]``: stack
    depth and samples of the current leaf held in ``buf``. ``out[0]`` receives the total when
    the stack empties. Returns the number of samples of ``x`` consumed.
    """
    n_x = x.shape[0]
    i = 0
    depth = meta[0]
    fill = meta[1]
    while depth > 0:
        t = depth - 1
        s = sizes[t]
        if s > 128:  # numpy: n2 = n / 2 rounded down to a multiple of 8, left then right
            h = s // 2
            h -= h % 8
            phases[t] = 1
            sizes[depth] = h
            phases[depth] = 0
            depth += 1
            continue
        if fill == 0 and n_x - i >= s:
            v = _pairwise_leaf(x, i, s)
            i += s
        else:
            take = min(s - fill, n_x - i)
            for k in range(take):
                buf[fill + k] = x[i + k]
            fill += take
            i += take
            if fill < s:
                break
            v = _pairwise_leaf(buf, 0, s)
            fill = 0
        depth -= 1  # the leaf is summed: hand its value up
        while depth > 0:
            t = depth - 1
            if phases[t] == 1:
                lefts[t] = v
                phases[t] = 2
                h = sizes[t] // 2
                h -= h % 8
                sizes[depth] = sizes[t] - h
                phases[depth] = 0
                depth += 1
                break
            v = lefts[t] + v
            depth -= 1
        if depth == 0:
            out[0] = v
    meta[0] = depth
    meta[1] = fill
    return i


class PairwiseSum:
    """``numpy.add.reduce`` of an ``n``-sample float64 sequence fed in chunks, bit for bit.

    numpy sums a float64 array pairwise (``pairwise_sum`` in ``loops_utils.h.src``): it splits
    ``n`` into ``n2 = n // 2`` rounded down to a multiple of 8 and ``n - n2`` until at most 128
    elements, which it sums with 8 interleaved accumulators, and adds the result to the identity
    0.0. The tree depends only on ``n``, so this class walks the same tree over the chunks (a
    stack of at most 64 partial sums and one 128-sample buffer): the total does not depend on
    the chunking and equals ``np.sum`` of the whole sequence to the bit (tests check it against
    the installed numpy). ``add(chunk)``, then ``value()`` once all ``n`` samples are in.
    """

    def __init__(self, n: int) -> None:
        self.n = int(n)
        if self.n < 0:
            raise ValueError(f"PairwiseSum: n must be >= 0 samples, got {n}")
        self.count = 0
        self._sizes = np.zeros(_PW_STACK, dtype=np.int64)
        self._sizes[0] = self.n
        self._phases = np.zeros(_PW_STACK, dtype=np.int64)
        self._lefts = np.zeros(_PW_STACK)
        self._meta = np.array([1 if self.n > 0 else 0, 0], dtype=np.int64)
        self._buf = np.zeros(_PW_BLOCK)
        self._out = np.zeros(1)

    def add(self, x: np.ndarray) -> None:
        """Feed the next samples (any length, 0 included; at most ``n`` in all)."""
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        if self.count + x.size > self.n:
            raise ValueError(
                f"PairwiseSum: {self.count + x.size} samples fed to a sum of n = {self.n}"
            )
        _pairwise_feed(x, self._sizes, self._phases, self._lefts, self._meta, self._buf, self._out)
        self.count += x.size

    def value(self) -> np.float64:
        """The sum; every one of the ``n`` samples must have been fed."""
        if self.count != self.n:
            raise ValueError(f"PairwiseSum: {self.count} of n = {self.n} samples fed")
        return np.float64(0.0) + (self._out[0] if self.n else np.float64(0.0))


def streaming_std(
    chunks: Callable[[], Iterable[Sequence[np.ndarray]]], n: int, exact: bool = True
) -> tuple[np.float64, ...]:
    """``np.std`` (population, mean removed) of signals of ``n`` samples given chunk by chunk.

    ``chunks()`` yields, per chunk, one array per signal, ``n`` samples in all, and must yield
    the same numbers every time it is called (regenerate them from the same seed and zero filter
    state). ``exact=True`` calls it twice and repeats numpy's arithmetic (``_var``: pairwise sum
    divided by ``n``; ``x - mean`` squared, pairwise sum divided by ``n``; square root), so the
    result equals ``np.std`` of the concatenation bit for bit. ``exact=False`` calls it once and
    combines per-chunk means and sums of squared deviations (Chan, Golub and LeVeque): a few
    1e-16 relative from ``np.std``, not bit for bit.
    """
    n = int(n)
    if exact:
        sums: list[PairwiseSum] | None = None
        for chunk in chunks():
            if sums is None:
                sums = [PairwiseSum(n) for _ in chunk]
            for acc, x in zip(sums, chunk, strict=True):
                acc.add(x)
        if sums is None:
            raise ValueError("streaming_std: chunks() yielded nothing")
        means = [acc.value() / n for acc in sums]
        squares: list[PairwiseSum] = [PairwiseSum(n) for _ in sums]
        for chunk in chunks():
            for acc, x, mu in zip(squares, chunk, means, strict=True):
                acc.add(np.square(np.subtract(np.asarray(x, dtype=np.float64), mu)))
        return tuple(np.sqrt(acc.value() / n) for acc in squares)
    stats: list[list] | None = None  # per signal: [count, mean, sum of squared deviations]
    for chunk in chunks():
        if stats is None:
            stats = [[0, np.float64(0.0), np.float64(0.0)] for _ in chunk]
        for st, x in zip(stats, chunk, strict=True):
            x = np.asarray(x, dtype=np.float64)
            if x.size == 0:
                continue
            mu = np.mean(x)
            m2 = np.sum(np.square(x - mu))
            k, mean, M2 = st
            tot = k + x.size
            delta = mu - mean
            st[:] = [
                tot,
                mean + delta * (x.size / tot),
                M2 + m2 + delta * delta * (k * x.size / tot),
            ]
    if stats is None:
        raise ValueError("streaming_std: chunks() yielded nothing")
    for st in stats:
        if st[0] != n:
            raise ValueError(f"streaming_std: chunks() gave {st[0]} samples, expected n = {n}")
    return tuple(np.sqrt(st[2] / n) for st in stats)


def chunk_sizes(n: int, size: int) -> Iterable[int]:
    """``size, size, ..., rest``: the lengths of the chunks that cover ``n`` samples."""
    size = int(size)
    if size < 1:
        raise ValueError(f"chunk size must be >= 1 sample, got {size}")
    for start in range(0, int(n), size):
        yield min(size, int(n) - start)


class _BandNoise:
    """``sosfilt(sos, N(0, 1))`` from a copy of ``rng``, the first ``warmup`` outputs dropped."""

    def __init__(self, sos: np.ndarray, rng: np.random.Generator, warmup: int) -> None:
        self.sos = sos
        self.rng = copy.deepcopy(rng)
        self.zi = np.zeros((sos.shape[0], 2))
        self.draw(warmup)

    def draw(self, m: int) -> np.ndarray:
        x, self.zi = scipy.signal.sosfilt(self.sos, self.rng.standard_normal(m), zi=self.zi)
        return x


class VibrationStream:
    """:func:`default_vibration` chunk by chunk: ``next(m)`` returns the next ``m`` samples.

    The chunks of any chunking, concatenated, equal ``default_vibration(n, fs, seed, rms,
    band_hz)`` bit for bit. Its scale ``rms / std(x)`` needs the std of the whole run: when the
    first chunk is the whole run it is taken from that chunk (``np.std``); otherwise
    :attr:`std` regenerates ``x`` from the seed in chunks of ``pass_chunk`` samples first (two
    passes, bit-identical to ``np.std``; one pass with ``exact_std=False``, a few 1e-16
    relative). Memory is O(chunk) whatever ``n``.
    """

    def __init__(
        self,
        n: int,
        fs: float,
        seed: int = 0,
        rms: float = DEFAULT_VIB_RMS,
        band_hz: tuple[float, float] = DEFAULT_VIB_BAND_HZ,
        *,
        exact_std: bool = True,
        pass_chunk: int = PASS_CHUNK,
    ) -> None:
        n = int(n)
        if n < 1:
            raise ValueError(f"default_vibration: n must be a positive number of samples, got {n}")
        lo, hi = band_hz
        if not (0 < lo < hi < fs / 2):
            raise ValueError(
                f"default_vibration: band_hz must satisfy 0 < lo < hi < fs/2, got {band_hz}"
            )
        self.n = n
        self.fs = fs
        self.rms = rms
        self.exact_std = bool(exact_std)
        self.pass_chunk = int(pass_chunk)
        self.sos = scipy.signal.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")
        self._rng = np.random.default_rng(seed)  # never drawn from: every pass copies it
        self._std: np.float64 | None = None
        self._source: _BandNoise | None = None
        self.position = 0

    @property
    def remaining(self) -> int:
        """Samples not yet returned by :meth:`next`."""
        return self.n - self.position

    @property
    def std_known(self) -> bool:
        """True once :attr:`std` is known (computed by passes or from a whole-run chunk)."""
        return self._std is not None

    @property
    def std(self) -> np.float64:
        """``np.std`` of the unscaled band-passed noise over the whole run (computed once)."""
        if self._std is None:

            def passes() -> Iterable[tuple[np.ndarray]]:
                src = _BandNoise(self.sos, self._rng, _WARMUP)
                for m in chunk_sizes(self.n, self.pass_chunk):
                    yield (src.draw(m),)

            (self._std,) = streaming_std(passes, self.n, self.exact_std)
        return self._std

    def next(self, m: int) -> np.ndarray:
        """The next ``m`` samples [rad/s^2] (``0 <= m <= remaining``)."""
        m = int(m)
        if not 0 <= m <= self.remaining:
            raise ValueError(f"next: m must be in [0, remaining = {self.remaining}], got {m}")
        if m == 0:
            return np.zeros(0)
        if self._source is None:
            self._source = _BandNoise(self.sos, self._rng, _WARMUP)
        x = self._source.draw(m)
        if self._std is None and m == self.n:
            self._std = np.std(x)
        self.position += m
        return self.rms * x / self.std


def default_vibration_stream(
    n: int,
    fs: float,
    seed: int = 0,
    rms: float = DEFAULT_VIB_RMS,
    band_hz: tuple[float, float] = DEFAULT_VIB_BAND_HZ,
    *,
    exact_std: bool = True,
    pass_chunk: int = PASS_CHUNK,
) -> VibrationStream:
    """:func:`default_vibration` as a :class:`VibrationStream` (``.next(m)``, ``.remaining``)."""
    return VibrationStream(n, fs, seed, rms, band_hz, exact_std=exact_std, pass_chunk=pass_chunk)


def default_vibration(
    n: int,
    fs: float,
    seed: int = 0,
    rms: float = DEFAULT_VIB_RMS,
    band_hz: tuple[float, float] = DEFAULT_VIB_BAND_HZ,
) -> np.ndarray:
    """Default base angular acceleration [rad/s^2] at ``fs``: band-passed Gaussian noise.

    ``v = rms * x / std(x)``, ``x = sosfilt(butter(2, band_hz, 'bandpass'), N(0, 1))`` with
    ``numpy.random.default_rng(seed)``; the first 2000 samples of filter transient are discarded
    before scaling. :func:`default_vibration_stream` gives the same samples chunk by chunk.
    """
    return VibrationStream(n, fs, seed, rms, band_hz).next(n)
