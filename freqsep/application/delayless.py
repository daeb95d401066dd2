"""The delayless subband controller (``algorithm = "delayless"``): FREQ_SEPA's identification,
with a full-band FIR per actuator in the signal path instead of the subband ``W_i``.

:func:`delayless_spec` turns a FREQ_SEPA spec into the delayless one; the graph is then
:func:`~freqsep.application.builder.frequency_separation`'s, with every region's controller a
part ``W^(i) = V_i c_i`` of its actuator's full-band filter (:func:`delayless_controller`;
by default :class:`~freqsep.blocks.DelaylessRegionFxRLS`)::

    u_act(k) = sum_{i of act} W^(i)(k-1)^T [a(k), ..., a(k-L+1)]
    every 4 samples: c_i <- c_i - RLS gain(V_i^T phi_i) e_m,   phi_i = [x_i(k), ..., x_i(k-L+1)]
    e_m = e_i - R_hat_i H_i u_act + W_act^T phi_i               (modified filtered-x error)

with ``x_i = R_hat_i H_i a`` through the region's identified ARX model, ``e_i = H_i e`` and
``V_i`` the region's band basis (:func:`band_basis`): no weight transform, no bank delay in
the control path. The schedule is the tracking one: the regions are identified one after
the other (``warmup`` samples each, with their excitation, as FREQ_SEPA does), each region's
part starts adapting when its model is ready and keeps adapting (``dwell`` samples before the
next region's identification starts), so the whole schedule takes ``n_regions (warmup +
dwell)`` samples. Each part is supervised on its own band (:mod:`freqsep.blocks.supervision`);
with ``watch`` (the RLS parts, :data:`DEFAULT_WATCH`) it also watches the other bands for its
spill, verified by probes, probes again after ``recheck`` good windows, and a
:class:`~freqsep.blocks.PlantWatch` judges all parts together by probes with all of them off.
:func:`mapped_bound_db` is the structure's own least-squares bound.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import scipy.linalg

from .. import blocks
from .builder import region_filters, supervisor_options, variant
from .spec import FreqSepSpec, SpecError

DEFAULT_TAPS = 64
"""Taps of each region's part ``W^(i)`` (so of the full-band filter of each actuator)."""

DEFAULT_MU = 0.002
"""NLMS step of each region's part."""

DEFAULT_LEAK = 0.001
"""Leak of each region's NLMS part, per unit step
(:class:`~freqsep.blocks.DelaylessRegionController`)."""

DEFAULT_DWELL = 20_000
"""Samples between a region's controller start and the next region's identification."""

DEFAULT_BAND_FLOOR_DB = -30.0
"""The band basis keeps the directions whose white-input power through the region's filter is
at least this far below the strongest (see :func:`band_basis`)."""

DEFAULT_PROJECT_EVERY = 16
"""Adapting samples between two projections of a region's part onto its band basis (NLMS)."""

DEFAULT_LAM = 0.9999
"""Forgetting factor of a region part's RLS, per update."""

DEFAULT_P0 = 100.0
"""Initial covariance of a region part's RLS, in units of the inverse regressor power."""

DEFAULT_WATCH = True
"""Whether the region parts take FREQ_SEPA's band watch, probes, rechecks and PlantWatch: on by
default, since unwatched the drifting peak ends worse than no control (-1.01 dB on the
authors' models); watched it ends at 0.00 dB (the PlantWatch switches the parts off) and the
stationary cases cost 0.1-2.8 dB, mostly the rechecks' probes (see the README, "The delayless
subband controller")."""

DEFAULT_RECHECK = 16
"""With ``watch``: good supervision windows after which a region part's supervisor probes
anyway (the baseline it judges by may be stale; :mod:`freqsep.blocks.supervision`, rechecks):
the parts keep adapting through models that a drifting vibration can leave wrong."""

DEFAULT_EVERY = 4
"""Samples between two RLS updates of a region part (the bands' decimation ratio)."""


def _band_correlation(h: np.ndarray, n_taps: int) -> np.ndarray:
    """``E[phi phi^T]`` of the last ``n_taps`` samples of ``h`` applied to unit white noise
    (Toeplitz, from the autocorrelation of ``h``)."""
    h = np.asarray(h, dtype=np.float64)
    r = np.correlate(h, h, mode="full")[h.size - 1 :]
    c = np.zeros(n_taps)
    c[: min(n_taps, r.size)] = r[:n_taps]
    return scipy.linalg.toeplitz(c)


def band_basis(
    filters: np.ndarray, i: int, n_taps: int, floor_db: float = DEFAULT_BAND_FLOOR_DB
) -> np.ndarray:
    """An orthonormal basis ``V`` (``n_taps x m``) of the ``n_taps``-tap FIRs that region
    ``i``'s analysis filter ``filters[i]`` passes more than the other regions' filters do.

    With ``C_j = E[phi phi^T]`` for ``phi`` the last ``n_taps`` samples of ``filters[j]``
    applied to unit white noise, the columns of ``V`` are the eigenvectors of
    ``C_i - sum_{j != i} C_j`` whose eigenvalue is at least ``10^(floor_db / 10)`` of the
    largest eigenvalue of ``C_i``. The filtered reference of the region, ``x_i = R_hat_i H_i
    a``, excites (almost) only the directions of ``C_i``; leaving out those a neighbour passes
    as much makes the regions' bases (almost) disjoint, so no direction can be cancelled by two
    parts (around a band edge), along which their taps would drift apart without bound."""
    H = np.atleast_2d(np.asarray(filters, dtype=np.float64))
    own = _band_correlation(H[i], n_taps)
    other = sum(
        (_band_correlation(H[j], n_taps) for j in range(H.shape[0]) if j != i),
        np.zeros_like(own),
    )
    top = float(scipy.linalg.eigh(own, eigvals_only=True).max())
    w, v = scipy.linalg.eigh(own - other)
    keep = w >= 10.0 ** (floor_db / 10.0) * top
    if not keep.any():
        raise SpecError(f"delayless: region {i}'s band holds no direction of its own")
    return np.ascontiguousarray(v[:, keep])


UPDATES = ("rls", "nlms")
"""How the region parts adapt: ``"rls"`` (:class:`~freqsep.blocks.DelaylessRegionFxRLS`, in the
band basis) or ``"nlms"`` (:class:`~freqsep.blocks.DelaylessRegionController`)."""


def delayless_controller(
    r,
    i: int,
    spec: FreqSepSpec,
    *,
    update: str = "rls",
    mu: float = DEFAULT_MU,
    leak: float = DEFAULT_LEAK,
    delta: float = 1e-12,
    lam: float = DEFAULT_LAM,
    p0: float = DEFAULT_P0,
    every: int = DEFAULT_EVERY,
    floor_db: float | None = DEFAULT_BAND_FLOOR_DB,
    project_every: int = DEFAULT_PROJECT_EVERY,
    watch: bool = DEFAULT_WATCH,
    recheck: int = DEFAULT_RECHECK,
):
    """Region ``i``'s part of the delayless controller (the ``"delayless"`` controller variant,
    :func:`~freqsep.application.builder.variant`, which resolves per-region lists): its band
    basis (:func:`band_basis` of the region's filter) and its update (:data:`UPDATES`)."""
    if update not in UPDATES:
        raise SpecError(f"delayless.update: one of {', '.join(UPDATES)}, got {update!r}")
    if update == "rls" and floor_db is None:
        raise SpecError("delayless.floor_db: the RLS update needs a band basis (a number)")
    basis = None
    if floor_db is not None:
        basis = band_basis(region_filters(spec)[0], i, r.n_q, floor_db=float(floor_db))
    if update == "rls":
        # with watch and several regions: the band watch, its probes and rechecks, and the
        # PlantWatch (the builder adds it for controllers that take its command)
        n_reg = len(spec.regions)
        kw = {}
        if watch and n_reg > 1:
            kw = {"supervisor_bands": n_reg, "supervisor_slot": i, "supervisor_recheck": recheck}
        return blocks.DelaylessRegionFxRLS(
            basis, lam=lam, p0=p0, every=every, **supervisor_options(spec), **kw
        )
    return blocks.DelaylessRegionController(
        r.n_q,
        mu=mu,
        leak=leak,
        delta=delta,
        basis=basis,
        project_every=project_every,
        **supervisor_options(spec),
    )


def delayless_spec(
    spec: FreqSepSpec,
    *,
    taps: int = DEFAULT_TAPS,
    mu: float | Sequence[float] = DEFAULT_MU,
    leak: float | Sequence[float] = DEFAULT_LEAK,
    delta: float = 1e-12,
    dwell: int = DEFAULT_DWELL,
    floor_db: float | None = DEFAULT_BAND_FLOOR_DB,
    project_every: int = DEFAULT_PROJECT_EVERY,
    update: str = "rls",
    lam: float | Sequence[float] = DEFAULT_LAM,
    p0: float = DEFAULT_P0,
    every: int = DEFAULT_EVERY,
    watch: bool = DEFAULT_WATCH,
    recheck: int = DEFAULT_RECHECK,
) -> FreqSepSpec:
    """``spec`` (FREQ_SEPA) as the delayless controller: every region's controller a
    ``taps``-tap part on the full-band accelerometer (:func:`delayless_controller`:
    ``update = "rls"``, :class:`~freqsep.blocks.DelaylessRegionFxRLS` with ``lam``, ``p0``,
    ``every``; ``"nlms"``, :class:`~freqsep.blocks.DelaylessRegionController` with ``mu``,
    ``leak``, ``delta``, ``project_every``; ``floor_db`` sets the band bases; ``mu``,
    ``leak`` and ``lam`` one number or one per region; ``watch`` and ``recheck``: the band
    watch, :data:`DEFAULT_WATCH` and :data:`DEFAULT_RECHECK`), and the tracking schedule with
    ``dwell`` samples of control before the next region's identification (see the module
    docstring). The identification (models, warm-up, excitation, listening phase) and the
    supervisors are ``spec``'s."""
    regions = tuple(dataclasses.replace(r, n_q=int(taps), theta0_q=None) for r in spec.regions)
    schedule = dataclasses.replace(
        spec.schedule,
        mode="tracking",
        tracking="regions",
        min_dwell=0,
        max_dwell=int(dwell),
        check_every=int(dwell),
        joint_dwell=0,
    )
    controller = variant(
        "controller",
        "delayless",
        update=update,
        mu=mu,
        leak=leak,
        delta=delta,
        lam=lam,
        p0=p0,
        every=every,
        floor_db=floor_db,
        project_every=project_every,
        watch=watch,
        recheck=recheck,
    )
    blocks = {**dict(spec.blocks), "controller": controller}
    return spec.with_(
        name=f"{spec.name}_delayless", regions=regions, schedule=schedule, blocks=blocks
    )


def mapped_bound_db(
    a: np.ndarray,
    d: np.ndarray,
    actuators: Sequence,
    filters: np.ndarray,
    region_actuator: Sequence[int],
    *,
    taps: int = DEFAULT_TAPS,
    start: int = 0,
    fs: float | None = None,
    floor_db: float = DEFAULT_BAND_FLOOR_DB,
) -> float:
    """The least-squares bound of the delayless structure, in dB over the rows ``[start, n)``:
    region ``i``'s part is ``V_i c_i`` (:func:`band_basis`, ``taps`` taps) on the full-band
    ``a`` through the TRUE path of its actuator ``region_actuator[i]``::

        min_c || d + sum_i sum_col c_i,col (V_i[:, col] * (R_act(i) a)) ||^2

    ``actuators``: the actuators' paths (anything :func:`freqsep.library.lti.as_model` takes).
    With one region whose filter passes everything this is the causal full-band FIR bound of
    ``taps`` taps; the gap between the two is what the region-to-actuator mapping costs."""
    from ..library import lti
    from ..library.evaluation import LeastSquaresAccumulator

    a = np.asarray(a, dtype=np.float64)
    d = np.asarray(d, dtype=np.float64)
    H = np.atleast_2d(np.asarray(filters, dtype=np.float64))
    models = [lti.as_model(m, fs=fs) for m in actuators]
    xs = [m.simulate(a) for m in models]
    bases = [band_basis(H, i, taps, floor_db) for i in range(H.shape[0])]
    acc = LeastSquaresAccumulator(sum(V.shape[1] for V in bases))
    first = max(int(start), taps - 1)
    step = 1 << 16
    for k in range(first, d.size, step):
        hi = min(k + step, d.size)
        cols = []
        for i, V in enumerate(bases):
            x = xs[region_actuator[i]][k - taps + 1 : hi]
            lags = np.lib.stride_tricks.sliding_window_view(x, taps)[:, ::-1]
            cols.append(lags @ V)
        acc.update(np.hstack(cols), d[k:hi])
    return float(acc.solve()[1])
