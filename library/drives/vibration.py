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

from dataclasses import dataclass

import numpy as np
import scipy.signal

from freqsep.library import lti

__all__ = [
    "ARM_RADIUS",
    "STRUCTURAL_MODES",
    "VIB_DELAY_SAMPLES",
    "VibrationModel",
    "default_vibration",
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
    before scaling.
    """
    n = int(n)
    if n < 1:
        raise ValueError(f"default_vibration: n must be a positive number of samples, got {n}")
    lo, hi = band_hz
    if not (0 < lo < hi < fs / 2):
        raise ValueError(
            f"default_vibration: band_hz must satisfy 0 < lo < hi < fs/2, got {band_hz}"
        )
    rng = np.random.default_rng(seed)
    sos = scipy.signal.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")
    warm = 2000
    x = scipy.signal.sosfilt(sos, rng.standard_normal(n + warm))[warm:]
    return rms * x / np.std(x)
