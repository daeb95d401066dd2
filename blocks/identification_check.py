"""IdentificationCheck: a region's identified model judged online against an independent one."""

from __future__ import annotations

import numpy as np

from .base import Block, Port, fail, float_array, kernel, positive_float, whole
from .values import as_array

POOR_MODEL_ERROR = 0.8
"""Default threshold on the in-band model error (median of ``|R_hat X - G| / |G|``): above it a
region's model is too poor to adapt its controller through. Where ``|R_hat / R - 1| < 1`` the
phase of R_hat is within 90 degrees of R's, the condition under which a filtered-x update
converges; a median of 0.8 leaves room for the frequencies above the median and for G's own
error. Measured: the identified models of the robustness study's 60 runs (both drives) give
0.07-0.65 online, those of the paper's scenario 0.10-0.42 (0.07-0.38 against the true R);
under-modelled ones (nA = nB = 1, the paper's scenario) 0.94-1.01, and adapted through they
made their bands 18-22 dB worse than no control. A G that the excitation cannot make
significant against the PES (a level far too low) gives about 1: a model that cannot be
verified is not used either."""

G_NOISE_MAX = 1.0
"""Default threshold on G's own noise ratio, ``sqrt(T) noise / median |G|`` over the band (the
predicted error of G's response from its noise, relative to the response; ``noise`` from
:class:`~freqsep.blocks.CrossCorrelationIdentifier`, an upper bound): above it G is not
significant and is not filtered through (the joint phase leaves the region out). Measured on
the authors' models with two peaks drifting apart and region 1 without vibration: a G made
from region 1's own, automatic, excitation alone read 7.3-7.6 (its response 2-2.2 times the
true R off in band, and a joint FxRLS through it diverged); pooled over the actuator's regions
0.24-0.25 (0.07-0.08 off); the other regions 0.02-0.29."""


@kernel
def _check_output(k, p, s, adapt):
    significant = 0.0 if s.noisy[0] == 1 else 1.0
    if s.poor[0] == 1:
        return (0.0, significant)
    return (adapt, significant)


@kernel
def _response(coef, first, n, z):
    """``sum_{j < n} coef[first + j] z^(j + 1)``: a polynomial in ``z = exp(-i w)`` without
    its constant term."""
    acc = 0.0 + 0.0j
    power = z
    for j in range(n):
        acc += coef[first + j] * power
        power *= z
    return acc


@kernel
def _model_error(p, s, theta, g):
    """Median over the band's frequencies of ``|R_hat(w) X(w) - G(w)| / |G(w)|``, with
    ``R_hat = B / A``, ``A = 1 - sum theta_A,j z^j``, ``B = sum theta_B,j z^j``, ``z = e^-iw``."""
    th = as_array(theta, s.theta_buf)
    G = as_array(g, s.g_buf)
    n_a, n_b = p.orders[0], p.orders[1]
    err = s.errors
    for m in range(p.w.shape[0]):
        z = np.exp(-1j * p.w[m])
        den = 1.0 - _response(th, 0, n_a, z)
        num = _response(th, n_a, n_b, z)
        gm = G[0] + _response(G, 1, G.shape[0] - 1, z)
        s.g_mag[m] = abs(gm)  # for _noise_ratio
        model = num / den * (p.x_re[m] + 1j * p.x_im[m])
        err[m] = abs(model - gm) / abs(gm) if abs(gm) > 0.0 else np.inf
    return _median_in_place(err)


@kernel
def _median_in_place(err):
    # insertion sort of the few points, then the median (kernels do not allocate)
    for i in range(1, err.shape[0]):
        v = err[i]
        j = i - 1
        while j >= 0 and err[j] > v:
            err[j + 1] = err[j]
            j -= 1
        err[j + 1] = v
    h = err.shape[0] // 2
    if err.shape[0] % 2 == 1:
        return err[h]
    return 0.5 * (err[h - 1] + err[h])


@kernel
def _noise_ratio(s, noise):
    """``sqrt(T) noise / median_m |G(w_m)|``: the error that G's own noise puts on its response
    over the band, relative to the response (``|G(w_m)|`` as :func:`_model_error` left it)."""
    med = _median_in_place(s.g_mag)
    return np.sqrt(s.g_buf.shape[0]) * noise / med if med > 0.0 else np.inf


@kernel(inline=False)
def _judge(p, s, theta, g, noise):
    """The evaluation. Compiled on its own: it runs once per ``every`` identifying samples, and
    inlined it would make the graph's loop body larger for nothing."""
    e = _model_error(p, s, theta, g)
    s.error[0] = e if np.isfinite(e) else p.threshold[0] * 1e6
    s.poor[0] = 1 if not s.error[0] <= p.threshold[0] else 0
    r = _noise_ratio(s, noise)
    s.noise_ratio[0] = r if np.isfinite(r) else p.noise_max[0] * 1e6
    s.noisy[0] = 1 if not s.noise_ratio[0] <= p.noise_max[0] else 0
    s.checks[0] += 1


@kernel
def _check_update(k, p, s, adapt, theta, g, identify, noise):
    on = identify > 0.5
    if on:
        s.count[0] += 1
        if s.count[0] % p.every[0] == 0:
            _judge(p, s, theta, g, noise)
    elif s.was_on[0] == 1:  # the identification just ended: its final model
        _judge(p, s, theta, g, noise)
    s.was_on[0] = 1 if on else 0


class IdentificationCheck(Block):
    """A region's identified model checked against an independent FIR model of the same plant,
    and the region's adaptation withheld while it is poor.

    In-band model error, over M frequencies ``w_m`` spanning the region's band::

        err = median_m |R_hat(w_m) X(w_m) - G(w_m)| / |G(w_m)|,    R_hat = B / A

    from the identifier's ``theta = [theta_A, theta_B, ...]`` (``A = 1 - sum_j theta_A,j z^-j``,
    ``B = sum_j theta_B,j z^-j``, :class:`~freqsep.blocks.SubbandIdentifier`) and the
    cross-correlation model ``G`` (:class:`~freqsep.blocks.CrossCorrelationIdentifier`: the
    response of the PES to the unit excitation sequence, independent of the vibration and of
    the ARX model's structure). ``X`` is the excitation's own filter between the unit sequence
    and the actuator (1 for a white excitation; the region's bank filter for a band-limited
    one). ``err`` is evaluated every ``every`` samples while ``identify > 0.5`` and when the
    identification ends; while ``err > threshold`` (:data:`POOR_MODEL_ERROR`) the region is
    *poor*: the output ``enable`` is 0, else it is the scheduler's ``adapt``::

        enable(k) = adapt(k)   if err <= threshold (or not yet evaluated)
                    0          otherwise

    The same evaluation judges G itself: its noise ratio ``sqrt(T) noise / median_m |G(w_m)|``
    (``noise`` the per-tap standard deviation of G's estimate, input ``noise``) is the error
    its own noise puts on G's response, relative to it. The output ``significant`` is 1 while
    it is at most ``noise_max`` (:data:`G_NOISE_MAX`; 1 before any evaluation), else 0: for the
    users of ``G`` (the joint phase filters through it; through a G that is noise a joint
    FxRLS diverges). A poor region with a significant G has a wrong ``R_hat``.

    Ports: inputs ``adapt`` (feedthrough), ``theta`` (width of the identifier's theta),
    ``g`` (width T), ``identify`` and ``noise`` (no feedthrough); outputs ``enable`` and
    ``significant``. State ``error`` (the last err), ``poor`` (1 while poor),
    ``noise_ratio`` (the last noise ratio), ``noisy`` (1 while G is not significant),
    ``checks`` (evaluations so far).
    """

    output_kernel = _check_output
    update_kernel = _check_update

    def __init__(
        self,
        n_a: int,
        n_b: int,
        n_theta: int,
        taps: int,
        band_hz: tuple[float, float],
        *,
        fs: float,
        points: int = 64,
        every: int = 5_000,
        threshold: float = POOR_MODEL_ERROR,
        noise_max: float = G_NOISE_MAX,
        excitation_filter=None,
    ) -> None:
        self.n_a = whole(self, "n_a", n_a, 1)
        self.n_b = whole(self, "n_b", n_b, 1)
        n_theta = whole(self, "n_theta", n_theta, self.n_a + self.n_b)
        taps = whole(self, "taps", taps, 1)
        fs = positive_float(self, "fs", fs)
        points = whole(self, "points", points, 1)
        every = whole(self, "every", every, 1)
        threshold = positive_float(self, "threshold", threshold)
        noise_max = positive_float(self, "noise_max", noise_max)
        lo, hi = (float(b) for b in band_hz)
        if not 0.0 <= lo < hi:
            raise fail(self, "band_hz", "(lo, hi) with 0 <= lo < hi (Hz)", band_hz)
        f = np.linspace(max(lo, 1.0), min(hi, 0.999 * fs / 2), points)
        w = 2 * np.pi * f / fs
        if excitation_filter is None:
            x = np.ones(points, dtype=complex)
        else:
            h = float_array(self, "excitation_filter", excitation_filter, ndim=1)
            x = np.polynomial.polynomial.polyval(np.exp(-1j * w), h)
        self.band_hz, self.freqs = (lo, hi), f
        super().__init__(
            inputs=[
                Port("adapt", 1, feedthrough=True),
                Port("theta", n_theta, feedthrough=False),
                Port("g", taps, feedthrough=False),
                Port("identify", 1, feedthrough=False),
                Port("noise", 1, feedthrough=False),
            ],
            outputs=[Port("enable", 1), Port("significant", 1)],
            params={
                "w": w,
                "x_re": np.ascontiguousarray(x.real),
                "x_im": np.ascontiguousarray(x.imag),
                "orders": np.array([self.n_a, self.n_b], dtype=np.int64),
                "every": np.array([every], dtype=np.int64),
                "threshold": np.array([threshold]),
                "noise_max": np.array([noise_max]),
            },
            state={
                "error": np.zeros(1),
                "poor": np.zeros(1, dtype=np.int64),
                "noise_ratio": np.zeros(1),
                "noisy": np.zeros(1, dtype=np.int64),
                "checks": np.zeros(1, dtype=np.int64),
                "count": np.zeros(1, dtype=np.int64),
                "was_on": np.zeros(1, dtype=np.int64),
                "errors": np.zeros(points),
                "g_mag": np.zeros(points),
                "theta_buf": np.zeros(n_theta),
                "g_buf": np.zeros(taps),
            },
            fs=fs,
        )
